# PostgreSQL for Scalewatch. The embedded default (SQLite in the data directory) needs none of
# this; the API and the worker services join this file when the service exists.
services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: scalewatch
      POSTGRES_PASSWORD: scalewatch
      POSTGRES_DB: scalewatch
    ports:
      - "127.0.0.1:5432:5432"
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U scalewatch -d scalewatch"]
      interval: 5s
      timeout: 5s
      retries: 10

volumes:
  postgres-data:
