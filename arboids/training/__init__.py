"""Training with RLlib SAC: the one engine behind `arboids train` and every league phase.

    config.py      TrainingSettings (shared with a league's `training:`) and TrainConfig
    runner.py      BatchedEnvRunner: B episodes of the batched core per step, frozen opponents inside
    replay.py      the flat replay
    algorithm.py   LeagueSAC and its learner; build_algorithm
    train.py       `arboids train`: checkpoints, best/, metrics.csv, TensorBoard, resume
    study.py       `arboids study`: a multi-seed grid on Ray Tune
    report.py      curves and summary tables of runs and studies

Import from the submodules; this package imports nothing heavy, so that reading a config does
not load Ray or torch.
"""
