"""Shared by the routes: the bearer token scheme, the league asked for, and the error answers
the OpenAPI document lists (the settings and a refusal's answer: `league.web`)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Query, Security
from fastapi.security import HTTPBearer

from ..config import NAME_PATTERN
from ..services import leagues
from ..web import SettingsDep
from .schemas import error_responses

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
