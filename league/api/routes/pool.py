from typing import Annotated, Literal

from fastapi import APIRouter, Path

from ...config import NAME_PATTERN
from ...services import leagues, pool
from ...services.views import LeaguePublic, MemberPublic, league_public
from ..deps import LEAGUE_ERRORS, LeagueDep, SettingsDep
from ..schemas import error_responses

router = APIRouter(tags=["pool"])


@router.get("/leagues", response_model=list[str])
def list_leagues(settings: SettingsDep) -> list[str]:
    return leagues.list_leagues(settings.root)


@router.get("/leagues/{name}", response_model=LeaguePublic,
            responses=error_responses(404, 409, 422, 503))
def league_status(name: Annotated[str, Path(pattern=NAME_PATTERN)],
                  settings: SettingsDep) -> LeaguePublic:
    """Phases, pool size per side and matrix coverage of one league."""
    return league_public(leagues.status(leagues.open_league(settings.root, name)))


@router.get("/pool", response_model=list[MemberPublic], responses=LEAGUE_ERRORS)
def list_pool(league: LeagueDep,
              side: Literal["defender", "attacker"] | None = None) -> list[MemberPublic]:
    return [MemberPublic.model_validate(m) for m in pool.pool(league, side)]
