# The whole system as containers: one image (deploy/Dockerfile), a router with TLS,
# authentication and ACL, one container per service. `docker compose up`; recordings land in
# the `runs` volume. Validated offline by tests/test_compose.py (`docker-compose config`).
x-service: &service
  image: myolink:latest
  depends_on:
    router:
      condition: service_healthy
  volumes:
    - credentials:/credentials:ro
    - runs:/runs
  restart: on-failure
  stop_grace_period: 10s

services:
  credentials:  # one-shot: a private CA, the router's certificate, one password per service
    image: myolink:latest
    build:
      context: .
      dockerfile: deploy/Dockerfile
    entrypoint: ["sh", "-c", "test -f /credentials/users.txt || myolink security init --out /credentials --names router,localhost"]
    volumes:
      - credentials:/credentials
    restart: "no"

  models:  # one-shot: the hand tracker's models, trained on a synthetic cued session
    image: myolink:latest
    entrypoint: ["sh", "-c", "test -f /models/force.json || (myolink train gesture --out /models/gesture.json && myolink train force --out /models/force.json)"]
    volumes:
      - models:/models
    restart: "no"

  router:
    image: myolink:latest
    command: ["router", "--config", "deploy/zenoh/router.json5", "--credentials", "/credentials", "--listen", "tls/0.0.0.0:7447"]
    depends_on:
      credentials:
        condition: service_completed_successfully
    volumes:
      - credentials:/credentials:ro
    ports:
      - "7447:7447"
    healthcheck:
      test: ["CMD", "myolink", "health", "-c", "deploy/hosts/compose.toml", "--connect", "tls/localhost:7447"]
      interval: 5s
      timeout: 5s
      retries: 3
      start_period: 5s
    restart: unless-stopped

  recorder:
    <<: *service
    command: ["run", "recorder", "-c", "deploy/hosts/compose.toml"]
    healthcheck: &health
      test: ["CMD-SHELL", "myolink health $${MYOLINK_SERVICE} -c deploy/hosts/compose.toml"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s
    environment:
      MYOLINK_SERVICE: recorder

  robot:
    <<: *service
    command: ["run", "robot", "-c", "deploy/hosts/compose.toml"]
    healthcheck: *health
    environment:
      MYOLINK_SERVICE: robot

  prosthesis:
    <<: *service
    command: ["run", "prosthesis", "-c", "deploy/hosts/compose.toml"]
    healthcheck: *health
    environment:
      MYOLINK_SERVICE: prosthesis

  arm_tracker:
    <<: *service
    command: ["run", "arm_tracker", "-c", "deploy/hosts/compose.toml"]
    healthcheck: *health
    environment:
      MYOLINK_SERVICE: arm_tracker

  hand_tracker:
    <<: *service
    command: ["run", "hand_tracker", "-c", "deploy/hosts/compose.toml"]
    depends_on:
      router:
        condition: service_healthy
      models:
        condition: service_completed_successfully
    volumes:
      - credentials:/credentials:ro
      - models:/models:ro
      - runs:/runs
    healthcheck: *health
    environment:
      MYOLINK_SERVICE: hand_tracker

  acquisition:
    <<: *service
    command: ["run", "acquisition", "-c", "deploy/hosts/compose.toml"]
    depends_on:
      router:
        condition: service_healthy
      robot:
        condition: service_healthy
      hand_tracker:
        condition: service_healthy
      arm_tracker:
        condition: service_healthy
    healthcheck: *health
    environment:
      MYOLINK_SERVICE: acquisition

volumes:
  credentials:
  models:
  runs:
