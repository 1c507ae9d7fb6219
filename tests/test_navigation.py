"""Navigation: grid shortest walks, held-out episode sampling, SPL, and an oracle episode into another room."""

import numpy as np
import pytest

from lime_sim.tasks.navigation import (
    NavigationMetric,
    draw_episode,
    geodesic_from,
    heldout_episodes,
    nav_episode_config,
    region_near,
)
from lime_sim.world.occupancy import OccupancyGrid

SMALL = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}


def _grid(wall: bool) -> OccupancyGrid:
    occ = np.zeros((60, 100), dtype=bool)  # 5 m × 3 m at 5 cm
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    if wall:
        occ[:45, 50] = True  # a wall from the bottom, leaving a gap at the top
    return OccupancyGrid(0.0, 0.0, 0.05, occ)


def test_geodesic_straight_and_around_a_wall():
    free = geodesic_from(_grid(False), (0.5, 0.5), radius=0.2)
    c = free.occ.world_to_cell(np.array([[4.5, 0.5]]))[0]
    assert free.dist[c[1], c[0]] == pytest.approx(4.0, abs=0.06)
    walled = geodesic_from(_grid(True), (0.5, 0.5), radius=0.2)
    d = walled.dist[c[1], c[0]]
    # around the wall's end at y = 2.25 (+ radius): at least the two straight legs, at most 10 % more
    lower = 2 * np.hypot(2.0, 2.45 - 0.5)
    assert lower - 0.05 <= d <= 1.1 * lower
    assert np.isinf(walled.dist[walled.occ.occ]).all()  # never through occupied cells


def test_heldout_episodes_are_on_test_scenes_and_mid_distance():
    from lime_sim.world.splits import split_of

    eps = heldout_episodes(2, seed=0)
    for s, d in eps:
        assert split_of(s) == "test"
        assert 3.0 <= d["shortest_path_m"] <= 10.0
        assert d["threshold"] >= 0.8 - 1e-9 and d["threshold"] <= 1.2 + 1e-9
    cfg = nav_episode_config("apartment", *eps[0])
    from lime_sim.data.intents import HELDOUT_TEMPLATES

    heads = [t.split("{")[0] for t in HELDOUT_TEMPLATES["navigate"]["object"]]
    assert all(any(t.startswith(h) for h in heads) for t in cfg.intent.params["texts"])
    assert cfg.stop.stop_on_success and cfg.judge.name == "benchmark"


def test_spl_never_exceeds_one():
    m = NavigationMetric(shortest_path_m=5.0)
    m.path_m, m.success = 3.0, True  # walked less than the bound (the camera reaches ahead): capped
    assert m.value()["spl"] == 1.0
    m.path_m = 10.0
    assert m.value()["spl"] == pytest.approx(0.5)
    m.success = False
    assert m.value()["spl"] == 0.0


def test_oracle_reaches_a_target_in_another_room(tmp_path):
    from lime_sim.planning.checks import check_base_path
    from lime_sim.tasks.episode import run_episode
    from lime_sim.world.catalog import load_scene

    sc = load_scene("two_rooms")
    d = draw_episode(sc, np.random.default_rng(0), target="silver fridge")
    assert d["other_room"] and d["shortest_path_m"] > 3.0
    cfg = nav_episode_config("two_rooms", 0, d, "oracle", renderer="tiny", camera=SMALL, steps=4, gif=False)
    cfg = cfg.model_copy(update={"out_dir": str(tmp_path / "ep")})
    r = run_episode(cfg)
    assert r.status == "ok", r.error
    assert r.success, r.judge
    m = r.metrics
    assert 0.0 < m["spl"] <= 1.0
    assert m["collisions"] == 0
    assert m["nav_path_m"] >= 0.9 * d["shortest_path_m"]  # no walking through walls
    occ = sc.occupancy()
    import json

    steps = [json.loads(x) for x in (tmp_path / "ep" / "steps.jsonl").read_text().splitlines()]
    for s in steps:
        if len(s["base_path"]) > 1:  # executed base paths never cross an occupied cell (exact footprint check)
            ok, bad = check_base_path(occ, np.asarray(s["base_path"]), 1.2, 0.62)
            assert ok, bad
    mask = region_near(occ, sc.by_name("silver fridge").aabb, d["threshold"] + 0.75)
    assert mask.any()


def test_worker_processes_know_the_navigation_plugins():
    import subprocess
    import sys

    code = ("import lime_sim.tasks as T; assert 'navigation' in T.METRICS and 'team_scan_coverage' in T.JUDGES; "
            "print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip().endswith("ok"), out.stderr


# ------------------------------------------------------------------------------------ --backend (issue 9)
def test_navigation_configs_carry_the_backend():
    from lime_sim.tasks.multi import TeamConfig, team_nav_config
    from lime_sim.world.catalog import load_scene

    d = draw_episode(load_scene("two_rooms"), np.random.default_rng(0), target="silver fridge")
    assert nav_episode_config("two_rooms", 0, d).backend == "pybullet"
    cfg = nav_episode_config("two_rooms", 0, d, backend="sapien")
    assert cfg.backend == "sapien"
    with pytest.raises(ValueError, match=r"unknown backend 'sapen'; did you mean 'sapien'"):
        nav_episode_config("two_rooms", 0, d, backend="sapen")
    tc = team_nav_config("two_rooms", 0, "silver fridge", 2, "oracle", rounds=1, backend="sapien")
    assert [r.backend for r in tc.robots] == ["sapien", "sapien"]
    mixed = [tc.robots[0], tc.robots[1].model_copy(update={"backend": "pybullet"})]
    with pytest.raises(ValueError, match="one backend"):  # the robots of a team live in one world
        TeamConfig(robots=mixed)


def test_nav_run_config_carries_the_backend():
    from lime_sim.tasks.navigation import nav_run_config

    rc = nav_run_config(1, 0, "oracle", steps=2, backend="sapien")
    assert rc.episode.backend == "sapien"


@pytest.mark.parametrize("cmd", [["navigate", "--scene", "two_rooms", "--target", "silver fridge"], ["team"],
                                 ["demo", "navigate", "--policy", "oracle"]])
def test_cli_unknown_backend_is_a_usage_error(cmd):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    res = CliRunner().invoke(app, [*cmd, "--backend", "sapen"])
    assert res.exit_code == 2, res.output
    msg = " ".join(res.output.replace("│", " ").split())  # the error panel wraps long lines
    assert "unknown backend 'sapen'; did you mean 'sapien'?" in msg, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)  # no traceback


def test_sapien_oracle_navigation_episode(tmp_path):
    from sapien_guard import REASON

    if REASON is not None:
        pytest.skip(f"SAPIEN unavailable: {REASON}")
    from lime_sim.tasks.episode import _PROCESS, run_episode
    from lime_sim.world.catalog import load_scene

    d = draw_episode(load_scene("two_rooms"), np.random.default_rng(0), target="silver fridge")
    cfg = nav_episode_config("two_rooms", 0, d, "oracle", camera=SMALL, steps=2, gif=False, pictures=False,
                             backend="sapien")
    r = run_episode(cfg.model_copy(update={"out_dir": str(tmp_path / "ep")}))
    assert r.status == "ok", r.error
    assert _PROCESS["backend"].name == "sapien"
    assert r.metrics["collisions"] == 0
