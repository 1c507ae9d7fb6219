"""Multi-robot scenes: rectangle tests, planning around other robots, the doorway, one-robot teams, shared memory."""

import itertools

import numpy as np
import pytest

from lime_sim.planning.obstacles import RobotObstacles, oriented_rect, rects_overlap, swept_rects

SMALL = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}


def test_rect_overlap_agrees_with_the_grid():
    from lime_sim.planning.checks import footprint_collides
    from lime_sim.world.occupancy import OccupancyGrid

    rng = np.random.default_rng(0)
    occ = OccupancyGrid(-3.0, -3.0, 0.02, np.zeros((300, 300), dtype=bool))
    for _ in range(200):
        a = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), *rng.uniform(0.1, 0.6, 2)])
        b = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), *rng.uniform(0.1, 0.6, 2)])
        sat = bool(rects_overlap(a, b[None])[0])
        grid = RobotObstacles(b[None], margin=0.0).rasterize(occ)
        on_grid = footprint_collides(grid, a[0], a[1], a[2], 2 * a[3], 2 * a[4])
        if sat:  # the rasterised rectangle covers at least the rectangle: overlapping ones always hit
            assert on_grid
    r = oriented_rect(1.0, 2.0, np.pi / 2, -0.5, 1.0, -0.2, 0.2)
    assert r[:2] == pytest.approx([1.0, 2.25]) and r[3:] == pytest.approx([0.75, 0.2])


def test_base_planner_goes_around_another_robot_and_its_reservation():
    from lime_sim.planning import BasePlanner, PlanningConfig
    from lime_sim.planning.checks import densify_se2
    from lime_sim.world.occupancy import OccupancyGrid

    occ_a = np.zeros((80, 120), dtype=bool)
    occ_a[0, :] = occ_a[-1, :] = occ_a[:, 0] = occ_a[:, -1] = True
    occ = OccupancyGrid(0.0, 0.0, 0.05, occ_a)  # an empty 6 m × 4 m room
    other = oriented_rect(3.0, 2.0, 0.0, -0.6, 0.6, -0.31, 0.31)
    reserved = swept_rects(np.array([[3.0, 0.3, np.pi / 2], [3.0, 1.4, np.pi / 2]]), 1.2, 0.62)
    obs = RobotObstacles(np.vstack([other[None], reserved]), margin=0.05)
    bp = BasePlanner(occ, (1.2, 0.62), PlanningConfig(base_time_s=2.0), obstacles=obs)
    res = bp.plan((1.0, 2.0, 0.0), (5.0, 2.0, 0.0), seed=3)
    assert res.ok, res.status
    for x, y, yaw in densify_se2(res.path, 0.02, 0.05):
        assert obs.free(x, y, yaw, 1.2, 0.62)
    blocked = bp.plan((1.0, 2.0, 0.0), (3.0, 2.0, 0.0), seed=3)  # the goal is where the other robot stands
    assert blocked.status == "invalid_goal"


@pytest.fixture(scope="module")
def doorway_team(tmp_path_factory):
    from lime_sim.tasks.multi import run_team, team_nav_config

    tc = team_nav_config("two_rooms", 0, "silver fridge", 2, "oracle", rounds=3,
                         starts=[(1.2, 2.2, 0.0), (2.6, 3.2, 0.0)], renderer="tiny", camera=SMALL)
    # the test is about safety, not path quality: RRT-Connect finds the doorway fast (BIT* needs its full budget)
    fast = [r.model_copy(update={"planning": r.planning.model_copy(update={"base_planner": "RRTConnect", "base_time_s": 1.0, "arm_time_s": 0.7})})
            for r in tc.robots]
    tc = tc.model_copy(update={"robots": fast})
    out = str(tmp_path_factory.mktemp("team") / "doorway")
    return run_team(tc.model_copy(update={"out_dir": out})), out


def test_two_robots_through_one_doorway_never_overlap(doorway_team):
    import os

    res, out = doorway_team
    t = res["team"]
    assert t["status"] == "ok", t["error"]
    assert t["overlaps"] == 0 and t["robot_contacts"] == 0
    assert t["waypoints_checked"] > 50  # robots did move and were monitored
    assert all(r["metrics"]["collisions"] == 0 for r in res["robots"])
    # both went for the kitchen through the one door, one after the other: somebody got there
    assert t["success_any"]
    assert os.path.exists(os.path.join(out, "team_topdown.png"))


