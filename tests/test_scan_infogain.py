"""Issue 15: the scan's own budget, "LIME proposes, the volume chooses", the non-privileged NBV, short moves."""

import itertools
import json

import numpy as np
import pytest
import yaml

from lime_sim.geometry import Intrinsics, camera_pose, look_at
from lime_sim.observation import Observation
from lime_sim.policy import make_policy
from lime_sim.recon.volume import UNKNOWN, VisibilityVolume
from lime_sim.selection import SelectionContext, make_strategy

INTR = Intrinsics.from_focal(320, 180, 150.0)


@pytest.fixture(scope="module")
def seen_box(box_scene):
    """A box on the floor seen once from its −x side: the robot's own volume after its first view."""
    scene, be = box_scene
    inst = scene.by_name("box")
    vol = VisibilityVolume(inst.aabb[0] - 0.1, inst.aabb[1] + 0.1, voxel=0.02)
    T = look_at([1.5, 2.0, 0.6], inst.center)
    vol.integrate(be.render(INTR, T).depth, INTR.K, T, stride=2)
    return inst, vol, T


def _loop_view_gain(vol, T, K, W, H, rays=(32, 18), max_range=4.0):
    """The per-ray reference implementation the vectorised ray cast replaced."""
    us = (np.arange(rays[0]) + 0.5) * W / rays[0]
    vs = (np.arange(rays[1]) + 0.5) * H / rays[1]
    U, V = np.meshgrid(us, vs)
    rc = np.stack([(U - K[0, 2]) / K[0, 0], (V - K[1, 2]) / K[1, 1], np.ones_like(U)], -1).reshape(-1, 3)
    rc /= np.linalg.norm(rc, axis=1, keepdims=True)
    dirs, o = rc @ T[:3, :3].T, T[:3, 3]
    t0, t1 = vol._ray_box(np.broadcast_to(o, dirs.shape), dirs)
    t1 = np.minimum(t1, max_range)
    seen = set()
    for k in np.nonzero(t1 > t0)[0]:
        idx, ok = vol._index(o + dirs[k] * np.arange(t0[k], t1[k], 0.5 * vol.voxel)[:, None])
        idx = idx[ok]
        st = vol.state[idx[:, 0], idx[:, 1], idx[:, 2]]
        occ = np.nonzero(st == 2)[0]
        end = occ[0] if len(occ) else len(st)
        seen.update(np.ravel_multi_index(idx[:end][st[:end] == UNKNOWN].T, vol.shape).tolist())
    return len(seen)


def test_vectorised_gain_matches_the_per_ray_cast_and_frontier_prefers_the_unseen_side(seen_box):
    inst, vol, T = seen_box
    rng = np.random.default_rng(0)
    for _ in range(4):
        eye = inst.center + rng.normal(size=3) * 0.8 + [0, 0, 0.5]
        G = look_at(eye, inst.center)
        assert vol.view_gain(G, INTR.K, 320, 180) == _loop_view_gain(vol, G, INTR.K, 320, 180)
    assert vol.camera is not None and vol.camera[1] == (320, 180)
    back = look_at([3.5, 2.0, 0.6], inst.center)
    assert vol.frontier_gain(back, INTR.K, 320, 180) > 2 * vol.frontier_gain(T, INTR.K, 320, 180)
    # no ray enters the box: nothing to gain
    away = look_at([1.5, 2.0, 0.6], [0.0, 2.0, 0.6])
    assert vol.frontier_gain(away, INTR.K, 320, 180) == 0 == vol.view_gain(away, INTR.K, 320, 180)


def test_infogain_ranks_by_the_robots_own_volume(seen_box):
    inst, vol, T = seen_box
    same = T.copy()
    same[:3, 3] += [0.0, 0.05, 0.0]  # almost the view already taken
    back = look_at([3.5, 2.2, 0.6], inst.center)  # the unseen side
    side = look_at([2.5, 0.9, 0.7], inst.center)
    S = np.stack([same, side, back])
    visited = [T, look_at([2.0, 3.5, 2.0], inst.center)]
    ctx = SelectionContext(T, visited, np.random.default_rng(0), {"scan_volume": vol})
    r = make_strategy("infogain").rank(S, ctx)
    assert r[0].index == 2 and r[-1].index == 0
    assert "frontier gain" in r[0].reason and r[0].score > r[-1].score
    assert make_strategy("infogain", gain="unknown").rank(S, ctx)[0].index == 2
    # the distance-discounted variant prefers the nearer of two equally informative views
    near = make_strategy("infogain_near").rank(S, ctx)
    assert near[0].score <= r[0].score
    # no volume (outside the scanning task): the paper's novelty order, every sample kept
    bare = make_strategy("infogain").rank(S, SelectionContext(T, visited, np.random.default_rng(0)))
    nov = make_strategy("novelty").rank(S, SelectionContext(T, visited, np.random.default_rng(0)))
    assert [c.index for c in bare] == [c.index for c in nov] and bare[0].reason.startswith("no volume")
    with pytest.raises(ValueError, match="unknown gain"):
        make_strategy("infogain", gain="bogus")
    with pytest.raises(ValueError, match="path_weight"):
        make_strategy("infogain", path_weight=-1.0)


def test_infogain_sphere_adds_view_sphere_poses_round_the_seen_surface(seen_box):
    from lime_sim.recon.volume import OCCUPIED

    _, vol, T = seen_box
    same = T.copy()
    same[:3, 3] += [0.0, 0.05, 0.0]  # LIME proposes only the view already taken ...
    ctx = SelectionContext(T, [T], np.random.default_rng(0), {"scan_volume": vol})
    s = make_strategy("infogain_sphere")
    r = s.rank(np.stack([same]), ctx)
    assert len(r) == 1 + 16 * 4 and sum(c.index is None for c in r) == 64
    assert r[0].index is None and r[0].reason.startswith("view-sphere pose")  # ... so a sphere view that sees more wins
    # the sphere: centred on the seen surface's voxels, radius 1.6 × the region's largest side within [0.6, 1.2] m
    occ = np.argwhere(vol.state == OCCUPIED)
    c = vol.lo + (occ.mean(axis=0) + 0.5) * vol.voxel
    r_m = float(np.clip(1.6 * float((vol.hi - vol.lo).max()), 0.6, 1.2))
    for ch in r:
        if ch.index is None:
            assert np.linalg.norm(ch.T_world_target[:3, 3] - c) == pytest.approx(r_m, abs=1e-9)
            to_c = (c - ch.T_world_target[:3, 3]) / r_m
            np.testing.assert_allclose(ch.T_world_target[:3, 2], to_c, atol=1e-9)  # looking at the centre
    # a sample as good as the best sphere view keeps its place before it (LIME wins ties); scores never rise
    best = r[0].T_world_target
    r2 = s.rank(np.stack([best.copy()]), ctx)
    assert r2[0].index == 0 and all(a.score >= b.score for a, b in itertools.pairwise(r2))
    # no volume: as infogain (novelty order over the samples only)
    bare = s.rank(np.stack([same]), SelectionContext(T, [T], np.random.default_rng(0)))
    assert len(bare) == 1 and bare[0].reason.startswith("no volume")


def test_a_view_already_taken_scores_nothing_however_much_it_leaves_unknown(seen_box):
    """The view the robot stands in keeps a leftover gain (unknown voxels its rays reach that its own frame did not
    resolve); ranked on gain alone it would be chosen again and again. Within 5 cm and 5° of a visited view a
    candidate scores 0, for LIME's samples and the sphere's poses alike."""
    from lime_sim.selection.infogain import already_taken

    _, vol, T = seen_box
    K, (W, H) = vol.camera
    assert vol.frontier_gain(T, K, W, H) > 0  # the leftover
    again = T.copy()
    again[:3, 3] += [0.0, 0.03, 0.0]  # 3 cm off, the same direction: the same view
    moved = T.copy()
    moved[:3, 3] += [0.0, 0.08, 0.0]  # 8 cm off: another view
    turned = look_at(T[:3, 3], T[:3, 3] + T[:3, 2] + [0.0, 0.2, 0.0])  # the same place, 11° turned
    np.testing.assert_array_equal(already_taken(np.stack([again, moved, turned]), [T]), [True, False, False])
    assert not already_taken(np.stack([again]), []).any()
    ctx = SelectionContext(T, [T], np.random.default_rng(0), {"scan_volume": vol})
    for name, kw in (("infogain_sphere", {}), ("infogain", {"skip_taken": True}), ("infogain_near", {"skip_taken": True})):
        r = make_strategy(name, **kw).rank(np.stack([again, moved]), ctx)
        taken = [c for c in r if c.index == 0]
        assert len(taken) == 1 and taken[0].score == 0.0 and "a view already taken" in taken[0].reason, name
        assert r[0].index != 0 and r[0].score > 0, name
    # infogain_near keeps the view's leftover gain (val chose it so): the view already taken scores above 0
    r = make_strategy("infogain_near").rank(np.stack([again, moved]), ctx)
    assert next(c for c in r if c.index == 0).score > 0


