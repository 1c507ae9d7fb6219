"""``lime-sim perf render``: render and whole-body-solve timings in the default apartment."""

from __future__ import annotations

import time

import numpy as np

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose


def sample_reachable_targets(robot, rng: np.random.Generator, n: int, max_tries: int = 2000) -> list[np.ndarray]:
    """Camera poses the robot can reach: random collision-free configurations near its spawn, through FK."""
    from lime_sim.embodiment.legged_arm import LeggedArmState
    from lime_sim.embodiment.legged_arm_model import P

    base = robot.state
    out = []
    for _ in range(max_tries):
        if len(out) >= n:
            break
        x = base.x + rng.uniform(-1.5, 1.5)
        y = base.y + rng.uniform(-1.5, 1.5)
        yaw = rng.uniform(-np.pi, np.pi)
        if not robot.base_free(x, y, yaw):
            continue
        q = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-2.2, -0.3), rng.uniform(0.6, 2.4), rng.uniform(-0.5, 0.5),
                      rng.uniform(-1.0, 1.0), rng.uniform(-0.3, 0.3)])
        st = LeggedArmState(x, y, yaw, float(rng.uniform(*P.height_range)), 0.0, 0.0, q)
        if robot.in_collision(st):
            continue
        out.append(robot.camera_pose(st))
    return out


def perf_render(repeats: int = 30, seed: int = 0, solves: int = 30, preset: str = "apartment") -> dict:
    from lime_sim.embodiment import make_robot
    from lime_sim.world.backend import make_backend
    from lime_sim.world.catalog import load_scene

    scene = load_scene(preset, seed)
    be = make_backend("pybullet")
    be.load_scene(scene)
    sp = scene.spec.robots[0]
    robot = make_robot("legged_arm", be, scene, sp.pose[0], sp.pose[1], np.deg2rad(sp.pose[2]))
    rng = np.random.default_rng(seed)
    c = robot.camera_pose()[:3, 3]
    poses = [camera_pose(c, yaw=float(y), pitch=float(rng.uniform(-0.4, 0.1))) for y in np.linspace(-np.pi, np.pi, 8, endpoint=False)]
    res = {}
    for w, h in ((640, 360), (224, 128)):
        intr = Intrinsics.from_focal(w, h, 300.0 * w / 640)
        be.render(intr, poses[0])  # warm-up
        ts = []
        for k in range(repeats):
            t0 = time.perf_counter()
            be.render(intr, poses[k % len(poses)])
            ts.append((time.perf_counter() - t0) * 1e3)
        res[f"render_ms_{w}x{h}"] = float(np.median(ts))
        res[f"render_p90_ms_{w}x{h}"] = float(np.percentile(ts, 90))
    targets = sample_reachable_targets(robot, rng, solves)
    ts, ok = [], 0
    for T in targets:
        sol = robot.solve(T)
        ts.append(sol.time_ms)
        ok += int(sol.reachable)
    res.update({
        "solve_ms_median": float(np.median(ts)) if ts else None,
        "solve_ms_p90": float(np.percentile(ts, 90)) if ts else None,
        "solve_reachable_rate": ok / max(1, len(targets)),
        "solves": len(targets),
        "renderer": be.renderer,  # type: ignore[attr-defined]
        "scene": scene.name,
        "instances": len(scene.instances),
        "targets": {"render_ms_640x360": 60.0, "solve_ms_median": 50.0},
    })
    be.close()
    return res
