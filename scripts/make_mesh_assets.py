"""Normalise the scanned meshes that ship with pybullet_data into lime_sim's mesh assets.

Each output OBJ is z-up, centred in x/y, standing on z = 0 and 1 m tall, so that a scene scales it
to the object's height with one number. Run once; the outputs are committed in lime_sim/assets/meshes.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pybullet_data
import trimesh

# source file, rotation that brings the model's up axis to +z (as axis-angle about x)
SOURCES = {
    "teddy": ("teddy2_VHACD_CHs.obj", np.pi / 2),
    "duck": ("duck.obj", np.pi / 2),
    "bunny": ("bunny.obj", 0.0),
    "mug": ("objects/mug.obj", 0.0),
}


def main(out_dir: str) -> None:
    os.makedirs(out_dir, exist_ok=True)
    for name, (src, rx) in SOURCES.items():
        m = trimesh.load(os.path.join(pybullet_data.getDataPath(), src), force="mesh", process=True)
        m.apply_transform(trimesh.transformations.rotation_matrix(rx, [1, 0, 0]))
        lo, hi = m.bounds
        m.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
        m.apply_scale(1.0 / (hi[2] - lo[2]))
        m.visual = trimesh.visual.ColorVisuals(m)  # geometry only: colours come from the scene
        m.export(os.path.join(out_dir, f"{name}.obj"), include_normals=True)
        print(name, np.round(m.extents, 3).tolist(), len(m.faces), "faces")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "lime_sim/assets/meshes")
