import dataclasses

import numpy as np
import pytest

from lime_sim.perf.planning import random_arm_config, random_base_pose
from lime_sim.planning import ArmPlanner, BasePlanner, CameraPlanner, PlanningConfig, plan_motion
from lime_sim.planning.checks import check_arm_path, densify_se2, footprint_cells, robot_state_collides


@pytest.fixture(scope="module")
def apartment():
    from lime_sim.embodiment import make_robot
    from lime_sim.world.backend import make_backend
    from lime_sim.world.catalog import load_scene

    sc = load_scene("apartment", 0)
    be = make_backend("pybullet", renderer="tiny")
    be.load_scene(sc)
    sp = sc.spec.robots[0]
    robot = make_robot("legged_arm", be, sc, sp.pose[0], sp.pose[1], np.deg2rad(sp.pose[2]))
    yield sc, be, robot
    be.close()


def test_footprint_cells_exact_on_a_tiny_grid():
    from lime_sim.world.occupancy import OccupancyGrid

    occ = OccupancyGrid(0.0, 0.0, 0.1, np.zeros((10, 10), dtype=bool))
    cells = {tuple(c) for c in footprint_cells(occ, 0.5, 0.5, 0.0, 0.2, 0.2)}
    assert cells == {(4, 4), (4, 5), (5, 4), (5, 5)}  # a 0.2 m square centred on a grid corner
    cells = {tuple(c) for c in footprint_cells(occ, 0.55, 0.55, np.pi / 4, 0.05, 0.05)}
    assert cells == {(5, 5)}


def test_base_paths_never_cross_an_obstacle_cell(apartment):
    sc, _, robot = apartment
    occ = sc.occupancy()
    bp = BasePlanner(occ, robot.footprint, PlanningConfig())
    rng = np.random.default_rng(1)
    n_ok = 0
    for k in range(8):
        i, j = rng.choice(len(sc.rooms), 2, replace=False)
        a, b = random_base_pose(bp, sc.rooms[i], rng), random_base_pose(bp, sc.rooms[j], rng)
        r = bp.plan(a, b, seed=k)
        assert r.status in ("exact", "timeout", "recheck_failed")
        if not r.ok:
            continue
        n_ok += 1
        np.testing.assert_allclose(r.path[0], a)
        np.testing.assert_allclose(r.path[-1], b)
        # the independent exact check, here directly: no cell under the true footprint is occupied
        for x, y, yaw in densify_se2(r.path, 0.02, 0.05):
            cells = footprint_cells(occ, x, y, yaw, *robot.footprint)
            assert not occ.occ[cells[:, 1], cells[:, 0]].any()
    assert n_ok >= 7


def test_base_plan_reports_invalid_goal(apartment):
    sc, _, robot = apartment
    bp = BasePlanner(sc.occupancy(), robot.footprint)
    wall = sc.by_name(next(i.name for i in sc.instances if i.category == "wall"))
    c = wall.center
    r = bp.plan((robot.state.x, robot.state.y, robot.state.yaw), (float(c[0]), float(c[1]), 0.0))
    assert r.status == "invalid_goal" and not r.ok


def test_base_planning_is_seeded(apartment):
    sc, _, robot = apartment
    bp = BasePlanner(sc.occupancy(), robot.footprint)
    rng = np.random.default_rng(5)
    a, b = random_base_pose(bp, sc.rooms[0], rng), random_base_pose(bp, sc.rooms[1], rng)
    p1, p2 = bp.plan(a, b, seed=3).path, bp.plan(a, b, seed=3).path
    np.testing.assert_array_equal(p1, p2)


def test_arm_paths_never_collide(apartment):
    _, _, robot = apartment
    ap = ArmPlanner(robot, PlanningConfig())
    body = robot.state
    rng = np.random.default_rng(2)
    for k in range(4):
        a, b = random_arm_config(robot, body, rng), random_arm_config(robot, body, rng)
        r = ap.plan(body, a, b, seed=k)
        assert r.ok, r.status
        ok, _ = check_arm_path(robot, body, r.path, step=0.04)
        assert ok


def test_arm_planner_takes_the_free_straight_line_and_plans_round_a_blocked_one(apartment):
    _, _, robot = apartment
    from lime_sim.planning.planners import _line_free

    body = robot.state
    valid = lambda q: not robot.in_collision(dataclasses.replace(body, arm=np.asarray(q, float)))  # noqa: E731
    rng = np.random.default_rng(7)
    direct = planned = 0
    for k in range(12):
        a, b = random_arm_config(robot, body, rng), random_arm_config(robot, body, rng)
        r = ArmPlanner(robot, PlanningConfig()).plan(body, a, b, seed=k)
        assert r.ok, r.status
        free = _line_free(valid, a, b, PlanningConfig().arm_step_rad)
        assert r.info.get("direct", False) == free  # the line when it is free, OMPL only when it is not
        if free:
            direct += 1
            assert len(r.path) == 2
        else:
            planned += 1
        assert check_arm_path(robot, body, r.path, step=0.04)[0]
        # with the shortcut off, OMPL plans every pair, and the free line's outcome is the same straight move
        off = ArmPlanner(robot, PlanningConfig(arm_direct_first=False)).plan(body, a, b, seed=k)
        assert off.ok and "direct" not in off.info
    assert direct > 0


