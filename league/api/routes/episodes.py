from typing import Annotated

from fastapi import APIRouter, Path, Query

from ...config import NAME_PATTERN
from ...services import episodes, leagues
from ..deps import SettingsDep
from ..schemas import EpisodePublic, error_responses

router = APIRouter(tags=["matrix"])

Member = Annotated[str, Query(pattern=NAME_PATTERN, description="A pool member's name.")]


# A plain function: Starlette runs it in its thread pool, so the episode never holds up the
# event loop.
@router.get("/leagues/{name}/episode", response_model=EpisodePublic,
            responses=error_responses(400, 404, 409, 422, 503))
def watch_episode(
    name: Annotated[str, Path(pattern=NAME_PATTERN)],
    settings: SettingsDep,
    defender: Member,
    attacker: Member,
    seed: Annotated[int, Query(ge=0, le=episodes.MAX_SEED)] = 0,
    agility: Annotated[float | None, Query(
        ge=episodes.MIN_AGILITY, le=episodes.MAX_AGILITY,
        description="The attacker's agility L; the league's environment's when left out.")] = None,
) -> EpisodePublic:
    """One episode of `defender` against `attacker` from `seed`, played on each request: the pose
    of every boat at every step, and how it ended."""
    handle = leagues.open_league(settings.root, name)
    return EpisodePublic.model_validate(
        episodes.episode(handle, defender, attacker, seed, agility))