def _obs(T, extras):
    H, W = 180, 320
    return Observation(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), np.full((H, W), -1, np.int32), INTR, T, extras)


def test_nbv_own_needs_no_target_and_privileged_flags(seen_box):
    from lime_sim.policy.base import POLICIES

    inst, vol, T = seen_box
    # no "target" in the extras at all: only the robot's own volume
    prop = make_policy("nbv_own").propose(_obs(T, {"scan_volume": vol}), "scan it", 3, np.random.default_rng(0))
    best = T @ prop.T_cam_target[0]
    assert best[0, 3] > inst.center[0]  # the best view is on the unseen (+x) side
    # without a volume it circles what the camera looks at, and never reads a target it is handed
    a = make_policy("nbv_own").propose(_obs(T, {"target": {"center": inst.center}}), "scan it", 2, np.random.default_rng(0))
    b = make_policy("nbv_own").propose(_obs(T, {}), "scan it", 2, np.random.default_rng(0))
    np.testing.assert_array_equal(a.T_cam_target, b.T_cam_target)
    assert POLICIES.get("nbv").privileged and POLICIES.get("orbit").privileged
    assert not getattr(POLICIES.get("nbv_own"), "privileged", False) and not getattr(POLICIES.get("lime"), "privileged", False)


def test_short_moves_hold_the_stance(studio_backend, studio_scene):
    from dataclasses import replace

    from lime_sim.embodiment import make_robot

    r = make_robot("legged_arm", studio_backend, studio_scene, 3.0, 1.2, np.pi / 2, index=3)
    try:
        T0 = r.camera_pose()
        T = T0 @ camera_pose([0.08, -0.05, 0.05], yaw=np.deg2rad(8))  # a small change of view
        far = r.solve(T, hint=r.state)
        r.solver = replace(r.solver, short_moves=True)
        sol = r.solve(T, hint=r.state)
        s0 = r.state
        assert sol.reachable and sol.collision_free and sol.info["move"] in ("arm", "body")
        assert (sol.state.x, sol.state.y, sol.state.yaw) == (s0.x, s0.y, s0.yaw)
        assert np.linalg.norm(sol.T_world_cam[:3, 3] - T[:3, 3]) < 0.01
        assert far.reachable  # without the preference the solver is free to re-place the base (the default)
        # a target beyond the arm's reach still walks
        T_far = T0.copy()
        T_far[:3, 3] += [0.0, 2.0, 0.0]
        assert "move" not in r.solve(T_far, hint=r.state).info
    finally:
        studio_backend.remove_robot(r.handle)


def test_scan_stop_rule_and_config():
    from lime_sim.tasks.components import STOP_RULES, build
    from lime_sim.tasks.records import StepRecord
    from lime_sim.tasks.scan import SCAN_COST_UNBOUNDED, scan_episode_config

    cfg = scan_episode_config("studio", 0, "teddy bear", "nbv", None, "first", views=12, samples=2, gif=False, max_path_m=3.0)
    assert cfg.stop.name == "scan" and cfg.stop.max_steps == 11 and cfg.stop.budget == SCAN_COST_UNBOUNDED
    assert cfg.judge.params == {"max_path_m": 3.0, "path_of": "camera"}
    rule = build(STOP_RULES, "scan", {"max_steps": 11, "budget": SCAN_COST_UNBOUNDED, "stop_on_success": False,
                                      "honour_policy_stop": True})
    eye = np.eye(4)
    step = StepRecord(3, "x", "", eye, eye, eye[None], eye[None])
    step.cum_cost = 500.0  # far past the benchmark's 60: never a reason to stop a scan
    step.judge = {"path_spent": False}
    assert rule.should_stop(None, step, False) is None
    step.judge = {"path_spent": True}
    assert rule.should_stop(None, step, False) == "path_budget"
    step.judge, step.step = {}, 11
    assert rule.should_stop(None, step, False) == "max_steps"
    with pytest.raises(ValueError, match="path_of"):
        from lime_sim.tasks.scan import ScanCoverage

        ScanCoverage(path_of="wheels")


def test_scan_reports_path_and_move_per_view(tmp_path):
    from conftest import run_scan_episode

    from lime_sim.tasks.scan import scan_episode_config

    cfg = scan_episode_config("studio", 0, "teddy bear", "nbv_own", None, "first", views=3, samples=2, gif=False)
    _, rec, m = run_scan_episode(cfg, str(tmp_path / "scan"))
    c = m["curve"]
    assert [p["view"] for p in c] == [1, 2, 3] and c[0]["move"] == "start"
    assert all(p["move"] in ("arm", "body", "walk", "stay") for p in c[1:])
    assert c[-1]["camera_path_m"] == pytest.approx(sum(p["step_camera_path_m"] for p in c))
    assert c[-1]["base_path_m"] == pytest.approx(rec["metrics"]["base_path_m"], abs=1e-6)
    assert sum(m["moves"].values()) == 2 and rec["metrics"]["views"] == 3


def test_compare_headline_at_equal_views_and_path(tmp_path):
    from lime_sim.tasks.compare import compare_report, compare_run_config, coverage_at_path, coverage_at_view

    curve = [{"view": 1, "coverage@2cm": 0.5, "camera_path_m": 0.0, "base_path_m": 0.0, "move": "start"},
             {"view": 2, "coverage@2cm": 0.7, "camera_path_m": 2.0, "base_path_m": 1.0, "move": "arm"},
             {"view": 3, "coverage@2cm": 0.9, "camera_path_m": 6.0, "base_path_m": 4.0, "move": "walk"}]
    assert coverage_at_view(curve, 2) == 0.7 and coverage_at_view(curve, 12) == 0.9
    assert coverage_at_path(curve, 3.0) == 0.7 and coverage_at_path(curve, 0.5, "base_path_m") == 0.5
    rc = compare_run_config(["novelty", "infogain"], ["teddy bear"], [0, 1, 2], views=3, anchors=("nbv",))
    d = tmp_path / "cmp"
    d.mkdir()
    (d / "config.yaml").write_text(yaml.safe_dump(rc.model_dump(mode="json")))
    lines = []
    for i, ov in enumerate(rc.overrides):
        m = ov["labels"]["method"]
        up = {"novelty": 0.0, "infogain": 0.05 + 0.01 * ov["run_seed"], "nbv": 0.08}[m]
        cv = [dict(p, **{"coverage@2cm": min(1.0, p["coverage@2cm"] + up)}) for p in curve]
        rdir = d / "episodes" / f"ep_{i:05d}" / "recon"
        rdir.mkdir(parents=True)
        (rdir / "metrics.json").write_text(json.dumps({"curve": cv, "to_80": None, "to_90": None}))
        lines.append({"episode_id": i, "status": "ok", "metrics": {"coverage@2cm": cv[-1]["coverage@2cm"]}})
    (d / "episodes.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    rep = compare_report(str(d))
    h = {r["method"]: r for r in rep["headline"]["rows"]}
    assert h["nbv"]["privileged"] and not h["infogain"]["privileged"] and not h["novelty"]["privileged"]
    assert h["novelty"]["vs_ref"] == "reference" and h["infogain"]["vs_ref"].startswith("+0.060 (n=3")
    assert h["infogain"]["in_place"] == "3/6"
    assert "camera ≤ 6.0 m" in rep["markdown"] and "base ≤ 2.0 m" in rep["markdown"] and "| nbv | yes |" in rep["markdown"]
    assert rep["headline"]["equal_base_path_m"] == pytest.approx(4.0)


def test_benchmark_ablation_leaves_out_strategies_that_need_the_scan_volume():
    from lime_sim.selection import STRATEGIES
    from lime_sim.tasks.benchmark.evaluate import ablation_variants

    settings = {v["setting"] for v in ablation_variants(["lime"], 5, "mean")}
    assert {"selection novelty", "selection random", "selection first", "selection medoid"} <= settings
    assert "selection infogain" not in settings and "selection infogain_near" not in settings
    assert STRATEGIES.get("infogain").needs == ("scan_volume",) == STRATEGIES.get("infogain_near").needs
