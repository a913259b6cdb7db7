"""`BatchedEnvRunner`: an RLlib env runner that advances B episodes of the batched core at once.

    sample() -> Sample(transitions, env_steps)     B x rollout_fragment_length env steps

Only the learner's boats are RLlib agents. One forward of the learner's module serves every
learner boat of every episode (B·n defender rows, or B attacker rows); the frozen side is drawn
per episode from its pool (`FrozenOpponents`) and acts in one batched call per opponent group
(a scripted kernel reads its action from the observation, a snapshot runs one forward). Each
row is its own episode: it resets alone when it ends, with a fresh agility draw from the
current range (the curriculum, `set_agility`) and a fresh opponent draw.

Why a custom runner rather than a vectorised `MultiAgentEnv`: RLlib's multi-agent runner keeps
per-env, per-agent episode objects and runs its connector pipelines on every step (~3.5 ms per
env step on this box, docs/benchmarks.md), which batching the env does not remove. This runner
hands the algorithm flat transition arrays instead, which go straight into the flat replay;
RLlib's learner, weight sync and checkpoints stay as they are.

Terminal flags: `terminateds` marks true ends (breach, collision, capture, passed) and
`truncateds` time-limit ends; the algorithm decides whether a truncation bootstraps
(`sac.bootstrap_truncation`). `next_obs` of an ended row is its final observation, never the
next episode's first.

Randomness: one generator draws the simulator's noise and initial states for the whole batch,
another the opponents. With B = 1 a row replays exactly the PettingZoo env seeded the same
way (`TargetDefenseEnv`); with B > 1 every row is an independent episode of the same
distribution. Both are tested (`tests/training/test_runner.py`). The generators, the batch's
simulator state and the opponents' win history are part of the runner's state, so an
algorithm checkpoint resumes sampling exactly where it stopped.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, fields

import numpy as np
import torch
from ray.rllib.core import COMPONENT_RL_MODULE
from ray.rllib.core.columns import Columns
from ray.rllib.env import INPUT_ENV_SPACES
from ray.rllib.env.env_runner import EnvRunner
from ray.rllib.utils.checkpoints import Checkpointable
from ray.rllib.utils.metrics import (
    NUM_ENV_STEPS_SAMPLED,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    NUM_EPISODES,
    WEIGHTS_SEQ_NO,
)

from arboids.envs import core
from arboids.envs.config import EnvConfig
from arboids.envs.outcomes import OUTCOME_NAMES, Outcome, defenders_win
from arboids.envs.scripted import MAX_PARAMS
from arboids.policies.kinds import MODULES, observation_space, other_side

from .opponents import FrozenOpponents


@dataclass(frozen=True)
class Sample:
    """What one `sample()` call returns: flat transitions of the learner's boats."""

    transitions: dict[str, np.ndarray]  # obs, actions, rewards, new_obs, terminateds, truncateds
    env_steps: int


def runner_env_config(env: EnvConfig, side: str, kind: str, opponents: list[dict], sampling: dict,
                      win_history: dict | None = None) -> dict:
    """The `env_config` a `BatchedEnvRunner` reads: the env, the learner and its frozen pool."""
    return {"env": env.model_dump(mode="json"), "learner": side, "kind": kind,
            "opponents": opponents, "sampling": sampling, "win_history": win_history or {}}


class BatchedEnvRunner(EnvRunner, Checkpointable):
    def __init__(self, *, config, **kwargs):
        super().__init__(config=config, **kwargs)
        setup = dict(config.env_config)
        self.env_cfg = EnvConfig(**setup["env"])
        self.side, self.kind = setup["learner"], setup["kind"]
        self.rows = int(config.num_envs_per_env_runner)
        self.steps_per_sample = int(config.rollout_fragment_length)
        self.opponents = FrozenOpponents(setup["opponents"], role=other_side(self.side),
                                         win_history=setup["win_history"], **setup["sampling"])
        self.module = config.get_multi_rl_module_spec(spaces=self.get_spaces(),
                                                      inference_only=True).build()
        seed = (config.seed or 0) + (self.worker_index or 0)
        self.rng = np.random.default_rng(seed)  # simulator: initial states and noise
        self.draw_rng = np.random.default_rng([seed, 1])  # opponent draws
        self.param_rng = np.random.default_rng([seed, 2])  # scripted opponents' parameters
        self.state: core.State | None = None
        self.obs: core.Observation | None = None
        self.row_opponent = np.empty(self.rows, dtype=object)
        self.row_params = np.zeros((self.rows, MAX_PARAMS))
        self.outcome_counts: Counter[str] = Counter()
        self.seconds = {"policy": 0.0, "opponents": 0.0, "simulator": 0.0}
        self._weights_seq_no = 0

    # ---- what the algorithm sets between samples --------------------------------------------
    def set_agility(self, low: float, high: float) -> None:
        """Agility range of the episodes that start from now on (the curriculum)."""
        self.env_cfg = self.env_cfg.model_copy(update={"agility": (float(low), float(high))})

    def set_uniform_exploration(self, uniform: bool) -> None:
        """Uniform random stored actions (the warm-up) instead of the policy's samples."""
        self.module[self.side].uniform_exploration = uniform

    def take_outcome_counts(self) -> dict[str, int]:
        """Outcomes of the episodes finished since the last call."""
        counts, self.outcome_counts = dict(self.outcome_counts), Counter()
        return counts

    # ---- sampling ---------------------------------------------------------------------------
    def sample(self, **kwargs) -> Sample:
        if self.state is None:
            self.state, self.obs = core.reset(self.env_cfg, self.rng, self.rows)
            for row in range(self.rows):
                self._draw_opponent(row)
        parts = [self._step() for _ in range(self.steps_per_sample)]
        transitions = {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}
        steps = self.rows * self.steps_per_sample
        self.num_env_steps_sampled_lifetime += steps
        self.metrics.log_value(NUM_ENV_STEPS_SAMPLED, steps, reduce="sum")
        self.metrics.log_value(NUM_ENV_STEPS_SAMPLED_LIFETIME, steps, reduce="lifetime_sum")
        return Sample(transitions, steps)

    def _learner_obs(self, obs: core.Observation) -> np.ndarray:
        if self.side == "defender":
            return obs.defender.reshape(-1, obs.defender.shape[-1])
        return obs.attacker

    def _step(self) -> dict[str, np.ndarray]:
        n, obs = self.env_cfg.n_defenders, self.obs
        started = time.perf_counter()
        learner_obs = self._learner_obs(obs)
        with torch.no_grad():
            out = self.module[self.side].forward_exploration({Columns.OBS: torch.from_numpy(learner_obs)})
        stored, executed = out[Columns.ACTIONS].numpy(), out[Columns.ACTIONS_FOR_ENV].numpy()
        policy_done = time.perf_counter()
        actions = np.empty((self.rows, n + 1, 2))
        if self.side == "defender":
            actions[:, :n] = executed.reshape(self.rows, n, 2)
            actions[:, n] = self._opponent_actions(obs.attacker)
        else:
            actions[:, n] = executed
            actions[:, :n] = self._opponent_actions(obs.defender)
        opponents_done = time.perf_counter()
        result = core.step(self.env_cfg, self.state, actions,
                           core.sample_noise(self.env_cfg, self.rng, self.rows))
        per_row = n if self.side == "defender" else 1
        transitions = {
            Columns.OBS: learner_obs,
            Columns.ACTIONS: stored.astype(np.float32),
            Columns.REWARDS: (result.defender_reward.reshape(-1) if self.side == "defender"
                              else result.attacker_reward).astype(np.float32),
            Columns.NEXT_OBS: self._learner_obs(result.obs),
            Columns.TERMINATEDS: np.repeat(result.terminated, per_row),
            Columns.TRUNCATEDS: np.repeat(result.truncated, per_row),
        }
        self._end_episodes(result)
        self.state, self.obs = core.reset_done(self.env_cfg, result, self.rng)
        finished = time.perf_counter()
        self.seconds["policy"] += policy_done - started
        self.seconds["opponents"] += opponents_done - policy_done
        self.seconds["simulator"] += finished - opponents_done
        return transitions

    def _opponent_actions(self, frozen_obs: np.ndarray) -> np.ndarray:
        """The frozen side's executed actions, one batched call per opponent in play."""
        actions = np.empty((*frozen_obs.shape[:-1], 2))
        for name in set(self.row_opponent):
            rows = np.flatnonzero(self.row_opponent == name)
            actions[rows] = self.opponents.act(name, frozen_obs[rows], self.row_params[rows])
        return actions

    def _draw_opponent(self, row: int) -> None:
        """The opponent of the episode that starts in `row`, with its parameters."""
        self.row_opponent[row] = name = self.opponents.pick(self.draw_rng)
        self.row_params[row] = self.opponents.draw_params(name, self.param_rng)

    def _end_episodes(self, result: core.StepResult) -> None:
        """Count finished episodes, record the learner's results, draw the next opponents."""
        ended = np.flatnonzero(result.outcome != Outcome.RUNNING)
        for row in ended:
            outcome = int(result.outcome[row])
            self.outcome_counts[OUTCOME_NAMES[outcome]] += 1
            learner_won = bool(defenders_win(outcome)) == (self.side == "defender")
            self.opponents.record(self.row_opponent[row], learner_won)
            self._draw_opponent(row)
        if ended.size:
            self.metrics.log_value(NUM_EPISODES, int(ended.size), reduce="sum")

    # ---- RLlib's EnvRunner API --------------------------------------------------------------
    def get_spaces(self):
        spaces = (observation_space(self.side, self.env_cfg.n_defenders),
                  MODULES[self.kind].stored_action_space)
        return {INPUT_ENV_SPACES: spaces, self.side: spaces}

    def get_metrics(self):
        return self.metrics.reduce()

    def assert_healthy(self):
        assert self.module is not None and self.rows >= 1

    def get_ctor_args_and_kwargs(self):
        return (), {"config": self.config}

    def get_checkpointable_components(self):
        return [(COMPONENT_RL_MODULE, self.module)]

    def get_state(self, components=None, *, not_components=None, **kwargs) -> dict:
        state = {WEIGHTS_SEQ_NO: self._weights_seq_no,
                 NUM_ENV_STEPS_SAMPLED_LIFETIME: self.num_env_steps_sampled_lifetime}
        if self._check_component(COMPONENT_RL_MODULE, components, not_components):
            state[COMPONENT_RL_MODULE] = self.module.get_state(
                components=self._get_subcomponents(COMPONENT_RL_MODULE, components),
                not_components=self._get_subcomponents(COMPONENT_RL_MODULE, not_components),
                **kwargs)
        if self._check_component("sampler", components, not_components):
            state["sampler"] = self._sampler_state()
        return state

    def set_state(self, state: dict) -> None:
        if COMPONENT_RL_MODULE in state:
            # As RLlib's own runners: a seq-no of 0 forces the update; otherwise only newer ones.
            seq_no = state.get(WEIGHTS_SEQ_NO, 0)
            if seq_no == 0 or self._weights_seq_no < seq_no:
                self.module.set_state(state[COMPONENT_RL_MODULE])
            if seq_no > 0:
                self._weights_seq_no = seq_no
        if NUM_ENV_STEPS_SAMPLED_LIFETIME in state:
            self.num_env_steps_sampled_lifetime = state[NUM_ENV_STEPS_SAMPLED_LIFETIME]
        if "sampler" in state:
            self._set_sampler_state(state["sampler"])

    def _sampler_state(self) -> dict:
        return {
            "rng": self.rng.bit_generator.state, "draw_rng": self.draw_rng.bit_generator.state,
            "param_rng": self.param_rng.bit_generator.state,
            "agility": self.env_cfg.agility_range,
            "state": None if self.state is None else {f.name: getattr(self.state, f.name)
                                                      for f in fields(core.State)},
            "obs": None if self.obs is None else tuple(self.obs),
            "row_opponent": list(self.row_opponent),
            "row_params": self.row_params.copy(),
            "win_history": self.opponents.win_history(),
        }

    def _set_sampler_state(self, saved: dict) -> None:
        if len(saved["row_opponent"]) != self.rows:
            raise ValueError(f"the checkpoint's runner holds {len(saved['row_opponent'])} episodes; "
                             f"this config runs {self.rows} (runners.envs_per_runner)")
        self.rng.bit_generator.state = saved["rng"]
        self.draw_rng.bit_generator.state = saved["draw_rng"]
        if "param_rng" in saved:  # checkpoints from before the zoo played no parameters
            self.param_rng.bit_generator.state = saved["param_rng"]
        self.set_agility(*saved["agility"])
        self.opponents.restore_history(saved["win_history"])
        if saved["state"] is None or not set(saved["row_opponent"]) <= set(self.opponents.members):
            # A new phase of a league learner: its pool changed, so its episodes start afresh.
            self.state = self.obs = None
            return
        self.state = core.State(**saved["state"])
        self.obs = core.Observation(*saved["obs"])
        self.row_opponent[:] = saved["row_opponent"]
        self.row_params[:] = saved.get("row_params", 0.0)