def test_one_robot_team_equals_a_single_episode():
    from lime_sim.tasks import Component, EpisodeConfig, StopConfig, run_episode
    from lime_sim.tasks.multi import TeamConfig, run_team
    from lime_sim.tasks.records import strip_timing

    ep = EpisodeConfig(scene="studio", renderer="tiny", camera=SMALL, stop=StopConfig(max_steps=2), n_samples=3,
                       recorders=[Component(name="steps")], run_seed=3)
    single = strip_timing(run_episode(ep).to_dict())
    team = run_team(TeamConfig(robots=[ep]))
    assert strip_timing(team["robots"][0]) == single


def test_cooperative_scan_shares_memory_and_tsdf():
    from lime_sim.tasks.multi import run_team, team_scan_config

    tc = team_scan_config("studio", 0, "teddy bear", 2, "oracle", rounds=2, renderer="tiny", camera=SMALL, samples=4, recon=False)
    res = run_team(tc)
    t = res["team"]
    assert t["status"] == "ok", t["error"]
    assert t["views"] == 2 * (2 + 1)  # one visited list: both robots' start views and steps
    cov = [p["coverage@2cm"] for p in res["curve"]]
    # TSDF coverage may dip a little when a later view revises surfaces; it grows overall
    assert all(b >= a - 0.02 for a, b in itertools.pairwise(cov)) and cov[-1] > cov[0]
    assert t["overlaps"] == 0 and t["robot_contacts"] == 0


def test_mixed_team_legged_robot_and_free_camera_keep_apart():
    from lime_sim.tasks.multi import run_team, team_scan_config

    tc = team_scan_config("studio", 0, "teddy bear", 2, "oracle", rounds=2, renderer="tiny", camera=SMALL, samples=4,
                          recon=False, embodiments=["legged_arm", "free_camera"])
    assert [r.embodiment for r in tc.robots] == ["legged_arm", "free_camera"]
    res = run_team(tc)
    t = res["team"]
    assert t["status"] == "ok", t["error"]
    assert t["overlaps"] == 0 and t["robot_contacts"] == 0
    assert res["curve"][-1]["coverage@2cm"] > res["curve"][0]["coverage@2cm"]


def test_mixed_team_legged_robot_and_fetch_keep_apart():
    import warnings

    from lime_sim.embodiment.fetch import FetchAssetsMissing, fetch_urdf_path

    try:
        fetch_urdf_path()
    except FetchAssetsMissing as e:  # the assets ship in mani-skill's wheel (the [sapien] extra)
        warnings.warn(f"legged+Fetch team test skipped: {e}", UserWarning, stacklevel=1)
        pytest.skip(f"Fetch assets unavailable: {e}")
    from lime_sim.tasks.multi import run_team, team_scan_config

    tc = team_scan_config("studio", 0, "teddy bear", 2, "oracle", rounds=2, renderer="tiny", camera=SMALL, samples=4,
                          recon=False, embodiments=["legged_arm", "fetch"])
    res = run_team(tc)
    t = res["team"]
    assert t["status"] == "ok", t["error"]
    assert t["overlaps"] == 0 and t["robot_contacts"] == 0 and t["waypoints_checked"] > 0
    assert all(r["metrics"]["collisions"] == 0 for r in res["robots"])


# ------------------------------------------------------------------------------------ team CLI: --robot, run folder
def _cli(args):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    return CliRunner().invoke(app, args)


def _flat(text: str) -> str:
    return " ".join(text.replace("│", " ").split())


def test_embodiments_cycle_over_the_robots():
    from lime_sim.tasks.multi import cycle_embodiments, team_nav_config

    assert cycle_embodiments(["legged_arm", "fetch"], 3) == ["legged_arm", "fetch", "legged_arm"]
    assert cycle_embodiments(None, 2) == ["legged_arm", "legged_arm"]
    tc = team_nav_config("two_rooms", 0, "silver fridge", 2, "oracle", rounds=1, embodiments=["legged_arm", "fetch"])
    assert [r.embodiment for r in tc.robots] == ["legged_arm", "fetch"]
    nav = [next(m for m in r.metrics if m.name == "navigation") for r in tc.robots]
    assert [tuple(m.params["footprint"]) for m in nav] == [(1.2, 0.62), (0.62, 0.62)]  # each robot's own shortest walk


