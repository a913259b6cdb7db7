"""The `arboids` command line: evaluate, render episodes, train, run the league and the API.

Heavy imports (RLlib, torch, SQLAlchemy) happen inside the commands that need them, so that
`arboids --help` and the simulator commands start quickly.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Literal, NoReturn

import typer

from arboids.league.cli import app as league_app
from arboids.league.cli import image_path

app = typer.Typer(help="ARBoids defenders for multi-USV target defense, in an adversarial league.",
                  no_args_is_help=True, pretty_exceptions_enable=False)
app.add_typer(league_app, name="league")



def _refuse(message: str) -> NoReturn:
    """One red line on stderr and exit code 2: how every command refuses a bad input."""
    typer.secho(f"error: {message}", err=True, fg=typer.colors.RED)
    raise typer.Exit(2)


def _parse_agilities(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise typer.BadParameter(f"--agility must be comma-separated numbers, got {text!r}") from None
    if not values or any(v <= 0 for v in values):
        raise typer.BadParameter(f"--agility needs positive numbers, got {text!r}")
    return values


def _controller(name: str, side: Literal["defender", "attacker"]):
    """The controller of the player `name` stands for (`Member.named`, then `controller_for`): a
    scripted one ('boids', 'apf', a zoo attacker such as 'weave' or 'weave:amplitude=0.9'), or a
    learned one from a snapshot, checkpoint or run directory or a shipped `pretrained:NAME`."""
    from arboids.envs.scripted import SCRIPTED
    from arboids.policies.controllers import PRETRAINED, Member, policy_directory

    scripted = name.partition(":")[0] in SCRIPTED
    if not scripted and not policy_directory(name).is_dir():
        kinds = ", ".join(k for k, policy in SCRIPTED.items() if policy.side == side)
        raise typer.BadParameter(
            f"--{side} {name!r} is neither a scripted {side} ({kinds}) "
            f"nor a snapshot, checkpoint or run directory, nor a shipped {PRETRAINED}NAME"
        )
    try:
        return Member.named(name, side).controller(side)
    except Exception as err:  # a foreign or broken snapshot can fail in any way torch or json allow
        if not scripted:
            raise typer.BadParameter(f"--{side} {name!r} is not a loadable snapshot: {err}") from None
        if isinstance(err, ValueError):  # bad parameters, or a scripted kind of the other side
            raise typer.BadParameter(f"--{side} {name!r}: {err}") from None
        raise


@app.command()
def evaluate(
    defender: Annotated[str, typer.Option(help="'boids', a snapshot, checkpoint or run directory, "
                                          "or pretrained:NAME (policies/pretrained).")] = "boids",
    attacker: Annotated[str, typer.Option(help="'apf', a zoo attacker ('weave', "
                                          "'weave:amplitude=0.9,wavelength=8..12'; docs/zoo.md) "
                                          "or a snapshot directory.")] = "apf",
    agility: Annotated[str, typer.Option(help="Comma-separated attacker agilities L.")] = "1.5,2.0,2.5,3.0",
    defenders: Annotated[int, typer.Option(min=1, max=64, help="Team size n.")] = 3,
    episodes: Annotated[int, typer.Option(min=1, help="Episodes per agility.")] = 1000,
    seed: Annotated[int, typer.Option(min=0)] = 0,
    protocol: Annotated[str, typer.Option(help="paper | release")] = "paper",
    boids_form: Annotated[str, typer.Option(help="release | paper")] = "release",
    batch: Annotated[int, typer.Option(min=1, help="Episodes simulated at once.")] = 1024,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    plot: Annotated[Path | None, typer.Option(help="Save success vs agility to this image.",
                                              callback=image_path)] = None,
):
    """Success rate (95% Wilson interval) and outcome counts per agility."""
    from pydantic import ValidationError
    from tqdm import tqdm

    from arboids.envs import EnvConfig
    from arboids.envs.rollout import count_outcomes, play

    agilities = _parse_agilities(agility)
    try:
        configs = [EnvConfig(n_defenders=defenders, agility=L, protocol=protocol, boids_form=boids_form)
                   for L in agilities]
    except ValidationError as err:
        raise typer.BadParameter(str(err)) from None
    defend, attack = _controller(defender, "defender"), _controller(attacker, "attacker")

    results = []
    with tqdm(total=episodes * len(configs), unit="ep", desc="evaluate", leave=False) as bar:
        for cfg, L in zip(configs, agilities):
            bar.set_postfix(L=L)
            codes = play(cfg, defend, attack, episodes, seed, batch, on_progress=bar.update)
            results.append({"agility": L, "defenders": defenders,
                            **count_outcomes(codes).as_dict()})
    if as_json:
        typer.echo(json.dumps({"results": results}))
    else:
        typer.echo(format_table(results, f"{defender} vs {attacker}, n = {defenders}, {protocol} protocol"))
    if plot is not None:
        save_success_plot(results, plot, f"{defender} vs {attacker} (n = {defenders})")
        typer.echo(f"plot saved to {plot}", err=as_json)


def format_table(results: list[dict], title: str) -> str:
    counts = ["capture", "breach", "collision", "timeout"]
    if any(row["passed"] for row in results):  # the release protocol's extra ending
        counts.append("passed")
    header = f"{'L':>5} {'success':>8} {'95% CI':>15} " + " ".join(f"{c:>9}" for c in counts)
    lines = [title, header, "-" * len(header)]
    for row in results:
        low, high = row["ci95"]
        lines.append(f"{row['agility']:>5.2f} {row['success_rate']:>8.1%} {f'[{low:.1%}, {high:.1%}]':>15} "
                     + " ".join(f"{row[c]:>9}" for c in counts))
    return "\n".join(lines)


def save_success_plot(results: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agility = [r["agility"] for r in results]
    rate = [r["success_rate"] for r in results]
    err = [[r["success_rate"] - r["ci95"][0] for r in results],
           [r["ci95"][1] - r["success_rate"] for r in results]]
    fig, ax = plt.subplots(figsize=(5, 3.5), dpi=110)
    ax.errorbar(agility, rate, yerr=err, marker="o", capsize=3)
    ax.set_xlabel("attacker agility L")
    ax.set_ylabel("defender success rate")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


@app.command()
def episode(
    out: Annotated[Path, typer.Option(help="Directory for episode.png and episode.gif.")] = Path("episode"),
    defender: str = "boids",
    attacker: str = "apf",
    defenders: Annotated[int, typer.Option(min=1, max=64)] = 3,
    agility: Annotated[float, typer.Option(min=0.01)] = 2.0,
    seed: Annotated[int, typer.Option(min=0)] = 0,
    gif: Annotated[bool, typer.Option(help="Also write the animation.")] = True,
):
    """Play one episode and save its trajectory plot (and GIF animation)."""
    import numpy as np

    from arboids.envs import TargetDefenseEnv
    from arboids.envs.render import save_animation, save_trajectory_plot
    from arboids.envs.rollout import PARAMETER_STREAM, act, episode_params

    defend, attack = _controller(defender, "defender"), _controller(attacker, "attacker")
    param_rng = np.random.default_rng([seed, PARAMETER_STREAM])
    defend_params, attack_params = (episode_params(c, param_rng, 1) for c in (defend, attack))
    env = TargetDefenseEnv(n_defenders=defenders, agility=agility)
    obs, _ = env.reset(seed=seed)
    infos = {}
    while env.agents:
        team = act(defend, np.stack([obs[name] for name in env.defenders])[None], defend_params)[0]
        actions = {name: team[i] for i, name in enumerate(env.defenders)}
        actions["attacker_0"] = act(attack, obs["attacker_0"][None], attack_params)[0]
        obs, _, _, _, infos = env.step(actions)
    outcome = infos["attacker_0"]["outcome"]
    out.mkdir(parents=True, exist_ok=True)
    seconds = (len(env.trajectory) - 1) * 0.2
    png = save_trajectory_plot(env.trajectory, out / "episode.png",
                               f"{defender} vs {attacker}: {outcome} after {seconds:.1f} s")
    typer.echo(f"{outcome}; trajectory plot: {png}")
    if gif:
        typer.echo(f"animation: {save_animation(env.trajectory, out / 'episode.gif')}")


@app.command()
def train(
    config: Annotated[Path, typer.Option(exists=True, dir_okay=False, help="Training config YAML.")],
    out: Annotated[Path | None, typer.Option(help="Run directory (default: runs/<name>-<time>).")] = None,
    verbose: Annotated[bool, typer.Option(help="Also print Ray's and RLlib's own log lines "
                                          "(always in the run directory's libraries.log).")] = False,
):
    """Train a defender with RLlib SAC against its config's frozen attacker pool (default APF)."""
    from arboids.league.errors import describe
    from arboids.training.config import check_fits_memory, load_config

    try:  # a bad config is one line here, before Ray and torch start
        checked = load_config(config)
        check_fits_memory(checked, checked.env)
    except ValueError as err:  # unreadable, not plain YAML, a bad field, or too big to fit
        _refuse(describe(err))
    from arboids.training.train import train as run_training

    typer.echo(f"run directory: {run_training(config, out, verbose)}")


