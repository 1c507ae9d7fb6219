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
    from lime_sim.language.intents import HELDOUT_TEMPLATES

    heads = [t.split("{")[0] for t in HELDOUT_TEMPLATES["navigate"]["object"]]
    assert all(any(t.startswith(h) for h in heads) for t in cfg.intent.params["texts"])
    # the robot's own stop ends an episode; the judge only scores
    assert cfg.stop.name == "nav_own" and not cfg.stop.stop_on_success and cfg.judge.name == "benchmark"


def test_spl_never_exceeds_one():
    m = NavigationMetric(shortest_path_m=5.0)
    m.path_m, m.final_success = 3.0, True  # walked less than the bound (the camera reaches ahead): capped
    assert m.value()["spl"] == 1.0
    m.path_m = 10.0
    assert m.value()["spl"] == pytest.approx(0.5)
    m.final_success = False  # the frame it stopped in is not a success
    assert m.value()["spl"] == 0.0


@pytest.mark.slow  # about 16 s; the pinned navigation reference run walks the oracle to other rooms in the default suite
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


@pytest.mark.slow  # about 17 s; the SAPIEN backend keeps its other tests in the default suite
def test_sapien_oracle_navigation_episode(tmp_path):
    from sapien_guard import REASON

    if REASON is not None:
        pytest.skip(f"SAPIEN unavailable: {REASON}")
    from lime_sim.tasks.episode import Worker, run_episode
    from lime_sim.world.catalog import load_scene

    d = draw_episode(load_scene("two_rooms"), np.random.default_rng(0), target="silver fridge")
    cfg = nav_episode_config("two_rooms", 0, d, "oracle", camera=SMALL, steps=2, gif=False, pictures=False,
                             backend="sapien")
    with Worker() as worker:
        r = run_episode(cfg.model_copy(update={"out_dir": str(tmp_path / "ep")}), worker=worker)
        assert worker.backend_name == "sapien"
    assert r.status == "ok", r.error
    assert r.metrics["collisions"] == 0


# ------------------------------------------------------------------------------------ embodiments, --robot, --resume, bad input
def _fetch_or_skip():
    import warnings

    from lime_sim.embodiment.fetch import FetchAssetsMissing, fetch_urdf_path

    try:
        return fetch_urdf_path()
    except FetchAssetsMissing as e:  # the assets ship in mani-skill's wheel (the [sapien] extra)
        warnings.warn(f"Fetch navigation test skipped: {e}", UserWarning, stacklevel=2)
        pytest.skip(f"Fetch assets unavailable: {e}")


def _cli(args, **kw):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    return CliRunner().invoke(app, args, **kw)


def _flat(text: str) -> str:
    return " ".join(text.replace("│", " ").split())  # the error panel wraps long lines


def test_nav_bodies_follow_the_embodiments():
    from lime_sim.embodiment.fetch import FetchSolverConfig
    from lime_sim.embodiment.free_camera import CLEARANCE
    from lime_sim.embodiment.legged_arm_model import LeggedArmParams
    from lime_sim.tasks.navigation import nav_body

    bx, by, _ = LeggedArmParams().body_size  # LeggedArm.footprint: the body plus the legs
    assert nav_body("legged_arm").footprint == pytest.approx((bx + 0.1, by + 0.12))
    assert nav_body("fetch").footprint == FetchSolverConfig().footprint  # what Fetch's base planner plans with
    assert nav_body("free_camera").radius == pytest.approx(CLEARANCE)
    with pytest.raises(ValueError, match="did you mean 'fetch'"):
        nav_body("fetsh")
    # Fetch's reach: the head camera's optical frame ahead of the base centre (mani-skill's URDF)
    from lime_sim.embodiment.fetch import CAMERA_LINK, _chain, chain_fk

    p = chain_fk(_chain(_fetch_or_skip(), CAMERA_LINK), {"head_pan_joint": 0.0, "head_tilt_joint": 0.0})[:3, 3]
    assert nav_body("fetch").reach_m == pytest.approx(float(p[0]), abs=0.02)


def test_draw_episode_per_embodiment():
    from lime_sim.world.catalog import load_scene

    sc = load_scene("two_rooms")
    legged = draw_episode(sc, np.random.default_rng(0), target="silver fridge")
    fetch = draw_episode(sc, np.random.default_rng(0), target="silver fridge", embodiment="fetch")
    assert legged["embodiment"] == "legged_arm" and fetch["embodiment"] == "fetch"
    # the head camera reaches 0.16 m ahead, the arm 0.75 m: Fetch's shortest walk is longer
    assert fetch["shortest_path_m"] > legged["shortest_path_m"] + 0.3
    cfg = nav_episode_config("two_rooms", 0, fetch)
    assert cfg.embodiment == "fetch"
    nav = next(m for m in cfg.metrics if m.name == "navigation")
    assert tuple(nav.params["footprint"]) == (0.62, 0.62)
    with pytest.raises(ValueError, match="drawn for 'fetch'"):
        nav_episode_config("two_rooms", 0, fetch, embodiment="legged_arm")


def test_cli_fetch_oracle_episode_and_resume(tmp_path):
    """One tiny Fetch oracle episode through the CLI; reusing --out is a clean error; --resume finishes it."""
    import json

    import yaml

    from lime_sim.planning.checks import check_base_path
    from lime_sim.world.catalog import load_scene

    _fetch_or_skip()
    out = str(tmp_path / "nav")
    args = ["navigate", "--scene", "two_rooms", "--target", "silver fridge", "--robot", "fetch", "--policy", "oracle",
            "--steps", "2", "--small", "--renderer", "tiny", "--quiet", "--out", out]
    res = _cli(args)
    assert res.exit_code == 0, res.output
    with open(f"{out}/config.yaml") as f:
        assert yaml.safe_load(f)["episode"]["embodiment"] == "fetch"
    rec = json.loads(open(f"{out}/episodes.jsonl").readline())  # noqa: SIM115
    assert rec["status"] == "ok", rec["error"]
    assert rec["success"], rec["judge"]
    m = rec["metrics"]
    assert 0.0 < m["spl"] <= 1.0 and m["collisions"] == 0 and m["min_base_clearance_m"] >= 0.0
    occ = load_scene("two_rooms").occupancy()
    steps = [json.loads(x) for x in open(f"{out}/episodes/ep_00000/steps.jsonl").read().splitlines()]  # noqa: SIM115
    walked = [s for s in steps if len(s["base_path"]) > 1]
    assert walked
    for s in walked:  # Fetch's base path, checked with Fetch's footprint (the base planner's)
        ok, bad = check_base_path(occ, np.asarray(s["base_path"]), 0.62, 0.62)
        assert ok, bad
    again = _cli(args)
    assert again.exit_code == 2, again.output
    assert f"use --resume {out}" in _flat(again.output) and "Traceback" not in again.output
    assert again.exception is None or isinstance(again.exception, SystemExit)
    resumed = _cli(["navigate", "--resume", out, "--quiet"])
    assert resumed.exit_code == 0, resumed.output
    assert len(open(f"{out}/episodes.jsonl").read().splitlines()) == 1  # noqa: SIM115  (nothing re-run, no duplicate)


def test_cli_navigation_table_resumes_per_policy(tmp_path, monkeypatch):
    """An interrupted --episodes table continues with --resume: finished episodes are kept, the rest run."""
    import json

    import lime_sim.tasks.episode as E
    from lime_sim.tasks.records import EpisodeResult

    calls: list[tuple[str, int]] = []

    def fake_run_episode(cfg, progress=False, worker=None):
        calls.append((cfg.policy.name, cfg.episode_id))
        if len(calls) == 3:
            raise KeyboardInterrupt  # the table is interrupted in the second policy's first episode
        return EpisodeResult(cfg.episode_id, cfg.task, cfg.scene, cfg.scene_seed, cfg.policy.name, cfg.strategy.name, "go",
                             "ok", success=True, steps=1, metrics={"spl": 0.5, "base_path_m": 4.0, "shortest_path_m": 3.0,
                                                                   "planning_total_ms": 10.0, "collisions": 0,
                                                                   "min_clearance_m": 0.3, "min_base_clearance_m": 0.1})

    monkeypatch.setattr(E, "run_episode", fake_run_episode)
    out = str(tmp_path / "table")
    args = ["navigate", "--episodes", "2", "--policy", "oracle,random", "--steps", "1", "--small", "--quiet", "--out", out]
    res = _cli(args)
    assert res.exit_code != 0 and not (tmp_path / "table" / "navigation.md").exists()
    assert calls == [("oracle", 0), ("oracle", 1), ("random", 0)]
    again = _cli(args)  # the folder holds a table: a clean error pointing at --resume
    assert again.exit_code == 2 and f"--resume {out}" in _flat(again.output), again.output
    calls.clear()
    resumed = _cli(["navigate", "--resume", out, "--quiet"])
    assert resumed.exit_code == 0, resumed.output
    assert calls == [("random", 0), ("random", 1)]  # oracle's finished episodes are not run again
    rows = json.loads((tmp_path / "table" / "navigation.json").read_text())
    assert rows["oracle"]["episodes"] == rows["random"]["episodes"] == 2
    assert "| oracle |" in resumed.output and "| random |" in resumed.output