def test_cli_team_robot_list_and_fresh_default_folders(tmp_path, monkeypatch):
    import lime_sim.tasks.multi as M

    seen = []

    def fake_run_team(tc):
        seen.append(tc)
        return {"team": {"status": "ok"}, "robots": [], "curve": []}

    monkeypatch.setattr(M, "run_team", fake_run_team)
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        res = _cli(["team", "--task", "scan", "--robots", "3", "--robot", "legged_arm,free_camera", "--rounds", "1",
                    "--policy", "oracle"])
        assert res.exit_code == 0, res.output
    assert [r.embodiment for r in seen[0].robots] == ["legged_arm", "free_camera", "legged_arm"]
    a, b = (tc.out_dir for tc in seen)
    assert a != b and all(d.startswith("runs/team-scan-") for d in (a, b))  # a rerun never lands in the same folder


@pytest.mark.parametrize("args,msg", [
    (["--robot", "legged_arm,fetsh"], "did you mean 'fetch'?"),
    (["--policy", "orcale"], "did you mean 'oracle'?"),
    (["--task", "navigate", "--target", "nope"], "no object named 'nope'"),
    (["--task", "dance"], "scan or navigate"),
    (["--robots", "7"], "1 to 6 robots"),
])
def test_cli_team_bad_input_is_a_usage_error(args, msg, tmp_path):
    res = _cli(["team", *args, "--out", str(tmp_path / "never")])
    assert res.exit_code == 2, res.output
    assert msg in _flat(res.output), res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert not (tmp_path / "never").exists()


def test_team_writes_a_run_folder_and_refuses_to_overwrite_it(doorway_team):
    """config.yaml (the TeamConfig), report.md (what ran, one row per robot, the picture), team.json; never overwritten."""
    import json
    import os

    import yaml

    from lime_sim.tasks.multi import TeamConfig, run_team

    res, out = doorway_team
    with open(os.path.join(out, "config.yaml")) as f:
        data = yaml.safe_load(f)
    assert data.pop("type") == "lime_sim.tasks.multi.TeamConfig"
    tc = TeamConfig.model_validate(data)  # the resolved TeamConfig, read back
    assert tc.rounds == 3 and [r.embodiment for r in tc.robots] == ["legged_arm", "legged_arm"] and tc.out_dir == out
    with open(os.path.join(out, "team.json")) as f:
        assert json.load(f)["team"]["overlaps"] == res["team"]["overlaps"]
    with open(os.path.join(out, "report.md")) as f:
        md = f.read()
    assert "# team-navigate: 2 robots on two_rooms" in md and "| SPL |" in md
    # navigation teams use navigation's strategy
    assert "| 0 | legged_arm | oracle / explore_then_mean |" in md and "| 1 | legged_arm | oracle / explore_then_mean |" in md
    assert "](team_topdown.png)" in md
    before = os.path.getmtime(os.path.join(out, "team.json"))
    with pytest.raises(FileExistsError, match="already holds a finished team run"):
        run_team(tc)  # refused before anything runs
    again = _cli(["team", "--task", "navigate", "--robots", "2", "--out", out])
    assert again.exit_code == 2, again.output
    assert "already holds a finished team run" in _flat(again.output)
    assert again.exception is None or isinstance(again.exception, SystemExit)
    assert os.path.getmtime(os.path.join(out, "team.json")) == before  # untouched


def test_rounds_to_coverage_counts_the_first_round_at_each_level():
    from lime_sim.tasks.multi import rounds_to_coverage

    a = [{"round": 0, "coverage@2cm": 0.5}, {"round": 1, "coverage@2cm": 0.85}, {"round": 2, "coverage@2cm": 0.93}]
    b = [{"round": 0, "coverage@2cm": 0.6}, {"round": 1, "coverage@2cm": 0.7}, {"round": 2, "coverage@2cm": 0.82}]
    s = rounds_to_coverage([a, b])
    assert s["n"] == 2 and s["to_80"] == 1.5 and s["n_80"] == 2 and s["to_90"] == 2.0 and s["n_90"] == 1
    assert abs(s["final"] - 0.875) < 1e-12
    assert rounds_to_coverage([b])["to_90"] is None


