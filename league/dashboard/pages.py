"""The dashboard's pages: each reads the service layer through the calls the JSON routes make
and renders the same `...Public` models they return, so a page and the API never disagree.

Pages are open GETs, like the API's. What changes state (launching a job, creating an
ensemble) is a form that the page's script posts to the JSON API with the token the user gave;
see static/dashboard.js.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any
from urllib.parse import quote, urlencode

from fastapi import APIRouter, FastAPI, Query, Request, status
from fastapi import Path as PathParameter
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse
from fastapi.routing import APIRoute
from fastapi.staticfiles import StaticFiles
from fastapi.templating import Jinja2Templates
from jinja2 import Environment, FileSystemLoader

from .. import curves
from ..champion import champion, champion_name
from ..config import NAME_PATTERN
from ..errors import LeagueError, field_errors, summary
from ..services import ensembles, episodes, evaluations, jobs, leagues, matrix, pool, ratings
from ..services.views import (
    EnsemblePublic,
    MemberPublic,
    ensemble_public,
    job_public,
    league_public,
    matrix_public,
    ratings_public,
)
from ..web import Settings, SettingsDep, public_error
from . import charts

HERE = Path(__file__).parent

templates = Jinja2Templates(env=Environment(loader=FileSystemLoader(HERE / "templates"),
                                            autoescape=True, trim_blocks=True,
                                            lstrip_blocks=True))
templates.env.filters["when"] = lambda moment: (moment.strftime("%Y-%m-%d %H:%M:%S UTC")
                                                if moment else "")

Name = Annotated[str, PathParameter(pattern=NAME_PATTERN)]


def _render(request: Request, template: str, context: dict[str, Any],
            status_code: int = status.HTTP_200_OK) -> HTMLResponse:
    # Its Content-Security-Policy and the other security headers: `api.headers`, on every response.
    return templates.TemplateResponse(request, template, context, status_code=status_code)


class PageRoute(APIRoute):
    """A page's route: what the service layer refuses, or a malformed name in the URL, is
    answered with an HTML page saying so (with the API's status code), not with JSON."""

    def get_route_handler(self):
        handler = super().get_route_handler()

        async def handle(request: Request):
            try:
                return await handler(request)
            except LeagueError as error:
                code, detail = public_error(error, request.app.state.settings)
            except RequestValidationError as error:
                code = status.HTTP_422_UNPROCESSABLE_CONTENT
                detail = summary(field_errors(error.errors()))
            return _render(request, "error.html", {"detail": detail}, code)

        return handle


router = APIRouter(route_class=PageRoute, include_in_schema=False,
                   default_response_class=HTMLResponse)


def mount(app: FastAPI) -> None:
    """Serve the pages at / and /ui/, and their scripts and styles at /static/."""
    app.include_router(router)
    app.mount("/static", StaticFiles(directory=HERE / "static"), name="static")


@router.get("/")
def leagues_page(request: Request, settings: SettingsDep):
    listed, unreadable = [], []
    for name in leagues.list_leagues(settings.root):
        try:
            listed.append(league_public(leagues.status(leagues.open_league(settings.root, name))))
        except LeagueError as error:
            unreadable.append((name, public_error(error, settings)[1]))
    return _render(request, "leagues.html", {"leagues": listed, "unreadable": unreadable})


@router.get("/ui/{league}")
def league_page(request: Request, league: Name, settings: SettingsDep):
    handle = leagues.open_league(settings.root, league)
    current = leagues.status(handle)
    return _render(request, "league.html", {
        "league": league, "page": "league", "status": league_public(current),
        "jobs": [job_public(league, job) for job in jobs.list_jobs(handle)],
        "defenders": [m.name for m in pool.pool(handle, "defender")],
        "curves": charts.phase_curves(handle.config, curves.curve_rows(handle)),
        "champion": champion(handle),
    })


@router.get("/ui/{league}/pool")
def pool_page(request: Request, league: Name, settings: SettingsDep):
    handle = leagues.open_league(settings.root, league)
    members = [MemberPublic.model_validate(m) for m in pool.pool(handle)]
    mixes, unreadable = _ensembles(handle, settings)
    return _render(request, "pool.html", {
        "league": league, "page": "pool", "members": members,
        "names": {m.id: m.name for m in members}, "ensembles": mixes, "unreadable": unreadable,
    })


@router.get("/ui/{league}/members/{member}")
def member_page(request: Request, league: Name, member: Name, settings: SettingsDep):
    handle = leagues.open_league(settings.root, league)
    members = {m.id: MemberPublic.model_validate(m) for m in pool.pool(handle)}
    this = MemberPublic.model_validate(pool.get_member(handle, member))
    lineage = [this]
    while lineage[-1].parent_id is not None:
        lineage.append(members[lineage[-1].parent_id])
    key, opponent_key = ("defender", "attacker") if this.side == "defender" else ("attacker",
                                                                                  "defender")
    played = {getattr(cell, opponent_key): cell for cell in matrix_public(matrix.matrix(handle)).cells
              if getattr(cell, key) == member}
    opponents = [m.name for m in members.values() if m.side == opponent_key]
    mixes, _ = _ensembles(handle, settings)  # the pool page says which cannot be read
    # Each report is read from stored matches; one not played yet says what to evaluate.
    reports = {against: _report(handle, member, against, settings)
               for against in ["pool"] + ([e.name for e in mixes] if this.side == "defender"
                                          else [])}
    return _render(request, "member.html", {
        "league": league, "page": "pool", "member": this, "lineage": lineage,
        "opponents": opponents, "played": played, "reports": reports, "ensembles": mixes,
        "members": list(members.values()),
    })


@router.get("/ui/{league}/ratings")
def ratings_page(request: Request, league: Name, settings: SettingsDep):
    handle = leagues.open_league(settings.root, league)
    view = ratings.nash(handle)
    return _render(request, "ratings.html", {
        "league": league, "page": "ratings",
        "ratings": ratings_public(ratings.ratings(handle), view, champion_name(handle)),
        "left_out": view.left_out,
    })


@router.get("/ui/{league}/matrix")
def matrix_page(request: Request, league: Name, settings: SettingsDep):
    current = matrix_public(matrix.matrix(leagues.open_league(settings.root, league)))
    return _render(request, "matrix.html", {
        "league": league, "page": "matrix", "matrix": current,
        "heatmap": charts.heatmap(current.defenders, current.attackers, current.cells,
                                  lambda defender, attacker: _episode_url(league, defender,
                                                                          attacker)),
    })


@router.get("/ui/{league}/episode/{defender}/{attacker}")
def episode_page(request: Request, league: Name, defender: Name, attacker: Name,
                 settings: SettingsDep,
                 seed: Annotated[int, Query(ge=0, le=episodes.MAX_SEED)] = 0,
                 agility: Annotated[float | None, Query(ge=episodes.MIN_AGILITY,
                                                        le=episodes.MAX_AGILITY)] = None):
    # The page only checks the pairing; its script fetches the episode from the JSON route
    # (with the same bounds), so an unknown member is a 404 page at once and the episode is
    # played once per view.
    episodes.pairing(leagues.open_league(settings.root, league), defender, attacker)
    options = {} if agility is None else {"agility": agility}
    return _render(request, "episode.html", {
        "league": league, "page": "matrix", "defender": defender, "attacker": attacker,
        "seed": seed, "agility": agility,
        "source": f"/leagues/{league}/episode?" + urlencode(
            {"defender": defender, "attacker": attacker, "seed": seed, **options}),
        "previous": _episode_url(league, defender, attacker, seed - 1, **options)
        if seed > 0 else None,
        "next": _episode_url(league, defender, attacker, seed + 1, **options)
        if seed < episodes.MAX_SEED else None,
    })


def _episode_url(league: str, defender: str, attacker: str, seed: int = 0, **options) -> str:
    # Names from the database reach a URL quoted: one edited by hand may hold any character.
    return (f"/ui/{league}/episode/{quote(defender, safe='')}/{quote(attacker, safe='')}?"
            + urlencode({"seed": seed, **options}))


def _ensembles(handle: leagues.LeagueHandle,
               settings: Settings) -> tuple[list[EnsemblePublic], list[tuple[str, str]]]:
    """The league's ensembles that can be read, and (name, why) for each that cannot (a row
    edited by hand): a page shows what it can read rather than failing as a whole."""
    readable, unreadable = [], []
    for name in ensembles.list_ensembles(handle):
        try:
            readable.append(ensemble_public(ensembles.get_ensemble(handle, name)))
        except LeagueError as error:
            unreadable.append((name, public_error(error, settings)[1]))
    return readable, unreadable


def _report(handle: leagues.LeagueHandle, member: str, against: str,
            settings: Settings) -> evaluations.Evaluation | str:
    """The member's evaluation report against `against`, or why there is none yet."""
    try:
        return evaluations.evaluation_report(handle, member, against)
    except LeagueError as error:
        return public_error(error, settings)[1]
