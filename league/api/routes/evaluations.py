from fastapi import APIRouter, status

from ...services import ensembles, jobs, leagues, pool
from ..deps import POST_ERRORS, SettingsDep, TokenRequired
from ..schemas import EvaluationCreate, JobPublic, job_public

router = APIRouter(tags=["evaluations"])


@router.post("/evaluations", response_model=JobPublic, status_code=status.HTTP_202_ACCEPTED,
             dependencies=[TokenRequired], responses=POST_ERRORS)
def create_evaluation(body: EvaluationCreate, settings: SettingsDep) -> JobPublic:
    """Evaluate a member against the pool or an ensemble, as a background job."""
    league = leagues.open_league(settings.root, body.league)
    pool.get_member(league, body.member)  # refuse an unknown member now, not in the job
    if body.against != "pool":
        ensembles.get_ensemble(league, body.against)
    job = jobs.submit_job(league, "evaluate", [body.member, "--against", body.against])
    return job_public(league.name, job)
