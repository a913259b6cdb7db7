"""The league manager: run the alternating phases of a league, snapshot learners into the pool.

    run_league(league)            every phase not completed yet, then the matrix and ratings

In a phase one side learns on the training engine (`arboids.training.build_algorithm`, the same
one `arboids train` uses); the other side is frozen and plays inside the batched env runner
(`arboids.training.opponents.FrozenOpponents`): each episode draws its opponent from the frozen side's pool.
A learner keeps its own weights, optimiser, alpha, replay and curriculum across phases (its
curriculum spans all of its phases: `LeagueConfig.learner_steps`): its RLlib checkpoint lives
in `learners/<side>/`, and `latest.json` there names the newest complete one, relative to the
league directory. A learner's first phase may start it from trained weights
(`init` in the config, `warm_start`). Writing order at a snapshot, so that a killed job
resumes without losing or duplicating anything:
    1. the learner checkpoint (staged, then renamed into place),
    2. latest.json (atomic replace),
    3. the learner's fixed-seed evaluations, appended to evaluations.csv (`curves`),
    4. the pool member: files staged and moved, then its row (and the phase's completion).
On resume the newest checkpoint is restored; steps 3 and 4 are redone for what they lack.
Steps 3 and 4 (and the exploit probes' snapshots, `league.probe`) take the learner's deployed weights,
`LeagueSAC.policy_module`: the Polyak average when `training.sac.eval_polyak` is set.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from arboids.policies.kinds import other_side
from tqdm import tqdm

from arboids.ray_connect import connect_ray
from arboids.stats import rate_text

from . import curves
from .domain.ensembles import pool_mixture
from .errors import LeagueError, NotFound
from .services import Progress, ensembles, leagues, matrix, pool, ratings
from .services.leagues import LeagueHandle

if TYPE_CHECKING:
    from arboids.training.algorithm import LeagueSAC

EXPLOITER = "exploiter"  # the name prefix of exploiter learners and their snapshots
# An attacker that starts from a learned attacker fine-tunes it, with these values of
# `training.sac` (the fine-tuning learner's) in place of `attacker_sac`'s. With a fresh
# learner's temperature 1 and uniform warm-up actions, a probe from an attacker that won 0.435
# against arboids-lure won nothing after 20k env steps; with the fine-tuning values it won
# 0.605 (docs/robustness.md, "The exploiters' route, and the lure").
FINE_TUNING = ("initial_alpha", "warmup_actions")
LEARNERS_DIR = "learners"
POINTER_FILE = "latest.json"


def learner_kind(league: LeagueHandle, side: str) -> str:
    from arboids.training.algorithm import learner_kind as kind_of

    return kind_of(league.config.training, side)


def opponents_of(league: LeagueHandle, side: str, names: list[str] | None = None) -> list[dict]:
    """The frozen pool a learner of `side` plays against (all members, or just `names`)."""
    members = pool.pool(league, other_side(side))
    if names is not None:
        members = [m for m in members if m.name in names]
    return [pool.player(league, m).as_dict() for m in members]


def learner_of(league: LeagueHandle, index: int) -> str:
    """Who trains in phase `index`: its side's main learner ("defender" or "attacker"), or the
    phase's own exploiter ("exploiter-pINDEX"). It names the learner's checkpoint folder."""
    plan = league.config.phases[index]
    return plan.side if plan.learner == "main" else f"{EXPLOITER}-p{index}"


def side_of(learner: str) -> str:
    return "attacker" if learner.startswith(f"{EXPLOITER}-") else learner


def current_defender(league: LeagueHandle) -> str:
    """What an exploiter attacks: the newest defender snapshot, else the defender's start."""
    from .warm_start import start_member

    member = pool.latest_snapshot(league, "defender") or start_member(league, "defender")
    return "boids" if member is None else member.name


def build_phase_algorithm(league: LeagueHandle, side: str, opponents: list[dict], seed_offset: int,
                          win_history: dict | None = None, mode: str | None = None,
                          total_steps: int | None = None, fine_tunes: bool = False):
    """The training engine for a learner of `side` against `opponents` (the frozen pool).

    The learner's curriculum spans `total_steps`: by default every env step this side takes
    over the league's phases, so it runs on from phase to phase. `mode` overrides the league's
    opponent sampling (the exploit probe has one opponent). A learner that `fine_tunes` a
    learned start takes `training.sac`'s `FINE_TUNING` values in place of its own.
    """
    from arboids.training.algorithm import build_algorithm

    config = league.config
    settings = config.training_for(side)
    update = {"seed": settings.seed + seed_offset}
    if fine_tunes:  # values of a validated SACSettings, so no re-validation
        update["sac"] = settings.sac.model_copy(
            update={key: getattr(config.training.sac, key) for key in FINE_TUNING})
    settings = settings.model_copy(update=update)
    sampling = config.sampling_for(side)
    mode = mode or sampling.mode
    ensemble = None
    if mode == "ensemble":
        ensemble = ensembles.get_ensemble(league, sampling.ensemble).mixture()
    elif mode == "mixture":  # an ensemble of the pool as it stands at this phase's start
        ensemble = pool_mixture({o["name"]: o["path"] is None for o in opponents},
                                sampling.scripted_weight, sampling.shares)
        mode = "ensemble"
    return build_algorithm(
        settings, env=config.env, side=side,
        total_steps=total_steps or config.learner_steps(side), opponents=opponents,
        sampling={"mode": mode, "weighting": sampling.weighting, "k": sampling.k,
                  "window": sampling.window, "ensemble": ensemble,
                  "shares": dict(sampling.shares) if mode == "pfsp" else None},
        win_history=win_history)


@dataclass
class Pointer:
    """Where a learner resumes: its newest complete checkpoint and the phase progress in it.

    `checkpoint` is relative to the league directory, so a moved or copied league resumes
    from its own files; a pointer that leads outside the league is refused.
    """

    checkpoint: str
    phase: int
    phase_steps: int
    snapshot: str
    win_history: dict

    @classmethod
    def read(cls, league: LeagueHandle, side: str) -> Pointer | None:
        path = league.directory / LEARNERS_DIR / side / POINTER_FILE
        return cls(**json.loads(path.read_text())) if path.is_file() else None

    def write(self, league: LeagueHandle, side: str) -> None:
        from .storage.files import atomic_write_text

        path = league.directory / LEARNERS_DIR / side / POINTER_FILE
        atomic_write_text(path, json.dumps(self.__dict__, indent=2))

    def checkpoint_path(self, league: LeagueHandle) -> Path:
        """The checkpoint directory, inside the league directory."""
        root = league.directory.resolve()
        path = (root / self.checkpoint).resolve()
        if not path.is_relative_to(root) or path == root:
            raise LeagueError(f"{POINTER_FILE} of this league points outside it "
                                      f"({self.checkpoint!r}); refusing to use it")
        return path


def collect_training_outcomes(algo) -> tuple[dict, dict]:
    """Outcome counts since the last call and the win history, from the env runner."""
    runner = algo.env_runner
    return runner.take_outcome_counts(), runner.opponents.win_history()


def _snapshot(league: LeagueHandle, algo, learner: str, phase_index: int, phase_steps: int,
              history: dict, final: bool) -> str:
    """Checkpoint the learner, move the pointer, then evaluate it and add it to the pool."""
    from .storage.files import atomic_directory

    side = side_of(learner)
    prefix = side if learner == side else EXPLOITER
    name = f"{prefix}-p{phase_index}-{phase_steps}"
    checkpoint = league.directory / LEARNERS_DIR / learner / name
    shutil.rmtree(checkpoint, ignore_errors=True)  # left by a crash before the pointer moved
    with atomic_directory(checkpoint) as staging:
        algo.save_to_path(str(staging.resolve()))
    previous = Pointer.read(league, learner)
    relative = checkpoint.relative_to(league.directory).as_posix()
    Pointer(relative, phase_index, phase_steps, name, history).write(league, learner)
    if previous is not None and previous.checkpoint != relative:
        shutil.rmtree(previous.checkpoint_path(league), ignore_errors=True)  # only the newest is kept
    _publish(league, algo, side, phase_index, phase_steps, name, final)
    return name


def _publish(league: LeagueHandle, algo, side: str, phase_index: int, phase_steps: int,
             name: str, final: bool) -> None:
    """Steps 3 and 4 of a snapshot, each skipped where it was done before a crash: the
    fixed-seed evaluations of the learner, then its pool member (before it, not after: a
    completed phase is never run again, so its last evaluations could not be redone)."""
    curves.record_snapshot_evaluations(league, algo.policy_module(), side, phase_index,
                                       phase_steps, name)
    _register(league, algo, side, phase_index, phase_steps, name, final)


def _register(league: LeagueHandle, algo, side: str, phase_index: int, phase_steps: int,
              name: str, final: bool) -> None:
    from arboids.policies.snapshot import save_snapshot

    from .warm_start import start_member

    try:
        pool.get_member(league, name)
        return  # registered before a crash
    except NotFound:
        pass
    kind = learner_kind(league, side)
    # A warm-started learner's first snapshot descends from its start, and a started
    # exploiter's from the member it fine-tunes; a fresh exploiter's has no parent.
    parent, start = None, league.config.phases[phase_index].start
    if name.startswith(f"{side}-"):
        parent = pool.latest_snapshot(league, side) or start_member(league, side)
    elif start is not None:
        parent = pool.get_member(league, start)
    module, model = algo.policy_module(), league.config.training.model.model_dump()
    pool.register_snapshot(
        league, name=name, side=side, kind=kind,
        write=lambda directory: save_snapshot(module, kind, model, directory,
                                              phase=phase_index, env_steps=algo.env_steps),
        phase=phase_index, env_steps=phase_steps, parent_id=None if parent is None else parent.id,
        completes_phase=final)


def start_learner(league: LeagueHandle, learner: str,
                  phase_index: int) -> tuple[LeagueSAC, Pointer | None]:
    """`learner` ("defender", "attacker" or "exploiter-pI") as phase `phase_index` starts, and
    its pointer (None if new).

    A learner with a pointer is restored from its checkpoint: weights, optimisers, alpha,
    replay and counters. A new main learner is fresh, or starts from its warm start when the
    config names one (`warm_start.apply`; an attacker's fine-tunes it), so a resumed league
    never re-applies the start. An
    exploiter is always fresh, plays the current defender alone, and its curriculum spans its
    own phase; one whose phase names a `start` fine-tunes that pool member instead.
    """
    from .warm_start import apply, init_member_name, start_learner_from

    side = side_of(learner)
    pointer = Pointer.read(league, learner)
    history = pointer.win_history if pointer else {}
    plan = league.config.phases[phase_index]
    origin = None
    if learner == side:
        # A main attacker warm-started from a learned attacker fine-tunes it, as a started
        # exploiter does: restarted at attacker_sac's temperature 1.0 with uniform warm-up
        # actions, such a learner won nothing (docs/robustness.md, "A main attacker beside the
        # exploiters"). The defender takes training.sac as it is either way.
        algo = build_phase_algorithm(
            league, side, opponents_of(league, side), seed_offset=1000 * phase_index,
            win_history=history,
            fine_tunes=side == "attacker" and init_member_name(league.config, side) is not None)
    else:
        if plan.start is not None:
            origin = pool.learned_member(league, plan.start, "attacker")
        algo = build_phase_algorithm(
            league, side, opponents_of(league, side, [current_defender(league)]),
            seed_offset=1000 * phase_index, win_history=history, mode="latest",
            total_steps=plan.env_steps, fine_tunes=origin is not None)
    try:
        if pointer is not None:
            algo.restore_from_path(str(pointer.checkpoint_path(league)))
        elif learner == side:  # its warm start, or else its prior start (they exclude each other)
            apply(league, algo, side)
            algo.start_at_prior()
        elif origin is not None:
            start_learner_from(league, algo, origin, f"phases.{phase_index}.start")
    except BaseException:
        algo.stop()
        raise
    return algo, pointer


def run_phase(league: LeagueHandle, phase, progress: Progress | None = None) -> None:
    """Train phase `phase` (a Phase row) to its target, snapshotting on the way."""
    plan = league.config.phases[phase.index]
    side, learner = phase.side, learner_of(league, phase.index)
    algo, pointer = start_learner(league, learner, phase.index)
    try:
        done = 0
        if pointer is not None and pointer.phase == phase.index:
            done = pointer.phase_steps
            _publish(league, algo, side, phase.index, done, pointer.snapshot,
                     final=done >= plan.env_steps)
        if done >= plan.env_steps:
            return
        start = algo.env_steps - done
        every = plan.snapshot_every or plan.env_steps
        next_snapshot = (done // every + 1) * every
        leagues.record_phase_progress(league, phase.index, done)
        bar = tqdm(total=plan.env_steps, initial=done, unit="step", leave=False,
                   desc=f"phase {phase.index} ({side})")
        success = float("nan")  # no training episode has finished yet
        while done < plan.env_steps:
            algo.train()
            done = algo.env_steps - start
            counts, history = collect_training_outcomes(algo)
            if sum(counts.values()):
                success = curves.record_training(league, phase.index, side, done, counts)
            bar.set_postfix(defender_success=rate_text(success))
            bar.update(min(done, plan.env_steps) - bar.n)
            if progress is not None:
                progress(min(done / plan.env_steps, 1.0), f"phase {phase.index} ({side}): "
                         f"{done:,}/{plan.env_steps:,} steps")
            final = done >= plan.env_steps
            if done >= next_snapshot or final:
                _snapshot(league, algo, learner, phase.index, min(done, plan.env_steps),
                          history, final=final)
                next_snapshot += every
            if not final:  # after a mid-phase snapshot too (the final one completes the phase)
                leagues.record_phase_progress(league, phase.index, done)
        bar.close()
    finally:
        algo.stop()


def evaluate_starts(league: LeagueHandle) -> None:
    """Each learner's warm start on the snapshot opponents (evaluations.csv, at league step 0),
    so that the league's snapshots are compared with where they began."""
    from arboids.policies.snapshot import load_module

    from .warm_start import start_member

    for side in ("defender", "attacker"):
        member = start_member(league, side)
        # Checked before loading: a resumed league has evaluated its starts already.
        if member is not None and not curves.evaluated(league, member.name):
            curves.record_snapshot_evaluations(league, load_module(league.path_of(member), side),
                                               side, 0, 0, member.name)


def run_league(league: LeagueHandle, progress: Progress | None = None) -> None:
    """Every phase not completed yet (resuming a killed one), then the matrix and the ratings."""
    upcoming = leagues.next_phase(league)
    problems = [] if upcoming is None else league.config.unfit_phases(upcoming.index)
    if problems:  # refused before any work, rather than run longer than asked
        raise LeagueError("; ".join(problems))
    # Before RLlib's first learner would start Ray with its defaults: the workers' own output
    # (RLlib's warnings as they build modules) stays in Ray's worker logs, as `arboids train`'s.
    connect_ray(log_to_driver=False)
    pool.sweep_orphans(league)
    evaluate_starts(league)
    total = len(league.config.phases)
    while (phase := leagues.next_phase(league)) is not None:
        def phase_progress(fraction: float, message: str, index=phase.index) -> None:
            if progress is not None:
                progress((index + fraction) / (total + 1), message)

        run_phase(league, phase, phase_progress)
    if progress is not None:
        progress(total / (total + 1), "cross-play matrix")
    matrix.play_matrix(league)
    ratings.update_ratings(league)
    if progress is not None:
        progress(1.0, "done")
