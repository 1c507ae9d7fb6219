"""The robot's own floor map (``selection/frontier.py``) and the frontier strategies, on a hand-made view.

The view is ray-cast by hand: a camera 1 m above the floor at the origin, looking level along +x, in front of a wall
at x = 3 m. Depth is the distance along the optical axis (x here), so a pixel's depth is the smaller of the wall's
(3 m) and the floor's (1 m / tan of the ray's dip below the horizon).
"""

import numpy as np
import pytest

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose
from lime_sim.selection import SelectionContext, make_strategy
from lime_sim.selection.frontier import FREE, OCCUPIED, UNKNOWN, FloorMap

INTR = Intrinsics(41, 31, 20.0, 20.0, 20.0, 15.0)


def wall_view(wall_x: float = 3.0, height: float = 1.0) -> np.ndarray:
    v = np.arange(INTR.height, dtype=np.float64)[:, None] * np.ones((1, INTR.width))
    dip = (v - INTR.cy) / INTR.fy  # the ray's z drop per metre along x
    with np.errstate(divide="ignore"):
        floor = np.where(dip > 0, height / dip, np.inf)
    return np.minimum(floor, wall_x).astype(np.float32)


def cell(fm: FloorMap, x: float, y: float) -> int:
    i, j, ok = fm._cells(np.array([[x, y]]))
    assert ok[0]
    return int(fm.grid[i[0], j[0]])


def test_floor_under_the_rays_is_free_the_wall_occupied_the_rest_unknown():
    fm = FloorMap()
    fm.integrate(wall_view(), INTR.K, camera_pose([0, 0, 1.0], 0.0))
    assert cell(fm, 2.0, 0.0) == FREE  # seen floor
    assert cell(fm, 0.6, 0.0) == FREE  # under the rays to the wall, though the camera cannot see that floor
    assert cell(fm, 3.05, 0.0) == OCCUPIED and cell(fm, 3.05, 1.0) == OCCUPIED  # the wall
    assert cell(fm, 4.0, 0.0) == UNKNOWN  # behind the wall
    assert cell(fm, -1.0, 0.0) == UNKNOWN and cell(fm, 1.0, 3.0) == UNKNOWN  # behind the camera, out of the view cone
    fronts = fm.frontiers(min_cells=1)
    assert fronts
    g = fm.grid
    for f in fronts:
        for i, j in f:
            assert g[i, j] == FREE
            assert UNKNOWN in (g[i - 1, j], g[i + 1, j], g[i, j - 1], g[i, j + 1])
    xy = np.concatenate([fm.centre(f[:, 0], f[:, 1]) for f in fronts])
    assert xy[:, 0].max() < 3.0  # never behind the wall


def test_clearance_keeps_the_goal_off_the_wall():
    fm = FloorMap()
    fm.integrate(wall_view(), INTR.K, camera_pose([0, 0, 1.0], 0.0))
    ij = np.stack(fm._cells(np.array([[2.95, 0.0], [2.0, 0.0]]))[:2], axis=1)
    assert fm.clearance_ok(ij, 0.3).tolist() == [False, True]


def test_frontier_strategy_walks_to_a_frontier_away_from_where_it_stood():
    s = make_strategy("frontier_then_mean")
    at = camera_pose([0, 0, 1.0], 0.0)
    S = np.stack([camera_pose([0.3, 0.1, 1.0], 0.0), camera_pose([0.4, -0.1, 1.0], 0.2)])
    ctx = SelectionContext(at, [at], np.random.default_rng(0), {}, {"pointer": {"not_in_view": 0.9, "u": 0, "v": 0}},
                           depth=wall_view(), intrinsics=INTR)
    r = s.rank(S, ctx)
    assert r[0].index is None and "a frontier of the robot's floor map" in r[0].reason
    goal = r[0].T_world_target[:3, 3]
    assert np.linalg.norm(goal[:2]) >= 1.5 and goal[0] < 3.0 and goal[2] == pytest.approx(1.0)
    assert s.floor_map is not None and cell(s.floor_map, 2.0, 0.0) == FREE  # the map kept the view
    assert [c.index for c in r[1:]][:2] != []  # LIME's samples follow as fallbacks
    # the same view with the target in view: LIME's mean, no frontier
    ctx.policy_info = {"pointer": {"not_in_view": 0.1, "u": 0, "v": 0}}
    assert "target in view" in s.rank(S, ctx)[0].reason


def test_a_new_episode_gets_a_new_map():
    a, b = make_strategy("frontier_then_mean"), make_strategy("frontier_then_mean")
    assert a.floor_map is not b.floor_map


