"""What the dashboard tests and screenshots use: leagues to look at, a real HTTP server, and
the system's headless Chromium.

Leagues are written straight into their rows and files (nothing trains or plays). The league
"demo" has four finished phases, a snapshot per phase with its lineage, every
cross-play cell played, ratings, an ensemble, curves and three jobs (one shown running). The league "tiny"
holds only the scripted members, so a real job on it (a matrix fill) runs in seconds.
"""

from __future__ import annotations

import os
import random
import shutil
import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import uvicorn
from arboids.league import curves
from arboids.league.config import LeagueConfig
from arboids.league.services import ensembles, leagues, ratings
from arboids.league.storage import repository

from arboids.stats import OutcomeCounts

TOKEN = "dashboard-token-0123456789"
# Debian's packages; never a downloaded browser build.
CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
PHASE_STEPS = 2000
SIDES = ("defender", "attacker", "defender", "attacker")
# name, side, kind, phase, parent: the learners start from the shipped defender and from scratch.
SNAPSHOTS = (
    ("defender-init", "defender", "arboids", None, None),
    ("defender-p0-2000", "defender", "arboids", 0, "defender-init"),
    ("attacker-p1-2000", "attacker", "attacker_sac", 1, None),
    ("defender-p2-2000", "defender", "arboids", 2, "defender-p0-2000"),
    ("attacker-p3-2000", "attacker", "attacker_sac", 3, "attacker-p1-2000"),
)
EPISODES_PER_ROUND = 16
# Every page of the dashboard, on these leagues.
PAGES = ["/", "/ui/demo", "/ui/demo/pool", "/ui/demo/ratings", "/ui/demo/matrix",
         "/ui/demo/members/defender-p2-2000", "/ui/demo/members/attacker-p1-2000",
         "/ui/demo/members/boids", "/ui/tiny", "/ui/demo/episode/boids/apf?seed=2"]


def build_demo_league(root: Path) -> leagues.LeagueHandle:
    config = LeagueConfig(name="demo", root=root,
                          phases=[{"side": side, "env_steps": PHASE_STEPS} for side in SIDES],
                          evaluation={"episodes_per_cell": EPISODES_PER_ROUND, "batch": 16})
    league = leagues.create_league(config)
    chance = random.Random(0)
    with league.sessions.begin() as session:
        ids = {m.name: m.id for m in repository.list_members(session=session,
                                                             league_id=league.league_id)}
        for name, side, kind, phase, parent in SNAPSHOTS:
            ids[name] = repository.add_member(
                session=session, league_id=league.league_id, name=name, side=side, kind=kind,
                phase=phase, env_steps=0 if phase is None else PHASE_STEPS,
                parent_id=ids.get(parent)).id
        for phase in repository.list_phases(session=session, league_id=league.league_id):
            repository.update_phase(session=session, phase=phase, status="running")
            repository.update_phase(session=session, phase=phase, status="completed",
                                    env_steps=PHASE_STEPS)
        defenders = ["boids"] + [s[0] for s in SNAPSHOTS if s[1] == "defender"]
        attackers = ["apf"] + [s[0] for s in SNAPSHOTS if s[1] == "attacker"]
        for strength, defender in enumerate(defenders):
            for weakness, attacker in enumerate(attackers):
                for seed in range(2):
                    repository.record_match(
                        session=session, defender_id=ids[defender], attacker_id=ids[attacker],
                        seed=seed, counts=_round(chance, 0.35 + 0.12 * strength - 0.08 * weakness))
        for params, status, progress, message in (
                ({"kind": "resume"}, "succeeded", 1.0, "done"),
                ({"kind": "matrix", "episodes": None}, "succeeded", 1.0, "done"),
                ({"kind": "evaluate", "member": "defender-p2-2000", "against": "pool"}, "running",
                 0.4, "defender-p2-2000 vs attacker-p3-2000: 69% of 16")):
            job = repository.create_job(session=session, league_id=league.league_id,
                                        kind=params["kind"], params=params, runner="local")
            repository.update_job(session=session, job_id=job.id, only_if=["queued"],
                                  status=status, progress=progress, message=message)
    ratings.update_ratings(league)
    ensembles.create_ensemble(league, "hard-mix", {"apf": 0.5, "attacker-p3-2000": 0.5})
    _write_curves(league, chance)
    return league


def _round(chance: random.Random, success: float) -> OutcomeCounts:
    """One round of episodes whose defender success is about `success`."""
    wins = sum(chance.random() < min(max(success, 0.05), 0.95) for _ in range(EPISODES_PER_ROUND))
    capture = chance.randint(wins // 2, wins)
    losses = EPISODES_PER_ROUND - wins
    collision = chance.randint(0, losses // 3)
    breach = chance.randint(0, losses - collision)
    return OutcomeCounts(episodes=EPISODES_PER_ROUND, capture=capture, timeout=wins - capture,
                         collision=collision, breach=breach, passed=losses - collision - breach)


def _write_curves(league: leagues.LeagueHandle, chance: random.Random) -> None:
    """Training rows every 250 steps and a snapshot's evaluation rows, as a league writes them."""
    training, evaluations = [], []
    for phase, side in enumerate(SIDES):
        level = 0.55 + 0.1 * (phase // 2) if side == "defender" else 0.8 - 0.1 * (phase // 2)
        for steps in range(250, PHASE_STEPS + 1, 250):
            learning = 0.15 * steps / PHASE_STEPS * (1 if side == "defender" else -1)
            counts = _round(chance, level + learning)
            training.append({"phase": phase, "side": side, "phase_steps": steps,
                             "episodes": counts.episodes,
                             "defender_success": counts.success_rate,
                             **{name: getattr(counts, name) for name in curves.OUTCOMES}})
        member = f"{side}-p{phase}-{PHASE_STEPS}"
        gauntlet = ("g-orbit-wide", "g-feint-near") if side == "defender" else ()
        for against, opponent in (("scripted", "apf" if side == "defender" else "boids"),
                                  ("frozen", "attacker-p1-2000" if phase >= 2 else None),
                                  *(("gauntlet", name) for name in gauntlet)):
            if opponent is None:
                continue
            counts = _round(chance, level + 0.1 * (1 if side == "defender" else -1))
            evaluations.append({
                "phase": phase, "side": side, "member": member, "phase_steps": PHASE_STEPS,
                "league_steps": league.config.steps_before(phase) + PHASE_STEPS,
                "against": against, "opponent": opponent, "episodes": counts.episodes,
                "defender_success": counts.success_rate,
                "attacker_success": (counts.breach + counts.passed) / counts.episodes,
                **{name: getattr(counts, name) for name in curves.OUTCOMES}})
    curves.append_rows(league.directory / curves.PROGRESS_FILE, curves.PROGRESS_COLUMNS, training)
    curves.append_rows(league.directory / curves.EVALUATIONS_FILE, curves.EVALUATION_COLUMNS,
                       evaluations)


def build_tiny_league(root: Path) -> leagues.LeagueHandle:
    return leagues.create_league(LeagueConfig(
        name="tiny", root=root, phases=[{"side": "defender", "env_steps": 10}],
        evaluation={"episodes_per_cell": 4, "batch": 4}))


@contextmanager
def serving(app) -> Iterator[str]:
    """Serve `app` with uvicorn on a free loopback port, in a thread; yields its base URL."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [listener]}, daemon=True)
    thread.start()
    try:
        while not server.started:
            if not thread.is_alive():
                raise RuntimeError("the dashboard's server did not start")
            threading.Event().wait(0.05)
        yield f"http://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        listener.close()


def chromium_missing() -> str | None:
    """Why the browser cannot run here, or None."""
    missing = [path for path in (CHROMIUM, CHROMEDRIVER) if not shutil.which(path)]
    if missing:
        return f"{' and '.join(missing)} not installed (apt-get install chromium chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[dev]')"
    return None


@contextmanager
def chromium(width: int = 1280, height: int = 900) -> Iterator:
    """A headless Chromium driven by Selenium, its console kept (`driver.get_log("browser")`)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--disable-gpu", "--disable-dev-shm-usage",
                     f"--window-size={width},{height}", "--hide-scrollbars"):
        options.add_argument(argument)
    if os.geteuid() == 0:
        options.add_argument("--no-sandbox")  # Chromium refuses to sandbox as root (CI)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    # An explicit driver path: Selenium Manager never looks for, or downloads, a browser.
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        yield driver
    finally:
        driver.quit()
