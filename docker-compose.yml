# A league on a Ray cluster: `docker compose up --scale ray-worker=4`.
#
# Every container mounts the same `leagues` volume at /leagues, so a snapshot written by a job
# is readable by the Ray tasks that evaluate it on any worker. A job started through the API is
# submitted to the Ray head's job API (RAY_API_SERVER_ADDRESS) and its worker runs on the
# cluster; the API reads the job's status from there. The head's dashboard (the job API) is
# reachable on the compose network only: it is not published.
#
# Required environment (e.g. in a .env file next to this one):
#   ARBOIDS_API_TOKEN   bearer token for every POST and DELETE to the API
#   POSTGRES_PASSWORD   password of the league database
#   RAY_AUTH_TOKEN      token every Ray node and client shows the cluster (openssl rand -hex 32)

x-arboids: &arboids
  build: .
  image: arboids-league:latest
  volumes:
    - leagues:/leagues
  environment: &arboids-env
    ARBOIDS_LEAGUE_ROOT: /leagues
    ARBOIDS_DATABASE_URL: postgresql://arboids:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/arboids
    RAY_ADDRESS: ray-head:6379
    RAY_AUTH_MODE: token
    RAY_AUTH_TOKEN: ${RAY_AUTH_TOKEN:?set RAY_AUTH_TOKEN}

services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: arboids
      POSTGRES_DB: arboids
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "arboids", "-d", "arboids"]
      interval: 5s
      retries: 10

  ray-head:
    <<: *arboids
    command: ["ray", "start", "--head", "--port", "6379", "--dashboard-host", "0.0.0.0",
              "--dashboard-port", "8265", "--block"]
    shm_size: 2gb

  ray-worker:
    <<: *arboids
    command: ["ray", "start", "--address", "ray-head:6379", "--block"]
    depends_on: [ray-head]
    shm_size: 2gb
    deploy:
      replicas: 2

  api:
    <<: *arboids
    command: ["arboids", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      <<: *arboids-env
      ARBOIDS_API_TOKEN: ${ARBOIDS_API_TOKEN:?set ARBOIDS_API_TOKEN}
      RAY_API_SERVER_ADDRESS: http://ray-head:8265  # where jobs are submitted
    ports:
      - "127.0.0.1:8000:8000"  # published on the host's loopback only
    depends_on:
      postgres:
        condition: service_healthy
      ray-head:
        condition: service_started

volumes:
  leagues:
  pgdata:
