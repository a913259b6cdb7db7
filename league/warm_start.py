"""Warm start: a league's learners may begin from trained weights instead of from scratch.

    init: {defender: runs/quick/best, attacker: my-attacker}   (league config; both optional)

A path source (a run directory, a checkpoint, `RUN_DIR/best` or a snapshot directory) is
checked when the league is created and copied into it as the pool member `<side>-init`, so
that after creation the league reads nothing outside its own directory. A member source names
a member of this league's pool (one imported after `arboids league init`); it is checked when
it is first used, and that member itself is the start: a copy would count twice wherever the
pool is sampled or rated.

At the first phase of a side (its learner has no checkpoint pointer yet) the learner's module
takes the start's weights: the actor (with ARBoids' theta adapter), the twin critics and the
target critics. A source without critics (an inference-only snapshot) leaves the learner's
fresh critics in place, and the log says so. The optimisers, alpha and the replay start fresh:
the source's Adam moments belong to its own loss landscape, and its replay was collected
against other opponents. A started attacker's alpha starts at `training.sac`'s value, the
fine-tuning learner's (`phases.start_learner`). A resumed league restores its learner and
never re-applies the start.
"""

from __future__ import annotations

import logging
import shutil
from collections.abc import Mapping
from pathlib import Path

import torch
from arboids.policies.kinds import ROLES, module_spec
from arboids.policies.snapshot import MODULE_FILE, read_meta, resolve_snapshot
from ray.rllib.core.rl_module.rl_module import RLModule

from arboids.training.algorithm import LeagueSAC, learner_kind

from .config import InitConfig, LeagueConfig
from .errors import LeagueError, NotFound
from .services import pool
from .services.handle import SCRIPTED_MEMBERS, LeagueHandle
from .storage.models import PoolMember

logger = logging.getLogger(__name__)
CRITIC_PREFIXES = ("qf", "target_qf")  # the twin critics and their targets, in a state_dict
SCRIPTED_NAMES = {name for name, _, _ in SCRIPTED_MEMBERS}


def init_member_name(config: LeagueConfig, side: str) -> str | None:
    """The pool member a learner of `side` starts from (None: from scratch)."""
    source = config.init.source(side)
    if source is None:
        return None
    return source if InitConfig.is_member(source) else f"{side}-init"


def load_weights(module: RLModule, state: Mapping[str, torch.Tensor]) -> bool:
    """Load `state` into a full learner module; returns whether it brought the critics.

    A state with critics must match the module exactly (actor, critics, target critics). One
    without any critic weights (an inference-only snapshot) loads the actor only and leaves
    the module's critics as they are. Any other gap, extra or shape is a ValueError that
    counts them and names one of each (torch's own message lists every tensor).
    """
    own = module.state_dict()
    with_critics = any(key.startswith(CRITIC_PREFIXES) for key in state)
    needed = {key for key in own if with_critics or not key.startswith(CRITIC_PREFIXES)}
    missing = sorted(needed - state.keys())
    unexpected = sorted(state.keys() - own.keys())
    reshaped = sorted(key for key in state.keys() & own.keys() if state[key].shape != own[key].shape)
    problems = []
    if missing:
        problems.append(f"{len(missing)} tensors missing (e.g. {missing[0]})")
    if unexpected:
        problems.append(f"{len(unexpected)} tensors the learner lacks (e.g. {unexpected[0]})")
    if reshaped:
        key = reshaped[0]
        problems.append(f"{len(reshaped)} tensors of other shapes (e.g. {key}: "
                        f"{tuple(state[key].shape)} here, {tuple(own[key].shape)} in the learner)")
    if problems:
        raise ValueError("; ".join(problems))
    module.load_state_dict(state, strict=with_critics)
    return with_critics


def check_sources(config: LeagueConfig) -> dict[str, Path]:
    """The snapshot directory of each path source, checked before a league is created.

    Raises LeagueError for a source that is missing, holds a link, holds another kind than the
    side's learner, or does not fit the league's `training.model`. A member source is checked
    here only for not being scripted (the member may be imported after creation).
    """
    found = {}
    for side in ROLES:
        source = config.init.source(side)
        if source is None:
            continue
        if not InitConfig.is_member(source):
            found[side] = _checked_snapshot(config, side, InitConfig.path_of(source))
        elif source in SCRIPTED_NAMES:
            raise LeagueError(f"init.{side}: {source!r} is scripted and has no weights "
                                      f"to start from")
    return found


def _checked_snapshot(config: LeagueConfig, side: str, path: Path) -> Path:
    where = f"init.{side}"
    if not path.is_dir():
        raise LeagueError(f"{where}: {config.init.source(side)} is not a directory")
    try:
        directory = resolve_snapshot(path, side)
    except FileNotFoundError as error:
        raise LeagueError(f"{where}: {error}") from None
    # Every step from the named directory down to the files: a link could later lead elsewhere.
    parts = directory.relative_to(path).parts
    steps = [path.joinpath(*parts[:depth]) for depth in range(len(parts) + 1)]
    steps += [directory / name for name in pool.SNAPSHOT_FILES]
    links = [step for step in steps if step.is_symlink()]
    if links:
        raise LeagueError(f"{where}: {links[0]} is a link; copy the files instead")
    try:
        meta = read_meta(directory)
        state = torch.load(directory / MODULE_FILE, weights_only=True, map_location="cpu")
    except Exception as error:  # a foreign file can fail in any way json or torch allow
        raise LeagueError(f"{where}: {directory} is not a loadable snapshot: {error}") \
            from None
    kind = learner_kind(config.training, side)
    if meta["kind"] != kind:
        raise LeagueError(f"{where}: {directory} holds a {meta['kind']!r} policy; this "
                                  f"league's {side} learner is {kind!r}")
    model = config.training.model.model_dump()
    learner = module_spec(kind, model, config.env.n_defenders, inference_only=False).build()
    learner.make_target_networks()
    try:
        load_weights(learner, state)
    except (RuntimeError, ValueError) as error:
        raise LeagueError(f"{where}: {directory} does not fit this league's "
                                  f"training.model: {error}") from None
    differ = sorted(key for key, value in model.items()
                    if meta["model_config"].get(key, value) != value)
    if differ:  # weights fit, but e.g. theta_min shapes how they act: the league's settings rule
        logger.warning("%s: %s was trained with other model settings (%s); the learner uses "
                       "this league's training.model", where, directory, ", ".join(differ))
    return directory


def register_sources(league: LeagueHandle, found: Mapping[str, Path]) -> None:
    """Copy each checked path source into the pool as `<side>-init`, at the league's creation.

    Idempotent and crash-safe, as creation is redone after a crash: a start already registered
    is skipped, and the files of one whose row never landed are cleared before the copy.
    """
    for side, directory in found.items():
        name = init_member_name(league.config, side)
        try:
            pool.get_member(league, name)
            continue
        except NotFound:
            pass
        shutil.rmtree(league.directory / pool.SNAPSHOTS_DIR / name, ignore_errors=True)
        pool.import_snapshot(league, directory, name=name,
                                kind=learner_kind(league.config.training, side))


def start_member(league: LeagueHandle, side: str) -> PoolMember | None:
    """The pool member the learner of `side` starts from (None: from scratch), checked."""
    name = init_member_name(league.config, side)
    if name is None:
        return None
    try:
        member = pool.get_member(league, name)
    except NotFound:
        raise LeagueError(f"init.{side} names {name!r}, which is not in the pool of "
                                  f"league {league.name!r}; import it first") from None
    kind = learner_kind(league.config.training, side)
    if member.kind != kind:
        raise LeagueError(f"init.{side}: member {name!r} is a {member.kind!r} "
                                  f"{member.side}; this league's {side} learner is {kind!r}")
    return member


def apply(league: LeagueHandle, algo: LeagueSAC, side: str) -> str | None:
    """Give a fresh learner of `side` its start's weights; returns the start's member name.

    Only for a learner without a checkpoint pointer (the first phase of its side): a resumed
    learner's own weights come from its checkpoint. Optimisers, alpha and replay stay fresh.
    """
    member = start_member(league, side)
    if member is None:
        return None
    start_learner_from(league, algo, member, f"init.{side}")
    return member.name


def start_learner_from(league: LeagueHandle, algo: LeagueSAC, member: PoolMember,
                       where: str) -> None:
    """Load `member`'s weights into `algo`'s learner (with its critics where it has them) and
    hand them to the env runner; `where` names the setting in a refusal."""
    state = torch.load(league.path_of(member) / MODULE_FILE, weights_only=True, map_location="cpu")
    try:
        with_critics = load_weights(algo.learner_module(), state)
    except (RuntimeError, ValueError) as error:
        raise LeagueError(f"{where}: member {member.name!r} does not fit this "
                                  f"league's training.model: {error}") from None
    if not with_critics:
        logger.warning("the %s learner starts from %s, which has no critics: its critics start "
                       "fresh", algo.side, member.name)
    algo.push_learner_module()
    logger.info("the %s learner starts from %s", algo.side, member.name)
