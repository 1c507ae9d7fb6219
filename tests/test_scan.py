import json
import os

import numpy as np
import pytest
import yaml
from conftest import run_scan_episode
from typer.testing import CliRunner

from lime_sim.cli.main import app
from lime_sim.selection import SelectionContext, make_strategy
from lime_sim.tasks.runs import RunConfig, run
from lime_sim.tasks.scan import scan_episode_config, views_to


def test_novelty_never_repeats_a_visited_view():
    from lime_sim.geometry import camera_pose

    visited = [camera_pose([0, 0, 1.5], yaw=0.0), camera_pose([1, 0, 1.5], yaw=1.0)]
    samples = np.stack([visited[0], visited[1], camera_pose([0.2, 0.1, 1.5], yaw=0.1), camera_pose([2, 2, 1.2], yaw=2.5)])
    ranked = make_strategy("novelty").rank(samples, SelectionContext(visited[-1], visited, np.random.default_rng(0)))
    assert ranked[0].index == 3
    assert ranked[-1].index in (0, 1)


def test_views_to_coverage_level():
    curve = [{"view": 1, "coverage@2cm": 0.3, "camera_path_m": 0, "cum_cost": 0},
             {"view": 2, "coverage@2cm": 0.85, "camera_path_m": 1.5, "cum_cost": 9},
             {"view": 3, "coverage@2cm": 0.95, "camera_path_m": 2.5, "cum_cost": 15}]
    assert views_to(curve, 0.8) == {"views": 2, "camera_path_m": 1.5, "cum_cost": 9}
    assert views_to(curve, 0.9)["views"] == 3
    assert views_to(curve, 0.99) is None


def test_scan_with_nbv_builds_a_reconstruction(tmp_path):
    cfg = scan_episode_config("studio", 0, "teddy bear", "nbv", None, "first", views=3, samples=2, gif=False)
    d, rec, m = run_scan_episode(cfg, str(tmp_path / "scan"))
    cov = [p["coverage@2cm"] for p in m["curve"]]
    assert len(cov) == 3 and cov[0] > 0.1 and cov[-1] > cov[0]  # coverage grows with views
    assert rec["metrics"]["collisions"] == 0
    assert "cost_to_80" in rec["metrics"] and "cost_to_90" in rec["metrics"]
    # per-step times for `perf scan` (median, p90, mean) over the 2 steps after the start view
    assert m["step_ms"]["n"] == 2 and 0 < m["step_ms"]["median"] <= m["step_ms"]["p90"]
    # export round trip through the CLI
    r = CliRunner().invoke(app, ["export", d, "--format", "pcd", "--out", str(tmp_path / "c.pcd")])
    assert r.exit_code == 0, r.output
    from lime_sim.recon import read_point_cloud

    n = len(read_point_cloud(os.path.join(d, "episodes", "ep_00000", "recon", "cloud.ply"))[0])
    assert f"{n} points" in r.output and n > 1000
    bad = CliRunner().invoke(app, ["export", str(tmp_path), "--format", "ply"])
    assert bad.exit_code != 0 and "not found" in bad.output


def test_unreachable_target_is_a_recorded_failure(tmp_path):
    from lime_sim.world import parse_scene

    spec = parse_scene({
        "name": "tall", "rooms": [{"name": "r", "footprint": [0, 0, 5, 4], "height": 2.8}],
        "objects": [{"name": "tall shelf", "category": "shelf", "color": "wood", "placement": "wall", "room": "r",
                     "wall": "north", "along": 2.5, "size": [0.35, 0.9, 2.45]},
                    {"name": "bunny", "category": "bunny", "color": "white", "placement": "top", "support": "tall shelf"}],
    })
    p = tmp_path / "tall.yaml"
    p.write_text(spec.to_yaml())
    cfg = scan_episode_config(str(p), 0, "bunny", "orbit", None, "first", views=3, samples=2, gif=False)
    d = run(RunConfig(task="scan", episodes=1, episode=cfg), out=str(tmp_path / "run"), quiet=True)
    rec = json.loads(open(os.path.join(d, "episodes.jsonl")).readline())  # noqa: SIM115
    assert rec["status"] == "ok", rec.get("error")
    steps = [json.loads(line) for line in open(os.path.join(d, "episodes", "ep_00000", "steps.jsonl"))]  # noqa: SIM115
    # the orbit views sit above the ceiling's reach: every step is clipped or could not be planned
    assert all(s["clipped"] or s["planner_status"] != "ok" for s in steps)
    assert any(a["solve"]["reason"] for s in steps for a in s["attempts"])


def test_quick_strategy_comparison_cli(tmp_path):
    # ~20 s on the shared 2-core machine: 2 strategies × 1 object × 1 seed, 3 views, 3 samples
    r = CliRunner().invoke(app, ["compare", "--strategies", "novelty,first", "--policy", "orbit", "--views", "3", "--samples", "3",
                                 "--seeds", "0", "--anchors", "", "--out", str(tmp_path / "cmp"), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "| novelty | 1 | 0 |" in r.output and "| first | 1 | 0 |" in r.output  # method, episodes, errors
    assert "| errors |" in r.output and "| cost_to_80 | cost_to_90 |" in r.output
    assert os.path.exists(tmp_path / "cmp" / "coverage_vs_views.png")


def test_compare_report_counts_errors_and_motion_cost(tmp_path):
    from lime_sim.tasks.compare import compare_report, compare_run_config

    rc = compare_run_config(["novelty", "first"], ["teddy bear"], [0, 1], anchors=())
    d = tmp_path / "cmp"
    d.mkdir()
    (d / "config.yaml").write_text(yaml.safe_dump(rc.model_dump(mode="json")))
    curve = [{"view": 1, "coverage@2cm": 0.5, "camera_path_m": 0.0, "cum_cost": 0.0},
             {"view": 2, "coverage@2cm": 0.85, "camera_path_m": 1.0, "cum_cost": 7.0}]
    lines = []
    for i, ov in enumerate(rc.overrides):
        method = ov["labels"]["method"]
        if method == "first" or i == 1:  # first: both seeds failed; novelty: seed 1 failed
            lines.append({"episode_id": i, "status": "error", "metrics": {}, "error": "NoStanceError: no free stance\nTraceback"})
            continue
        rdir = d / "episodes" / f"ep_{i:05d}" / "recon"
        rdir.mkdir(parents=True)
        (rdir / "metrics.json").write_text(json.dumps({"curve": curve, "to_80": views_to(curve, 0.8), "to_90": None}))
        lines.append({"episode_id": i, "status": "ok", "metrics": {"coverage@2cm": 0.85, "views_to_80": 2, "path_to_80_m": 1.0}})
    (d / "episodes.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    rep = compare_report(str(d))
    rows = {r["method"]: r for r in rep["rows"]}
    assert (rows["novelty"]["episodes"], rows["novelty"]["errors"]) == (1, 1)
    assert (rows["first"]["episodes"], rows["first"]["errors"]) == (0, 2)  # all failed: still a row
    assert rows["novelty"]["cost_to_80"] == "7.00 ± 0.00"  # from the recon summary (runs without the metric)
    assert rows["novelty"]["cost_to_90"] == "–" and rows["first"]["coverage@2cm"] == "–"
    assert rows["first"]["first_error"] == "NoStanceError: no free stance"
    assert "- first: 2 failed; episode 2: NoStanceError: no free stance" in rep["markdown"]
    assert (rep["errors"], rep["finished"]) == (3, 1)


def test_no_stance_is_a_recorded_failure_in_multi_episode_runs(tmp_path):
    from lime_sim.tasks.scan import NoStanceError
    from lime_sim.world import parse_scene

    spec = parse_scene({"name": "closet", "rooms": [{"name": "r", "footprint": [0, 0, 1.5, 1.5], "height": 2.5}],
                        "objects": [{"name": "duck", "category": "rubber duck", "color": "yellow", "placement": "floor",
                                     "position": [0.75, 0.75]}]})
    p = tmp_path / "closet.yaml"
    p.write_text(spec.to_yaml())
    with pytest.raises(NoStanceError, match="no free stance for the robot near 'duck' in scene 'closet'"):
        scan_episode_config(str(p), 0, "duck", "orbit", None, "first", views=2, samples=1, gif=False)
    cfg = scan_episode_config(str(p), 0, "duck", "orbit", None, "first", views=2, samples=1, gif=False, no_stance="record")
    d = run(RunConfig(task="scan", episodes=1, episode=cfg), out=str(tmp_path / "run"), quiet=True)
    rec = json.loads(open(os.path.join(d, "episodes.jsonl")).readline())  # noqa: SIM115
    assert rec["status"] == "error" and rec["error"].startswith("NoStanceError: no free stance")


def test_region_mask_windowed_equals_the_whole_image_back_projection():
    """The crop-box mask back-projects only the rectangle the box projects into; it must equal the mask of every
    pixel back-projected (random boxes, views and depth maps, the box in view, partly or behind the camera)."""
    from types import SimpleNamespace

    from lime_sim.geometry.camera import backproject
    from lime_sim.geometry.se3 import camera_pose, look_at
    from lime_sim.tasks.scan import _region_mask

    def every_pixel(obs, lo, hi):
        pts = backproject(obs.depth, obs.K, obs.T_world_cam)
        valid = np.isfinite(obs.depth) & (obs.depth > 0)
        m = np.zeros(obs.depth.size, bool)
        m[np.flatnonzero(valid.ravel())] = np.all((pts >= lo) & (pts <= hi), axis=1)
        return m.reshape(obs.depth.shape)

    rng = np.random.default_rng(0)
    K = np.array([[300.0, 0, 319.5], [0, 300, 179.5], [0, 0, 1]])
    inside = 0
    for t in range(60):
        lo = rng.uniform(-0.3, 0, 3)
        hi = lo + rng.uniform(0.1, 0.6, 3)
        eye = rng.uniform(-2, 2, 3)
        T = look_at(eye, (lo + hi) / 2 + rng.normal(0, 0.3, 3)) if t % 2 == 0 else \
            camera_pose(eye, rng.uniform(-np.pi, np.pi), rng.uniform(-1, 1))
        depth = rng.uniform(0.1, 5, (90, 160))
        depth[rng.random(depth.shape) < 0.1] = 0
        obs = SimpleNamespace(depth=depth, K=K / np.array([[4], [4], [1]]), T_world_cam=T)
        want = every_pixel(obs, lo, hi)
        assert np.array_equal(_region_mask(obs, lo, hi), want)
        inside += int(want.sum())
    assert inside > 100  # the comparison saw boxes in view