def test_sweep_then_frontier_walks_a_step_toward_the_frontier_once_the_look_around_is_done():
    """After the sweep (here: one already done), a step of at most ``frontier_step_m`` toward the frontier, looking
    toward it; the samples' mean follows; with the target seen surely, the paper's mean and no walk."""
    at = camera_pose([0, 0, 1.0], 0.0)
    S = np.stack([camera_pose([0.3, 0.1, 1.0], 0.0), camera_pose([0.4, -0.1, 1.0], 0.2)])
    absent = {"pointer": {"not_in_view": 0.995, "u": 0, "v": 0}}
    done = [{"sign": 1.0, "heads": [0.0], "done": True}]
    s = make_strategy("sweep_then_frontier", sweeps=1, _sweeps=[dict(sw) for sw in done])
    ctx = SelectionContext(at, [at], np.random.default_rng(0), {}, absent, depth=wall_view(), intrinsics=INTR)
    r = s.rank(S, ctx)
    front = make_strategy("frontier_then_mean").rank(S, ctx)[0].T_world_target  # the frontier cell of the same map
    assert r[0].index is None and "a frontier of the robot's floor map" in r[0].reason
    assert r[0].reason.endswith("walking 1.00 m toward it")
    h = front[:2, 3] / np.linalg.norm(front[:2, 3])
    np.testing.assert_allclose(r[0].T_world_target[:3, 3], [h[0], h[1], 1.0], atol=1e-9)  # 1 m toward it, height kept
    f = r[0].T_world_target[:3, 2]
    assert np.arctan2(f[1], f[0]) == pytest.approx(np.arctan2(h[1], h[0]))  # looking toward it
    assert r[1].reason.startswith("looked around") and "mean of 2 samples" in r[1].reason
    # a longer step reaches the frontier cell and stops there
    far = make_strategy("sweep_then_frontier", sweeps=1, frontier_step_m=50.0, _sweeps=[dict(sw) for sw in done])
    np.testing.assert_allclose(far.rank(S, ctx)[0].T_world_target[:2, 3], front[:2, 3], atol=1e-9)
    # seen surely once: no more walks away, the paper's mean
    s.rank(S, SelectionContext(at, [at, at], np.random.default_rng(0), {}, {"pointer": {"not_in_view": 0.05}},
                               depth=wall_view(), intrinsics=INTR))
    r = s.rank(S, SelectionContext(at, [at, at, at], np.random.default_rng(0), {}, absent, depth=wall_view(), intrinsics=INTR))
    assert r[0].reason.startswith("looked around") and "mean of 2 samples" in r[0].reason
    # before any look-around, or where the pointer only doubts (not-in-view 0.9 < 0.99), no walk: the paper's mean
    doubt = {"pointer": {"not_in_view": 0.9, "u": 0, "v": 0}}
    for strat, info in ((make_strategy("sweep_then_frontier", sweeps=0), absent),
                        (make_strategy("sweep_then_frontier", sweeps=1, _sweeps=[dict(sw) for sw in done]), doubt)):
        r = strat.rank(S, SelectionContext(at, [at], np.random.default_rng(0), {}, info, depth=wall_view(), intrinsics=INTR))
        assert r[0].reason.startswith("looked around") and "mean of 2 samples" in r[0].reason
    # no depth, no map: the paper's mean after the sweep
    bare = make_strategy("sweep_then_frontier", sweeps=1, _sweeps=[dict(sw) for sw in done])
    r = bare.rank(S, SelectionContext(at, [at], np.random.default_rng(0), {}, absent))
    assert r[0].reason.startswith("looked around") and "mean of 2 samples" in r[0].reason


def test_a_sweep_can_walk_toward_the_frontier_and_the_map_takes_each_view_once():
    at = camera_pose([0, 0, 1.0], 0.0)
    S = np.stack([camera_pose([0.3, -0.5, 1.0], -0.3), camera_pose([0.4, -0.6, 1.0], -0.2)])  # right, behind the wall's end
    absent = {"pointer": {"not_in_view": 0.995, "u": 0, "v": 0}}
    s = make_strategy("sweep_then_frontier", sweep_toward="frontier", sweep_deg=60.0)
    ctx = SelectionContext(at, [at], np.random.default_rng(0), {}, absent, depth=wall_view(), intrinsics=INTR)
    r = s.rank(S, ctx)
    assert r[0].reason.startswith("looking around") and "walking 0.60 m toward the frontier" in r[0].reason
    front = make_strategy("frontier_then_mean").rank(S, ctx)[0].T_world_target[:2, 3]
    np.testing.assert_allclose(r[0].T_world_target[:2, 3], 0.6 * front / np.linalg.norm(front), atol=1e-9)
    grid = s.floor_map.grid.copy()
    s._integrate(SelectionContext(camera_pose([0, 0, 1.0], 1.5), [at], depth=wall_view(), intrinsics=INTR))
    np.testing.assert_array_equal(s.floor_map.grid, grid)  # the same step's view is not added twice


