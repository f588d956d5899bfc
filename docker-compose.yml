# Scalewatch on PostgreSQL: the database, the API and its workers. The embedded default
# (`scalewatch serve` alone: SQLite in the data directory, the worker in the same process)
# needs none of this.
#
#   cp .env.example .env            # then set SCALEWATCH_DB_PASSWORD in .env (kept out of git)
#   docker compose up -d --build
#   docker compose exec api scalewatch keys create --role admin
#   docker compose up -d --scale worker=3      # more workers: they share the queue
#
# One image (scalewatch:local, or SCALEWATCH_IMAGE) serves the API and the workers. They share
# the raw recordings (volume scalewatch-data) and the database; each migrates at start (under
# an advisory lock) once PostgreSQL is healthy. PostgreSQL is not published on the host: only
# the services reach it, on the compose network. The API is published on 127.0.0.1 only; put a
# TLS-terminating proxy in front of it and set SCALEWATCH_PUBLIC_URL (docs/configuration.md).
x-scalewatch: &scalewatch
  image: ${SCALEWATCH_IMAGE:-scalewatch:local}
  build: .
  env_file: .env
  environment: &scalewatch-env
    SCALEWATCH_DATABASE_URL: postgresql://scalewatch:${SCALEWATCH_DB_PASSWORD:?set SCALEWATCH_DB_PASSWORD in .env (see .env.example)}@postgres:5432/scalewatch
    SCALEWATCH_DATA_DIR: /data
    SCALEWATCH_EMBEDDED_WORKER: "false"
    SCALEWATCH_DB_WAIT_S: "60"
  volumes:
    - scalewatch-data:/data
  depends_on:
    postgres:
      condition: service_healthy
  restart: unless-stopped

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: scalewatch
      POSTGRES_PASSWORD: ${SCALEWATCH_DB_PASSWORD:?set SCALEWATCH_DB_PASSWORD in .env (see .env.example)}
      POSTGRES_DB: scalewatch
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U scalewatch -d scalewatch"]
      interval: 5s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  api:
    <<: *scalewatch
    command: ["scalewatch", "serve", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "127.0.0.1:${SCALEWATCH_HTTP_PORT:-8000}:8000"
    healthcheck:
      # ready: the database answers at the migrated revision and the library is loaded
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=4)"]
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 60s

  worker:
    <<: *scalewatch
    command: ["scalewatch", "worker"]
    environment:
      <<: *scalewatch-env
      SCALEWATCH_WORKER_HEARTBEAT_FILE: /tmp/scalewatch-worker.alive
    healthcheck:
      test: ["CMD", "scalewatch", "worker", "--healthcheck"]
      interval: 15s
      timeout: 10s
      retries: 4
      start_period: 60s

volumes:
  postgres-data:
  scalewatch-data:
