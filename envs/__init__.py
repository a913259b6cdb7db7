"""Target-defense simulator: a batched array core (`core`) and a PettingZoo adapter."""

from .config import EnvConfig
from .outcomes import Outcome

__all__ = ["EnvConfig", "Outcome", "TargetDefenseEnv", "env"]


def __getattr__(name: str):
    # The PettingZoo adapter brings in pettingzoo, gymnasium and matplotlib, which the array
    # core and everything built on it (training, the league) never use: loaded on first use.
    if name in ("TargetDefenseEnv", "env"):
        from . import target_defense

        return getattr(target_defense, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
