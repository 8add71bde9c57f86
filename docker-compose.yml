# Scale-out deployment: PostgreSQL and Redis, a one-shot migration, the API, any number of
# workers and the dashboard, all from one image (Dockerfile).
#
#   export TCOPT_API_TOKEN=$(python -c 'import secrets; print(secrets.token_urlsafe(32))')
#   docker compose up -d --scale worker=4
#   tcopt sweep reaching --targets original --solvers bo,cmaes     # with the same token
#
# The API and the dashboard publish on 127.0.0.1 only. The dashboard has no login of its
# own: to reach it from elsewhere, put it behind a reverse proxy that checks the same bearer
# token (or another login) and terminates TLS; do not publish its port on 0.0.0.0.
name: tcopt

x-tcopt: &tcopt
  build: .
  image: tcopt:latest
  restart: unless-stopped
  environment:
    DATABASE_URL: postgresql+psycopg://tcopt:${POSTGRES_PASSWORD:-tcopt}@postgres:5432/tcopt
    BROKER_URL: redis://redis:6379/0
    TCOPT_API_TOKEN: ${TCOPT_API_TOKEN:?set TCOPT_API_TOKEN to a secret}
    TCOPT_WORKER_CONCURRENCY: ${TCOPT_WORKER_CONCURRENCY:-1}
  depends_on: &after-migrate
    migrate:
      condition: service_completed_successfully
    redis:
      condition: service_healthy

services:
  redis:
    image: redis:7-alpine
    command: ["redis-server", "--appendonly", "yes"]
    restart: unless-stopped
    volumes: ["redis:/data"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      retries: 10

  postgres:
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: tcopt
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-tcopt}
      POSTGRES_DB: tcopt
    volumes: ["postgres:/var/lib/postgresql/data"]
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "tcopt", "-d", "tcopt"]
      interval: 5s
      retries: 10

  migrate:  # alembic upgrade head, once, before anything else starts
    <<: *tcopt
    restart: "no"
    command: ["python", "-m", "services.store.migrate"]
    depends_on:
      postgres:
        condition: service_healthy

  api:
    <<: *tcopt
    command: ["python", "-m", "services.api", "--host", "0.0.0.0", "--port", "8000"]
    ports: ["127.0.0.1:8000:8000"]
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health')"]
      interval: 10s
      retries: 5

  worker:  # scale with: docker compose up --scale worker=N
    <<: *tcopt
    command: ["celery", "-A", "services.worker.app", "worker", "--loglevel=WARNING",
              "--without-gossip", "--without-mingle", "--without-heartbeat"]
    stop_grace_period: 60s  # SIGTERM lets a running rollout finish and store its result

  dashboard:  # reads the database only; see the note on exposure at the top
    <<: *tcopt
    command: ["python", "-m", "services.dashboard", "--host", "0.0.0.0", "--port", "8080"]
    ports: ["127.0.0.1:8080:8080"]

volumes:
  postgres:
  redis:
