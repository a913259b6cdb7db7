"""Dependencies shared by the routes: settings, the bearer token check, the league asked for."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Query, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from .. import service
from ..config import NAME_PATTERN
from .settings import Settings


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings)]
_bearer = HTTPBearer(auto_error=False, description="The server's API token.")


def require_token(
    settings: SettingsDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """401 without a bearer token, 403 with a wrong one (compared in constant time)."""
    if credentials is None:
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "a bearer token is required",
                            headers={"WWW-Authenticate": "Bearer"})
    expected = settings.token.get_secret_value().encode()
    if not secrets.compare_digest(credentials.credentials.encode(), expected):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "the bearer token is not valid")


TokenRequired = Depends(require_token)


def get_league(
    settings: SettingsDep,
    league: Annotated[str | None, Query(pattern=NAME_PATTERN, description=(
        "League name; may be left out when the server holds exactly one league."))] = None,
) -> service.LeagueHandle:
    return service.open_league(settings.root, league)


LeagueDep = Annotated[service.LeagueHandle, Depends(get_league)]
