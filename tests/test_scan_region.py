"""Issue 30: the scan region is the robot's own (seeded from its start view, grown from what it fused); no
non-privileged method reads the target's box, pose or segmentation; a view without motion says why."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lime_sim.geometry import Intrinsics, look_at
from lime_sim.recon.region import NoSeedError, OwnRegion, seed_region

INTR = Intrinsics.from_focal(320, 180, 160.0)


# ------------------------------------------------------------------------------------- synthetic depth
def _depth(T_world_cam: np.ndarray, boxes: list[tuple], floor_z: float = 0.0, intr: Intrinsics = INTR) -> np.ndarray:
    """Depth (along the optical axis) of a floor plane at ``floor_z`` and axis-aligned boxes ``(lo, hi)``."""
    W, H = intr.width, intr.height
    K = intr.K
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    rc = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1).reshape(-1, 3)
    R, o = T_world_cam[:3, :3], T_world_cam[:3, 3]
    d = rc @ R.T  # point = o + d · z (z the depth)
    best = np.full(len(d), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        tf = (floor_z - o[2]) / d[:, 2]
        best = np.where(tf > 0, tf, best)
        for lo, hi in boxes:
            t1 = (np.asarray(lo) - o) / d
            t2 = (np.asarray(hi) - o) / d
            tmin = np.nanmax(np.minimum(t1, t2), axis=1)
            tmax = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (tmax >= tmin) & (tmin > 0)
            best = np.where(hit & (tmin < best), tmin, best)
    best[~np.isfinite(best)] = 0.0
    return best.reshape(H, W).astype(np.float32)


def _surface(lo, hi, step: float = 0.01) -> np.ndarray:
    """Points on the surface of the box (lo, hi) every ``step`` metres."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    axes = [np.arange(lo[i], hi[i] + 1e-9, step) for i in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    on = np.any(np.isclose(g, lo, atol=step / 2) | np.isclose(g, hi, atol=step / 2), axis=1)
    return g[on]


def _contains(reg: OwnRegion, lo, hi, tol: float = 0.005) -> bool:
    return bool(np.all(reg.lo <= np.asarray(lo) + tol) and np.all(reg.hi >= np.asarray(hi) - tol))


BOX = (np.array([0.9, -0.1, 0.0]), np.array([1.1, 0.1, 0.3]))  # 20 × 20 × 30 cm on the floor


def test_seed_box_of_an_object_on_the_floor():
    T = look_at([0.0, 0.0, 1.0], (BOX[0] + BOX[1]) / 2)
    reg = seed_region(_depth(T, [BOX]), INTR.K, T)
    assert reg.support_z == pytest.approx(0.0, abs=0.005)
    assert _contains(reg, [BOX[0][0], BOX[0][1], 0.004], BOX[1])  # the far side too: as deep as it is wide
    assert np.all(reg.hi - reg.lo <= (BOX[1] - BOX[0]) * 2 + 0.1)  # and not the room
    assert reg.lo[2] == pytest.approx(0.004, abs=0.006)  # stands on the floor, the floor itself left out
    assert 0.2 <= reg.seed_side <= 0.45
    assert np.all(reg.cap_lo <= reg.lo) and np.all(reg.cap_hi >= reg.hi)


def test_seed_box_on_a_table_ignores_the_table_and_the_floor():
    table = (np.array([0.5, -0.6, 0.0]), np.array([1.5, 0.6, 0.75]))
    obj = (np.array([0.9, -0.08, 0.75]), np.array([1.06, 0.08, 0.95]))
    T = look_at([0.0, 0.0, 1.5], (obj[0] + obj[1]) / 2)
    reg = seed_region(_depth(T, [table, obj]), INTR.K, T)
    assert reg.support_z == pytest.approx(0.75, abs=0.005)
    assert _contains(reg, [obj[0][0], obj[0][1], 0.754], obj[1])
    assert reg.hi[0] - reg.lo[0] < 0.5 and reg.hi[1] - reg.lo[1] < 0.4  # not the table top


