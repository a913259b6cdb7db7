"""Shared by the routes: settings, the bearer token scheme, the league asked for, and how a
refusal of the service layer is answered."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Query, Request, Security, status
from fastapi.security import HTTPBearer

from ..config import NAME_PATTERN
from ..errors import Conflict, LeagueError, NotFound, Unavailable, redact
from ..services import leagues
from .schemas import error_responses
from .settings import Settings


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings)]

# Declares the bearer scheme on a route (OpenAPI). It checks nothing itself: `guard.BodyGuard`
# checks the token of every request with a body, before the body is read.
TokenRequired = Security(HTTPBearer(auto_error=False, description="The server's API token."))


def get_league(
    settings: SettingsDep,
    league: Annotated[str | None, Query(pattern=NAME_PATTERN, description=(
        "League name; may be left out when the server holds exactly one league."))] = None,
) -> leagues.LeagueHandle:
    return leagues.open_league(settings.root, league)


LeagueDep = Annotated[leagues.LeagueHandle, Depends(get_league)]

# What the OpenAPI document lists: a route on one league (LeagueDep), and a POST (TokenRequired).
LEAGUE_ERRORS = error_responses(400, 404, 409, 422, 503)
POST_ERRORS = error_responses(400, 401, 403, 404, 409, 413, 422, 503)

_STATUS = ((NotFound, status.HTTP_404_NOT_FOUND),
           (Conflict, status.HTTP_409_CONFLICT),
           (Unavailable, status.HTTP_503_SERVICE_UNAVAILABLE),
           (LeagueError, status.HTTP_400_BAD_REQUEST))


def public_error(error: LeagueError, settings: Settings) -> tuple[int, str]:
    """The HTTP status of a refusal and its message as any client may read it."""
    code = next(code for kind, code in _STATUS if isinstance(error, kind))
    # Messages name leagues, not folders; should one slip through, the server's root is hidden.
    return code, redact(str(error)).replace(str(settings.root.resolve()), "<root>")
