"""HTTP API of the league (FastAPI): pool, ratings, matrix, jobs and evaluations."""

from ..web import Settings
from .main import create_app, serve

__all__ = ["Settings", "create_app", "serve"]