def test_seed_on_a_table_top_beside_a_small_object_takes_the_object_not_the_table():
    # the pointer lands on the table top 5 cm in front of the object's foot (the mission's bowl on the counter)
    table = (np.array([0.5, -0.6, 0.0]), np.array([1.5, 0.6, 0.75]))
    obj = (np.array([0.9, -0.08, 0.75]), np.array([1.06, 0.08, 0.95]))
    T = look_at([0.0, 0.0, 1.5], [0.85, 0.0, 0.75])
    depth = _depth(T, [table, obj])
    reg = seed_region(depth, INTR.K, T)
    assert reg.support_z == pytest.approx(0.75, abs=0.005)  # the table top is the support, not the floor
    # seen: the front face and the top (x 0.90–1.06, y ±0.08, z up to 0.95); the unseen depth adds the width
    # across the view (0.16 m) along +x: x 0.90–1.22; then the 2 cm margin; the floor of the box 4 mm above the top
    want_lo, want_hi = np.array([0.88, -0.10, 0.754]), np.array([1.24, 0.10, 0.97])
    assert reg.lo == pytest.approx(want_lo, abs=0.015) and reg.hi == pytest.approx(want_hi, abs=0.015)
    assert 0.3 <= reg.seed_side <= 0.4  # the voxels are chosen for the object, not for a 1.2 m table


def test_seed_on_a_chair_seat_keeps_the_whole_chair_on_the_floor():
    # a seat is the object's own top: the back standing on it is no small object next to the chair
    seat = (np.array([0.8, -0.225, 0.0]), np.array([1.25, 0.225, 0.45]))
    back = (np.array([1.2, -0.225, 0.45]), np.array([1.25, 0.225, 0.9]))
    T = look_at([0.0, 0.0, 1.5], [1.1, 0.0, 0.45])  # the centre on the seat, 10 cm in front of the back
    reg = seed_region(_depth(T, [seat, back]), INTR.K, T)
    assert reg.support_z == pytest.approx(0.0, abs=0.005)
    assert _contains(reg, [0.8, -0.225, 0.004], [1.25, 0.225, 0.9])


def test_a_chair_seat_beside_a_desk_is_not_the_desks_support():
    # seen from close above, the desk's top fills the view and no floor shows; a chair seat beside it (0.46 m, below
    # the top and within the support radius) is the only upward-facing surface below the seed. The desk does not
    # stand on it, so the desk stands on the robot's floor: its legs below the seat's height are in the region.
    top = (np.array([0.6, -0.65, 0.70]), np.array([1.3, 0.65, 0.75]))
    legs = [(np.array([x, y, 0.0]), np.array([x + 0.05, y + 0.05, 0.70])) for x in (0.62, 1.23) for y in (-0.63, 0.58)]
    seat = (np.array([0.75, 0.70, 0.0]), np.array([1.2, 1.15, 0.46]))
    T = look_at([0.25, 0.0, 1.55], [0.8, 0.45, 0.75])
    depth = _depth(T, [top, seat, *legs], floor_z=-50.0)  # the floor far out of range: never in view
    reg = seed_region(depth, INTR.K, T)
    assert reg.support_z == pytest.approx(0.0, abs=1e-9)
    assert reg.lo[2] == pytest.approx(0.004, abs=1e-6)
    # with the seat taken for the support (the rule before), the region began at 0.46 m and left the legs out
    from lime_sim.recon.region import _points_image, support_height
    P, valid = _points_image(depth, INTR.K, T)
    r, c = INTR.height // 2, INTR.width // 2
    assert support_height(P, valid, P[r, c], hold_m=np.inf) == pytest.approx(0.46, abs=0.01)
    assert support_height(P, valid, P[r, c]) is None


