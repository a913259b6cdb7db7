from typing import Annotated

from fastapi import APIRouter, Path, status

from ...domain.jobs import RunPhases
from ...services import jobs, leagues
from ...services.views import JobPublic, job_public
from ..deps import LEAGUE_ERRORS, POST_ERRORS, LeagueDep, SettingsDep, TokenRequired
from ..schemas import JobCreate, StartJob, error_responses, job_params

router = APIRouter(tags=["jobs"])

JobId = Annotated[str, Path(pattern=jobs.JOB_ID_PATTERN)]


@router.post("/jobs", response_model=JobPublic, status_code=status.HTTP_202_ACCEPTED,
             dependencies=[TokenRequired], responses=POST_ERRORS)
def create_job(body: JobCreate, settings: SettingsDep) -> JobPublic:
    """Launch a league job in the background; follow it with `GET /jobs/{id}`."""
    if isinstance(body, StartJob):
        league = leagues.create_league(body.config.model_copy(update={"root": settings.root}))
        job = jobs.submit_job(league, RunPhases())
    else:
        league = leagues.open_league(settings.root, body.league)
        job = jobs.submit_job(league, job_params(body))
    return job_public(league.name, job)


@router.get("/jobs", response_model=list[JobPublic], responses=LEAGUE_ERRORS)
def list_jobs(league: LeagueDep) -> list[JobPublic]:
    return [job_public(league.name, job) for job in jobs.list_jobs(league)]


@router.get("/jobs/{job_id}", response_model=JobPublic, responses=error_responses(404, 422))
def get_job(job_id: JobId, settings: SettingsDep) -> JobPublic:
    league, job = jobs.find_job(settings.root, job_id)
    return job_public(league.name, job)


@router.delete("/jobs/{job_id}", response_model=JobPublic, dependencies=[TokenRequired],
               responses=error_responses(400, 401, 403, 404, 409, 422, 503))
def cancel_job(job_id: JobId, settings: SettingsDep) -> JobPublic:
    """Cancel a queued or running job: it ends `cancelled`, its worker is stopped and the
    league's lock released; the league resumes from its last snapshot."""
    league, _ = jobs.find_job(settings.root, job_id)
    return job_public(league.name, jobs.cancel_job(league, job_id))
