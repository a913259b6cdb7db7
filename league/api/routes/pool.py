from typing import Literal

from fastapi import APIRouter

from ... import service
from ..deps import LeagueDep, SettingsDep
from ..schemas import LeaguePublic, MemberPublic, league_public

router = APIRouter(tags=["pool"])


@router.get("/leagues", response_model=list[str])
def list_leagues(settings: SettingsDep) -> list[str]:
    return service.list_leagues(settings.root)


@router.get("/league", response_model=LeaguePublic)
def league_status(league: LeagueDep) -> LeaguePublic:
    return league_public(service.status(league))


@router.get("/pool", response_model=list[MemberPublic])
def list_pool(league: LeagueDep,
              side: Literal["defender", "attacker"] | None = None) -> list[MemberPublic]:
    return [MemberPublic.model_validate(m) for m in service.pool(league, side)]