def test_hull_distance_inside_outside_and_degenerate():
    from lime_sim.recon.region import hull_distance
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float)
    assert hull_distance(sq, [0.5, 0.2]) == 0.0
    assert hull_distance(sq, [1.3, 0.5]) == pytest.approx(0.3)
    assert hull_distance(sq, [2.0, 2.0]) == pytest.approx(np.sqrt(2))
    assert hull_distance(np.array([[0, 0], [2, 0], [1, 0]], float), [1.0, 0.4]) == pytest.approx(0.4)  # collinear
    assert hull_distance(np.array([[1, 1]], float), [1.0, 2.0]) == pytest.approx(1.0)
    assert hull_distance(np.zeros((0, 2)), [0, 0]) == np.inf


def test_seed_on_a_toy_bricks_top_beside_a_stud_keeps_the_brick():
    # the brick's top is its own, not a support: a 16 cm brick is no table, so its stud is no object on it
    brick = (np.array([0.92, -0.04, 0.0]), np.array([1.08, 0.04, 0.087]))
    stud = (np.array([0.995, -0.015, 0.087]), np.array([1.025, 0.015, 0.107]))
    T = look_at([0.0, 0.0, 1.0], [0.975, 0.0, 0.087])  # the centre on the top, 2 cm in front of the stud
    reg = seed_region(_depth(T, [brick, stud]), INTR.K, T)
    assert reg.support_z == pytest.approx(0.0, abs=0.005)
    # seen: the front face and the top (x 0.92–1.08, y ±0.04, z up to the stud's 0.107); unseen depth 0.08 m
    # along +x: x 0.92–1.16; 2 cm margin
    assert reg.lo == pytest.approx([0.90, -0.06, 0.004], abs=0.015) and reg.hi == pytest.approx([1.18, 0.06, 0.127], abs=0.015)

def test_seed_on_the_floor_beside_an_object_takes_the_object():
    # the centre lands on the floor 8 cm in front of the box: the floor is its support
    T = look_at([0.0, 0.0, 1.0], [0.82, 0.0, 0.0])
    reg = seed_region(_depth(T, [BOX]), INTR.K, T)
    assert reg.support_z == pytest.approx(0.0, abs=0.005)
    assert _contains(reg, [BOX[0][0], BOX[0][1], 0.004], BOX[1])
    assert np.all(reg.hi - reg.lo <= (BOX[1] - BOX[0]) * 2 + 0.1)


def test_seed_at_the_pointer_pixel_picks_the_pointed_object():
    a = (np.array([0.9, -0.5, 0.0]), np.array([1.1, -0.3, 0.3]))
    b = (np.array([0.9, 0.3, 0.0]), np.array([1.1, 0.5, 0.3]))
    T = look_at([0.0, 0.0, 1.0], [1.0, 0.0, 0.15])
    depth = _depth(T, [a, b])
    from lime_sim.geometry.camera import project

    uv, _ = project((b[0] + b[1]) / 2, INTR.K, T)
    ptr = (2 * uv[0, 0] / (INTR.width - 1) - 1, 2 * uv[0, 1] / (INTR.height - 1) - 1)
    reg = seed_region(depth, INTR.K, T, pixel=ptr)
    assert _contains(reg, [b[0][0], b[0][1], 0.004], b[1]) and reg.lo[1] > a[1][1]  # b, and nothing of a
    with pytest.raises(NoSeedError):  # the centre sees only the floor between them
        seed_region(depth, INTR.K, T, pixel=(0.0, 0.0))


def test_region_grows_with_the_fused_surface_of_the_object_only():
    # a long bench seen end-on: the start view sees its near end, the rest lies behind
    bench = (np.array([0.9, -0.1, 0.0]), np.array([1.35, 0.1, 0.25]))
    T = look_at([0.0, 0.0, 0.18], [0.95, 0.0, 0.12])  # lower than its top: only its front face shows
    reg = seed_region(_depth(T, [bench]), INTR.K, T)
    assert reg.hi[0] < bench[1][0] - 0.1  # it cannot know how long the bench is yet
    other = (np.array([reg.hi[0] + 0.02, 0.6, 0.0]), np.array([reg.hi[0] + 0.2, 0.8, 0.3]))  # a separate object
    floor = np.stack(np.meshgrid(np.arange(0.0, 3.0, 0.02), np.arange(-1.5, 1.5, 0.02), [0.0], indexing="ij"), -1).reshape(-1, 3)
    pts = np.concatenate([_surface(*bench), _surface(*other), floor])
    grown = 0
    for view in range(2, 30):
        if not reg.grow(pts, view=view):
            break
        grown += 1
    assert grown >= 2  # it grows view after view, at most a margin each time
    assert _contains(reg, [bench[0][0], bench[0][1], 0.004], bench[1], tol=0.01)  # the whole bench
    assert reg.hi[1] < other[0][1] and reg.lo[2] == pytest.approx(0.004, abs=0.006)  # not the other object, not the floor
    assert not reg.grow(pts)  # nothing new: it stays
    assert [g["view"] for g in reg.log[1:]] == list(range(2, 2 + grown))


def test_region_growth_stops_at_its_cap():
    wall = (np.array([0.9, -3.0, 0.0]), np.array([1.0, 3.0, 2.5]))  # the object runs into a wall
    obj = (np.array([0.7, -0.1, 0.0]), np.array([0.9, 0.1, 0.3]))
    T = look_at([-0.3, 0.0, 1.0], (obj[0] + obj[1]) / 2)
    reg = seed_region(_depth(T, [obj]), INTR.K, T)
    pts = np.concatenate([_surface(*obj), _surface(*wall, step=0.02)])
    for _ in range(40):
        if not reg.grow(pts):
            break
    assert np.all(reg.lo >= reg.cap_lo - 1e-9) and np.all(reg.hi <= reg.cap_hi + 1e-9)
    assert float((reg.cap_hi - reg.cap_lo)[:2].max()) <= 3.0 + 1e-9


def test_volume_rebound_keeps_the_voxel_and_forgets():
    from lime_sim.recon.volume import UNKNOWN, VisibilityVolume

    vol = VisibilityVolume(np.zeros(3), np.ones(3), voxel=0.05)
    vol.state[:] = 1
    ref = vol
    vol.rebound(np.full(3, -0.5), np.full(3, 1.5))
    assert vol is ref and vol.voxel == 0.05 and vol.shape == (40, 40, 40) and np.all(vol.state == UNKNOWN)


# ------------------------------------------------------------------------------------- stand-still reasons
def _step(**kw):
    from lime_sim.tasks.records import StepRecord

    eye = np.eye(4)
    s = StepRecord(1, "x", "", eye, eye.copy(), eye[None], eye[None])
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def test_stay_reason_names_why_the_robot_did_not_move():
    from lime_sim.tasks.scan import move_kind, stay_reason

    assert stay_reason(_step(planner_status="no_candidate")) == "no_feasible_sample"
    gic = {"plan": {"status": "goal_in_collision"}}
    assert stay_reason(_step(attempts=[gic, gic])) == "all_unreachable: goal_in_collision×2"
    rej = [{"plan": {"status": "walk:recheck_failed"}}] * 3 + [{"plan": {"status": "base:approximate"}}]
    assert stay_reason(_step(attempts=rej)) == "all_rejected: walk:recheck_failed×3, base:approximate×1"
    # a plan that ran and ended where the camera was is no motion either (it used to count as an arm move)
    still = _step(moved=True, planner_status="ok", clipped=True, attempts=[{"plan": {"status": "ok"}}])
    assert stay_reason(still) == "reached_current_view (clipped target)" and move_kind(still) == "stay"
    still.attempts = [{"plan": {"status": "walk:recheck_failed"}}] * 3 + [{"plan": {"status": "ok"}}]
    assert stay_reason(still) == "reached_current_view (clipped target) after walk:recheck_failed×3"
    T = np.eye(4)
    T[:3, 3] = [0.2, 0.0, 0.0]
    moved = _step(moved=True, planner_status="ok", T_world_cam=T)
    assert stay_reason(moved) is None and move_kind(moved) == "arm"


@pytest.mark.parametrize("how", ["unreachable", "rejected"])
def test_a_scan_that_cannot_move_records_why_at_every_view(tmp_path, monkeypatch, how):
    from conftest import run_scan_episode

    import lime_sim.tasks.planning_bridge as bridge
    from lime_sim.embodiment.legged_arm import LeggedArm
    from lime_sim.planning.motion import MotionPlan
    from lime_sim.tasks.scan import scan_episode_config

    if how == "unreachable":  # every stance collides: the filter keeps no sample
        solve = LeggedArm.solve
        monkeypatch.setattr(LeggedArm, "solve", lambda self, *a, **k: dataclasses.replace(solve(self, *a, **k), collision_free=False))
        want = "no_feasible_sample"
    else:  # every plan is rejected by the re-check

        class Rejecting:
            def plan(self, start, goal, seed):
                return MotionPlan("walk:recheck_failed")

            def goal_walkable(self, start, goal):  # the walking lattice joins every stance: the plans are what fail
                return True

        monkeypatch.setattr(bridge, "motion_planner", lambda *a, **k: Rejecting())
        want = "all_rejected: walk:recheck_failed×4"
    cfg = scan_episode_config("studio", 0, "teddy bear", "nbv", None, "first", views=3, samples=4, gif=False,
                              renderer="tiny")
    cfg = cfg.model_copy(update={"camera": cfg.camera.model_copy(update={"width": 160, "height": 90, "f": 80.0})})
    _, rec, m = run_scan_episode(cfg, str(tmp_path / "scan"))
    assert [p.get("stay_reason") for p in m["curve"][1:]] == [want, want]
    assert [p["move"] for p in m["curve"][1:]] == ["stay", "stay"] and m["stay_reasons"] == {want: 2}
    assert rec["judge"]["final"]["stay_reason"] == want  # the step record's judge entry says it too


# ------------------------------------------------------------------------------------- nothing privileged is read
def _poisoned(inst, shift=(0.6, -0.4, 0.2), scale=1.8):
    """A copy of a scene instance whose box, pose and size lie (its geometry, the parts, is unchanged)."""
    fake = dataclasses.replace(inst)
    lo, hi = inst.aabb
    c, h = (lo + hi) / 2 + np.asarray(shift), (hi - lo) / 2 * scale
    fake.__dict__["aabb"] = (c - h, c + h)
    T = np.asarray(inst.T_world_obj, dtype=np.float64).copy()
    T[:3, 3] += shift
    fake.T_world_obj = T
    fake.size = tuple(float(s) * scale for s in inst.size)
    return fake


def _scan_poses(tmp, cfg, poison: bool, monkeypatch) -> tuple[list, list, float]:
    from conftest import run_scan_episode

    from lime_sim.tasks.worker import Worker

    with Worker() as w, monkeypatch.context() as mp:
        scene, be = w.load(cfg)
        if poison:
            real = scene.by_name
            mp.setattr(scene, "by_name", lambda name: _poisoned(real(name)) if name == cfg.target else real(name))
            render = be.render

            def render_wrong_seg(*a, **k):  # the segmentation says every pixel is the target
                o = render(*a, **k)
                o.seg = np.full_like(o.seg, real(cfg.target).id)
                return o

            mp.setattr(be, "render", render_wrong_seg)
        mp.setattr(Worker, "_default", w)
        _, _, m = run_scan_episode(cfg, tmp)
    import json
    import os

    with open(os.path.join(tmp, "episodes", "ep_00000", "steps.jsonl")) as f:
        steps = [json.loads(x) for x in f if x.strip()]
    return [s["T_world_cam"] for s in steps], [s["chosen_index"] for s in steps], m["final"]["coverage@2cm"]


