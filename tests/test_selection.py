import numpy as np
import pytest

from lime_sim.embodiment.base import Solution
from lime_sim.geometry.se3 import camera_pose, geodesic_angle
from lime_sim.registry import RegistryError
from lime_sim.selection import (
    STRATEGIES,
    Feasible,
    SelectionContext,
    make_strategy,
    novelty_scores,
    view_distance,
)


def cam(x, y, yaw_deg, z=1.5):
    return camera_pose([x, y, z], yaw=np.deg2rad(yaw_deg))


def ctx(visited=(), seed=0):
    return SelectionContext(cam(0, 0, 0), [np.asarray(v) for v in visited], np.random.default_rng(seed))


def test_first_and_random():
    S = np.stack([cam(1, 0, 0), cam(0, 1, 90), cam(-1, 0, 180)])
    r = make_strategy("first").rank(S, ctx())
    assert [c.index for c in r] == [0, 1, 2]
    rr = make_strategy("random").rank(S, ctx(seed=3))
    assert sorted(c.index for c in rr) == [0, 1, 2]
    assert [c.index for c in rr] == [c.index for c in make_strategy("random").rank(S, ctx(seed=3))]


def test_mean_translation_and_rotation():
    S = np.stack([cam(1, 0, 10), cam(3, 0, -10)])
    r = make_strategy("mean").rank(S, ctx())
    assert r[0].index is None
    np.testing.assert_allclose(r[0].T_world_target[:3, 3], [2, 0, 1.5])
    assert geodesic_angle(r[0].T_world_target[:3, :3], cam(0, 0, 0)[:3, :3]) < 1e-9
    assert sorted(c.index for c in r[1:]) == [0, 1]


def test_mean_of_opposite_yaws_is_well_defined():
    S = np.stack([cam(0, 0, 0), cam(0, 0, 180)])
    M = make_strategy("mean").rank(S, ctx())[0].T_world_target
    R = M[:3, :3]
    assert np.all(np.isfinite(M))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # deterministic
    np.testing.assert_array_equal(M, make_strategy("mean").rank(S, ctx())[0].T_world_target)


def test_novelty_picks_the_unvisited_side():
    visited = [cam(0, 0, 0), cam(1, 0, 0), cam(0.5, 0.2, 10)]  # everything seen from the +x side looking +x
    S = np.stack([cam(0.8, 0.1, 5), cam(-2, 0, 180), cam(1.1, 0, 0)])
    r = make_strategy("novelty").rank(S, ctx(visited))
    assert r[0].index == 1
    # a sample identical to a visited view is never chosen when another exists
    S2 = np.stack([visited[1], cam(1, 0, 30)])
    assert make_strategy("novelty").rank(S2, ctx(visited))[0].index == 1
    assert novelty_scores(S2, visited)[0] == pytest.approx(0.0)


def test_view_distance_uses_position_and_direction():
    a = cam(0, 0, 0)
    assert view_distance(a, cam(0.5, 0, 0))[0, 0] == pytest.approx(1.0)  # 0.5 m ≡ 1
    assert view_distance(a, cam(0, 0, 45))[0, 0] == pytest.approx(1.0)  # 45° ≡ 1
    assert view_distance(a, cam(0.5, 0, 45))[0, 0] == pytest.approx(np.sqrt(2))


def test_medoid_is_the_central_sample():
    S = np.stack([cam(0, 0, 0), cam(1, 0, 0), cam(0.45, 0, 0), cam(5, 0, 90)])
    assert make_strategy("medoid").rank(S, ctx())[0].index == 2


def _sol(reachable, free=True):
    return Solution(None, np.eye(4), 0.0, 0.0, reachable, free)


def test_feasibility_filter_and_fallbacks():
    S = np.stack([cam(1, 0, 0), cam(2, 0, 0), cam(3, 0, 0)])
    reach = {1.0: False, 2.0: True, 3.0: True}
    f = Feasible(make_strategy("first"), lambda T: _sol(reach[round(float(T[0, 3]), 1)]))
    assert [c.index for c in f.rank(S, ctx())] == [1, 2]
    none = Feasible(make_strategy("first"), lambda T: _sol(False))
    r = none.rank(S, ctx())
    assert [c.index for c in r] == [0, 1, 2] and "nearest" in r[0].reason
    assert Feasible(make_strategy("first"), lambda T: _sol(False), fallback="stay").rank(S, ctx()) == []
    assert Feasible(make_strategy("first"), lambda T: _sol(False, free=False)).rank(S, ctx()) == []
    with pytest.raises(ValueError):
        Feasible(make_strategy("first"), lambda T: _sol(True), fallback="bogus")