def test_escapable_drops_only_the_rectangles_a_robot_already_stands_in():
    """A robot standing in another's reservation could never plan (invalid_start); those rectangles are not
    obstacles for it, the others stay (hand-computed edge gaps against the 0.05 m robot gap)."""
    from lime_sim.tasks.multi import escapable

    here = np.array([0.0, 0.0, 0.0, 0.5, 0.25])  # 1 m × 0.5 m at the origin, facing +x
    R = np.array([[0.70, 0.0, 0.0, 0.1, 0.1],   # edge gap 0.10 m > 0.05: kept
                  [0.62, 0.0, 0.0, 0.1, 0.1],   # edge gap 0.02 m < 0.05: dropped
                  [0.0, 0.0, 0.3, 0.1, 0.1],    # inside it: dropped
                  [3.0, 3.0, 1.0, 0.4, 0.2]])   # far away: kept
    kept = escapable(R, here, 0.05)
    assert np.array_equal(kept, R[[0, 3]])
    assert np.array_equal(escapable(R, here, 0.0), R[[0, 1, 3]])  # without the gap the 0.02 m one is clear
    assert escapable(np.zeros((0, 5)), here, 0.05).shape == (0, 5)


def test_a_goal_stance_inside_another_robot_is_not_feasible(studio_scene, studio_backend):
    """The feasibility filter sees another robot like a wall: a sample whose stance overlaps it is passed over
    (the base planner would refuse it with invalid_goal); alone, the same solution is untouched."""
    from types import SimpleNamespace

    from lime_sim.embodiment import make_robot
    from lime_sim.planning import PlanningConfig
    from lime_sim.tasks.planning_bridge import clear_of_others

    sp = studio_scene.spec.robots[0]
    robot = make_robot("legged_arm", studio_backend, studio_scene, sp.pose[0], sp.pose[1], np.deg2rad(sp.pose[2]))
    try:
        st = robot.state
        fwd = np.array([np.cos(st.yaw), np.sin(st.yaw)])
        moved = False
        for d in (1.0, 0.8, 0.6, -0.8):
            goal = st.copy()
            goal.x, goal.y = float(st.x + d * fwd[0]), float(st.y + d * fwd[1])
            sol = robot.solve(robot.camera_pose(goal), hint=st)
            if sol.collision_free and np.hypot(sol.state.x - st.x, sol.state.y - st.y) > 0.1:
                moved = True
                break
        assert moved, "no walkable goal in front of the studio spawn"
        g = sol.state
        there = RobotObstacles(oriented_rect(g.x, g.y, g.yaw, -0.6, 0.6, -0.31, 0.31)[None], margin=0.05)
        far = RobotObstacles(oriented_rect(g.x + 20.0, g.y, 0.0, -0.6, 0.6, -0.31, 0.31)[None], margin=0.05)
        cfg = PlanningConfig()
        blocked = clear_of_others(SimpleNamespace(robot=robot, obstacles=lambda: there), sol, cfg)
        assert not blocked.collision_free and "another robot" in blocked.reason
        assert clear_of_others(SimpleNamespace(robot=robot, obstacles=lambda: far), sol, cfg) is sol
        assert clear_of_others(SimpleNamespace(robot=robot, obstacles=None), sol, cfg) is sol
        # an arm-only goal keeps the stance the robot already has: never refused for the robot's own place
        from lime_sim.planning import motion_planner

        here = RobotObstacles(oriented_rect(st.x, st.y, st.yaw, -0.6, 0.6, -0.31, 0.31)[None], margin=0.05)
        arm_only = st.copy()
        arm_only.arm = np.asarray(st.arm) + 0.1
        assert motion_planner(robot, cfg, obstacles=here).goal_clear_of_others(st, arm_only)
        assert not motion_planner(robot, cfg, obstacles=there).goal_clear_of_others(st, g)
    finally:
        studio_backend.remove_robot(robot.handle)  # the backend is shared by the session's tests


def test_team_summary_is_a_few_lines_from_team_json():
    from lime_sim.cli.navigate import _team_summary

    t = {"robots": 2, "status": "ok", "error": None, "overlaps": 0, "robot_contacts": 1, "views": 18,
         "final": {"round": 8, "views": 18, "success": [True, False], "coverage@2cm": 0.91234},
         "success_any": True, "success_all": False}
    assert _team_summary(t).splitlines() == [
        "status ok · 2 robots · 8 rounds, 18 views · footprint overlaps 0, robot contacts 1",
        "  success: robot 0 yes, robot 1 no",
        "  coverage@2cm: 0.912",
        "  the team: a success yes, every robot no",
    ]
    assert _team_summary({"status": "failed", "error": "no stance"}).startswith("status failed: no stance · ? robots")
