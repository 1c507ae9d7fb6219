import json
import os

import numpy as np
import pytest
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
    d = run(RunConfig(task="scan", episodes=1, episode=cfg), out=str(tmp_path / "scan"), quiet=True)
    rec = json.loads(open(os.path.join(d, "episodes.jsonl")).readline())  # noqa: SIM115
    assert rec["status"] == "ok", rec.get("error")
    with open(os.path.join(d, "episodes", "ep_00000", "recon", "metrics.json")) as f:
        m = json.load(f)
    cov = [p["coverage@2cm"] for p in m["curve"]]
    assert len(cov) == 3 and cov[0] > 0.1 and cov[-1] > cov[0]  # coverage grows with views
    assert rec["metrics"]["collisions"] == 0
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


@pytest.mark.slow
def test_quick_strategy_comparison_cli(tmp_path):
    r = CliRunner().invoke(app, ["compare", "--strategies", "novelty,first", "--policy", "orbit", "--views", "3", "--samples", "3",
                                 "--seeds", "0", "--anchors", "", "--out", str(tmp_path / "cmp"), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "| novelty |" in r.output and "| first |" in r.output
    assert os.path.exists(tmp_path / "cmp" / "coverage_vs_views.png")
