"""A free-flying camera: the paper's renderer-only agent, behind the embodiment interface."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lime_sim.embodiment.base import ROBOTS, BodySpec, Embodiment, Solution, default_camera
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose, geodesic_angle, make_T
from lime_sim.observation import Observation
from lime_sim.world.backend import Backend
from lime_sim.world.scene import Scene

#: Minimum distance from the camera centre to the scene point cloud (the paper's CA-SR margin).
CLEARANCE = 0.15


@ROBOTS.register("free_camera")
class FreeCamera(Embodiment):
    """A camera that can be anywhere with at least 0.15 m clearance inside the scene's rooms."""

    name = "free_camera"
    #: a point with CLEARANCE (0.15 m) around it (a 0.3 m box on the grid), no reach; its navigation path is its own;
    #: placed at a floor stance (a team's scan) it starts 1.4 m up
    BODY = BodySpec((0.3, 0.3), 0.0, 0.2, (0.9, 1.6), frozenset(), camera_path=True, start_height=1.4)

    def __init__(self, backend: Backend, scene: Scene, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                 height: float = 1.6, intrinsics: Intrinsics | None = None, clearance: float = CLEARANCE, **_: object) -> None:
        self.backend = backend
        self.scene = scene
        self.intrinsics = intrinsics or default_camera()
        self.clearance = clearance
        self._T = camera_pose([x, y, height], yaw)

    @property
    def state(self) -> NDArray[np.float64]:
        return self._T.copy()

    def set_state(self, state: NDArray[np.float64]) -> None:
        self._T = np.asarray(state, dtype=np.float64).copy()

    def camera_pose(self, state: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        return (self._T if state is None else np.asarray(state)).copy()

    def place_camera(self, T_world_cam: NDArray[np.float64]) -> None:
        """The camera's state is its pose: set as given, clearance or not."""
        self.set_state(T_world_cam)

    def observe(self, extras: dict[str, Any] | None = None) -> Observation:
        f = self.backend.render(self.intrinsics, self._T)
        return Observation(f.rgb, f.depth, f.seg, self.intrinsics, self._T.copy(), dict(extras or {}))

    def valid(self, p: NDArray[np.float64]) -> bool:
        inside = self.scene.room_of(p[:2]) is not None and 0.0 < p[2] < self.scene.wall_height
        return bool(inside and self.scene.clearance(p[None])[0] >= self.clearance)

    def solve(self, T_world_cam: NDArray[np.float64], hint: NDArray[np.float64] | None = None) -> Solution:
        """The target itself when it has clearance; otherwise the last valid point on the segment from the current pose."""
        t0 = time.perf_counter()
        T = np.asarray(T_world_cam, dtype=np.float64)
        if not np.all(np.isfinite(T)):
            raise ValueError("solve: target pose contains non-finite values")
        if self.valid(T[:3, 3]):
            return Solution(T.copy(), T.copy(), 0.0, 0.0, True, True, 1, (time.perf_counter() - t0) * 1e3, "ok")
        start = (self._T if hint is None else np.asarray(hint))[:3, 3]
        best = start
        for s in np.linspace(0.0, 1.0, 41)[1:]:
            p = (1 - s) * start + s * T[:3, 3]
            if not self.valid(p):
                break
            best = p
        Tn = make_T(T[:3, :3], best)
        return Solution(Tn, Tn.copy(), float(np.linalg.norm(best - T[:3, 3])), geodesic_angle(Tn[:3, :3], T[:3, :3]),
                        False, self.valid(best), 41, (time.perf_counter() - t0) * 1e3,
                        "target lacks clearance: nearest valid pose on the way returned")
