"""The embodiment interface: robots whose camera the loop moves, found by name in ``ROBOTS``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from lime_sim.geometry.camera import Intrinsics
from lime_sim.observation import Observation
from lime_sim.registry import Registry


@dataclass
class Solution:
    """Result of a whole-body camera-pose solve.

    ``state`` is the goal configuration (embodiment-specific); ``T_world_cam`` the camera pose it
    achieves; residuals compare it with the requested pose. ``reachable`` is False when the
    target could not be met within tolerance and the nearest feasible pose was returned instead.
    """

    state: Any
    T_world_cam: np.ndarray
    residual_t: float
    residual_rot: float
    reachable: bool
    collision_free: bool
    candidates_tried: int = 0
    time_ms: float = 0.0
    reason: str = ""
    info: dict = field(default_factory=dict)


class Embodiment(Protocol):
    name: str
    intrinsics: Intrinsics

    @property
    def state(self) -> Any: ...

    def set_state(self, state: Any) -> None:
        """Apply a configuration in the backend."""

    def camera_pose(self, state: Any | None = None) -> np.ndarray:
        """World pose of the (OpenCV) camera for ``state`` (default: the current one)."""

    def observe(self, extras: dict | None = None) -> Observation:
        """Render the camera."""

    def solve(self, T_world_cam: np.ndarray, hint: Any | None = None) -> Solution:
        """Whole-body configuration whose camera matches ``T_world_cam``."""


ROBOTS: Registry[type] = Registry("robot")

#: Solver tolerances (the issue's 1 cm / 1°).
TOL_T = 0.01
TOL_ROT = np.deg2rad(1.0)


def default_camera(width: int = 640, height: int = 360, f: float = 300.0) -> Intrinsics:
    """The hand camera: 640×360, square pixels, f = 300 px (vertical FoV ≈ 62°, inside the paper's range)."""
    return Intrinsics.from_focal(width, height, f * width / 640.0)
