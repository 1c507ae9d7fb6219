"""``lime-sim perf plan``: base and arm planning times in the default apartment, runner overhead per step."""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def random_base_pose(bp, room, rng: np.random.Generator, tries: int = 2000) -> tuple[float, float, float] | None:
    """A pose whose (inflated) footprint is free, uniformly inside a room's footprint."""
    x0, y0, x1, y1 = room.footprint
    for _ in range(tries):
        p = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)), float(rng.uniform(-np.pi, np.pi)))
        if bp.valid(*p):
            return p
    return None


def random_arm_config(robot, body, rng: np.random.Generator, tries: int = 500) -> np.ndarray | None:
    lim = np.array(robot.params.arm_limits)
    for _ in range(tries):
        q = rng.uniform(lim[:, 0], lim[:, 1])
        s = body.copy()
        s.arm = q
        if not robot.in_collision(s):
            return q
    return None


def perf_plan(seed: int = 0, base_pairs: int = 20, arm_pairs: int = 15, steps: int = 6, preset: str = "apartment") -> dict:
    from lime_sim.embodiment import make_robot
    from lime_sim.embodiment.base import body_of
    from lime_sim.planning.planners import ArmPlanner, BasePlanner
    from lime_sim.planning.result import PlanningConfig
    from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig
    from lime_sim.tasks.episode import run_episode
    from lime_sim.world.backend import make_backend
    from lime_sim.world.catalog import load_scene

    scene = load_scene(preset, seed)
    rng = np.random.default_rng(seed)
    cfg = PlanningConfig()
    t0 = time.perf_counter()
    bp = BasePlanner(scene.occupancy(), body_of("legged_arm").footprint, cfg)
    be = make_backend("pybullet", renderer="tiny")
    be.load_scene(scene)
    sp = scene.spec.robots[0]
    robot: Any = make_robot("legged_arm", be, scene, sp.pose[0], sp.pose[1], np.deg2rad(sp.pose[2]))
    bp = BasePlanner(scene.occupancy(), robot.footprint, cfg)
    bp.lut()
    lut_ms = (time.perf_counter() - t0) * 1e3
    base_ms, base_ok, recheck = [], 0, []
    for k in range(base_pairs):
        i, j = rng.choice(len(scene.rooms), 2, replace=False)
        a, b = random_base_pose(bp, scene.rooms[i], rng), random_base_pose(bp, scene.rooms[j], rng)
        if a is None or b is None:
            continue
        r = bp.plan(a, b, seed=k)
        base_ms.append(r.time_ms)
        base_ok += int(r.ok)
        recheck.append(r.info.get("recheck_ms", 0.0))
    ap = ArmPlanner(robot, cfg)
    body = robot.state
    arm_ms, arm_ok, arm_re = [], 0, []
    for k in range(arm_pairs):
        qa, qb = random_arm_config(robot, body, rng), random_arm_config(robot, body, rng)
        if qa is None or qb is None:
            continue
        r = ap.plan(body, qa, qb, seed=k)
        arm_ms.append(r.time_ms)
        arm_ok += int(r.ok)
        arm_re.append(r.info.get("recheck_ms", 0.0))
    be.close()
    ep = run_episode(EpisodeConfig(scene=preset, scene_seed=seed, renderer="tiny", policy=Component(name="random"),
                                   stop=StopConfig(max_steps=steps), run_seed=seed))
    return {
        "base_plan_ms_median": float(np.median(base_ms)) if base_ms else None,
        "base_plan_ms_p90": float(np.percentile(base_ms, 90)) if base_ms else None,
        "base_plan_success": base_ok / max(1, len(base_ms)), "base_plans": len(base_ms),
        "base_recheck_ms_median": float(np.median(recheck)) if recheck else None,
        "base_cspace_table_build_ms": lut_ms,
        "arm_plan_ms_median": float(np.median(arm_ms)) if arm_ms else None,
        "arm_plan_ms_p90": float(np.percentile(arm_ms, 90)) if arm_ms else None,
        "arm_plan_success": arm_ok / max(1, len(arm_ms)), "arm_plans": len(arm_ms),
        "arm_recheck_ms_median": float(np.median(arm_re)) if arm_re else None,
        "runner_overhead_ms_per_step": ep.timing.get("mean_overhead_ms"),
        "runner_overhead_definition": "step time minus policy, rendering, whole-body solves, planning, re-checks, path execution in the backend and recorders",
        "runner_select_ms_per_step": ep.timing.get("mean_select_ms"),
        "runner_execute_ms_per_step": ep.timing.get("mean_execute_ms"),
        "runner_steps": ep.steps, "episode_status": ep.status,
        "scene": scene.name,
        "targets": {"base_plan_ms_median": 100.0, "arm_plan_ms_median": 200.0, "runner_overhead_ms_per_step": 5.0},
    }
