"""Server settings: where the leagues live and the bearer token for state-changing requests.

The token comes from `ARBOIDS_API_TOKEN`, or else from `<root>/.api-token`, which is generated
(random, mode 0600) the first time the server starts without one.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, SecretStr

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
