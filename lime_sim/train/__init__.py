"""The LIME training loop: ``TrainConfig`` + ``train`` (see :mod:`lime_sim.train.loop`)."""

from lime_sim.train.loop import TrainConfig, lr_at, train

__all__ = ["TrainConfig", "lr_at", "train"]
