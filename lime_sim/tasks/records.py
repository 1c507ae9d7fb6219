"""What the loop records: one :class:`StepRecord` per step and one :class:`EpisodeResult` per episode.

Timings live in ``timing`` dictionaries only, so that two runs with the same seed compare equal once
those are dropped (:func:`strip_timing`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


def _pose(T: np.ndarray | None) -> list | None:
    return None if T is None else np.asarray(T, dtype=np.float64).round(9).tolist()


@dataclass
class StepRecord:
    """One step. Poses are 4×4 OpenCV camera poses (world) and relative motions ``T_cam_*``."""

    step: int
    intent: str
    gain_text: str | None
    T_world_cam_before: np.ndarray
    T_world_cam: np.ndarray  # after executing the step
    T_cam_samples: np.ndarray  # (n, 4, 4) policy output
    T_world_samples: np.ndarray  # (n, 4, 4)
    chosen_index: int | None = None  # sample index (None: synthesised such as the mean, or no motion)
    chosen_reason: str = ""
    T_world_target: np.ndarray | None = None
    T_world_reached: np.ndarray | None = None  # what the solver achieved for the target
    clipped: bool = False  # target unreachable: the solver's nearest reachable pose was used
    planner_status: str = "not_planned"
    attempts: list[dict] = field(default_factory=list)
    moved: bool = False
    cost: float = 0.0
    cum_cost: float = 0.0
    eligible: bool = True
    clearance_m: float = float("inf")
    camera_path_m: float = 0.0
    #: (k, 3) camera centres (world) along the executed path, the start first (empty: no motion was planned)
    camera_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    base_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    base_xy_yaw: tuple[float, float, float] | None = None
    success: bool = False
    judge: dict = field(default_factory=dict)
    policy_stop: bool = False
    timing: dict[str, float] = field(default_factory=dict)
    #: what a stop rule that looks at the view after the step read there (the own stop's pointer, pointed depth, ...)
    stop_look: dict = field(default_factory=dict)

    @property
    def T_cam_rel(self) -> np.ndarray:
        """Executed relative motion (after in the before camera's frame)."""
        from lime_sim.geometry.se3 import relative

        return relative(self.T_world_cam_before, self.T_world_cam)

    def to_dict(self) -> dict[str, Any]:
        d = {
            "step": self.step, "intent": self.intent, "gain_text": self.gain_text,
            "T_world_cam_before": _pose(self.T_world_cam_before), "T_world_cam": _pose(self.T_world_cam),
            "T_cam_rel": _pose(self.T_cam_rel), "T_cam_samples": _pose(self.T_cam_samples),
            "T_world_samples": _pose(self.T_world_samples), "chosen_index": self.chosen_index,
            "chosen_reason": self.chosen_reason, "T_world_target": _pose(self.T_world_target),
            "T_world_reached": _pose(self.T_world_reached), "clipped": self.clipped,
            "planner_status": self.planner_status, "attempts": self.attempts, "moved": self.moved,
            "cost": self.cost, "cum_cost": self.cum_cost, "eligible": self.eligible,
            "clearance_m": None if not np.isfinite(self.clearance_m) else float(self.clearance_m),
            "camera_path_m": self.camera_path_m, "camera_path": np.asarray(self.camera_path).round(4).tolist(),
            "base_path": np.asarray(self.base_path).round(6).tolist(),
            "base_xy_yaw": None if self.base_xy_yaw is None else [float(v) for v in self.base_xy_yaw],
            "success": self.success, "judge": self.judge, "policy_stop": self.policy_stop, "timing": self.timing,
        }
        if self.stop_look:
            d["stop_look"] = self.stop_look
        return d


@dataclass
class EpisodeResult:
    """The typed outcome of one episode (what ``episodes.jsonl`` holds, one line each)."""

    episode_id: int
    task: str
    scene: str
    scene_seed: int
    policy: str
    strategy: str
    intent: str
    status: str  # "ok" or "error"
    success: bool = False
    ca_success: bool = False
    success_step: int | None = None
    steps: int = 0
    cost: float = 0.0
    stopped_by: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)
    judge: dict[str, Any] = field(default_factory=dict)
    artefacts: dict[str, str] = field(default_factory=dict)
    error: str | None = None
    timing: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def strip_timing(obj: Any) -> Any:
    """A copy of a record dict without any ``timing`` entries or ``*_ms`` values (for equality checks)."""
    if isinstance(obj, dict):
        return {k: strip_timing(v) for k, v in obj.items() if k != "timing" and not k.endswith("_ms")}
    if isinstance(obj, list):
        return [strip_timing(v) for v in obj]
    return obj
