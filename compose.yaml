# The whole system as containers: one image (deploy/Dockerfile, built by `make image`), a router
# with TLS, mutual TLS, authentication and ACL, one container per service, on a network of its
# own in 198.18.20.0/24. `docker compose up` (or Debian's docker-compose against podman's
# Docker API: docs/deployment.md); recordings land in the `runs` volume.
# Secrets: the `credentials` job makes the CA and every user's keys in the `ca` volume, which no
# service mounts, and copies each container only its own share (`myolink security bundle`).
# Run for real by tests/deploy/test_compose_run.py (`make deploy-test`); validated offline by
# tests/test_compose.py.
x-service: &service
  image: myolink:latest
  depends_on:
    router:
      condition: service_healthy
  restart: on-failure
  stop_grace_period: 10s
  healthcheck: &health
    test: ["CMD-SHELL", "myolink health $${MYOLINK_SERVICE} -c deploy/hosts/compose.toml"]
    interval: 10s
    timeout: 5s
    retries: 3
    start_period: 20s

services:
  credentials:  # one-shot: a private CA, the router's certificate, a password and client certificate per user
    image: myolink:latest
    entrypoint:
      - sh
      - -ec
      - |
        test -f /ca/users.txt || myolink security init --out /ca --names router,localhost
        myolink security bundle --credentials /ca --out /share/router --router
        myolink security bundle --credentials /ca --out /share/router --users ctl
        for svc in recorder robot prosthesis arm_tracker hand_tracker acquisition; do
          myolink security bundle --credentials /ca --out /share/$$svc --users $$svc
        done
    volumes:
      - ca:/ca
      - cred_router:/share/router
      - cred_recorder:/share/recorder
      - cred_robot:/share/robot
      - cred_prosthesis:/share/prosthesis
      - cred_arm_tracker:/share/arm_tracker
      - cred_hand_tracker:/share/hand_tracker
      - cred_acquisition:/share/acquisition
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
      - cred_router:/credentials:ro
    ports:
      - "127.0.0.1:7447:7447"  # this host's own tools (myolink ctl, view) reach it; no other host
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
    volumes:
      - cred_recorder:/credentials:ro
      - runs:/runs
    environment:
      MYOLINK_SERVICE: recorder

  robot:
    <<: *service
    command: ["run", "robot", "-c", "deploy/hosts/compose.toml"]
    volumes:
      - cred_robot:/credentials:ro
    environment:
      MYOLINK_SERVICE: robot

  prosthesis:
    <<: *service
    command: ["run", "prosthesis", "-c", "deploy/hosts/compose.toml"]
    volumes:
      - cred_prosthesis:/credentials:ro
    environment:
      MYOLINK_SERVICE: prosthesis

  arm_tracker:
    <<: *service
    command: ["run", "arm_tracker", "-c", "deploy/hosts/compose.toml"]
    volumes:
      - cred_arm_tracker:/credentials:ro
      - runs:/runs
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
      - cred_hand_tracker:/credentials:ro
      - models:/models:ro
    environment:
      MYOLINK_SERVICE: hand_tracker

  acquisition:  # last: the operator starts once every consumer answers
    <<: *service
    command: ["run", "acquisition", "-c", "deploy/hosts/compose.toml"]
    depends_on:
      router:
        condition: service_healthy
      recorder:
        condition: service_healthy
      robot:
        condition: service_healthy
      prosthesis:
        condition: service_healthy
      hand_tracker:
        condition: service_healthy
      arm_tracker:
        condition: service_healthy
    volumes:
      - cred_acquisition:/credentials:ro
    environment:
      MYOLINK_SERVICE: acquisition

networks:
  default:
    ipam:
      config:
        - subnet: 198.18.20.0/24

volumes:
  ca:
  models:
  runs:
  cred_router:
  cred_recorder:
  cred_robot:
  cred_prosthesis:
  cred_arm_tracker:
  cred_hand_tracker:
  cred_acquisition:
