"""Target-defense simulator: a batched array core (`core`) and a PettingZoo adapter."""

from .config import EnvConfig
from .outcomes import Outcome
from .target_defense import TargetDefenseEnv, env

__all__ = ["EnvConfig", "Outcome", "TargetDefenseEnv", "env"]
