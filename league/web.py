"""What the HTTP API and the dashboard both serve with: the server's settings (where the leagues
live, the bearer token for state-changing requests), how a request reaches them, and the status
and public message of a refusal.

The token comes from `ARBOIDS_API_TOKEN`, or else from `<root>/.api-token`, which is generated
(random, mode 0600) the first time the server starts without one.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request, status
from pydantic import BaseModel, ConfigDict, Field, SecretStr

from .errors import Conflict, LeagueError, NotFound, Unavailable, redact

TOKEN_ENV = "ARBOIDS_API_TOKEN"
ROOT_ENV = "ARBOIDS_LEAGUE_ROOT"
TOKEN_FILE = ".api-token"
MIN_TOKEN_LENGTH = 16


class Settings(BaseModel):
    model_config = ConfigDict(frozen=True)

    root: Path = Field(description="Folder holding one directory per league.")
    token: SecretStr = Field(min_length=MIN_TOKEN_LENGTH,
                             description="Bearer token required by every POST and DELETE.")


def load_token(root: Path) -> tuple[str, Path | None]:
    """(token, path of a token file created just now, else None)."""
    from_env = os.environ.get(TOKEN_ENV)
    if from_env:
        return from_env, None
    path = Path(root) / TOKEN_FILE
    if path.is_file():
        return path.read_text(encoding="utf-8").strip(), None
    path.parent.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    # O_EXCL: never overwrite a token another server wrote meanwhile; 0600: owner only.
    handle = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(handle, "w", encoding="utf-8") as stream:
        stream.write(token + "\n")
    return token, path


def settings_from_env(root: Path | None = None) -> tuple[Settings, Path | None]:
    """Settings for `root` (default `$ARBOIDS_LEAGUE_ROOT` or ./leagues) and a new token file."""
    root = Path(root or os.environ.get(ROOT_ENV, "leagues"))
    token, created = load_token(root)
    return Settings(root=root, token=token), created


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings)]

_STATUS = ((NotFound, status.HTTP_404_NOT_FOUND),
           (Conflict, status.HTTP_409_CONFLICT),
           (Unavailable, status.HTTP_503_SERVICE_UNAVAILABLE),
           (LeagueError, status.HTTP_400_BAD_REQUEST))


def public_error(error: LeagueError, settings: Settings) -> tuple[int, str]:
    """The HTTP status of a refusal and its message as any client may read it."""
    code = next(code for kind, code in _STATUS if isinstance(error, kind))
    # Messages name leagues, not folders; should one slip through, the server's root is hidden.
    return code, redact(str(error)).replace(str(settings.root.resolve()), "<root>")
