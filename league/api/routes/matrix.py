from fastapi import APIRouter

from ...services import matrix
from ...services.views import MatrixPublic, matrix_public
from ..deps import LEAGUE_ERRORS, LeagueDep

router = APIRouter(tags=["matrix"])


@router.get("/matrix", response_model=MatrixPublic, responses=LEAGUE_ERRORS)
def get_matrix(league: LeagueDep) -> MatrixPublic:
    """Cross-play cells played so far (defender success rate and outcome counts)."""
    return matrix_public(matrix.matrix(league))
