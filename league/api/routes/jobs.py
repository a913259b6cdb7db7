from typing import Annotated

from fastapi import APIRouter, Path, status

from ...errors import LeagueError
from ...services import jobs, leagues, pool
from ..deps import LEAGUE_ERRORS, POST_ERRORS, LeagueDep, SettingsDep, TokenRequired
from ..schemas import (
    ExploitJob,
    JobCreate,
    JobPublic,
    MatrixJob,
    ResumeJob,
    StartJob,
    error_responses,
    job_public,
)

router = APIRouter(tags=["jobs"])


@router.post("/jobs", response_model=JobPublic, status_code=status.HTTP_202_ACCEPTED,
             dependencies=[TokenRequired], responses=POST_ERRORS)
def create_job(body: JobCreate, settings: SettingsDep) -> JobPublic:
    """Launch a league job in the background; follow it with `GET /jobs/{id}`."""
    match body:
        case StartJob(config=config):
            league = leagues.create_league(config.model_copy(update={"root": settings.root}))
            job = jobs.submit_job(league, "resume", [])
        case ResumeJob(league=name):
            league = leagues.open_league(settings.root, name)
            job = jobs.submit_job(league, "resume", [])
        case MatrixJob(league=name, episodes=episodes):
            league = leagues.open_league(settings.root, name)
            job = jobs.submit_job(league, "matrix", ["--fill", *(
                ["--episodes", str(episodes)] if episodes else [])])
        case ExploitJob(league=name, defender=defender, steps=steps):
            league = leagues.open_league(settings.root, name)
            if pool.get_member(league, defender).side != "defender":
                raise LeagueError(f"{defender!r} is not a defender")
            job = jobs.submit_job(league, "exploit", [defender, "--steps", str(steps)])
    return job_public(league.name, job)


@router.get("/jobs", response_model=list[JobPublic], responses=LEAGUE_ERRORS)
def list_jobs(league: LeagueDep) -> list[JobPublic]:
    return [job_public(league.name, job) for job in jobs.list_jobs(league)]


@router.get("/jobs/{job_id}", response_model=JobPublic, responses=error_responses(404, 422))
def get_job(job_id: Annotated[str, Path(pattern=jobs.JOB_ID_PATTERN)],
            settings: SettingsDep) -> JobPublic:
    league, job = jobs.find_job(settings.root, job_id)
    return job_public(league.name, job)
