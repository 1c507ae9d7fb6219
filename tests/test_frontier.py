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
