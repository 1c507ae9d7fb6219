"""What every planner returns, and the planning configuration shared by the planners."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class PlanningConfig(BaseModel):
    """Planner settings (one for base, arm and free camera); saved with every run."""

    model_config = ConfigDict(extra="forbid")

    base_planner: str = "RRTConnect"
    arm_planner: str = "RRTConnect"
    camera_planner: str = "RRTConnect"
    base_time_s: float = Field(2.0, gt=0, description="Time limit of one base plan (a budget for optimal planners).")
    arm_time_s: float = Field(2.0, gt=0)
    camera_time_s: float = Field(3.0, gt=0)
    simplify: bool = True
    base_margin_m: float = Field(0.06, ge=0, description="Footprint inflation used by the base planner.")
    base_step_m: float = Field(0.05, gt=0, description="Validity-check resolution along base edges (exact re-check is denser).")
    base_range_m: float = Field(1.5, ge=0, description="RRT extension range in metres (0 = OMPL default); short edges waste fewer checks at walls.")
    arm_step_rad: float = Field(0.12, gt=0, description="Validity-check resolution along arm edges (joint-space L2); the re-check is denser.")
    camera_clearance_m: float = Field(0.15, ge=0)
    camera_step_m: float = Field(0.03, gt=0)
    recheck: bool = True
    recheck_base_step_m: float = Field(0.02, gt=0)
    recheck_yaw_step_rad: float = Field(0.05, gt=0)
    recheck_arm_step_rad: float = Field(0.05, gt=0)
    recheck_body_every_m: float = Field(0.15, gt=0, description="Whole-body contact checks along a walk.")
    exec_base_step_m: float = Field(0.05, gt=0, description="Waypoint spacing of an executed walk.")
    exec_arm_step_rad: float = Field(0.1, gt=0)
    stride_m: float = 0.3
    gait_cycle_m: float = 0.6


@dataclass
class PlanResult:
    """One planner call. ``path``: (N, d) configurations (SE(2): x, y, yaw; arm: q; camera: 4×4 poses as (N, 4, 4)).

    ``status`` is ``'exact'`` on success, otherwise why not (``'invalid_start'``, ``'invalid_goal'``,
    ``'timeout'``, ``'approximate'``, ``'recheck_failed'`` …). ``checked`` is True when the
    independent dense re-check passed.
    """

    status: str
    path: np.ndarray
    time_ms: float
    planner: str
    checked: bool = False
    length: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "exact" and self.checked

    def to_dict(self) -> dict:
        return {"status": self.status, "time_ms": self.time_ms, "planner": self.planner, "checked": self.checked,
                "length": self.length, "waypoints": len(self.path), **self.info}