def test_no_non_privileged_method_reads_the_target_box_pose_or_segmentation(tmp_path, monkeypatch):
    from tiny_checkpoints import make_tiny_checkpoint

    from lime_sim.tasks.scan import scan_episode_config

    ck = str(make_tiny_checkpoint(tmp_path / "tiny"))
    cfg = scan_episode_config("studio", 0, "teddy bear", "lime", {"checkpoint": ck}, "infogain_near", views=3, samples=3,
                              gif=False, renderer="tiny")
    assert cfg.judge.params.get("region") == "own"  # the default for a non-privileged policy
    cfg = cfg.model_copy(update={"camera": cfg.camera.model_copy(update={"width": 160, "height": 90, "f": 80.0})})
    poses, chosen, cov = _scan_poses(str(tmp_path / "a"), cfg, False, monkeypatch)
    poses_p, chosen_p, cov_p = _scan_poses(str(tmp_path / "b"), cfg, True, monkeypatch)
    assert len(poses) == 2 and chosen == chosen_p and poses == poses_p
    assert cov_p != cov  # the poison did reach what reads the box: the metric (against the lying instance)
    # the poison reaches what a privileged method reads: nbv (the target's centre and size) goes elsewhere
    nbv = cfg.model_copy(update={"policy": cfg.policy.model_copy(update={"name": "nbv", "params": {}}),
                                 "strategy": cfg.strategy.model_copy(update={"name": "first"}),
                                 "judge": cfg.judge.model_copy(update={"params": {}}),
                                 "stop": cfg.stop.model_copy(update={"max_steps": 1})})
    poses_n, _, _ = _scan_poses(str(tmp_path / "c"), nbv, False, monkeypatch)
    poses_np, _, _ = _scan_poses(str(tmp_path / "d"), nbv, True, monkeypatch)
    assert poses_n != poses_np


def test_infogain_sphere_reads_no_target_box_pose_or_segmentation(tmp_path, monkeypatch):
    """The view sphere is built on the robot's own volume: the poisoned scene gives the same poses."""
    from tiny_checkpoints import make_tiny_checkpoint

    from lime_sim.tasks.scan import scan_episode_config

    ck = str(make_tiny_checkpoint(tmp_path / "tiny"))
    cfg = scan_episode_config("studio", 0, "teddy bear", "lime", {"checkpoint": ck}, "infogain_sphere", views=3,
                              samples=3, gif=False, renderer="tiny")
    cfg = cfg.model_copy(update={"camera": cfg.camera.model_copy(update={"width": 160, "height": 90, "f": 80.0})})
    poses, chosen, _ = _scan_poses(str(tmp_path / "a"), cfg, False, monkeypatch)
    poses_p, chosen_p, _ = _scan_poses(str(tmp_path / "b"), cfg, True, monkeypatch)
    assert len(poses) == 2 and chosen == chosen_p and poses == poses_p
    assert None in chosen  # a view-sphere pose was taken (a sample has its index)


def test_scan_config_picks_the_region_by_privilege():
    from lime_sim.tasks.compare import compare_run_config
    from lime_sim.tasks.scan import ScanCoverage, scan_episode_config

    assert scan_episode_config("studio", 0, "teddy bear", "nbv", None, "first", views=3, gif=False).judge.params == {}
    assert scan_episode_config("studio", 0, "teddy bear", "orbit", None, "first", views=3, gif=False).judge.params == {}
    own = scan_episode_config("studio", 0, "teddy bear", "nbv_own", None, "first", views=3, gif=False)
    assert own.judge.params == {"region": "own"}
    given = scan_episode_config("studio", 0, "teddy bear", "lime", None, "infogain", views=3, gif=False, region="given")
    assert given.judge.params == {}
    with pytest.raises(ValueError, match="region"):
        scan_episode_config("studio", 0, "teddy bear", "lime", None, "infogain", views=3, gif=False, region="mine")
    with pytest.raises(ValueError, match="region"):
        ScanCoverage(region="mine")
    rc = compare_run_config(["infogain_near"], ["teddy bear"], [0], views=3, anchors=("nbv", "nbv_own"), region="both")
    rows = [(o["labels"]["method"], o["judge"]["params"].get("region", "given")) for o in rc.overrides]
    assert rows == [("infogain_near", "own"), ("infogain_near (given)", "given"), ("nbv", "given"), ("nbv_own", "own"),
                    ("nbv_own (given)", "given")]


