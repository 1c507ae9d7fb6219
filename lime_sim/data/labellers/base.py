"""The labeller interface: a start–goal pair in, a :class:`~lime_sim.data.schema.PairLabel` (or None = drop) out."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import relative
from lime_sim.registry import Registry


@dataclass
class PairContext:
    """What a labeller may read about one pair. ``scene``, ``depth`` and ``seg`` are privileged (simulator only)."""

    rgb_start: np.ndarray  # (H, W, 3) uint8
    rgb_goal: np.ndarray
    T_world_start: np.ndarray  # OpenCV camera poses
    T_world_goal: np.ndarray
    intrinsics: Intrinsics
    pose_summary: str
    depth_start: np.ndarray | None = None
    depth_goal: np.ndarray | None = None
    seg_start: np.ndarray | None = None
    seg_goal: np.ndarray | None = None
    scene: Any = None  # lime_sim.world.scene.Scene
    extras: dict = field(default_factory=dict)

    @property
    def T_start_goal(self) -> np.ndarray:
        return relative(self.T_world_start, self.T_world_goal)


@runtime_checkable
class Labeller(Protocol):
    name: str

    def label(self, ctx: PairContext, rng: np.random.Generator) -> Any:
        """A :class:`PairLabel`, or None to drop the pair."""


LABELLERS: Registry[type[Labeller]] = Registry("labeller")


def make_labeller(name: str, **kwargs) -> Labeller:
    """A registered labeller by name (``privileged`` or ``vlm``)."""
    if name not in LABELLERS:
        import lime_sim.data.labellers.privileged
        import lime_sim.data.labellers.vlm  # noqa: F401
    return LABELLERS.get(name)(**kwargs)