def test_feasibility_filter_solves_lazily_in_the_same_order():
    S = np.stack([cam(x, 0, 0) for x in (1, 2, 3, 4, 5, 6)])
    reach = {1.0: False, 2.0: True, 3.0: False, 4.0: True, 5.0: True, 6.0: True}
    calls: list[float] = []

    def solve(T):
        calls.append(round(float(T[0, 3]), 1))
        return _sol(reach[calls[-1]])

    f = Feasible(make_strategy("first"), solve, limit=3)
    eager = [c.index for c in f.rank(S, ctx())]
    assert eager == [1, 3, 4] and calls == [1.0, 2.0, 3.0, 4.0, 5.0]
    calls.clear()
    it = f.iter_rank(S, ctx())
    first = next(it)
    assert first.index == 1 and calls == [1.0, 2.0]  # solved up to the first feasible candidate only
    assert "[feasible]" in first.reason
    assert [first.index] + [c.index for c in it] == eager  # the rest, asked for, in rank's order, up to the limit
    assert calls == [1.0, 2.0, 3.0, 4.0, 5.0]
    # no feasible sample: the same nearest-pose fallback as rank, after every sample was solved
    none = Feasible(make_strategy("first"), lambda T: _sol(False))
    assert [c.index for c in none.iter_rank(S, ctx())] == [c.index for c in none.rank(S, ctx())] == list(range(6))
    assert list(Feasible(make_strategy("first"), lambda T: _sol(False), fallback="stay").iter_rank(S, ctx())) == []
    # then_nearest: the feasible ones, then the nearest reachable poses of the others (tried when the feasible fail)
    tn = Feasible(make_strategy("first"), solve, fallback="then_nearest", limit=5)
    calls.clear()
    got = [(c.index, "failed: nearest" in c.reason) for c in tn.iter_rank(S, ctx())]
    assert got == [(1, False), (3, False), (4, False), (5, False), (0, True), (2, True)]
    assert [c.index for c in tn.rank(S, ctx())] == [g[0] for g in got]
    # the limit met: nothing after the feasible ones (the rest were never solved)
    assert [c.index for c in Feasible(make_strategy("first"), solve, fallback="then_nearest", limit=2).iter_rank(S, ctx())] \
        == [1, 3]


def test_every_registered_strategy_ranks_every_sample():
    S = np.stack([cam(k * 0.3, 0, k * 20) for k in range(5)])
    for name in STRATEGIES.names():
        r = make_strategy(name).rank(S, ctx([cam(0, 0, 0)]))
        assert {c.index for c in r if c.index is not None} == set(range(5)), name


def test_unknown_strategy_suggests():
    with pytest.raises(RegistryError, match="did you mean"):
        make_strategy("novelyt")


def test_mode_mean_averages_the_majority_mode_and_equals_mean_when_samples_agree():
    from lime_sim.geometry.se3 import yaw_pitch_of

    # three samples turn ~60° left, two ~60° right: the mean would barely turn; mode_mean turns left
    S = np.stack([cam(0, 0, 55), cam(0, 0, 60), cam(0, 0, 65), cam(0, 0, -60), cam(0, 0, -58)])
    r = make_strategy("mode_mean").rank(S, ctx())
    assert r[0].index is None and r[0].score == 3.0
    assert np.degrees(yaw_pitch_of(r[0].T_world_target)[0]) == pytest.approx(60.0, abs=1e-6)
    assert abs(np.degrees(yaw_pitch_of(make_strategy("mean").rank(S, ctx())[0].T_world_target)[0])) < 25  # ~19°
    assert [c.index for c in r[1:4]] == [1, 0, 2] or [c.index for c in r[1:4]] == [1, 2, 0]
    # samples within the radius of one another: exactly the paper's mean
    S2 = np.stack([cam(1, 0, 10), cam(1.2, 0, -10), cam(1.1, 0.1, 0)])
    np.testing.assert_allclose(make_strategy("mode_mean").rank(S2, ctx())[0].T_world_target,
                               make_strategy("mean").rank(S2, ctx())[0].T_world_target, atol=1e-12)
    # a tie in size goes to the tighter group
    S3 = np.stack([cam(0, 0, 50), cam(0, 0, 70), cam(0, 0, -60), cam(0, 0, -61)])
    r3 = make_strategy("mode_mean").rank(S3, ctx())
    assert np.degrees(yaw_pitch_of(r3[0].T_world_target)[0]) == pytest.approx(-60.5, abs=1e-6)