@pytest.mark.parametrize("args,hint,msg", [
    (["--scene", "two_rooms", "--target", "nope"], "--target", "no object named 'nope' in scene 'two_rooms'"),
    (["--scene", "two_rooms", "--target", "silver fridg"], "--target", "did you mean 'silver fridge'?"),
    (["--scene", "two_rooms", "--target", "silver fridge", "--start", "1,2"], "--start", "give x,y,yaw"),
    (["--scene", "two_rooms", "--target", "silver fridge", "--start", "a,b,c"], "--start", "give x,y,yaw"),
    (["--scene", "two_rooms", "--target", "silver fridge", "--policy", "orcale"], "--policy", "did you mean 'oracle'?"),
    (["--episodes", "3", "--policy", "oracle,rnd"], "--policy", "unknown policy 'rnd'"),
    (["--scene", "two_rooms", "--target", "silver fridge", "--strategy", "meen"], "--strategy", "did you mean 'mean'?"),
    (["--scene", "two_rooms", "--target", "silver fridge", "--robot", "fetsh"], "--robot", "did you mean 'fetch'?"),
    (["--scene", "tworooms", "--target", "silver fridge"], "--scene", "did you mean 'two_rooms'?"),
    (["--resume", "no/such/folder"], "--resume", "neither a navigation table"),
    (["--episodes", "3", "--split", "bench"], "--split", "test, val or train split"),
])
def test_cli_navigate_bad_input_is_a_usage_error(args, hint, msg, tmp_path):
    res = _cli(["navigate", *args, "--out", str(tmp_path / "never")])
    assert res.exit_code == 2, res.output
    text = _flat(res.output)
    assert hint in text and msg in text, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)  # no traceback
    assert not (tmp_path / "never").exists()  # rejected before anything ran


def test_cli_target_list_names_a_few_objects():
    res = _cli(["navigate", "--scene", "two_rooms", "--target", "nope"])
    assert res.exit_code == 2
    assert "silver fridge" in _flat(res.output) and "blue sofa" in _flat(res.output)  # valid names to choose from


def test_cli_demo_navigate_validates_policy_and_robot():
    for args, msg in ((["--policy", "orcale"], "did you mean 'oracle'?"), (["--policy", "oracle", "--robot", "fetsh"],
                                                                            "did you mean 'fetch'?")):
        res = _cli(["demo", "navigate", *args])
        assert res.exit_code == 2 and msg in _flat(res.output), res.output


def test_demo_navigate_says_truthfully_whether_lime_reached_the_fridge(tmp_path):
    """The navigation demo runs the default LIME checkpoint and says whether it arrived, as its record says (v11
    reached the fridge in this episode; v12 stops short of it, and the demo says so)."""
    import json

    res = _cli(["demo", "navigate", "--out", str(tmp_path / "default"), "--quiet"])
    assert res.exit_code == 0, res.output
    rec = json.loads((tmp_path / "default" / "episodes.jsonl").read_text().splitlines()[0])
    assert rec["policy"] == "lime"
    said = "lime reached the silver fridge in" in _flat(res.output)
    assert said == bool(rec["success"]), res.output
    assert said or "lime did not reach the silver fridge" in _flat(res.output)


def test_val_episodes_are_other_scenes_than_the_test_episodes():
    """Strategies and checkpoints are chosen on val episodes (``--split val``): never the test episodes' scenes."""
    from lime_sim.tasks.navigation import heldout_episodes, nav_run_config
    from lime_sim.world.splits import split_of

    val = heldout_episodes(2, seed=7, split="val", offset=600)
    test = heldout_episodes(2, seed=7)
    assert all(split_of(s) == "val" and s >= 5600 for s, _ in val)
    assert all(split_of(s) == "test" for s, _ in test)
    rc = nav_run_config(2, seed=7, split="val", split_offset=600, pictures=False)
    assert [o["scene_seed"] for o in rc.overrides] == [s for s, _ in val]
    with pytest.raises(ValueError, match="test, val, train split"):
        nav_run_config(2, split="bench")  # the benchmark's scenes are never navigation episodes
    # train: rollouts for DAgger (lime-sim mine --rollouts), on train scenes only
    tr = nav_run_config(1, seed=7, split="train", split_offset=2400, pictures=False)
    assert all(split_of(o["scene_seed"]) == "train" for o in tr.overrides)
