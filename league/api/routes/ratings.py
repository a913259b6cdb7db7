from fastapi import APIRouter

from ...services import ratings
from ..deps import LEAGUE_ERRORS, LeagueDep
from ..schemas import RatingsPublic, ratings_public

router = APIRouter(tags=["ratings"])


@router.get("/ratings", response_model=RatingsPublic, responses=LEAGUE_ERRORS)
def get_ratings(league: LeagueDep, nash: bool = False) -> RatingsPublic:
    """Stored OpenSkill leaderboards per role; `nash=true` adds Nash averaging of the matrix."""
    return ratings_public(ratings.ratings(league), ratings.nash(league) if nash else None)
