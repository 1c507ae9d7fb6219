"""What every planner returns, and the planning configuration shared by the planners."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator


class PlanningConfig(BaseModel):
    """Planner settings (one for base, arm and free camera); saved with every run."""

    model_config = ConfigDict(extra="forbid")

    base_planner: str = "RRTConnect"
    arm_planner: str = "RRTConnect"
    camera_planner: str = "RRTConnect"
    base_time_s: float = Field(2.0, gt=0, description="Time limit of one base plan (a budget for optimal planners).")
    arm_time_s: float = Field(2.0, gt=0)
    camera_time_s: float = Field(3.0, gt=0)
    # termination by work instead of wall-clock time: the same seed then gives the same plan on any
    # machine and under any load (0 keeps the time limit above)
    base_iterations: int = Field(0, ge=0, description="> 0: a base plan stops after this many planner iterations, not base_time_s.")
    arm_iterations: int = Field(0, ge=0, description="> 0: an arm plan stops after this many planner iterations, not arm_time_s.")
    camera_iterations: int = Field(0, ge=0, description="> 0: a camera plan stops after this many planner iterations, not camera_time_s.")
    base_restarts: int = Field(1, ge=1, description="Base searches with seeds derived from the plan's (a fixed schedule); the "
                                                   "shortest path wins. After a failed first search no more are run.")
    grid: Literal["centre", "conservative"] = Field(
        "centre", description="Base planning grid: 'centre' (cells whose centre lies in a footprint, band 0.05–1.0 m: the "
                              "scene generator's grid) or 'conservative' (every cell a part in grid_band_m touches).")
    grid_band_m: tuple[float, float] = Field((0.0, 1.2), description="Heights the walking body, legs and feet sweep: the "
                                                                     "conservative grid's band and the exact re-check's.")
    recheck_exact: bool = Field(False, description="Also re-check base paths against the scene's exact shapes (no grid).")
    base_goal_walkable: bool = Field(False, description="The feasibility filter passes over a goal stance the base would walk "
                                                        "to when the walking lattice joins it nowhere to the start (as if "
                                                        "it collided), instead of sending the planner on a search that "
                                                        "cannot end.")
    goal_stance_tries: int = Field(1, ge=1, description="> 1: when the feasibility filter passes over the stance of an "
                                                        "exact solution (walled in under base_goal_walkable, or on another "
                                                        "robot), the solver is asked again for an exact stance the filter "
                                                        "accepts, offering up to this many base poses; 1: the solver's "
                                                        "first stance only.")
    goal_must_move: bool = Field(False, description="The feasibility filter passes over a solution that would leave the "
                                                    "camera where it is (a target no stance reaches, for which the solver "
                                                    "returns the current pose): it would plan, 'succeed' and stand still, "
                                                    "ending the step's attempts.")
    simplify: bool = True
    base_simplify_max: bool = Field(False, description="Simplify base paths with OMPL's simplifyMax (shortcuts until no gain) "
                                                       "instead of two shortcut passes: near-optimal paths from a fast planner.")
    base_margin_m: float = Field(0.06, ge=0, description="Footprint inflation used by the base planner.")
    base_margin_fallback: bool = Field(False, description="A goal the footprint inflated by base_margin_m cannot walk to "
                                                          "on the walking lattice, but the true footprint can, is planned "
                                                          "without the margin (the re-checks judge the true footprint "
                                                          "either way).")
    base_step_m: float = Field(0.05, gt=0, description="Validity-check resolution along base edges (exact re-check is denser).")
    base_range_m: float = Field(1.5, ge=0, description="RRT extension range in metres (0 = OMPL default); short edges waste fewer checks at walls.")
    arm_step_rad: float = Field(0.12, gt=0, description="Validity-check resolution along arm edges (joint-space L2); the re-check is denser.")
    arm_direct_first: bool = Field(True, description="Try the straight joint-space line first (checked every arm_step_rad); "
                                                     "OMPL plans only when it collides. The dense re-check runs either way.")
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

    @field_validator("grid_band_m")
    @classmethod
    def _band(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not v[0] < v[1]:
            raise ValueError(f"grid_band_m must be (low, high) with low < high, got {v}")
        return v


@dataclass
class PlanResult:
    """One planner call. ``path``: (N, d) configurations (SE(2): x, y, yaw; arm: q; camera: 4×4 poses as (N, 4, 4)).

    ``status`` is ``'exact'`` on success, otherwise why not (``'invalid_start'``, ``'invalid_goal'``,
    ``'unreachable'`` (base: the goal is in another component of the footprint's free space, proved before any
    search), ``'timeout'``, ``'approximate'``, ``'recheck_failed'`` …). ``checked`` is True when the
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
