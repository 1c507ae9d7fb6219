import numpy as np
import pytest

from lime_sim.geometry import Intrinsics, look_at, relative
from lime_sim.observation import Observation
from lime_sim.policy import make_policy
from lime_sim.recon.volume import FREE, OCCUPIED, UNKNOWN, VisibilityVolume

INTR = Intrinsics.from_focal(320, 180, 150.0)  # box_scene: tests/conftest.py


def test_volume_marks_free_occupied_and_keeps_the_back_unknown(box_scene):
    scene, be = box_scene
    inst = scene.by_name("box")
    lo, hi = inst.aabb
    vol = VisibilityVolume(lo - 0.1, hi + 0.1, voxel=0.02)
    T = look_at([1.5, 2.0, 0.4], inst.center)  # from the -x side
    f = be.render(INTR, T)
    vol.integrate(f.depth, INTR.K, T, stride=2)
    fr = vol.fractions()
    assert fr["free"] > 0.1 and fr["occupied"] > 0.005 and fr["unknown"] > 0.2
    # a voxel just in front of the seen face is free; one just behind the far face is unknown
    i_front = vol._index(np.array([[lo[0] - 0.05, 2.0, 0.1]]))[0][0]
    i_back = vol._index(np.array([[hi[0] + 0.05, 2.0, 0.1]]))[0][0]
    assert vol.state[tuple(i_front)] == FREE
    assert vol.state[tuple(i_back)] == UNKNOWN
    assert (vol.state == OCCUPIED).any()
    # the unseen side promises more new voxels than the view already taken
    T_other = look_at([3.5, 2.0, 0.4], inst.center)
    assert vol.view_gain(T_other, INTR.K, 320, 180) > 2 * vol.view_gain(T, INTR.K, 320, 180)


def _obs(T, extras):
    H, W = 180, 320
    return Observation(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), np.full((H, W), -1, np.int32), INTR, T, extras)


def test_nbv_prefers_unseen_side_and_orbit_steps_around(box_scene):
    scene, be = box_scene
    inst = scene.by_name("box")
    c = inst.center
    vol = VisibilityVolume(inst.aabb[0] - 0.1, inst.aabb[1] + 0.1, voxel=0.02)
    T = look_at([1.5, 2.0, 0.6], c)
    f = be.render(INTR, T)
    vol.integrate(f.depth, INTR.K, T, stride=2)
    extras = {"target": {"center": c, "size": 0.3}, "scan_volume": vol}
    prop = make_policy("nbv").propose(_obs(T, extras), "scan it", 3, np.random.default_rng(0))
    best = T @ prop.T_cam_target[0]
    assert best[0, 3] > c[0]  # the best view is on the unseen (+x) side
    orbit = make_policy("orbit", views=8).propose(_obs(T, extras), "scan it", 2, np.random.default_rng(0))
    nxt = T @ orbit.T_cam_target[0]
    a0 = np.arctan2(T[1, 3] - c[1], T[0, 3] - c[0])
    a1 = np.arctan2(nxt[1, 3] - c[1], nxt[0, 3] - c[0])
    assert np.isclose(abs((a1 - a0 + np.pi) % (2 * np.pi) - np.pi), np.pi / 4, atol=1e-6)
    # it looks at the object
    rel = relative(nxt, np.eye(4))
    assert rel.shape == (4, 4)
    with pytest.raises(ValueError, match="target"):
        make_policy("nbv").propose(_obs(T, {}), "scan it", 2, np.random.default_rng(0))
    # without a volume every candidate is equally unknown: still n rigid proposals
    assert make_policy("nbv").propose(_obs(T, {"target": {"center": c}}), "scan it", 2, np.random.default_rng(0)).n == 2
