"""Whole-body motion of the Fetch (:mod:`lime_sim.embodiment.fetch`): an SE(2) drive, then the head.

The arm stays tucked inside the footprint, so a move is the base's OMPL path on the occupancy grid
(Fetch's footprint) with the torso lift and the head's pan and tilt interpolated along it; the
whole body is re-checked for contacts in the backend every ``recheck_body_every_m``. Registered as
``MOTION_PLANNERS["fetch"]`` when this module is imported.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lime_sim.planning import checks
from lime_sim.planning.grid import planning_occupancy, planning_shapes
from lime_sim.planning.motion import MOTION_PLANNERS, MotionPlan, base_moves
from lime_sim.planning.planners import BasePlanner
from lime_sim.planning.result import PlanningConfig

if TYPE_CHECKING:
    from lime_sim.embodiment.fetch import Fetch, FetchState
    from lime_sim.planning.obstacles import RobotObstacles


@MOTION_PLANNERS.register("fetch")
class FetchMotion:
    def __init__(self, robot: Fetch, config: PlanningConfig, obstacles: RobotObstacles | None = None) -> None:
        self.robot = robot
        self.cfg = config
        self.base = BasePlanner(planning_occupancy(robot.scene, config), robot.footprint, config, obstacles,
                                shapes=planning_shapes(robot.scene, config))

    def goal_clear_of_others(self, start: FetchState, goal: FetchState) -> bool:
        """A goal the base drives to must leave its footprint clear of the other robots (a head or torso move
        keeps the stance it already has)."""
        return not base_moves(start, goal) or self.base.clear_of_others(goal.x, goal.y, goal.yaw)

    def goal_walkable(self, start: FetchState, goal: FetchState) -> bool:
        """A goal the base drives to must lie where a drive from the start can reach on the lattice
        (:meth:`~lime_sim.planning.planners.BasePlanner.walkable`; no verdict counts as reachable)."""
        return not base_moves(start, goal) or self.base.walkable((start.x, start.y, start.yaw), (goal.x, goal.y, goal.yaw)) is not False

    def _blend(self, start: FetchState, goal: FetchState, s: float, x: float, y: float, yaw: float) -> FetchState:
        st = start.copy()
        st.x, st.y, st.yaw = float(x), float(y), float(yaw)
        st.torso = start.torso + s * (goal.torso - start.torso)
        st.pan = start.pan + s * (goal.pan - start.pan)
        st.tilt = start.tilt + s * (goal.tilt - start.tilt)
        return st

    def plan(self, start: FetchState, goal: FetchState, seed: int = 0) -> MotionPlan:
        cfg = self.cfg
        mp = MotionPlan("ok", [])
        if not base_moves(start, goal):
            n = max(1, int(np.ceil(max(abs(goal.torso - start.torso) / 0.03, abs(goal.pan - start.pan) / 0.1,
                                       abs(goal.tilt - start.tilt) / 0.1))))
            mp.states = [self._blend(start, goal, s, goal.x, goal.y, goal.yaw) for s in np.linspace(0, 1, n + 1)[1:]]
            if self.robot.in_collision(mp.states[-1]):
                mp.status, mp.states = "head:goal_in_collision", []
            return mp
        res = self.base.plan((start.x, start.y, start.yaw), (goal.x, goal.y, goal.yaw), seed)
        mp.add("base", res)
        if not res.ok:
            mp.status = f"base:{res.status}"
            return mp
        mp.base_path = res.path
        dense = checks.densify_se2(res.path, cfg.exec_base_step_m, np.deg2rad(5))
        seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense[:, :2], axis=0), axis=1))]
        total = max(float(seg[-1]), 1e-9)
        states = [self._blend(start, goal, float(seg[i] / total), *dense[i]) for i in range(1, len(dense))]
        every = max(1, round(cfg.recheck_body_every_m / cfg.exec_base_step_m))
        for i in [*range(0, len(states), every), len(states) - 1]:
            if self.robot.in_collision(states[i]):
                mp.segments.append({"kind": "drive_check", "status": "recheck_failed", "index": i})
                mp.status = "drive:recheck_failed"
                return mp
        mp.states = states
        return mp
