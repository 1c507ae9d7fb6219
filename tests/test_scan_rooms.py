"""Scans in crowded, narrow and L-shaped rooms: the scan's base planning grid, the walking lattice that keeps walled-in
stances out of the feasibility filter, and a scan in the crowded bedroom that moves."""

from __future__ import annotations

import numpy as np
import pytest

from lime_sim.planning.cspace import CSpaceLUT
from lime_sim.world.occupancy import OccupancyGrid

ROOM_SCENES = {"scan_crowded": "red chair", "scan_narrow": "blue armchair", "scan_lshape": "green armchair"}


def _two_halves(gap_rows: range) -> OccupancyGrid:
    """A 4 × 2 m grid (5 cm cells) walled round, split by a wall at x = 1.95–2.05 m with an opening at ``gap_rows``."""
    occ = np.zeros((40, 80), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 39:41] = True
    occ[list(gap_rows), 39:41] = False
    return OccupancyGrid(0.0, 0.0, 0.05, occ)


def test_walking_lattice_joins_halves_through_a_wide_opening_only():
    # a 0.4 × 0.2 m footprint at yaw 0 centred in the opening's middle row spans 0.2 m across it: an opening of 8
    # cells (0.40 m) lets it through, one of 3 cells (0.15 m) does not; each half is one component either way
    left, right, left2 = (1.0, 1.0, 0.0), (3.0, 1.0, 0.0), (0.5, 0.5, np.pi / 2)
    wide = CSpaceLUT(_two_halves(range(16, 24)), 0.4, 0.2)
    narrow = CSpaceLUT(_two_halves(range(19, 22)), 0.4, 0.2)
    assert wide.walk_connected(left, right) is True
    assert narrow.walk_connected(left, right) is False
    assert narrow.walk_connected(left, left2) is True
    # inside the wall, or off the grid: no verdict
    assert narrow.walk_connected((2.0, 0.3, 0.0), left) is None
    assert narrow.walk_connected((5.0, 1.0, 0.0), left) is None
    # the component proof of the look-up table cannot tell the two apart (it only says "maybe")
    assert narrow.connected(left, right) is True


