"""Boids and APF as non-learning RLModules, so that they can sit in an RLlib MultiRLModule
(and in the league's pool) beside learned modules.

Each reads the action its observation carries (a_Boids, resp. the privileged a_APF). They are
torch modules without parameters (NumpyToTensor needs at least one torch module in a
MultiRLModule) and refuse to train.
"""

from __future__ import annotations

from arboids.envs.observations import A_APF, A_BOIDS
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.torch.torch_rl_module import TorchRLModule

from .sac import THRUST_SPACE


class ScriptedModule(TorchRLModule):
    framework = "torch"
    stored_action_space = THRUST_SPACE
    action_slice: slice

    def setup(self):
        pass

    def _forward(self, batch: dict, **kwargs) -> dict:
        action = batch[Columns.OBS][..., self.action_slice]
        return {Columns.ACTIONS: action, Columns.ACTIONS_FOR_ENV: action}

    def _forward_train(self, batch: dict, **kwargs) -> dict:
        raise NotImplementedError(f"{type(self).__name__} is scripted and does not learn")


class BoidsModule(ScriptedModule):
    action_slice = A_BOIDS


class APFModule(ScriptedModule):
    action_slice = A_APF
