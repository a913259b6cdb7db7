from fastapi import APIRouter, status

from ...services import ensembles, leagues
from ...services.views import EnsemblePublic, ensemble_public
from ..deps import LEAGUE_ERRORS, POST_ERRORS, LeagueDep, SettingsDep, TokenRequired
from ..schemas import EnsembleCreate

router = APIRouter(tags=["ensembles"])


@router.post("/ensembles", response_model=EnsemblePublic, status_code=status.HTTP_201_CREATED,
             dependencies=[TokenRequired], responses=POST_ERRORS)
def create_ensemble(body: EnsembleCreate, settings: SettingsDep) -> EnsemblePublic:
    """Store a named mixture of attackers, to evaluate defenders against."""
    league = leagues.open_league(settings.root, body.league)
    return ensemble_public(ensembles.create_ensemble(league, body.name, body.weights))


@router.get("/ensembles", response_model=list[EnsemblePublic], responses=LEAGUE_ERRORS)
def list_ensembles(league: LeagueDep) -> list[EnsemblePublic]:
    return [ensemble_public(ensembles.get_ensemble(league, name))
            for name in ensembles.list_ensembles(league)]