def test_free_camera_path_keeps_clearance(apartment):
    sc = apartment[0]
    from lime_sim.geometry.se3 import camera_pose
    from lime_sim.planning.planners import _subdivide

    cp = CameraPlanner(sc, PlanningConfig(camera_time_s=8.0))
    rng = np.random.default_rng(4)
    pts = []
    while len(pts) < 2:
        r = sc.rooms[len(pts)]
        x0, y0, x1, y1 = r.footprint
        p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(1.2, 1.8)])
        if cp.valid(p):
            pts.append(p)
    res = cp.plan(camera_pose(pts[0], 0.0), camera_pose(pts[1], 1.0), seed=0)
    assert res.ok, res.status
    dense = _subdivide(res.path[:, :3, 3], 0.01)
    assert sc.clearance(dense).min() >= 0.15 - 0.01


def test_whole_body_motion_is_collision_free(apartment):
    robot = apartment[2]
    from lime_sim.geometry.se3 import camera_pose

    start = robot.state
    c = robot.camera_pose()[:3, 3]
    sol = robot.solve(camera_pose(c + np.array([0.6, -0.4, -0.3]), yaw=start.yaw + 0.8, pitch=-0.3), hint=start)
    assert sol.collision_free
    mp = plan_motion(robot, start, sol.state, PlanningConfig(), seed=0)
    assert mp.ok, mp.status
    for s in mp.states[::3]:
        assert not robot_state_collides(robot, s)
    robot.set_state(start)


def _walled_grid(gap_m: float):
    """A 6 × 4 m room split by a wall at x = 3 m with one doorway ``gap_m`` wide (0: no doorway); 0.05 m cells."""
    from lime_sim.world.occupancy import OccupancyGrid

    res = 0.05
    occ = np.zeros((80, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = True
    occ[:, 0] = occ[:, -1] = True
    occ[:, 59:61] = True  # the dividing wall, 0.1 m thick
    if gap_m > 0:
        n = round(gap_m / res)
        occ[40 - n // 2: 40 - n // 2 + n, 59:61] = False
    return OccupancyGrid(0.0, 0.0, res, occ)


def test_a_goal_behind_a_closed_wall_is_proved_unreachable_without_a_search():
    occ = _walled_grid(0.0)
    bp = BasePlanner(occ, (0.6, 0.4), PlanningConfig(base_iterations=50_000))
    r = bp.plan((1.5, 2.0, 0.0), (4.5, 2.0, 0.0))
    assert r.status == "unreachable" and not r.ok
    assert r.info["proof"] == "cspace_components" and "iterations" not in r.info  # no search ran
    assert bp.lut().connected((1.5, 2.0, 0.0), (1.0, 1.0, 2.0))  # the same side: no proof
    # a doorway wider than the robot: the same two poses are one component, and a search finds the way
    occ2 = _walled_grid(1.0)
    bp2 = BasePlanner(occ2, (0.6, 0.4), PlanningConfig(base_iterations=50_000))
    assert bp2.lut().connected((1.5, 2.0, 0.0), (4.5, 2.0, 0.0))
    assert bp2.plan((1.5, 2.0, 0.0), (4.5, 2.0, 0.0)).status == "exact"


def test_the_component_proof_keeps_narrow_doorways_and_wraps_yaw():
    # a doorway only just wide enough (0.5 m for a 0.4 m wide robot) stays one component: the proof refuses only
    # what no motion reaches (the search through it is test_a_goal_behind_a_closed_wall_...'s 1 m doorway case);
    # yaw wraps round (poses at yaw ±π are one box column)
    occ = _walled_grid(0.5)
    lut = BasePlanner(occ, (0.6, 0.4), PlanningConfig(base_margin_m=0.0)).lut()
    assert lut.connected((1.5, 2.0, np.pi - 1e-3), (1.5, 2.0, -np.pi + 1e-3))
    assert lut.connected((1.5, 2.0, 0.0), (4.5, 2.0, np.pi))
    assert not BasePlanner(_walled_grid(0.0), (0.6, 0.4), PlanningConfig(base_margin_m=0.0)).lut().connected(
        (1.5, 2.0, 0.0), (4.5, 2.0, np.pi))
