"""Frozen policies on disk, and numpy controllers for `arboids.envs.rollout.play`.

A snapshot directory holds
    module.pt   the module's torch state_dict (tensors only: loads with weights_only=True)
    meta.json   {"kind", "model_config", "side", "format", ...}
`load_module` and `load_controller` also accept a training checkpoint
directory (they use its `defender/` snapshot) or a run directory (its latest checkpoint), so
`arboids evaluate --defender RUN_OR_CHECKPOINT` works on training output.

A controller maps observations to *executed* actions: defenders (B, n, D) -> (B, n, 2),
attackers (B, 10) -> (B, 2). Learned ones are deterministic (inference forward pass); an
ARBoids controller records the theta it used: `last_theta` (mean of the last call) and
`mean_theta` (mean over every call since `reset_theta()`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule

from .kinds import SIDES, check_kind, module_spec

MODULE_FILE = "module.pt"
META_FILE = "meta.json"
SNAPSHOT_FORMAT = 1
CHECKPOINTS_DIR = "checkpoints"


def save_snapshot(module_or_state: RLModule | Mapping, kind: str, model_config: dict,
                  directory: Path, **extra_meta) -> Path:
    """Write `directory/module.pt` and `directory/meta.json`; returns the directory.

    module_or_state: an RLModule, or its `get_state()` / `state_dict()`.
    """
    check_kind(kind)
    if isinstance(module_or_state, RLModule):
        state = module_or_state.state_dict()
    else:
        state = module_or_state
    tensors = {k: torch.as_tensor(np.asarray(v)) if not isinstance(v, torch.Tensor) else v.detach().cpu()
               for k, v in state.items()}
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    torch.save(tensors, directory / MODULE_FILE)
    meta = {"kind": kind, "side": SIDES[kind], "model_config": dict(model_config),
            "format": SNAPSHOT_FORMAT, **extra_meta}
    (directory / META_FILE).write_text(json.dumps(meta, indent=2))
    return directory


def export_actor(source: Path, destination: Path, side: str = "defender") -> Path:
    """Write an actor-only copy of a snapshot, checkpoint or run to `destination`.

    The copy holds only what acting needs. The critics and their targets are dropped, which
    makes it about 5x smaller; a warm start from it begins with fresh critics. The meta
    (kind, model_config, env_steps, success_rate) is kept.
    """
    directory = resolve_snapshot(Path(source), side)
    meta = read_meta(directory)
    state = torch.load(directory / MODULE_FILE, weights_only=True, map_location="cpu")
    actor = {key: value for key, value in state.items() if not key.startswith(("qf", "target_"))}
    extra = {k: v for k, v in meta.items() if k not in ("kind", "side", "model_config", "format")}
    return save_snapshot(actor, meta["kind"], meta["model_config"], Path(destination), **extra)


def resolve_snapshot(directory: Path, side: str = "defender") -> Path:
    """The snapshot directory for a snapshot, checkpoint (its `side/`) or run directory."""
    directory = Path(directory)
    if (directory / META_FILE).is_file():
        return directory
    if (directory / side / META_FILE).is_file():
        return directory / side
    checkpoints = sorted((directory / CHECKPOINTS_DIR).glob("step_*")) if directory.is_dir() else []
    if checkpoints and (checkpoints[-1] / side / META_FILE).is_file():
        return checkpoints[-1] / side
    raise FileNotFoundError(f"{directory} holds no {side} snapshot ({META_FILE} + {MODULE_FILE}), "
                            "no checkpoint with one, and no run with checkpoints")


def read_meta(directory: Path) -> dict:
    meta = json.loads((Path(directory) / META_FILE).read_text())
    missing = {"kind", "model_config"} - meta.keys()
    if missing:
        raise ValueError(f"{directory / META_FILE} lacks {sorted(missing)}")
    check_kind(meta["kind"])
    if not isinstance(meta["model_config"], dict):
        raise ValueError(f"{directory / META_FILE}: model_config must be a mapping")
    return meta


def load_module(directory: Path, side: str = "defender") -> RLModule:
    """Rebuild the module of a snapshot (weights loaded with weights_only=True), in eval mode."""
    directory = resolve_snapshot(directory, side)
    meta = read_meta(directory)
    state = torch.load(directory / MODULE_FILE, weights_only=True, map_location="cpu")
    full = any(key.startswith("qf") for key in state)
    module = module_spec(meta["kind"], meta["model_config"], inference_only=not full).build()
    if any(key.startswith("target_") for key in state):
        module.make_target_networks()
    module.load_state_dict(state, strict=True)
    module.eval()
    return module


class ModuleController:
    """Deterministic numpy controller around an RLModule's inference pass."""

    def __init__(self, module: RLModule):
        self.module = module
        self.last_theta = float("nan")
        self.reset_theta()

    def reset_theta(self) -> None:
        self._theta_sum, self._theta_count = 0.0, 0

    @property
    def mean_theta(self) -> float:
        return self._theta_sum / self._theta_count if self._theta_count else float("nan")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        # The module may live on a GPU (a learner's, `runners.device`); the simulator is numpy.
        device = next(self.module.parameters(), torch.empty(0)).device
        flat = torch.as_tensor(np.asarray(obs, np.float32).reshape(-1, obs.shape[-1]), device=device)
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: flat})
        stored = out[Columns.ACTIONS]
        if stored.shape[-1] == 3:  # ARBoids: (a_DRL, theta)
            theta = stored[:, 2]
            self.last_theta = float(theta.mean())
            self._theta_sum += float(theta.sum())
            self._theta_count += theta.numel()
        return out[Columns.ACTIONS_FOR_ENV].cpu().numpy().reshape(*obs.shape[:-1], 2)


def load_controller(directory: Path, side: str = "defender") -> ModuleController:
    return ModuleController(load_module(directory, side))
