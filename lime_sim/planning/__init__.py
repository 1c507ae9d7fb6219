"""OMPL planning: base SE(2) on the occupancy grid, arm joint space, free-camera SE(3), whole-body moves.

Every path is re-checked by the independent checkers in :mod:`lime_sim.planning.checks` before it is
returned as executable. OMPL is imported lazily on the first plan.
"""

from lime_sim.planning import fetch_motion  # noqa: F401  (registers MOTION_PLANNERS["fetch"])
from lime_sim.planning.motion import MOTION_PLANNERS, MotionPlan, motion_planner, plan_motion
from lime_sim.planning.planners import ArmPlanner, BasePlanner, CameraPlanner
from lime_sim.planning.result import PlanningConfig, PlanResult

__all__ = [
    "MOTION_PLANNERS",
    "ArmPlanner",
    "BasePlanner",
    "CameraPlanner",
    "MotionPlan",
    "PlanResult",
    "PlanningConfig",
    "motion_planner",
    "plan_motion",
]
