"""The motion-planner protocol: what ``MOTION_PLANNERS`` holds, one class per robot name.

A motion planner is built for one robot (``MotionPlannerCls(robot, config, obstacles=...)``, see
:func:`~lime_sim.planning.motion.motion_planner`) and plans between two of that robot's states. States are
embodiment-specific (``LeggedArmState``, ``FetchState``, a free camera's 4×4 pose), as in
:class:`~lime_sim.embodiment.base.Embodiment`, so the protocol types them ``Any``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

from lime_sim.planning.result import PlanningConfig

if TYPE_CHECKING:
    from lime_sim.embodiment.base import Embodiment
    from lime_sim.planning.motion import MotionPlan
    from lime_sim.planning.obstacles import RobotObstacles


class MotionPlanner(Protocol):
    """Whole-body motion of one robot between two of its states, planned and re-checked (:class:`MotionPlan`)."""

    def __init__(self, robot: Embodiment, config: PlanningConfig, obstacles: RobotObstacles | None = None) -> None:
        """``obstacles``: the other robots of a multi-robot scene (None when alone)."""

    def goal_clear_of_others(self, start: Any, goal: Any) -> bool:
        """Whether ``goal`` leaves the robot clear of the other robots (always True when alone)."""
        ...

    def goal_walkable(self, start: Any, goal: Any) -> bool:
        """Whether a move from ``start`` can reach ``goal`` at all (no verdict counts as reachable)."""
        ...

    def plan(self, start: Any, goal: Any, seed: int = 0) -> MotionPlan:
        """Dense waypoints from ``start`` to ``goal``, or the status saying why there are none."""
        ...


__all__ = ["MotionPlanner"]