def test_cli_refuses_an_unknown_region():
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    r = CliRunner().invoke(app, ["scan", "--region", "mine"])
    assert r.exit_code == 2 and "--region must be own or given" in r.output
    r = CliRunner().invoke(app, ["compare", "--region", "mine"])
    assert r.exit_code == 2 and "--region must be own, given or both" in r.output


def test_a_furniture_sized_seed_keeps_the_near_side_it_saw():
    """A bed (2 m long, 1.6 m wide) against a wall, seen from its foot: its segment runs into the wall (3 m wide), the
    hidden depth is guessed as deep as that, and the 3 m cap must hold what was seen, so that it cuts the guess
    behind the wall, not the bed's foot that the camera saw (the cap centred on the guessed box began 0.26 m into the
    bed here)."""
    bed = (np.array([1.5, -0.8, 0.0]), np.array([3.5, 0.8, 0.5]))
    wall = (np.array([3.5, -1.5, 0.0]), np.array([3.6, 1.5, 2.5]))
    T = look_at([0.3, 0.0, 1.3], (bed[0] + bed[1]) / 2)
    reg = seed_region(_depth(T, [bed, wall]), INTR.K, T)
    assert reg.lo[0] <= bed[0][0] + 0.01  # the foot of the bed is in the region
    assert reg.cap_lo[0] <= bed[0][0] and reg.cap_hi[0] >= bed[1][0]  # the whole bed fits the cap
    assert np.all(reg.cap_hi - reg.cap_lo <= 3.0 + 1e-9)  # still the largest cap


def test_furniture_named_so_stands_on_the_floor_not_on_a_board_it_holds():
    """A bookcase (0.35 deep, 0.9 wide, 1.8 tall: two sides, a back, five boards) against a wall, seen from close by
    and above, the view's centre on a board: read as a support, the board left everything under it out of the
    region; furniture (by its name) stands on the floor."""
    x0, x1, y0, y1 = 2.0, 2.35, -0.45, 0.45
    parts = [(np.array([x0, y0, 0.0]), np.array([x1, y0 + 0.02, 1.8])), (np.array([x0, y1 - 0.02, 0.0]), np.array([x1, y1, 1.8])),
             (np.array([x1 - 0.02, y0, 0.0]), np.array([x1, y1, 1.8]))]
    parts += [(np.array([x0, y0, z]), np.array([x1, y1, z + 0.02])) for z in (0.0, 0.45, 0.9, 1.35, 1.78)]
    wall = (np.array([x1, -1.5, 0.0]), np.array([x1 + 0.1, 1.5, 2.5]))
    T = look_at([1.25, 0.0, 1.6], [2.17, 0.0, 0.92])
    depth = _depth(T, [*parts, wall])
    shelf = seed_region(depth, INTR.K, T)
    assert shelf.support_z > 0.4  # what the seed reads without the name: a board (the failure this guards)
    reg = seed_region(depth, INTR.K, T, on_floor=True)
    assert reg.support_z == pytest.approx(0.0) and reg.lo[2] <= 0.01
    assert reg.lo[0] <= x0 + 0.01 and reg.lo[1] <= y0 + 0.01 and reg.hi[1] >= y1 - 0.01


def test_category_named_reads_the_words_only():
    from lime_sim.world.assets import category_named

    assert [category_named(w) for w in ("Steel Fridge", "bookcase", "a small plant", "tall plant", "kitchen table",
                                        "the red mug", "widget")] == \
        ["fridge", "shelf", "small plant", "plant", "dining table", "mug", None]
