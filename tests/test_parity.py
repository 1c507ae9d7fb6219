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


@pytest.fixture(scope="module")
def backends():
    """One PyBullet and one SAPIEN backend for the whole module (each test loads its scene into both):
    a fresh pair per test would pay SAPIEN's first-frame set-up again (seconds on lavapipe)."""
    pb, sp = make_backend("pybullet"), make_backend("sapien")
    yield pb, sp
    pb.close()
    sp.close()


def _check(backends, scene, robots, cams, intr):
    from lime_sim.embodiment import make_robot

    handles = []
    for be in backends:
        be.load_scene(scene)
        for k, (name, x, y, yaw) in enumerate(robots):
            handles.append((be, make_robot(name, be, scene, x, y, yaw, index=k).handle))
    try:
        pb, sp = backends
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
        for be, h in handles:
            be.remove_robot(h)


def test_parity_studio_with_robot(backends, studio_scene):
    intr = Intrinsics.from_focal(640, 360, 300.0)
    cams = [look_at([3.0, 1.0, 1.6], [3.0, 3.5, 0.6]), look_at([1.0, 1.0, 1.5], [4.0, 3.0, 0.8]),
            look_at([5.0, 4.0, 1.7], [2.0, 1.0, 0.5]), look_at([4.0, 0.8, 1.6], [1.5, 2.0, 0.5]),
            look_at([2.0, 2.0, 0.5], [3.5, 3.0, 0.3])]
    _check(backends, studio_scene, [("legged_arm", 1.5, 2.0, 0.3)], cams, intr)


def test_parity_generated_apartment(backends):
    from lime_sim.world.catalog import load_scene

    scene = load_scene("apartment", 0)
    sp = scene.spec.robots[0]
    x, y = sp.pose[0], sp.pose[1]
    intr = Intrinsics.from_focal(640, 360, 280.0)
    cams = [camera_pose([x, y, 1.6], yaw=float(a), pitch=-0.25) for a in np.linspace(-np.pi, np.pi, 4, endpoint=False)]
    _check(backends, scene, [], cams, intr)


def _verdicts(example: dict, scene, be) -> dict[str, bool]:
    """The benchmark judges' verdicts for an example's start and reference views on one backend."""
    from lime_sim.tasks.benchmark.judges import perspective_ok, visibility

    intr = Intrinsics(**example["start"]["intrinsics"])
    inst = scene.by_id(example["target"]["instance_id"])
    T0 = np.array(example["start"]["T_world_cam"])
    out = {}
    for view in ("start", "reference"):
        T = np.array(example[view]["T_world_cam"])
        f = be.render(intr, T)
        v = visibility(inst, f.seg, f.depth, intr, T)
        out[f"{view}_visible"] = bool((f.seg == inst.id).any())
        out[f"{view}_recognisable"] = v.recognisable
        out[f"{view}_margin"] = _margin(v)
        if example["family"] == "perspective_shift":
            out[f"{view}_predicate"] = perspective_ok(example["kind"], inst, T, T0, v, intr, f.seg, f.depth)
    return out


def _margin(v) -> float:
    """Relative distance of the deciding visibility measure to its threshold (small = borderline)."""
    from lime_sim.tasks.benchmark import judges as J

    pairs = ((v.visible_frac, J.MIN_VISIBLE_FRAC), (v.in_image, J.MIN_IN_IMAGE), (v.unoccluded, J.MIN_UNOCCLUDED))
    return float(min(abs(x - t) / t for x, t in pairs))


def _judge_parity(backends, per_family: int | None) -> tuple[int, list]:
    from lime_sim.tasks.benchmark.generate import load_benchmark
    from lime_sim.world.catalog import load_scene

    examples = load_benchmark(subset="quick")["examples"]
    if per_family is not None:
        fams: dict[str, list] = {}
        for e in examples:
            fams.setdefault(e["family"], []).append(e)
        examples = [e for es in fams.values() for e in es[:per_family]]
    pb, sp = backends
    diff, key = [], None
    for e in sorted(examples, key=lambda e: e["scene"]["seed"]):
        if key != (e["scene"]["preset"], e["scene"]["seed"]):
            key = (e["scene"]["preset"], e["scene"]["seed"])
            scene = load_scene(*key)
            pb.load_scene(scene)
            sp.load_scene(scene)
        a, b = _verdicts(e, scene, pb), _verdicts(e, scene, sp)
        diff += [(e["id"], k, a[k], b[k], round(min(a[k.split("_")[0] + "_margin"], b[k.split("_")[0] + "_margin"]), 3))
                 for k in a if not k.endswith("_margin") and a[k] != b[k]]
    return len(examples), diff


def test_judges_agree_on_part_of_the_quick_subset(backends):
    """Same verdicts on both backends: 2 examples per family here, the whole quick subset under -m slow."""
    n, diff = _judge_parity(backends, 2)
    assert n == 6 and all(d[4] < 0.1 for d in diff), diff


@pytest.mark.slow
def test_judges_agree_on_the_quick_subset(backends):
    """All verdicts agree but where a visibility measure is within 10 % of its threshold on a backend.

    Measured: 1 of 30 examples differs (s9029-p74-1, a blue bottle seen with 471 px on PyBullet
    and 448 px on SAPIEN against the 460 px threshold). The analytic silhouette of its 2.8 cm neck
    covers 4 pixel centres per row; SAPIEN draws 4, PyBullet's EGL renderer 6."""
    n, diff = _judge_parity(backends, None)
    print(f"judge verdicts compared on {n} quick-subset examples; differing (id, verdict, pybullet, sapien, margin): {diff}")
    assert n == 30
    assert all(d[4] < 0.1 for d in diff), diff


def _inside_any_part(scene, pts: np.ndarray) -> np.ndarray:
    """Points inside some part's (oriented) bounding box."""
    from lime_sim.world.scene import part_local_bounds

    inside = np.zeros(len(pts), bool)
    for inst in scene.instances:
        for part, T in inst.parts:
            c = part_local_bounds(part)
            q = (pts - T[:3, 3]) @ T[:3, :3]
            inside |= np.all((q >= c.min(axis=0) - 1e-3) & (q <= c.max(axis=0) + 1e-3), axis=1)
    return inside


def test_ray_casts_agree(backends, studio_scene):
    """Random segments through the studio hit the same instance at the same distance on both backends.

    Rays that start inside an object are compared on the instance hit only: Bullet then reports the
    next inner face of the same multi-part body, SAPIEN leaves the body first (see ray_cast)."""
    pb, sp = backends
    for be in backends:
        be.load_scene(studio_scene)
    rng = np.random.default_rng(0)
    lo, hi = studio_scene.bounds
    s, e = rng.uniform(lo, hi, (2000, 3)), rng.uniform(lo, hi, (2000, 3))
    (fa, ia), (fb, ib) = pb.ray_cast(s, e), sp.ray_cast(s, e)
    assert (ia == ib).mean() > 0.98
    free = ~_inside_any_part(studio_scene, s)
    assert free.sum() > 1000
    close = np.abs(fa - fb) * np.linalg.norm(e - s, axis=1) < 0.01
    assert close[free].mean() > 0.995 and (ia == ib)[free].mean() > 0.995