def test_walking_lattice_state_is_the_exact_footprint_at_the_cell_centre():
    # one occupied cell at (2.0–2.05, 1.0–1.05); the footprint 0.4 × 0.2 centred at a cell centre, yaw 0, touches it
    # exactly when the centre lies within 0.2 + 0.025 m in x and 0.1 + 0.025 m in y of the cell's centre
    occ = np.zeros((40, 80), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[20, 40] = True
    lut = CSpaceLUT(OccupancyGrid(0.0, 0.0, 0.05, occ), 0.4, 0.2)
    lab = lut.lattice()
    free = lab[0] > 0
    assert not free[20, 40 - 4] and not free[20, 40 + 4]  # 0.2 m in x: the rectangle's end still overlaps the cell
    assert free[20, 40 - 5] and free[20, 40 + 5]  # 0.25 m: clear
    assert not free[22, 40] and free[23, 40]  # 0.10 m in y overlaps, 0.15 m is clear


def test_scan_plans_on_the_grid_that_holds_the_lamps():
    from lime_sim.planning.grid import planning_occupancy
    from lime_sim.tasks.scan import scan_planning
    from lime_sim.world.catalog import load_scene

    cfg = scan_planning()
    assert cfg.grid == "conservative" and cfg.recheck_exact and cfg.base_goal_walkable
    sc = load_scene("scan_crowded")
    lamps = [i for i in sc.instances if i.category == "floor lamp"]
    assert len(lamps) == 3
    for lamp in lamps:
        xy = np.asarray(lamp.center[:2])[None]
        # the centre-sampled grid misses a lamp's 3 cm pole and its base below 5 cm; the scan's grid has it
        assert not sc.occupancy().occupied(xy)[0]
        assert planning_occupancy(sc, cfg).occupied(xy)[0]


@pytest.mark.parametrize("scene", list(ROOM_SCENES))
def test_room_scenes_have_a_start_stance_for_every_seed(scene):
    from lime_sim.tasks.scan import scan_start
    from lime_sim.world.catalog import load_scene

    sc = load_scene(scene)
    starts = {tuple(round(v, 3) for v in scan_start(sc, ROOM_SCENES[scene], seed)) for seed in (0, 1, 2)}
    assert len(starts) >= 2


def _small(cfg):
    return cfg.model_copy(update={"camera": cfg.camera.model_copy(update={"width": 160, "height": 90, "f": 80.0})})


def test_feasibility_filter_passes_over_a_walled_in_stance():
    """In the crowded bedroom a stance in another component of the walking lattice is dropped as if it collided;
    a stance the robot can walk to, or any stance without ``base_goal_walkable``, is left as it was."""
    from lime_sim.embodiment.base import Solution
    from lime_sim.planning.grid import planning_occupancy, planning_shapes
    from lime_sim.planning.planners import BasePlanner
    from lime_sim.tasks.episode import setup_episode, teardown
    from lime_sim.tasks.planning_bridge import clear_of_others
    from lime_sim.tasks.scan import scan_episode_config

    cfg = _small(scan_episode_config("scan_crowded", 0, "red chair", "random", None, "first", views=2, gif=False))
    ctx = setup_episode(cfg)
    robot = ctx.robot
    bp = BasePlanner(planning_occupancy(ctx.scene, cfg.planning), robot.footprint, cfg.planning,
                     shapes=planning_shapes(ctx.scene, cfg.planning))
    s = robot.state
    margin = cfg.planning.base_margin_m if bp.valid(s.x, s.y, s.yaw) else 0.0
    lut = bp.lut(margin)
    lab = lut.lattice()
    mine = lut.lattice_labels(s.x, s.y, s.yaw)
    assert mine
    res, n_yaw = lut.occ.resolution, lut.n_yaw

    def pose_in(pick) -> tuple[float, float, float]:
        k, iy, ix = (int(v[0]) for v in np.nonzero(pick))
        return lut.occ.x0 + (ix + 0.5) * res, lut.occ.y0 + (iy + 0.5) * res, k * 2 * np.pi / n_yaw

    elsewhere = pose_in((lab > 0) & ~np.isin(lab, list(mine)))
    # a reachable stance well away from the robot (so the base would walk)
    far = (lab > 0) & np.isin(lab, list(mine))
    iy, ix = np.mgrid[0:lab.shape[1], 0:lab.shape[2]]
    far &= (np.hypot(lut.occ.x0 + (ix + 0.5) * res - s.x, lut.occ.y0 + (iy + 0.5) * res - s.y) > 0.5)[None]
    reachable = pose_in(far)

    def sol_at(p):
        st = s.copy()
        st.x, st.y, st.yaw = p
        return Solution(st, robot.camera_pose(st), 0.0, 0.0, True, True, reason="ok")

    try:
        out = clear_of_others(ctx, sol_at(elsewhere), cfg.planning)
        assert not out.collision_free and "no walk reaches the stance" in out.reason
        assert clear_of_others(ctx, sol_at(reachable), cfg.planning).collision_free
        off = cfg.planning.model_copy(update={"base_goal_walkable": False})
        assert clear_of_others(ctx, sol_at(elsewhere), off).collision_free
    finally:
        teardown(ctx)  # the worker's backend is shared: leave no robot standing in the bedroom


@pytest.mark.slow
def test_a_scan_in_the_crowded_bedroom_moves(tmp_path):
    """Two moves of the shipped LIME around the chair among three floor lamps: the camera travels (> 1 m) and both
    views move (what the old scan planning could not promise there: on the centre-sampled grid the lamps were not
    there, and at the study's camera 30 of 36 walks failed the whole-body re-check; the fast tests above pin the
    grid and the filter themselves)."""
    import json
    import os

    from lime_sim.tasks.runs import RunConfig, run
    from lime_sim.tasks.scan import scan_episode_config

    cfg = _small(scan_episode_config("scan_crowded", 0, "red chair", "lime", None, "infogain_near", views=3, samples=4,
                                     gif=False))
    d = run(RunConfig(task="scan", seed=0, episodes=1, episode=cfg), out=str(tmp_path), quiet=True)
    with open(os.path.join(d, "episodes", "ep_00000", "recon", "metrics.json")) as f:
        m = json.load(f)
    stays = [p.get("stay_reason") for p in m["curve"][1:]]
    assert m["final"]["camera_path_m"] > 1.0 and stays == [None, None], (m["final"]["camera_path_m"], stays)
    with open(os.path.join(d, "episodes", "ep_00000", "steps.jsonl")) as f:
        statuses = [(a.get("plan") or {}).get("status") for line in f for a in json.loads(line)["attempts"]]
    assert "walk:recheck_failed" not in statuses, statuses


def test_nbv_caps_its_view_sphere_for_furniture():
    """``nbv``'s views lie 2.2 × the target's size out, at least 0.6 m and at most 1.2 m: a 0.9 m chair's at 1.2 m
    (not 1.98 m, outside a 2 m hallway), a 0.3 m teddy bear's at 0.66 m as before the cap, a 0.1 m duck's at 0.6 m."""
    from lime_sim.geometry import Intrinsics, look_at
    from lime_sim.observation import Observation
    from lime_sim.policy import make_policy
    from lime_sim.policy.scan_baselines import NBVPolicyConfig

    cfg = NBVPolicyConfig()
    assert cfg.radius(0.9) == pytest.approx(1.2)
    assert cfg.radius(0.3) == pytest.approx(0.66)
    assert cfg.radius(0.1) == pytest.approx(0.6)
    assert cfg.radius(0.5) == pytest.approx(1.1)  # below the cap's 0.545 m size: 2.2 × the size
    intr = Intrinsics.from_focal(80, 45, 40.0)
    c = np.array([2.5, 1.5, 0.45])
    T = look_at([4.0, 1.5, 1.2], c)
    for size, r in ((0.9, 1.2), (0.3, 0.66)):
        obs = Observation(np.zeros((45, 80, 3), np.uint8), np.zeros((45, 80), np.float32), np.full((45, 80), -1, np.int32),
                          intr, T, {"target": {"center": c, "size": size}})
        prop = make_policy("nbv").propose(obs, "scan it", 8, np.random.default_rng(0))
        eyes = (T @ prop.T_cam_target)[:, :3, 3]
        np.testing.assert_allclose(np.linalg.norm(eyes - c, axis=1), r, atol=1e-9)
    with pytest.raises(ValueError, match="max_radius_m"):
        make_policy("nbv", max_radius_m=0.5)  # below min_radius_m


@pytest.fixture()
def studio_robot(studio_backend, studio_scene):
    from lime_sim.embodiment import make_robot

    r = make_robot("legged_arm", studio_backend, studio_scene, 3.0, 1.2, np.pi / 2, index=4)
    yield r
    studio_backend.remove_robot(r.handle)


def _base(st) -> tuple[float, float, float]:
    return round(st.x, 3), round(st.y, 3), round(st.yaw, 3)


def test_solver_passes_over_stances_its_test_refuses(studio_robot, studio_scene):
    """The solver's ``accept``: accepting every stance changes nothing; refusing the first choice's base pose gives
    another exact stance (the test asked once per base pose, one refused); refusing all with ``tries=3`` asks three
    base poses and counts every later stance refused unasked, so no stance is left and the robot stays put."""
    from lime_sim.embodiment.base import TOL_ROT, TOL_T
    from lime_sim.geometry import look_at

    robot = studio_robot
    teddy = studio_scene.by_name("teddy bear")
    T = look_at(teddy.center + np.array([0.0, -0.7, 0.45]), teddy.center)
    first = robot.solve(T)
    assert first.reachable and "stances_refused" not in first.info
    np.testing.assert_array_equal(first.info["T_target"], T)
    same = robot.solve(T, accept=lambda st: True)
    assert _base(same.state) == _base(first.state) and same.info["stances_refused"] == 0
    np.testing.assert_array_equal(same.state.arm, first.state.arm)

    asked: list[tuple[float, float, float]] = []

    def not_first(st) -> bool:
        asked.append(_base(st))
        return _base(st) != _base(first.state)

    alt = robot.solve(T, accept=not_first)
    assert alt.reachable and alt.collision_free and not robot.in_collision(alt.state)
    assert alt.residual_t <= TOL_T and alt.residual_rot <= TOL_ROT
    assert _base(alt.state) != _base(first.state)
    assert alt.info["stances_refused"] == 1 and asked[0] == _base(first.state)
    assert len(asked) == len(set(asked))  # one verdict per base pose

    calls: list[int] = []
    none = robot.solve(T, accept=lambda st: bool(calls.append(1)), tries=3)
    assert len(calls) == 3 and none.info["stances_refused"] == 3
    assert not none.reachable and none.reason == "no collision-free stance found; staying put"
    assert _base(none.state) == _base(robot.state)
    with pytest.raises(ValueError, match="tries"):
        robot.solve(T, accept=lambda st: True, tries=0)


def test_feasibility_filter_asks_the_solver_for_a_walkable_stance():
    """With ``goal_stance_tries`` > 1 (scans; 1 elsewhere) a solution whose stance is walled in is solved again for
    its requested pose with the filter's tests as the solver's ``accept``: here a pose the robot reaches from where it
    stands, so the second solve's stance is one a walk joins and the sample survives; with one try it is dropped as
    before. A nearest reachable pose is not solved again, and an exact sample whose second solve is only a nearest
    reachable pose is dropped too."""
    from lime_sim.embodiment.base import Solution
    from lime_sim.planning import motion_planner
    from lime_sim.planning.result import PlanningConfig
    from lime_sim.tasks.episode import setup_episode, teardown
    from lime_sim.tasks.navigation import nav_planning
    from lime_sim.tasks.planning_bridge import clear_of_others
    from lime_sim.tasks.scan import scan_episode_config, scan_planning

    assert PlanningConfig().goal_stance_tries == 1 and nav_planning().goal_stance_tries == 1
    assert scan_planning().goal_stance_tries == 8
    cfg = _small(scan_episode_config("scan_crowded", 0, "red chair", "random", None, "first", views=2, gif=False))
    ctx = setup_episode(cfg)
    robot = ctx.robot
    mp = motion_planner(robot, cfg.planning)
    lut = mp.base.lut(cfg.planning.base_margin_m if mp.base.valid(robot.state.x, robot.state.y, robot.state.yaw) else 0.0)
    lab = lut.lattice()
    mine = lut.lattice_labels(robot.state.x, robot.state.y, robot.state.yaw)
    k, iy, ix = (int(v[0]) for v in np.nonzero((lab > 0) & ~np.isin(lab, list(mine))))
    walled = robot.state
    res = lut.occ.resolution
    walled.x, walled.y, walled.yaw = lut.occ.x0 + (ix + 0.5) * res, lut.occ.y0 + (iy + 0.5) * res, k * 2 * np.pi / lut.n_yaw
    assert not mp.goal_walkable(robot.state, walled)
    T = robot.camera_pose()  # reached from where the robot stands
    sol = Solution(walled, robot.camera_pose(walled), 0.0, 0.0, True, True, reason="ok", info={"T_target": T})

    try:
        out = clear_of_others(ctx, sol, cfg.planning)
        assert out.collision_free and out.reachable and "another stance (no walk reaches the stance" in out.reason
        assert mp.goal_walkable(robot.state, out.state) and out.residual_t <= 0.01
        one = cfg.planning.model_copy(update={"goal_stance_tries": 1})
        dropped = clear_of_others(ctx, sol, one)
        assert not dropped.collision_free and dropped.reason == "ok; no walk reaches the stance"
        # a walled-in nearest reachable pose is dropped unsolved (a pose near it is another view, not another stance)
        clipped = Solution(walled, robot.camera_pose(walled), 0.3, 0.0, False, True, reason="unreachable",
                           info={"T_target": T})
        out = clear_of_others(ctx, clipped, cfg.planning)
        assert not out.collision_free and out.reason == "unreachable; no walk reaches the stance"
        # an exact sample never becomes a clipped one: a pose at the ceiling (2.45 m) no stance reaches
        from lime_sim.geometry import camera_pose

        ceiling = camera_pose([robot.state.x, robot.state.y, 2.45], yaw=0.0)
        assert not robot.solve(ceiling).reachable
        exact = Solution(walled, robot.camera_pose(walled), 0.0, 0.0, True, True, reason="ok", info={"T_target": ceiling})
        kept = clear_of_others(ctx, exact, cfg.planning)
        assert not kept.collision_free and kept.reason == "ok; no walk reaches the stance"
    finally:
        teardown(ctx)


#: the val rooms, where scanning's default is chosen (the rooms above are measured once)
VAL_ROOM_SCENES = {"scanval_office": "teal armchair", "scanval_corridor": "red chair", "scanval_opening": "oak desk"}


@pytest.mark.parametrize("scene", list(VAL_ROOM_SCENES))
def test_val_room_scenes_load_and_have_a_start_stance(scene):
    from lime_sim.tasks.scan import scan_start
    from lime_sim.world.catalog import load_scene

    sc = load_scene(scene)
    assert sc.name == scene
    target = next(i for i in sc.instances if i.name == VAL_ROOM_SCENES[scene])
    x, y, _ = scan_start(sc, VAL_ROOM_SCENES[scene], 0)
    assert 0.5 < float(np.hypot(x - target.center[0], y - target.center[1])) < 3.0
