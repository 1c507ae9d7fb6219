"""Whole-body motion between two embodiment states, planned with OMPL and re-checked, as waypoints.

``plan_motion(robot, start, goal, config, seed)`` returns a :class:`MotionPlan`: a dense list of
states the executor applies in order. For the legged robot a move is up to three segments:

1. arm: current joints → the robot's stow pose (``robot.stow()``, the arm folded over the body) at the start body
   pose;
2. base: SE(2) path on the occupancy grid with the footprint; body height and pitch interpolate
   along it, the trot gait's phase advances with the distance walked;
3. arm: stow pose → goal joints at the goal body pose.

When the base does not move (≤ 2 cm, ≤ 2°) only the arm segment is planned (after a checked body
height/pitch change). Each segment's path is re-checked by :mod:`lime_sim.planning.checks`; the
walk is additionally checked whole-body in PyBullet at intervals. A free camera is one SE(3) plan.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lime_sim.geometry.se3 import interpolate_pose, wrap_angle
from lime_sim.planning import checks
from lime_sim.planning.base import MotionPlanner
from lime_sim.planning.grid import planning_occupancy, planning_shapes
from lime_sim.planning.planners import ArmPlanner, BasePlanner, CameraPlanner
from lime_sim.planning.result import PlanningConfig, PlanResult
from lime_sim.registry import Registry

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from lime_sim.embodiment.base import Embodiment
    from lime_sim.embodiment.fetch import FetchState
    from lime_sim.embodiment.free_camera import FreeCamera
    from lime_sim.embodiment.legged_arm import LeggedArm, LeggedArmState
    from lime_sim.planning.obstacles import RobotObstacles

__all__ = ["MOTION_PLANNERS", "FreeCameraMotion", "LeggedArmMotion", "MotionPlan", "base_moves",
           "motion_planner", "plan_motion"]


@dataclass
class MotionPlan:
    """Dense waypoints (embodiment states) from start to goal, or why there are none.

    ``status``: ``'ok'`` or ``'<segment>:<planner status>'`` of the first failing segment.
    ``base_path``: (N, 3) SE(2) waypoints of the walk (empty when the base did not move).
    """

    status: str
    states: list[Any] = field(default_factory=list)
    segments: list[dict[str, Any]] = field(default_factory=list)
    base_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plan_ms: float = 0.0
    base_ms: float = 0.0
    arm_ms: float = 0.0
    recheck_ms: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def add(self, kind: str, res: PlanResult) -> None:
        self.segments.append({"kind": kind, **res.to_dict()})
        self.plan_ms += res.time_ms
        self.recheck_ms += float(res.info.get("recheck_ms", 0.0))
        if kind == "base":
            self.base_ms += res.time_ms
        elif kind.startswith("arm"):
            self.arm_ms += res.time_ms

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "segments": self.segments, "waypoints": len(self.states),
                "plan_ms": self.plan_ms, "base_ms": self.base_ms, "arm_ms": self.arm_ms, "recheck_ms": self.recheck_ms}


MOTION_PLANNERS: Registry[type[MotionPlanner]] = Registry("motion planner")


def base_moves(start: LeggedArmState | FetchState, goal: LeggedArmState | FetchState) -> bool:
    """The goal state stands elsewhere than the start (more than 2 cm or 2°): the base has to walk or drive there."""
    return bool(np.hypot(goal.x - start.x, goal.y - start.y) > 0.02
                or abs(float(wrap_angle(goal.yaw - start.yaw))) > np.deg2rad(2))


@MOTION_PLANNERS.register("legged_arm")
class LeggedArmMotion:
    def __init__(self, robot: LeggedArm, config: PlanningConfig, obstacles: RobotObstacles | None = None) -> None:
        self.robot = robot
        self.cfg = config
        stow = robot.stow()
        if stow is None:
            raise ValueError(f"{type(robot).__name__} has no stow pose: the walk folds the arm first")
        self.stow = stow  # the arm folded over the body for the walk
        # obstacles: other robots (lime_sim.planning.obstacles.RobotObstacles) for the base planner
        self.base = BasePlanner(planning_occupancy(robot.scene, config), robot.footprint, config, obstacles=obstacles,
                                shapes=planning_shapes(robot.scene, config))
        self.arm = ArmPlanner(robot, config)

    def goal_clear_of_others(self, start: LeggedArmState, goal: LeggedArmState) -> bool:
        """A goal the base walks to must leave its footprint clear of the other robots (a goal the arm or body
        reaches from where the robot stands keeps the stance it already has)."""
        return not base_moves(start, goal) or self.base.clear_of_others(goal.x, goal.y, goal.yaw)

    def goal_walkable(self, start: LeggedArmState, goal: LeggedArmState) -> bool:
        """A goal the base walks to must lie where a walk from the start can reach on the walking lattice
        (:meth:`~lime_sim.planning.planners.BasePlanner.walkable`; no verdict counts as reachable); a goal the arm or
        body reaches in place always can."""
        return not base_moves(start, goal) or self.base.walkable((start.x, start.y, start.yaw), (goal.x, goal.y, goal.yaw)) is not False

    def _arm_states(self, body: LeggedArmState, path: np.ndarray) -> list[LeggedArmState]:
        out = []
        for q in checks.densify_joints(path, self.cfg.exec_arm_step_rad)[1:]:
            s = body.copy()
            s.arm = q
            s.stride = 0.0
            out.append(s)
        return out

    def plan(self, start: LeggedArmState, goal: LeggedArmState, seed: int = 0) -> MotionPlan:
        cfg = self.cfg
        t0 = time.perf_counter()
        mp = MotionPlan("ok", [])
        start = start.copy()
        start.stride = 0.0
        goal = goal.copy()
        moved = base_moves(start, goal)
        if not moved:
            # body height / pitch change with the arm held, then the arm
            body = start.copy()
            n = max(1, int(np.ceil(max(abs(goal.height - start.height) / 0.03, abs(goal.pitch - start.pitch) / 0.03))))
            for s in np.linspace(0, 1, n + 1)[1:]:
                b = start.copy()
                b.x, b.y, b.yaw = goal.x, goal.y, goal.yaw
                b.height = start.height + s * (goal.height - start.height)
                b.pitch = start.pitch + s * (goal.pitch - start.pitch)
                b.roll = start.roll + s * (goal.roll - start.roll)
                if checks.robot_state_collides(self.robot, b):
                    moved = True  # cannot change the body here with the arm out: go through the stow route
                    mp.states = []
                    break
                mp.states.append(b)
                body = b
            if not moved:
                res = self.arm.plan(body, start.arm, goal.arm, seed)
                mp.add("arm", res)
                if not res.ok:
                    return self._fail(mp, "arm", res, t0)
                mp.states += self._arm_states(body, res.path)
                return mp
        # 1. stow at the start body
        res = self.arm.plan(start, start.arm, self.stow.copy(), seed)
        mp.add("arm_stow", res)
        if not res.ok:
            return self._fail(mp, "arm_stow", res, t0)
        mp.states += self._arm_states(start, res.path)
        # 2. walk
        res = self.base.plan((start.x, start.y, start.yaw), (goal.x, goal.y, goal.yaw), seed + 1)
        mp.add("base", res)
        if not res.ok:
            return self._fail(mp, "base", res, t0)
        mp.base_path = res.path
        walk = self._walk_states(start, goal, res.path)
        t1 = time.perf_counter()
        every = max(1, round(cfg.recheck_body_every_m / cfg.exec_base_step_m))
        for i in [*list(range(0, len(walk), every)), len(walk) - 1]:
            if checks.robot_state_collides(self.robot, walk[i]):
                mp.recheck_ms += (time.perf_counter() - t1) * 1e3
                mp.segments.append({"kind": "walk_check", "status": "recheck_failed", "index": i})
                mp.status = "walk:recheck_failed"
                return mp
        mp.recheck_ms += (time.perf_counter() - t1) * 1e3
        mp.states += walk
        # 3. unstow at the goal body
        body = walk[-1].copy() if walk else start
        body.stride = 0.0
        res = self.arm.plan(body, self.stow.copy(), goal.arm, seed + 2)
        mp.add("arm_goal", res)
        if not res.ok:
            return self._fail(mp, "arm_goal", res, t0)
        mp.states += self._arm_states(body, res.path)
        return mp

    def _walk_states(self, start: LeggedArmState, goal: LeggedArmState, path: np.ndarray) -> list[LeggedArmState]:
        cfg = self.cfg
        dense = checks.densify_se2(path, cfg.exec_base_step_m, np.deg2rad(5))
        seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense[:, :2], axis=0), axis=1))]
        total = max(seg[-1], 1e-9)
        out = []
        phase = start.phase
        for i in range(1, len(dense)):
            x, y, yaw = dense[i]
            d = dense[i, :2] - dense[i - 1, :2]
            dist = float(np.hypot(*d))
            phase += dist / cfg.gait_cycle_m + (abs(float(wrap_angle(yaw - dense[i - 1, 2]))) * 0.3 / cfg.gait_cycle_m)
            s = seg[i] / total
            st = start.copy()
            st.x, st.y, st.yaw = float(x), float(y), float(yaw)
            st.height = start.height + s * (goal.height - start.height)
            st.pitch = start.pitch + s * (goal.pitch - start.pitch)
            st.roll = start.roll + s * (goal.roll - start.roll)
            st.arm = self.stow.copy()
            st.phase = phase
            last = i == len(dense) - 1
            st.stride = 0.0 if last else cfg.stride_m
            st.walk_dir = float(np.arctan2(-np.sin(yaw) * d[0] + np.cos(yaw) * d[1], np.cos(yaw) * d[0] + np.sin(yaw) * d[1])) if dist > 1e-6 else 0.0
            out.append(st)
        return out

    @staticmethod
    def _fail(mp: MotionPlan, kind: str, res: PlanResult, t0: float) -> MotionPlan:
        mp.status = f"{kind}:{res.status}"
        mp.states = []
        return mp


@MOTION_PLANNERS.register("free_camera")
class FreeCameraMotion:
    def __init__(self, robot: FreeCamera, config: PlanningConfig, obstacles: RobotObstacles | None = None) -> None:
        # obstacles: other robots' floor rectangles, which the camera keeps out of below their tops
        self.robot = robot
        self.cfg = config
        self.planner = CameraPlanner(robot.scene, config.model_copy(update={"camera_clearance_m": min(config.camera_clearance_m, robot.clearance)}),
                                     obstacles=obstacles)

    def goal_clear_of_others(self, start: NDArray[np.float64], goal: NDArray[np.float64]) -> bool:
        """The camera's goal lies outside the other robots' floor rectangles (or above their tops)."""
        return self.planner._robots_free(np.asarray(goal)[:3, 3])

    def goal_walkable(self, start: NDArray[np.float64], goal: NDArray[np.float64]) -> bool:
        """A free camera flies: no walk to check (its planner judges the flight)."""
        return True

    def plan(self, start: NDArray[np.float64], goal: NDArray[np.float64], seed: int = 0) -> MotionPlan:
        mp = MotionPlan("ok", [])
        res = self.planner.plan(np.asarray(start), np.asarray(goal), seed)
        mp.add("camera", res)
        if not res.ok:
            mp.status = f"camera:{res.status}"
            return mp
        for a, b in zip(res.path[:-1], res.path[1:], strict=True):
            n = max(1, int(np.ceil(np.linalg.norm(b[:3, 3] - a[:3, 3]) / self.cfg.exec_base_step_m)))
            mp.states += [interpolate_pose(a, b, s) for s in np.linspace(0, 1, n + 1)[1:]]
        return mp


def motion_planner(robot: Embodiment, config: PlanningConfig | None = None,
                   obstacles: RobotObstacles | None = None) -> MotionPlanner:
    """The whole-body motion planner registered for ``robot.name``; ``obstacles``: other robots (multi-robot scenes)."""
    return MOTION_PLANNERS.get(robot.name)(robot, config or PlanningConfig(), obstacles=obstacles)


def plan_motion(robot: Embodiment, start: Any, goal: Any, config: PlanningConfig | None = None, seed: int = 0) -> MotionPlan:
    return motion_planner(robot, config).plan(start, goal, seed)
