# One image for every service of docker-compose.yml: Ray head, Ray workers and the API.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /app

# Dependencies first, so that a code change does not reinstall torch and Ray.
COPY pyproject.toml README.md ./
COPY arboids arboids
COPY envs envs
COPY policies policies
COPY league league
RUN pip install .
COPY configs configs

# The league directory is a volume shared by every container (snapshots, logs, token file).
ENV ARBOIDS_LEAGUE_ROOT=/leagues
RUN useradd --create-home --uid 1000 arboids && mkdir /leagues && chown arboids /leagues
USER arboids
VOLUME ["/leagues"]