@app.command()
def export(
    source: Annotated[Path, typer.Argument(help="A snapshot, training checkpoint or run directory.")],
    destination: Annotated[Path, typer.Argument(help="New directory for the actor-only snapshot.")],
    side: Annotated[Literal["defender", "attacker"], typer.Option(
        help="Which side's policy, where SOURCE is a checkpoint or run.")] = "defender",
):
    """Export a policy's actor alone (module.pt + meta.json): what evaluation and warm starts need."""
    from arboids.league.errors import describe
    from arboids.policies.snapshot import export_actor

    if destination.exists():
        _refuse(f"{destination} exists; give a new directory")
    try:
        written = export_actor(source, destination, side=side)
    except (OSError, ValueError, RuntimeError) as err:
        _refuse(describe(err))
    typer.echo(f"actor-only snapshot: {written}")


@app.command()
def study(
    config: Annotated[Path, typer.Argument(exists=True, dir_okay=False, help="Base training config YAML.")],
    seeds: Annotated[int, typer.Option(help="Seeds per defender, 1 to 32: seeds 0 ... N-1.")] = 3,
    defenders: Annotated[str, typer.Option(help="Comma-separated: arboids, rp, sac.")] = "arboids,rp,sac",
    out: Annotated[Path | None, typer.Option(help="Study directory (default: runs/<name>-study).")] = None,
    steps: Annotated[int | None, typer.Option(min=1, max=10**10, help="total_steps of every run "
                                              "(default: the config's).")] = None,
    concurrent: Annotated[int | None, typer.Option(min=1, max=1024, help="At most this many runs at "
                                                   "once (default: as many as the CPUs allow).")] = None,
):
    """Train every defender kind with every seed on Ray Tune, then report median curves and a table.

    Runs on the Ray cluster at RAY_ADDRESS, else on a local one; one CPU per run. Running the
    same command again resumes the study.
    """
    from arboids.league.errors import describe
    from arboids.training.config import check_fits_memory, load_config

    try:
        base = load_config(config)  # a bad config is one line here, before Ray and torch load
        check_fits_memory(base, base.env)  # each run's differs only in defender, seed, steps
        from arboids.training import study as grid

        plan = grid.plan_study(base, grid.parse_defenders(defenders), seeds, steps)
        study_dir = grid.prepare_out(out or Path("runs") / f"{base.name}-study", plan)
    except (OSError, ValueError) as err:
        _refuse(describe(err))
    from arboids.training.report import report_study

    failures = grid.run_study(study_dir, plan, concurrent)
    typer.echo(report_study(study_dir))
    typer.echo(f"study directory: {study_dir}")
    for line in failures:
        typer.secho(f"error: {line}", err=True, fg=typer.colors.RED)
    if failures:
        raise typer.Exit(1)


@app.command()
def serve(
    host: Annotated[str, typer.Option(help="Bind address; 127.0.0.1 unless told otherwise.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=1, max=65535)] = 8000,
    root: Annotated[Path | None, typer.Option(envvar="ARBOIDS_LEAGUE_ROOT",
                                              help="Folder holding the leagues (default ./leagues).")] = None,
):
    """Serve the league HTTP API (OpenAPI at /openapi.json); POSTs need the bearer token."""
    from pydantic import ValidationError

    from arboids.league.api import serve as run_server
    from arboids.league.errors import describe

    try:
        run_server(host=host, port=port, root=root)
    except ValidationError as err:
        _refuse(f"invalid server settings ({describe(err)}); ARBOIDS_API_TOKEN must be at least "
                "16 characters")
    except OSError as err:  # a root that is a file, or that cannot be made or read
        _refuse(describe(err))


if __name__ == "__main__":
    app()
