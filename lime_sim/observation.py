"""The observation every backend renders and every policy reads."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lime_sim.geometry.camera import Intrinsics


@dataclass
class Observation:
    """One camera frame.

    rgb: (H, W, 3) uint8; depth: (H, W) float32 metres along the optical axis (0 = no return);
    seg: (H, W) int32 instance ids (-1 = nothing); T_world_cam: 4×4 OpenCV camera pose.
    ``extras`` carries privileged episode data (e.g. the target) that only oracles and judges read.
    """

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray
    intrinsics: Intrinsics
    T_world_cam: np.ndarray
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def K(self) -> np.ndarray:
        return self.intrinsics.K

    def __post_init__(self) -> None:
        H, W = self.intrinsics.height, self.intrinsics.width
        if self.rgb.shape != (H, W, 3) or self.rgb.dtype != np.uint8:
            raise ValueError(f"Observation.rgb must be ({H}, {W}, 3) uint8, got {self.rgb.shape} {self.rgb.dtype}")
        if self.depth.shape != (H, W):
            raise ValueError(f"Observation.depth must be ({H}, {W}), got {self.depth.shape}")
        if self.seg.shape != (H, W):
            raise ValueError(f"Observation.seg must be ({H}, {W}), got {self.seg.shape}")
        if np.asarray(self.T_world_cam).shape != (4, 4):
            raise ValueError("Observation.T_world_cam must be 4×4")
