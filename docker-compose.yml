# Production-like deployment. Set GAUSSLAB_SECRET_KEY and POSTGRES_PASSWORD in .env.
# Station workers run on the lab PCs wired to the instruments (`gausslab worker
# --queues station.<name>` with GAUSSLAB_STATION_FILE); here the virtual lab stands in.
x-gausslab: &gausslab
  build: .
  image: gausslab:latest
  environment:
    GAUSSLAB_DATABASE_URL: postgresql+psycopg://gausslab:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/gausslab
    GAUSSLAB_BROKER_URL: redis://redis:6379/0
    GAUSSLAB_SECRET_KEY: ${GAUSSLAB_SECRET_KEY:?set GAUSSLAB_SECRET_KEY}
    GAUSSLAB_STATION_NAME: sim
    GAUSSLAB_STATION_FILE: /app/var/station.json
  depends_on:
    postgres: {condition: service_healthy}
    redis: {condition: service_healthy}

services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: gausslab
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}
      POSTGRES_DB: gausslab
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "gausslab"]
      interval: 5s
      retries: 20

  redis:
    image: redis:7
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      retries: 20

  api:
    <<: *gausslab
    command: sh -c "gausslab migrate && gausslab serve --host 0.0.0.0 --port 8000"
    ports: ["8000:8000"]

  worker:
    <<: *gausslab
    command: gausslab worker --queues solve,reports --concurrency 2

  # The virtual lab and its station worker share the pty devices, so they share a container.
  station-sim:
    <<: *gausslab
    command: sh -c "gausslab sim --descriptor /app/var/station.json & sleep 3 && gausslab worker --queues station.sim --concurrency 1"

volumes:
  pgdata:
