"""`arboids league ...`: the league from the command line (the same services as the HTTP API).

Every command takes `--root` (default `$ARBOIDS_LEAGUE_ROOT` or ./leagues) and `--league`
(may be left out when the root holds one league). The long commands (start, resume,
matrix --fill, evaluate, exploit) are league jobs (`services.jobs`): each is a row with the same
parameters the API takes, run here with a progress bar, or with `--detach` by a worker in the
background (on the Ray cluster when RAY_ADDRESS is set). `jobs` lists them, `cancel` stops one.
Commands that write a league hold its lock: while another process writes it they exit with
code 3. Any other refusal or bad input exits with 2.
"""

from __future__ import annotations

import functools
import json
import math
import os
import shutil
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer
from pydantic import ValidationError

from arboids.config_files import ConfigError

from .domain.jobs import Exploit, FillMatrix, JobParams, RunPhases
from .errors import LeagueError, describe, field_errors
from .lock import LeagueLocked

# The services load SQLAlchemy and Alembic: each command imports those it uses, so that `--help`
# and the commands that need no league start without them.
if TYPE_CHECKING:
    from .services import Progress, evaluations, leagues, matrix

app = typer.Typer(help="Adversarial league: pool, cross-play matrix, ratings, ensembles.",
                  no_args_is_help=True)
ensemble_app = typer.Typer(help="Named attacker ensembles (mixing weights).",
                           no_args_is_help=True)
app.add_typer(ensemble_app, name="ensemble")

RootOption = Annotated[Path, typer.Option(
    "--root", envvar="ARBOIDS_LEAGUE_ROOT", help="Folder holding one directory per league.")]
LeagueOption = Annotated[str | None, typer.Option(
    "--league", "-l", envvar="ARBOIDS_LEAGUE", help="League name (optional if only one).")]
DetachOption = Annotated[bool, typer.Option(
    "--detach", help="Queue the job and let a worker run it in the background (on the Ray "
    "cluster when RAY_ADDRESS is set); print its id.")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
VerboseOption = Annotated[bool, typer.Option(
    "--verbose", help="Also print Ray's and RLlib's own log lines (always in the league's "
    "libraries.log).")]
DEFAULT_ROOT = Path("leagues")
EXIT_REFUSED = 2  # a bad input or a refusal: the message says which
EXIT_BUSY = 3  # another process is writing the league: try again later
EXIT_CANCELLED = 4  # the worker's job was cancelled


def _friendly(command):
    """Turn refusals, config errors and unreadable files into one line and a non-zero exit."""

    @functools.wraps(command)
    def run(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except (LeagueError, ValidationError, ConfigError, OSError) as error:
            typer.secho(f"error: {describe(error)}", err=True, fg=typer.colors.RED)
            raise typer.Exit(EXIT_BUSY if isinstance(error, LeagueLocked) else EXIT_REFUSED) \
                from None

    return run


@contextmanager
def _bar(label: str) -> Iterator[Progress]:
    """A progress reporter that draws a terminal bar."""
    from tqdm import tqdm

    with tqdm(total=100, desc=label, bar_format="{l_bar}{bar}| {postfix}") as bar:

        def progress(fraction: float, message: str) -> None:
            bar.n = round(100 * fraction)
            bar.set_postfix_str(message)

        yield progress
        bar.n = 100
        bar.refresh()


def _params(model: Callable[..., JobParams], **values) -> JobParams:
    """A job's parameters, checked by the schema the API uses too; errors name the option."""
    try:
        return model(**values)
    except ValidationError as error:
        problems = [f"{_flag(problem['loc'][0])}: {problem['msg']}"
                    for problem in field_errors(error.errors(include_url=False))]
        raise LeagueError("; ".join(problems)) from None


def _flag(field: str) -> str:
    flags = ("episodes", "steps", "seeds", "every", "start", "against")
    return f"--{field}" if field in flags else field.upper()


def _job(handle: leagues.LeagueHandle, params: JobParams, detach: bool, label: str,
         verbose: bool = False):
    """Run a job here with a progress bar and return its result; with `detach`, submit it to a
    worker instead, print its id and return None. The libraries' log lines go to the league's
    libraries.log, and with `verbose` to the terminal too."""
    from arboids.library_logs import route_library_logs

    from .services import jobs

    if detach:
        job = jobs.submit_job(handle, params)
        typer.echo(f"job {job.id} ({job.kind}) queued for a {job.runner} worker; follow it with "
                   f"`arboids league jobs {job.id}`")
        return None
    job = jobs.create_job(handle, params)
    log = route_library_logs(handle.directory, verbose)
    typer.echo(f"Ray's and RLlib's log: {log}" + ("" if verbose else " (--verbose prints it too)"))
    with _bar(label) as progress:
        return jobs.run_job(handle, job.id, progress)


def _rate(value: float) -> str:
    return "   -" if math.isnan(value) else f"{value:4.0%}"


@app.command()
@_friendly
def init(config: Annotated[Path, typer.Argument(help="League YAML config.")]) -> None:
    """Create a league (directory, database, scripted pool) from CONFIG without training."""
    from .config import load_league_config
    from .services import leagues

    league = leagues.create_league(load_league_config(config))
    typer.echo(f"league {league.name!r} ready in {league.directory}")


@app.command()
@_friendly
def start(config: Annotated[Path, typer.Argument(help="League YAML config.")],
          detach: DetachOption = False, verbose: VerboseOption = False) -> None:
    """Create the league from CONFIG and run its phases, then the matrix and the ratings.

    Starting a league that exists with the same config resumes it.
    """
    import ray  # noqa: F401  (its loggers' terminal handlers exist before they are held)

    from arboids.library_logs import hold_library_logs

    from .config import load_league_config
    from .services import leagues

    hold_library_logs(verbose)  # creating the league loads its starts, and RLlib warns then
    _run_league(leagues.create_league(load_league_config(config)), detach, verbose)


@app.command()
@_friendly
def resume(root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
           detach: DetachOption = False, verbose: VerboseOption = False) -> None:
    """Continue a league from its last snapshot (a killed job loses no completed work)."""
    from .services import leagues

    _run_league(leagues.open_league(root, league), detach, verbose)


def _run_league(handle: leagues.LeagueHandle, detach: bool, verbose: bool) -> None:
    from .services import matrix, ratings

    _job(handle, _params(RunPhases), detach, "league", verbose)
    if detach:
        return
    from .champion import champion_name
    from .curves import plot_progress
    from .services.views import ratings_public

    typer.echo(f"league {handle.name!r}: every phase completed\n")
    _print_ratings(ratings_public(ratings.ratings(handle), ratings.nash(handle),
                                  champion_name(handle)))
    matrix_plot = handle.directory / "matrix.png"
    _plot_matrix(matrix.matrix(handle), matrix_plot)
    typer.echo(f"\ncross-play matrix plot: {matrix_plot}")
    typer.echo(f"training curves over phases: {plot_progress(handle, handle.directory / 'phases.png')}")
    _print_robustness(handle)


def _print_robustness(handle: leagues.LeagueHandle) -> None:
    """Each defender snapshot against APF and the gauntlet, and the champion they give."""
    from .champion import champion
    from .curves import EVALUATIONS_FILE, read_rows

    rows = [r for r in read_rows(handle.directory / EVALUATIONS_FILE)
            if r.get("side") == "defender" and r.get("against") in ("scripted", "gauntlet")]
    opponents = list(dict.fromkeys(r["opponent"] for r in rows))
    if not rows:
        return
    typer.echo("\ndefender snapshots on the evaluation seeds (APF and the gauntlet; defender "
               "success):")
    width = max(8, *(len(name) + 2 for name in opponents))
    typer.echo(f"  {'member':24s}" + "".join(f"{name:>{width}s}" for name in opponents))
    table: dict[str, dict[str, str]] = {}
    for row in rows:
        table.setdefault(row["member"], {})[row["opponent"]] = row["defender_success"]
    for member, cells in table.items():
        typer.echo(f"  {member:24s}" + "".join(
            f"{float(cells[name]):>{width}.1%}" if name in cells else f"{'-':>{width}s}"
            for name in opponents))
    best = champion(handle)
    if best is not None:
        typer.echo(f"champion (best worst case): {best.member}, worst {best.worst:.1%} against "
                   f"{best.worst_opponent}, mean {best.mean:.1%} over {best.opponents}")


@app.command("champion")
@_friendly
def champion_command(root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
                     as_json: JsonOption = False,
                     export: Annotated[Path | None, typer.Option(
                         help="Also copy the champion's snapshot (module.pt with actor and "
                         "critics, meta.json) to this new directory: a snapshot directory "
                         "that `arboids evaluate`, `init:` and `arboids export` take.")]
                     = None) -> None:
    """The league's most robust defender snapshot: the best worst case against APF and the
    gauntlet on the evaluation seeds (not the newest one)."""
    from .champion import champion
    from .services import leagues, pool

    handle = leagues.open_league(root, league)
    best = champion(handle)
    if best is None:
        raise LeagueError(f"league {handle.name!r} has no evaluated defender snapshot yet")
    if export is not None:
        if export.exists():
            raise LeagueError(f"{export} exists; give a new directory")
        source = handle.path_of(pool.get_member(handle, best.member))
        if source is None:  # evaluations.csv names learned snapshots, unless edited by hand
            raise LeagueError(f"the champion {best.member!r} is scripted: it has no snapshot "
                              f"to export")
        shutil.copytree(source, export)
    if as_json:
        typer.echo(json.dumps(best.as_dict(), indent=2))
        return
    typer.echo(f"{best.member}: worst {best.worst:.1%} against {best.worst_opponent}, mean "
               f"{best.mean:.1%} over {best.opponents} opponents ({best.candidates} snapshots "
               f"compared)")
    if export is not None:
        typer.echo(f"snapshot copied to {export}")


@app.command("status")
@_friendly
def show_status(root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
           as_json: JsonOption = False) -> None:
    """Phases, pool size, matrix coverage and recent jobs."""
    from .services import jobs, leagues

    handle = leagues.open_league(root, league)
    current = leagues.status(handle)
    if as_json:
        from .services.views import league_public
        typer.echo(league_public(current).model_dump_json(indent=2))
        return
    typer.echo(f"league {current.name} ({current.directory}), config {current.config_hash}")
    for phase in current.phases:
        typer.echo(f"  phase {phase.index}: {phase.side:8s} {phase.status:9s} "
                   f"{phase.env_steps:>9,}/{phase.target_steps:,} steps")
    typer.echo(f"  pool: {current.members['defender']} defenders, "
               f"{current.members['attacker']} attackers; matrix "
               f"{current.cells_played}/{current.cells_total} cells played")
    for job in jobs.list_jobs(handle)[:5]:
        typer.echo(f"  job {job.id} {job.kind:8s} {job.status:9s} {job.progress:4.0%} "
                   f"{job.message}")


@app.command("pool")
@_friendly
def list_pool(root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
         side: Annotated[Literal["defender", "attacker"] | None, typer.Option(
             help="Only this side's members.")] = None,
         as_json: JsonOption = False) -> None:
    """The frozen pool: scripted members, snapshots and imports."""
    from .services import leagues, pool

    members = pool.pool(leagues.open_league(root, league), side)
    if as_json:
        from .services.views import MemberPublic
        typer.echo(json.dumps([MemberPublic.model_validate(m).model_dump(mode="json")
                               for m in members], indent=2))
        return
    for m in members:
        origin = f"phase {m.phase}" if m.phase is not None else ("scripted" if m.path is None
                                                                  else "imported")
        typer.echo(f"{m.id:4d}  {m.name:24s} {m.side:8s} {m.kind:12s} {origin:10s} "
                   f"{m.env_steps:>10,} steps")


@app.command("ratings")
@_friendly
def show_ratings(root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
            nash: Annotated[bool, typer.Option(help="Add Nash averaging of the matrix.")] = False,
            as_json: JsonOption = False) -> None:
    """Leaderboards per role (OpenSkill mu, sigma; sorted by mu - 3 sigma), the champion
    defender marked (`arboids league champion`)."""
    from .champion import champion_name
    from .services import leagues, ratings
    from .services.views import ratings_public

    handle = leagues.open_league(root, league)
    public = ratings_public(ratings.ratings(handle), ratings.nash(handle) if nash else None,
                            champion_name(handle))
    if as_json:
        typer.echo(public.model_dump_json(indent=2))
        return
    _print_ratings(public)


def _print_ratings(public) -> None:
    for role, rows in (("defender", public.defender), ("attacker", public.attacker)):
        typer.echo(f"{role}s")
        for rank, row in enumerate(rows, 1):
            # The champion is judged on its worst case, not on mu: it need not lead the board.
            mark = "  champion (best worst case)" if row.champion else ""
            typer.echo(f"  {rank:3d}. {row.member:24s} mu {row.mu:6.2f} ± {row.sigma:5.2f}  "
                       f"(mu-3σ {row.ordinal:6.2f}){mark}")
    if public.nash is not None:
        typer.echo(f"Nash value (defender success at equilibrium): {public.nash.value:.1%}")
        for role, mixture, scores in (
                ("defender", public.nash.defender_mixture, public.nash.defender_scores),
                ("attacker", public.nash.attacker_mixture, public.nash.attacker_scores)):
            played = sorted((n for n, w in mixture.items() if w >= 0.005), key=lambda n: -mixture[n])
            typer.echo(f"  {role} mix: " + ", ".join(f"{n} {mixture[n]:.0%}" for n in played))
            # Each member's own success against the other side's mix: where the mix is beaten.
            ranked = sorted(scores.items(), key=lambda item: -item[1])
            typer.echo(f"  {role}s against the other side's mix: "
                       # The solver's round-off can leave -0.0, which reads as a sign.
                       + ", ".join(f"{n} {max(s, 0.0):.0%}" for n, s in ranked))


@app.command("matrix")
@_friendly
def show_matrix(root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
           fill: Annotated[bool, typer.Option(
               help="Play the missing rounds first (least-played cells first), then re-rate.")]
           = False,
           episodes: Annotated[int | None, typer.Option(
               help="Episodes per cell to reach with --fill.")] = None,
           plot: Annotated[Path | None, typer.Option(
               help="Write a heatmap image here (PNG, SVG, PDF, ...: by its suffix).",
               callback=image_path)] = None,
           as_json: JsonOption = False, detach: DetachOption = False) -> None:
    """The cross-play matrix: defender success rate for each defender x attacker cell."""
    from .services import leagues, matrix

    params = _params(FillMatrix, episodes=episodes)  # checked with or without --fill
    handle = leagues.open_league(root, league)
    if fill:
        played = _job(handle, params, detach, "cross-play")
        if detach:
            return
        typer.echo(f"played {played} rounds; ratings updated", err=True)
    current = matrix.matrix(handle)
    if plot is not None:
        _plot_matrix(current, plot)
        typer.echo(f"heatmap written to {plot}", err=True)
    if as_json:
        from .services.views import matrix_public
        typer.echo(matrix_public(current).model_dump_json(indent=2))
        return
    width = max([len(a.name) for a in current.attackers] + [6])
    typer.echo(" " * 24 + " ".join(f"{a.name:>{width}s}" for a in current.attackers))
    for d in current.defenders:
        cells = [current.cell(d, a) for a in current.attackers]
        typer.echo(f"{d.name:24s}" + " ".join(
            f"{_rate(c.counts.success_rate if c else math.nan):>{width}s}" for c in cells))


def image_path(path: Path | None) -> Path | None:
    """A --plot option's file, checked before any work is done: matplotlib takes the image
    format from the suffix (and writes "x" to "x.png"), and the file's folder must exist."""
    if path is None:
        return None
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    formats = FigureCanvasAgg.get_supported_filetypes()
    if path.suffix[1:].lower() not in formats:
        raise typer.BadParameter(f"{path}: the suffix names the image format, one of "
                                 f"{', '.join(sorted(formats))}")
    if path.is_dir() or not path.parent.is_dir():
        raise typer.BadParameter(f"{path}: name a file in an existing folder")
    return path


def _plot_matrix(current: matrix.Matrix, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    values = np.array([[c.counts.success_rate if (c := current.cell(d, a)) else np.nan
                        for a in current.attackers] for d in current.defenders], dtype=float)
    figure, axes = plt.subplots(figsize=(max(5.0, 2.5 + 0.7 * len(current.attackers)),
                                         max(3.5, 1.5 + 0.45 * len(current.defenders))))
    image = axes.imshow(values, vmin=0, vmax=1, cmap="viridis")
    for (row, column), value in np.ndenumerate(values):
        if not np.isnan(value):
            axes.text(column, row, f"{value:.0%}", ha="center", va="center",
                      color="black" if value > 0.5 else "white", fontsize=8)
    axes.set_xticks(range(len(current.attackers)), [a.name for a in current.attackers],
                    rotation=60, ha="right")
    axes.set_yticks(range(len(current.defenders)), [d.name for d in current.defenders])
    axes.set_xlabel("attacker")
    axes.set_ylabel("defender")
    figure.colorbar(image, ax=axes, label="defender success rate")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


@app.command()
@_friendly
def evaluate(member: Annotated[str, typer.Argument(help="Pool member name.")],
             against: Annotated[str, typer.Option(
                 help='"pool", an ensemble name, or a scripted attacker for a defender: KIND or '
                 "KIND:NAME=VALUE,NAME=LOW..HIGH, e.g. weave, 'orbit:radius=22' (docs/zoo.md); "
                 "KIND: when an ensemble has that name.")] = "pool",
             root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
             as_json: JsonOption = False, detach: DetachOption = False) -> None:
    """MEMBER against the pool or an ensemble: per opponent, mixture, worst, overfitting.
    Against a scripted attacker: a defender on the league's evaluation seeds, stored nowhere."""
    from .services import evaluations, leagues

    params = _params(evaluations.EvaluateRequest, member=member, against=against)
    handle = leagues.open_league(root, league)
    result = _job(handle, params, detach, f"evaluate {member}")
    if detach:
        return
    if as_json:
        typer.echo(json.dumps(_evaluation_json(result), indent=2))
        return
    view = "defender success" if result.side == "defender" else "attacker success"
    seeds = (f" on the evaluation seeds (seed {handle.config.evaluation.seed})"
             if result.scripted else "")
    typer.echo(f"{result.member} ({result.side}) against {result.against}{seeds}: {view}")
    for name, cell in result.opponents.items():
        rate = cell.counts.success_rate
        rate = rate if result.side == "defender" else 1 - rate
        typer.echo(f"  {name:24s} {rate:6.1%}  of {cell.episodes} episodes (capture "
                   f"{cell.counts.capture}, timeout {cell.counts.timeout})")
    if result.ensemble is not None:
        mix = result.ensemble
        typer.echo(f"  mixture {mix.mixture_success:.1%} "
                   f"[{mix.mixture_ci95[0]:.1%}, {mix.mixture_ci95[1]:.1%}], worst "
                   f"{mix.worst_member.member_id} {mix.worst_member.success_rate:.1%}")
    if result.overfitting is not None:
        over = result.overfitting
        held = (f"{over.held_out.success_rate:.1%}" if over.held_out else "none held out")
        typer.echo(f"  overfitting: trained-against {over.trained.success_rate:.1%}, APF "
                   f"{over.apf.success_rate:.1%}, held-out {held}")


def _evaluation_json(result: evaluations.Evaluation) -> dict:
    from dataclasses import asdict

    return {
        "member": result.member, "side": result.side, "against": result.against,
        "scripted": result.scripted,
        "opponents": {name: {"episodes": c.episodes, "defender_successes": c.successes,
                             **c.counts.as_dict()} for name, c in result.opponents.items()},
        "ensemble": asdict(result.ensemble) if result.ensemble else None,
        "overfitting": asdict(result.overfitting) if result.overfitting else None,
    }


@app.command()
@_friendly
def exploit(defender: Annotated[str, typer.Argument(help="Defender pool member to probe.")],
            steps: Annotated[int, typer.Option(help="Env steps to train each probe.")],
            seeds: Annotated[int, typer.Option(help="Probes to train, each from its own seed.")] = 1,
            every: Annotated[int | None, typer.Option(
                help="Evaluate each probe every this many env steps too (default: at the end "
                "only).")] = None,
            start: Annotated[str | None, typer.Option(
                help="A learned attacker of the pool that every probe starts from (default: "
                "from scratch).")] = None,
            root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
            as_json: JsonOption = False, detach: DetachOption = False) -> None:
    """Exploitability probe: train attackers against DEFENDER and report the strongest
    checkpoint of any of them, beside the defender against APF."""
    from .probe import REPORT_FILE
    from .services import leagues

    handle = leagues.open_league(root, league)
    result = _job(handle, _params(Exploit, defender=defender, steps=steps, seeds=seeds,
                                       every=every, start=start),
                  detach, f"exploit {defender}")
    if detach:
        return
    if as_json:
        typer.echo(json.dumps(result.as_dict(), indent=2))
        return
    typer.echo(f"{'probe':>6s} {'env steps':>10s} {'attacker':>9s} {'breach':>7s} {'capture':>8s} "
               f"{'timeout':>8s} {'collision':>10s}")
    for checkpoint in result.checkpoints:
        counts = checkpoint.counts
        typer.echo(f"{'s' + str(checkpoint.seed):>6s} {checkpoint.env_steps:>10,} "
                   f"{checkpoint.attacker_success:>9.1%} {counts.breach:>7d} {counts.capture:>8d} "
                   f"{counts.timeout:>8d} {counts.collision:>10d}")
    typer.echo(result.summary())
    typer.echo(f"snapshots and {REPORT_FILE} in {(handle.directory / result.best.snapshot).parent}")


@app.command("import")
@_friendly
def import_(source: Annotated[Path, typer.Argument(help="Snapshot directory to import.")],
            name: Annotated[str, typer.Option(help="Pool member name for it.")],
            root: RootOption = DEFAULT_ROOT, league: LeagueOption = None) -> None:
    """Add a user's snapshot to the pool (copied into the league, checked to load)."""
    from .services import jobs, leagues, pool

    handle = leagues.open_league(root, league)
    with jobs.writing(handle):
        member = pool.import_snapshot(handle, source, name=name)
    typer.echo(f"imported {member.name} ({member.side}, {member.kind})")


@app.command("jobs")
@_friendly
def show_jobs(job_id: Annotated[str | None, typer.Argument(help="One job (all if left out).")]
              = None, root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
              as_json: JsonOption = False) -> None:
    """The league's jobs, newest first, or one job with the tail of its log."""
    from .services import jobs, leagues
    from .services.views import job_public

    if job_id is not None:
        handle, job = jobs.find_job(root, job_id)
        rows = [job]
    else:
        handle = leagues.open_league(root, league)
        rows = jobs.list_jobs(handle)
    public = [job_public(handle.name, job) for job in rows]
    if as_json:
        typer.echo(json.dumps([job.model_dump(mode="json") for job in public], indent=2))
        return
    for job in public:
        typer.echo(f"{job.id} {job.kind:8s} {job.runner:5s} {job.status:9s} {job.progress:4.0%} "
                   f"{job.message}")
    if job_id is not None and public[0].log_tail:
        typer.echo(public[0].log_tail)


@app.command()
@_friendly
def cancel(job_id: Annotated[str, typer.Argument(help="The job to cancel.")],
           root: RootOption = DEFAULT_ROOT) -> None:
    """Cancel a queued or running job; the league resumes from its last snapshot."""
    from .services import jobs

    handle, _ = jobs.find_job(root, job_id)
    job = jobs.cancel_job(handle, job_id)
    typer.echo(f"job {job.id}: {job.status}")


@app.command()
@_friendly
def worker(job_id: Annotated[str, typer.Argument(help="The queued job to run.")],
           root: RootOption = DEFAULT_ROOT, league: LeagueOption = None) -> None:
    """Run a queued job from its row (what the API and --detach start, here or on Ray)."""
    from .services import jobs, leagues

    handle = leagues.open_league(root, league) if league else jobs.find_job(root, job_id)[0]
    _log_to(jobs.log_path(handle, job_id))
    shown = -1

    def print_progress(fraction: float, message: str) -> None:
        nonlocal shown
        if round(100 * fraction) != shown:
            shown = round(100 * fraction)
            print(f"{fraction:4.0%} {message}", flush=True)

    try:
        jobs.run_job(handle, job_id, print_progress)
    except jobs.JobCancelled:
        print("cancelled", flush=True)
        raise typer.Exit(EXIT_CANCELLED) from None
    print("done", flush=True)


def _log_to(path: Path) -> None:
    """Send this process's output to the job's log, wherever the worker runs (the league
    directory is shared by every node)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(descriptor, 1)
    os.dup2(descriptor, 2)
    os.close(descriptor)


@ensemble_app.command("create")
@_friendly
def ensemble_create(
    name: Annotated[str, typer.Argument(help="Ensemble name.")],
    members: Annotated[list[str], typer.Argument(help="Attackers as NAME=WEIGHT (or NAME: 1).")],
    root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
) -> None:
    """Store a named mixture of attacker pool members, e.g. `apf=0.5 a-p1-s3000=0.5`."""
    from .services import ensembles, leagues

    weights = {}
    for item in members:
        member, _, weight = item.partition("=")
        try:
            weights[member] = float(weight) if weight else 1.0
        except ValueError:
            raise LeagueError(f"bad weight in {item!r}: use NAME=WEIGHT") from None
    mix = ensembles.create_ensemble(leagues.open_league(root, league), name, weights)
    typer.echo(f"ensemble {mix.name}: " + ", ".join(f"{m} {w:.3f}"
                                                    for m, w in mix.mixture().items()))


@ensemble_app.command("show")
@_friendly
def ensemble_show(name: Annotated[str | None, typer.Argument(help="Ensemble (all if left out).")]
                  = None, root: RootOption = DEFAULT_ROOT, league: LeagueOption = None,
                  as_json: JsonOption = False) -> None:
    """An ensemble's members and normalised weights."""
    from .services import ensembles, leagues

    handle = leagues.open_league(root, league)
    names = [name] if name is not None else ensembles.list_ensembles(handle)
    mixes = {n: ensembles.get_ensemble(handle, n).mixture() for n in names}
    if as_json:
        typer.echo(json.dumps(mixes, indent=2))
        return
    for ensemble_name, mixture in mixes.items():
        typer.echo(f"{ensemble_name}: " + ", ".join(f"{m} {w:.3f}" for m, w in mixture.items()))


if __name__ == "__main__":  # `python -m arboids.league.cli worker ID`: how jobs are started
    app()
