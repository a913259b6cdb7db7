"""HTTP API of the league (FastAPI): pool, ratings, matrix, jobs and evaluations."""

from .main import create_app, serve
from .settings import Settings

__all__ = ["Settings", "create_app", "serve"]