@pytest.mark.parametrize("bad, match", [({"frontier_step_m": 0.0}, "frontier_step_m"), ({"sweep_toward": "door"}, "sweep_toward")])
def test_sweep_then_frontier_refuses_bad_parameters(bad, match):
    with pytest.raises(ValueError, match=match):
        make_strategy("sweep_then_frontier", **bad)


def test_frontier_lead_weighs_frontiers_by_where_the_samples_look():
    """Two views 10 m apart, one along +x to a wall 3 m ahead and one along -x to a wall 2.5 m ahead, the robot
    between them: without a lead one frontier wins; a strong lead toward the other side picks the other one."""
    s = make_strategy("frontier_then_mean")
    for x, yaw, wall in ((5.0, 0.0, 3.0), (-5.0, np.pi, 2.5)):
        s.floor_map.integrate(wall_view(wall), INTR.K, camera_pose([x, 0, 1.0], yaw))
    at = camera_pose([0, 0, 1.0], 0.0)
    ctx = SelectionContext(at, [at], np.random.default_rng(0), {}, {})
    side = np.sign(s.frontier_pose(ctx, "test").T_world_target[0, 3])
    toward = {1.0: 0.0, -1.0: np.pi}
    assert np.sign(s.frontier_pose(ctx, "test", lead_yaw=toward[-side], lead=20.0).T_world_target[0, 3]) == -side
    assert np.sign(s.frontier_pose(ctx, "test", lead_yaw=toward[side], lead=20.0).T_world_target[0, 3]) == side
    with pytest.raises(ValueError, match="frontier_lead"):
        make_strategy("sweep_then_frontier", frontier_lead=-1.0)


def test_the_overshoot_guard_holds_a_pose_off_the_pointed_point_along_its_walk():
    """Target in view, LIME's mean 0.4 m from the wall the pointer shows (x = 3 m): held back along the walk to
    0.8 m from the pointed point (x = 2.2), its rotation kept; far poses, a camera near already, the floor under the
    pointer, no depth or no guard leave the pose alone."""
    at = camera_pose([0, 0, 1.0], 0.0)
    seen = {"pointer": {"not_in_view": 0.05, "u": 0.0, "v": 0.0}}
    S = np.stack([camera_pose([2.6, 0.0, 1.0], 0.1), camera_pose([2.6, 0.0, 1.0], -0.1)])
    guard = make_strategy("explore_then_mean", keep_m=0.8)
    ctx = SelectionContext(at, [at], np.random.default_rng(0), {}, seen, depth=wall_view(), intrinsics=INTR)
    r = guard.rank(S, ctx)
    mean = make_strategy("explore_then_mean").rank(S, ctx)[0]
    assert r[0].reason == f"{mean.reason} (held 0.80 m off the pointed point)" and r[0].index is None
    np.testing.assert_allclose(r[0].T_world_target[:3, 3], [2.2, 0.0, 1.0], atol=0.02)
    np.testing.assert_allclose(r[0].T_world_target[:3, :3], mean.T_world_target[:3, :3])
    # a pose that stays 0.8 m off, a camera that is that near already, the floor, no depth, no guard: unchanged
    far = np.stack([camera_pose([1.5, 0.0, 1.0], 0.0)] * 2)
    np.testing.assert_allclose(guard.rank(far, ctx)[0].T_world_target, make_strategy("explore_then_mean").rank(far, ctx)[0].T_world_target)
    near = camera_pose([2.5, 0.0, 1.0], 0.0)
    ctx_near = SelectionContext(near, [near], np.random.default_rng(0), {}, seen, depth=wall_view(0.5), intrinsics=INTR)
    assert "held" not in guard.rank(S, ctx_near)[0].reason
    floor = {"pointer": {"not_in_view": 0.05, "u": 0.0, "v": 0.95}}
    for c in (SelectionContext(at, [at], np.random.default_rng(0), {}, floor, depth=wall_view(), intrinsics=INTR),
              SelectionContext(at, [at], np.random.default_rng(0), {}, seen)):
        assert "held" not in guard.rank(S, c)[0].reason
    with pytest.raises(ValueError, match="keep_m"):
        make_strategy("explore_then_mean", keep_m=0.0)
