"""Render parity PyBullet ⇄ SAPIEN: the same cameras in one scene give the same depth and instances.

Issue 9's bar: depth within 2 cm on ≥ 95 % of the pixels valid in both, and every visible
instance's segmentation IoU ≥ 0.9 ("visible": at least 150 pixels in either frame, below which
an IoU is decided by a few edge pixels)."""

import numpy as np
import pytest
from sapien_guard import requires_sapien

from lime_sim.geometry import Intrinsics, look_at
from lime_sim.geometry.se3 import camera_pose
from lime_sim.world import make_backend

pytestmark = requires_sapien
MIN_PIXELS = 150


def parity(a, b) -> tuple[float, float, dict[int, float]]:
    valid = (a.depth > 0) & (b.depth > 0)
    within = float((np.abs(a.depth - b.depth)[valid] < 0.02).mean())
    ious = {}
    for i in set(np.unique(a.seg)) | set(np.unique(b.seg)):
        if i < 0:
            continue
        A, B = a.seg == i, b.seg == i
        if max(A.sum(), B.sum()) >= MIN_PIXELS:
            ious[int(i)] = float((A & B).sum() / (A | B).sum())
    return float(valid.mean()), within, ious


def _check(scene, robots, cams, intr):
    pb, sp = make_backend("pybullet"), make_backend("sapien")
    try:
        from lime_sim.embodiment import make_robot

        for be in (pb, sp):
            be.load_scene(scene)
            for k, (name, x, y, yaw) in enumerate(robots):
                make_robot(name, be, scene, x, y, yaw, index=k)
        report = []
        for T in cams:
            a, b = pb.render(intr, T), sp.render(intr, T)
            vfrac, within, ious = parity(a, b)
            report.append((vfrac, within, min(ious.values()) if ious else 1.0))
            assert vfrac > 0.5
            assert within >= 0.95, f"depth within 2 cm on only {within:.3f} of the valid pixels"
            bad = {scene.by_id(i).name if i < 10_000 else f"robot {i}": round(v, 3) for i, v in ious.items() if v < 0.9}
            assert not bad, f"segmentation IoU below 0.9: {bad}"
        print("parity (valid fraction, depth within 2 cm, min IoU) per camera:", [tuple(round(v, 4) for v in r) for r in report])
    finally:
        pb.close()
        sp.close()


def test_parity_studio_with_robot(studio_scene):
    intr = Intrinsics.from_focal(640, 360, 300.0)
    cams = [look_at([3.0, 1.0, 1.6], [3.0, 3.5, 0.6]), look_at([1.0, 1.0, 1.5], [4.0, 3.0, 0.8]),
            look_at([5.0, 4.0, 1.7], [2.0, 1.0, 0.5]), look_at([4.0, 0.8, 1.6], [1.5, 2.0, 0.5]),
            look_at([2.0, 2.0, 0.5], [3.5, 3.0, 0.3])]
    _check(studio_scene, [("legged_arm", 1.5, 2.0, 0.3)], cams, intr)


def test_parity_generated_apartment():
    from lime_sim.world.catalog import load_scene

    scene = load_scene("apartment", 0)
    sp = scene.spec.robots[0]
    x, y = sp.pose[0], sp.pose[1]
    intr = Intrinsics.from_focal(640, 360, 280.0)
    cams = [camera_pose([x, y, 1.6], yaw=float(a), pitch=-0.25) for a in np.linspace(-np.pi, np.pi, 4, endpoint=False)]
    _check(scene, [], cams, intr)


@pytest.mark.parametrize("shader", ["default"])
def test_parity_default_shader(studio_scene, shader):
    """The slower ``default`` shader (float positions) agrees as well."""
    intr = Intrinsics.from_focal(320, 180, 150.0)
    T = look_at([1.0, 1.0, 1.5], [4.0, 3.0, 0.8])
    pb, sp = make_backend("pybullet"), make_backend("sapien", shader=shader)
    pb.load_scene(studio_scene)
    sp.load_scene(studio_scene)
    _, within, ious = parity(pb.render(intr, T), sp.render(intr, T))
    pb.close()
    sp.close()
    assert within >= 0.95 and min(ious.values()) >= 0.9
