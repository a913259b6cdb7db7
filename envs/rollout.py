"""Batched evaluation: play many episodes at once on the array core and count outcomes.

A controller is any callable from a batch of observations to actions in [-1, 1]:
    defender(obs (B, n, D)) -> (B, n, 2)      attacker(obs (B, 10)) -> (B, 2)
Learned ones wrap a network. Scripted ones (`envs.scripted`) also take one parameter row per
episode, drawn when the episode starts from a generator of their own, so adding a zoo member
to a comparison leaves every other controller's episodes as they were.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from arboids.stats import OutcomeCounts

from . import core
from .config import EnvConfig
from .outcomes import OUTCOME_NAMES, Outcome
from .scripted import ScriptedController

Controller = Callable[[np.ndarray], np.ndarray]
PARAMETER_STREAM = 2  # the zoo's draws: np.random.default_rng([seed, PARAMETER_STREAM])


def episode_params(controller: Controller, rng: np.random.Generator,
                   episodes: int) -> np.ndarray | None:
    """One parameter row per new episode for a scripted controller; None for a learned one."""
    return controller.draw(rng, episodes) if isinstance(controller, ScriptedController) else None


def act(controller: Controller, obs: np.ndarray, params: np.ndarray | None) -> np.ndarray:
    """The controller's actions; a scripted one also gets its episodes' parameter rows."""
    return controller(obs, params) if isinstance(controller, ScriptedController) else controller(obs)


def count_outcomes(codes: np.ndarray) -> OutcomeCounts:
    """How many of the episodes with these Outcome codes ended each way."""
    counts = np.bincount(codes.astype(np.intp), minlength=len(Outcome))
    named = {name: int(counts[o]) for o, name in zip(Outcome, OUTCOME_NAMES) if o != Outcome.RUNNING}
    return OutcomeCounts(episodes=int(codes.size), **named)


def play(cfg: EnvConfig, defender: Controller, attacker: Controller, episodes: int, seed: int,
         batch: int = 1024, on_progress: Callable[[int], None] | None = None,
         on_observation: Callable[[core.Observation], None] | None = None,
         on_state: Callable[[core.State], None] | None = None) -> np.ndarray:
    """Play `episodes` episodes, `batch` at a time; returns each episode's Outcome code.

    The result depends only on (cfg, controllers, episodes, seed, batch). `on_observation`
    sees the observations of the running episodes before every step (e.g. to collect the
    states a controller visits). `on_state` sees their state after the reset and after every
    step, the episodes that ended on that step included (e.g. to draw an episode).
    """
    rng = np.random.default_rng(seed)
    param_rng = np.random.default_rng([seed, PARAMETER_STREAM])
    codes = np.zeros(episodes, dtype=np.int8)
    for start in range(0, episodes, batch):
        size = min(batch, episodes - start)
        codes[start:start + size] = play_batch(cfg, defender, attacker, size, rng, param_rng,
                                               on_observation, on_state)
        if on_progress is not None:
            on_progress(size)
    return codes


def play_batch(cfg: EnvConfig, defender: Controller, attacker: Controller, size: int,
               rng: np.random.Generator, param_rng: np.random.Generator,
               on_observation: Callable[[core.Observation], None] | None = None,
               on_state: Callable[[core.State], None] | None = None) -> np.ndarray:
    """One batch of episodes played to the end; finished rows are dropped as they end."""
    state, obs = core.reset(cfg, rng, size)
    if on_state is not None:
        on_state(state)
    defender_params = episode_params(defender, param_rng, size)
    attacker_params = episode_params(attacker, param_rng, size)
    codes = np.zeros(size, dtype=np.int8)
    alive = np.arange(size)
    while alive.size:
        if on_observation is not None:
            on_observation(obs)
        actions = np.concatenate([act(defender, obs.defender, defender_params),
                                  act(attacker, obs.attacker, attacker_params)[:, None]], 1)
        result = core.step(cfg, state, actions, core.sample_noise(cfg, rng, alive.size))
        if on_state is not None:
            on_state(result.state)
        ended = result.outcome != Outcome.RUNNING
        codes[alive[ended]] = result.outcome[ended]
        keep = ~ended
        alive = alive[keep]
        defender_params = None if defender_params is None else defender_params[keep]
        attacker_params = None if attacker_params is None else attacker_params[keep]
        state = result.state.take(keep)
        obs = core.Observation(result.obs.defender[keep], result.obs.attacker[keep])
    return codes
