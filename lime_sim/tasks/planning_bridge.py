"""One attempt at a candidate: whole-body solve (unless the feasibility filter did it) and the OMPL motion plan."""

from __future__ import annotations

import time

from lime_sim.planning import motion_planner


def clear_of_others(ctx, sol, planning):
    """``sol`` as the feasibility filter should see it in a multi-robot scene: a goal whose stance overlaps another
    robot (its body, reserved path or arm's reach) is not collision-free — the base planner would refuse it
    (``invalid_goal``), so the filter passes over it to a sample the robot can walk to. Alone: ``sol`` unchanged."""
    import dataclasses

    obstacles = ctx.obstacles
    if obstacles is None or not sol.collision_free:
        return sol
    obs = obstacles() if callable(obstacles) else obstacles
    if obs is None or not len(obs):
        return sol
    robot = ctx.robot
    if motion_planner(robot, planning, obstacles=obs).goal_clear_of_others(robot.state, sol.state):
        return sol
    return dataclasses.replace(sol, collision_free=False,
                               reason=(sol.reason + "; " if sol.reason else "") + "the stance overlaps another robot")


def plan_to(ctx, choice, cfg, seed: int):
    """Returns (attempt record, MotionPlan or None, Solution or None, solve ms)."""
    robot = ctx.robot
    t0 = time.perf_counter()
    sol = choice.solution
    dt_solve = 0.0
    if sol is None:
        sol = robot.solve(choice.T_world_target, hint=robot.state)
        dt_solve = (time.perf_counter() - t0) * 1e3
    attempt = {"index": choice.index, "reason": choice.reason,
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
