from fastapi import APIRouter, status

from ...services import jobs, leagues
from ...services.views import JobPublic, job_public
from ..deps import POST_ERRORS, SettingsDep, TokenRequired
from ..schemas import EvaluationCreate, job_params

router = APIRouter(tags=["evaluations"])


@router.post("/evaluations", response_model=JobPublic, status_code=status.HTTP_202_ACCEPTED,
             dependencies=[TokenRequired], responses=POST_ERRORS)
def create_evaluation(body: EvaluationCreate, settings: SettingsDep) -> JobPublic:
    """Evaluate a member against the pool or an ensemble, or a defender against one scripted
    attacker on the league's evaluation seeds, as a background job."""
    league = leagues.open_league(settings.root, body.league)
    return job_public(league.name, jobs.submit_job(league, job_params(body)))
