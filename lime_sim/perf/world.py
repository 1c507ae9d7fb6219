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
    out: list[np.ndarray] = []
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


def _setup(name: str, scene):
    """``name`` is a backend, or ``backend:renderer`` (e.g. ``pybullet:tiny``)."""
    from lime_sim.embodiment import make_robot
    from lime_sim.world.backend import make_backend

    backend, _, renderer = name.partition(":")
    be = make_backend(backend, **({"renderer": renderer} if renderer else {}))
    be.load_scene(scene)
    sp = scene.spec.robots[0]
    return be, make_robot("legged_arm", be, scene, sp.pose[0], sp.pose[1], np.deg2rad(sp.pose[2]))


def perf_render(repeats: int = 30, seed: int = 0, solves: int = 30, preset: str = "apartment",
                backends: tuple[str, ...] = ("pybullet",)) -> dict:
    """Median ms per RGB+depth+seg frame and per whole-body solve, on one or several backends.

    Several backends render the same camera poses in the same scene, interleaved frame by frame so
    that a machine shared with other work slows them alike; the result then holds each backend's
    numbers under its name, the 640×360 ratio (first backend's ms over each other's) and the
    fraction of pixels whose depth agrees within 2 cm on those frames (worst frame)."""
    from lime_sim.world.catalog import load_scene

    if not backends:
        raise ValueError("perf_render: no backend given")
    scene = load_scene(preset, seed)
    made = {name: _setup(name, scene) for name in backends}
    rng = np.random.default_rng(seed)
    c = made[backends[0]][1].camera_pose()[:3, 3]
    poses = [camera_pose(c, yaw=float(y), pitch=float(rng.uniform(-0.4, 0.1))) for y in np.linspace(-np.pi, np.pi, 8, endpoint=False)]
    per: dict[str, dict] = {n: {} for n in backends}
    frames: dict[str, list] = {n: [] for n in backends}
    for w, h in ((640, 360), (224, 128)):
        intr = Intrinsics.from_focal(w, h, 300.0 * w / 640)
        ts: dict[str, list[float]] = {n: [] for n in backends}
        for be, _ in made.values():
            be.render(intr, poses[0])  # warm-up (SAPIEN compiles its shaders on the first frame)
        for k in range(repeats):
            for n, (be, _) in made.items():
                t0 = time.perf_counter()
                f = be.render(intr, poses[k % len(poses)])
                ts[n].append((time.perf_counter() - t0) * 1e3)
                if w == 640 and k < len(poses):
                    frames[n].append(f)
        for n in backends:
            per[n][f"render_ms_{w}x{h}"] = float(np.median(ts[n]))
            per[n][f"render_p90_ms_{w}x{h}"] = float(np.percentile(ts[n], 90))
    state = rng.bit_generator.state
    for n, (be, robot) in made.items():
        rng.bit_generator.state = state  # the same targets on every backend
        targets = sample_reachable_targets(robot, rng, solves)
        st, ok = [], 0
        for T in targets:
            sol = robot.solve(T)
            st.append(sol.time_ms)
            ok += int(sol.reachable)
        per[n].update({
            "solve_ms_median": float(np.median(st)) if st else None,
            "solve_ms_p90": float(np.percentile(st, 90)) if st else None,
            "solve_reachable_rate": ok / max(1, len(targets)),
            "solves": len(targets),
            "renderer": getattr(be, "renderer", n),
        })
        be.close()
    base = {"scene": scene.name, "instances": len(scene.instances),
            "targets": {"render_ms_640x360": 60.0, "solve_ms_median": 50.0}}
    if len(backends) == 1:
        return {**per[backends[0]], **base}
    first = backends[0]
    out: dict = {**base, "backends": list(backends), "frames_timed": repeats, "per_backend": per}
    for key in ("render_ms_640x360", "render_ms_224x128", "solve_ms_median"):
        out[key] = {n: per[n][key] for n in backends}
    for other in backends[1:]:
        out[f"ratio_640x360_{first}_over_{other}"] = per[first]["render_ms_640x360"] / per[other]["render_ms_640x360"]
        within = []
        for a, b in zip(frames[first], frames[other], strict=True):
            valid = (a.depth > 0) & (b.depth > 0)
            within.append(float((np.abs(a.depth - b.depth)[valid] < 0.02).mean()) if valid.any() else 0.0)
        out[f"depth_within_2cm_{first}_vs_{other}"] = float(np.min(within)) if within else None
    return out
