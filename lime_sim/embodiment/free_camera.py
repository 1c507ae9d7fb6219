"""A free-flying camera: the paper's renderer-only agent, behind the embodiment interface."""

from __future__ import annotations

import time

import numpy as np

from lime_sim.embodiment.base import ROBOTS, BodySpec, Solution, default_camera
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose, geodesic_angle, make_T
from lime_sim.observation import Observation
from lime_sim.world.backend import Backend
from lime_sim.world.scene import Scene

#: Minimum distance from the camera centre to the scene point cloud (the paper's CA-SR margin).
CLEARANCE = 0.15


@ROBOTS.register("free_camera")
class FreeCamera:
    """A camera that can be anywhere with at least 0.15 m clearance inside the scene's rooms."""

    name = "free_camera"
    #: a point with CLEARANCE (0.15 m) around it (a 0.3 m box on the grid), no reach; its navigation path is its own
    BODY = BodySpec((0.3, 0.3), 0.0, 0.2, (0.9, 1.6), frozenset(), camera_path=True)

    def __init__(self, backend: Backend, scene: Scene, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                 height: float = 1.6, intrinsics: Intrinsics | None = None, clearance: float = CLEARANCE, **_: object) -> None:
        self.backend = backend
        self.scene = scene
        self.intrinsics = intrinsics or default_camera()
        self.clearance = clearance
        self._T = camera_pose([x, y, height], yaw)

    @property
    def state(self) -> np.ndarray:
        return self._T.copy()

    def set_state(self, state: np.ndarray) -> None:
        self._T = np.asarray(state, dtype=np.float64).copy()

    def camera_pose(self, state: np.ndarray | None = None) -> np.ndarray:
        return (self._T if state is None else np.asarray(state)).copy()

    def observe(self, extras: dict | None = None) -> Observation:
        f = self.backend.render(self.intrinsics, self._T)
        return Observation(f.rgb, f.depth, f.seg, self.intrinsics, self._T.copy(), dict(extras or {}))

    def valid(self, p: np.ndarray) -> bool:
        inside = self.scene.room_of(p[:2]) is not None and 0.0 < p[2] < self.scene.wall_height
        return bool(inside and self.scene.clearance(p[None])[0] >= self.clearance)

    def solve(self, T_world_cam: np.ndarray, hint: np.ndarray | None = None) -> Solution:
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
