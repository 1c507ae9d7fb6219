"""The scene preview behind ``lime-sim scenes show`` (and ``make demo`` for now)."""

from __future__ import annotations

import os
from typing import Any

import imageio.v2 as imageio
import numpy as np

from lime_sim.world.backend import make_backend
from lime_sim.world.catalog import resolve_spec
from lime_sim.world.images import depth_to_rgb, seg_to_rgb
from lime_sim.world.scene import build_scene
from lime_sim.world.topdown import topdown_png


def scene_preview(name: str, seed: int, out: str, backend: str = "pybullet", renderer: str = "auto", gui: bool = False) -> dict[str, str]:
    """Build the scene, spawn its robots, render the first robot's hand camera and a top-down map."""
    from lime_sim.embodiment import body_of, make_robot

    spec = resolve_spec(name, seed)
    scene = build_scene(spec, source=name)
    kw = {"renderer": renderer, "gui": gui} if backend == "pybullet" else {}
    be = make_backend(backend, **kw)
    be.load_scene(scene)
    os.makedirs(out, exist_ok=True)
    robots: list[Any] = []
    if not spec.robots:
        from lime_sim.world.generator import spawn_pose

        x, y, yaw = spawn_pose(scene, np.random.default_rng(seed))
        spawns = [("legged_arm", x, y, yaw)]
    else:
        spawns = [(r.robot, r.pose[0], r.pose[1], np.deg2rad(r.pose[2])) for r in spec.robots]
    for k, (kind, x, y, yaw) in enumerate(spawns):
        robots.append(make_robot(kind, be, scene, x, y, yaw, index=k))
    r0 = robots[0]
    obs = r0.observe()
    paths = {
        "rgb": os.path.join(out, "rgb.png"), "depth": os.path.join(out, "depth.png"),
        "seg": os.path.join(out, "seg.png"), "topdown": os.path.join(out, "topdown.png"),
        "scene": os.path.join(out, "scene.yaml"),
    }
    imageio.imwrite(paths["rgb"], obs.rgb)
    imageio.imwrite(paths["depth"], depth_to_rgb(obs.depth))
    imageio.imwrite(paths["seg"], seg_to_rgb(obs.seg))
    feet = []
    for r in robots:
        if body_of(r).has("base"):  # a robot with a base stands on the map (the free camera has none)
            st = r.state
            feet.append(((st.x, st.y, st.yaw), r.footprint))
    topdown_png(paths["topdown"], scene, robots=feet, cameras=[(r.camera_pose(), r.intrinsics) for r in robots],
                title=f"{scene.name}: {len(scene.rooms)} rooms, {len(scene.objects)} objects")
    with open(paths["scene"], "w") as f:
        f.write(spec.to_yaml())
    visible = sorted({scene.by_id(int(i)).name for i in np.unique(obs.seg) if 0 < i < 10_000 and not scene.by_id(int(i)).is_structure})
    with open(os.path.join(out, "visible.txt"), "w") as f:
        f.write("\n".join(visible) + "\n")
    be.close()
    return paths
