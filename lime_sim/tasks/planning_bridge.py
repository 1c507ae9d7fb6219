"""One attempt at a candidate: whole-body solve (unless the feasibility filter did it) and the OMPL motion plan."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np

from lime_sim.planning import motion_planner

if TYPE_CHECKING:
    from lime_sim.embodiment.base import Solution
    from lime_sim.planning.motion import MotionPlan
    from lime_sim.planning.result import PlanningConfig
    from lime_sim.selection.strategies import Choice
    from lime_sim.tasks.components import EpisodeContext
    from lime_sim.tasks.config import EpisodeConfig


class StanceSolver(Protocol):
    """A robot whose solver also takes a test of the stance and how many stances to offer (the legged robot's)."""

    def solve(self, T_world_cam: np.ndarray, hint: Any | None = None, accept: Callable[[Any], bool] | None = None,
              tries: int = 8) -> Solution: ...


def clear_of_others(ctx: EpisodeContext, sol: Solution, planning: PlanningConfig) -> Solution:
    """``sol`` as the feasibility filter should see it: in a multi-robot scene a goal whose stance overlaps another
    robot (its body, reserved path or arm's reach) is not collision-free — the base planner would refuse it
    (``invalid_goal``), so the filter passes over it to a sample the robot can walk to. With
    ``planning.base_goal_walkable`` (scans) a goal stance the base would walk to that the walking lattice joins nowhere
    to where the robot stands is passed over the same way: in a crowded bedroom 10–15 of 24 stances around a chair
    were collision-free but walled in by lamps and chairs, and each cost a search that ended ``approximate``.
    With ``planning.goal_must_move`` (scans) a solution that leaves the camera where it is (the solver's "staying put"
    for a target no stance reaches) is passed over too: planned, it "succeeded" at once and ended the step's
    attempts, so the privileged ``nbv`` in the crowded bedroom, whose best views lie behind the furniture, never moved
    in 11 steps although farther candidates had stances. With ``planning.goal_stance_tries`` > 1 (scans) a passed-over
    stance of a reachable solution is not the end of the sample: the legged robot's solver picks one stance per
    camera pose, the most comfortable, so the pose is solved once more with the filter's own tests as its ``accept``
    (up to that many base poses offered), and an exact solution from a stance the robot can walk to replaces ``sol``.
    A nearest reachable pose is never taken in its place, nor is one offered for a sample no stance reaches: moving
    to such a pose from a walkable stance (0.3–1.2 m from the view asked for) turned the hallway's stays into moves,
    but sent the privileged ``nbv`` to poorer places (0.729 → 0.664). Otherwise ``sol`` unchanged."""
    import dataclasses

    from lime_sim.tasks.scan import same_view

    if not sol.collision_free:
        return sol
    robot = ctx.robot
    obstacles = ctx.obstacles
    obs = obstacles() if callable(obstacles) else obstacles
    if obs is not None and not len(obs):
        obs = None
    if planning.goal_must_move and not sol.reachable and same_view(sol.T_world_cam, robot.camera_pose()):
        return dataclasses.replace(sol, collision_free=False,
                                   reason=(sol.reason + "; " if sol.reason else "") + "the nearest pose is the current view")
    if obs is None and not planning.base_goal_walkable:
        return sol
    mp = motion_planner(robot, planning, obstacles=obs)
    why = None
    if obs is not None and not mp.goal_clear_of_others(robot.state, sol.state):
        why = "the stance overlaps another robot"
    elif planning.base_goal_walkable and not mp.goal_walkable(robot.state, sol.state):
        why = "no walk reaches the stance"
    if why is None:
        return sol
    if planning.goal_stance_tries > 1 and sol.reachable and "T_target" in sol.info:
        here = robot.state

        def accept(st: Any) -> bool:
            return ((obs is None or mp.goal_clear_of_others(here, st))
                    and (not planning.base_goal_walkable or mp.goal_walkable(here, st)))

        alt = cast("StanceSolver", robot).solve(sol.info["T_target"], hint=here, accept=accept,
                                                tries=planning.goal_stance_tries)
        if alt.reachable and alt.collision_free:
            return dataclasses.replace(alt, reason=(alt.reason + "; " if alt.reason else "") + f"another stance ({why} "
                                       f"at the first, {alt.info.get('stances_refused', 0)} refused)")
    return dataclasses.replace(sol, collision_free=False, reason=(sol.reason + "; " if sol.reason else "") + why)


def plan_to(ctx: EpisodeContext, choice: Choice, cfg: EpisodeConfig,
            seed: int) -> tuple[dict[str, Any], MotionPlan | None, Solution, float]:
    """Returns (attempt record, MotionPlan or None, Solution or None, solve ms)."""
    robot = ctx.robot
    t0 = time.perf_counter()
    sol = choice.solution
    dt_solve = 0.0
    if sol is None:
        sol = robot.solve(choice.T_world_target, hint=robot.state)
        dt_solve = (time.perf_counter() - t0) * 1e3
    attempt: dict[str, Any] = {"index": choice.index, "reason": choice.reason,
               "solve": {"reachable": bool(sol.reachable), "collision_free": bool(sol.collision_free),
                         "residual_t": float(sol.residual_t), "residual_rot": float(sol.residual_rot), "reason": sol.reason}}
    if not sol.collision_free:
        attempt["plan"] = {"status": "goal_in_collision"}
        return attempt, None, sol, dt_solve
    # multi-robot scenes set ctx.obstacles: a callable giving the other robots' footprints and reserved paths now
    obstacles = ctx.obstacles
    mp = motion_planner(robot, cfg.planning, obstacles=obstacles() if callable(obstacles) else obstacles).plan(
        robot.state, sol.state, seed)
    attempt["plan"] = mp.to_dict()
    return attempt, mp, sol, dt_solve
