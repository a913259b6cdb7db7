from fastapi import APIRouter

from ...champion import champion_name
from ...services import ratings
from ...services.views import RatingsPublic, ratings_public
from ..deps import LEAGUE_ERRORS, LeagueDep

router = APIRouter(tags=["ratings"])


@router.get("/ratings", response_model=RatingsPublic, responses=LEAGUE_ERRORS)
def get_ratings(league: LeagueDep, nash: bool = False) -> RatingsPublic:
    """Stored OpenSkill leaderboards per role, the champion defender's row marked
    (`champion: true`); `nash=true` adds Nash averaging of the matrix."""
    return ratings_public(ratings.ratings(league), ratings.nash(league) if nash else None,
                          champion_name(league))
