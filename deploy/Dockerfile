# One image for every myolink service and the router; compose.yaml picks the command.
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends openssl iproute2 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY common ./common
COPY services ./services
COPY deploy ./deploy
RUN pip install --no-cache-dir .
ENTRYPOINT ["myolink"]
