"""The web dashboard at / of `arboids serve`: server-rendered pages over the service layer."""

from .pages import mount

__all__ = ["mount"]
