"""Training with RLlib SAC: config schema, env wrapper, flat replay, algorithm, trainer.

    from arboids.training import train, TrainConfig, load_config, build_algorithm
"""

from .algorithm import LeagueSAC, build_algorithm, set_module_weights
from .config import TrainConfig, load_config
from .train import train

__all__ = ["LeagueSAC", "TrainConfig", "build_algorithm", "load_config", "set_module_weights", "train"]
