"""``explore_then_mean``: away from visited places until the policy sees the target, then the paper's mean."""

import numpy as np
import pytest

from lime_sim.geometry.se3 import camera_pose
from lime_sim.selection import SelectionContext, make_strategy


def cam(x, y, yaw_deg=0.0, z=1.5):
    return camera_pose([x, y, z], yaw=np.deg2rad(yaw_deg))


def _ctx(visited, info=None):
    return SelectionContext(visited[-1], list(visited), np.random.default_rng(0), {}, info or {})


def test_out_of_view_prefers_the_sample_leading_away_from_visited_places():
    visited = [cam(0, 0), cam(1, 0), cam(2, 0)]  # walked along +x, now at (2, 0)
    S = np.stack([cam(1.2, 0.2, 180), cam(2.0, 1.5, 90), cam(3.0, 0.0)])  # back, sideways, onward
    r = make_strategy("explore_then_mean").rank(S, _ctx(visited, {"pointer": {"not_in_view": 0.9, "u": 0.5, "v": 0.5}}))
    assert r[0].index in (1, 2) and r[0].index != 0  # never back to where it has been
    samples = [c for c in r if "no sample reachable" not in c.reason]
    assert [c.index for c in samples][-2:] == [0, None]  # the way back last but one, then the mean
    assert "exploring" in r[0].reason and "pointer not-in-view 0.90" in r[0].reason


def test_a_search_with_no_reachable_sample_turns_or_steps_back_and_turns():
    """The last resort after LIME's samples and their mean: turning on the spot by +90° / -90° / 180°, then the
    same after a step 0.5 m back, the gaze level; through the feasibility filter a reachable turn is taken instead
    of the nearest reachable pose of an unreachable sample (facing a wall, that pose is no move at all)."""
    from lime_sim.embodiment.base import Solution
    from lime_sim.selection.strategies import Feasible

    visited = [cam(0, 0), cam(1, 0, 90, z=1.2)]  # now at (1, 0), looking along +y
    S = np.stack([cam(1.0, 1.0, 90), cam(1.2, 0.8, 60)])
    ctx = _ctx(visited, {"pointer": {"not_in_view": 0.95, "u": 0.0, "v": 0.0}})
    r = make_strategy("explore_then_mean").rank(S, ctx)
    turns = [c for c in r if "no sample reachable" in c.reason]
    assert r[-len(turns):] == turns and len(turns) == 6
    heads = [np.degrees(np.arctan2(c.T_world_target[1, 2], c.T_world_target[0, 2])) for c in turns]
    assert np.allclose(heads, [180.0, 0.0, -90.0] * 2, atol=1e-6)  # from +90°: +90 → 180, -90 → 0, 180 → -90
    assert np.allclose([c.T_world_target[2, 2] for c in turns], 0.0)  # level gaze
    assert np.allclose(turns[0].T_world_target[:3, 3], [1.0, 0.0, 1.2])  # on the spot
    assert np.allclose(turns[3].T_world_target[:3, 3], [1.0, -0.5, 1.2])  # 0.5 m back along the gaze first
    # every sample out of reach (only its nearest reachable pose is collision-free), the turns reachable
    reach = {tuple(np.round(c.T_world_target[:3, 3], 6)) for c in turns}

    def solve(T):
        ok = tuple(np.round(np.asarray(T)[:3, 3], 6)) in reach
        return Solution(None, np.asarray(T), 0.0 if ok else 1.0, 0.0, reachable=ok, collision_free=True)

    got = list(Feasible(make_strategy("explore_then_mean"), solve).iter_rank(S, ctx))
    assert "turning on the spot by +90°" in got[0].reason and "[feasible]" in got[0].reason
    assert len(got) == 6 and not any("nearest reachable pose" in c.reason for c in got)  # no pose short of a sample


def test_in_view_is_the_papers_mean():
    visited = [cam(0, 0), cam(1, 0)]
    S = np.stack([cam(1.5, 0.1), cam(1.7, -0.1), cam(1.6, 0.0)])
    r = make_strategy("explore_then_mean").rank(S, _ctx(visited, {"pointer": {"not_in_view": 0.1}}))
    m = make_strategy("mean").rank(S, _ctx(visited))
    assert r[0].index is None and "target in view" in r[0].reason
    np.testing.assert_allclose(r[0].T_world_target, m[0].T_world_target)
    assert [c.index for c in r] == [c.index for c in m]


def test_without_a_pointer_sample_agreement_decides():
    visited = [cam(0, 0)]
    tight = np.stack([cam(1.0, 0.05), cam(1.05, -0.05), cam(0.95, 0.0)])
    loose = np.stack([cam(1.0, 2.0, 90), cam(1.0, -2.0, -90), cam(-1.5, 0.0, 180)])
    s = make_strategy("explore_then_mean")
    assert s.target_in_view(tight, _ctx(visited))[0]
    assert not s.target_in_view(loose, _ctx(visited))[0]
    with pytest.raises(ValueError, match="in_view_below"):
        make_strategy("explore_then_mean", in_view_below=1.5)


def test_look_then_mean_turns_to_the_heading_not_looked_in_yet():
    # looked along +x (0°) and +y (90°) from the origin; samples look 10°, 180° (after a 1 m walk), -100°, 175°
    visited = [cam(0, 0, 0), cam(0, 0, 90)]
    S = np.stack([cam(0.0, 0.0, 10), cam(1.0, 0.0, 180), cam(0.0, 0.0, -100), cam(0.2, 0.0, 175)])
    r = make_strategy("look_then_mean").rank(S, _ctx(visited, {"pointer": {"not_in_view": 0.95}}))
    # nearest looked-in heading: 10° → 10° away, 180° → 90° (from 90°), -100° → 100° (from 0°), 175° → 85°
    assert r[0].index == 2, [c.reason for c in r]
    assert [c.index for c in r][:3] == [2, 1, 3] and r[-1].index is None
    assert "from every heading looked in" in r[0].reason
    # in view: the paper's mean, like explore_then_mean
    r2 = make_strategy("look_then_mean").rank(S, _ctx(visited, {"pointer": {"not_in_view": 0.05}}))
    assert r2[0].index is None and "target in view" in r2[0].reason
    from lime_sim.selection.explore import ExploreThenMean

    with pytest.raises(ValueError, match="away"):
        ExploreThenMean(away="sideways")


def _pitched(x, y, pitch_deg):
    return camera_pose([x, y, 1.5], yaw=0.0, pitch=np.deg2rad(pitch_deg))


def test_level_then_mean_averages_only_the_level_gazes_while_the_target_is_out_of_view():
    from lime_sim.selection.explore import _pitch

    S = np.stack([_pitched(1.0, 0.0, -5), _pitched(1.2, 0.2, -10), _pitched(0.3, 0.0, -60), _pitched(0.2, 0.1, -70)])
    out = make_strategy("level_then_mean").rank(S, _ctx([cam(0, 0)], {"pointer": {"not_in_view": 0.9}}))
    want = make_strategy("mean").rank(S[:2], _ctx([cam(0, 0)]))[0].T_world_target
    assert out[0].index is None and "2 of 4 samples within 25° of level" in out[0].reason
    np.testing.assert_allclose(out[0].T_world_target, want)
    assert abs(np.degrees(_pitch(out[0].T_world_target))) < 25
    assert [c.index for c in out[-2:]] == [2, 3]  # the floor-gazing samples last, the least tilted first
    # nothing level: the most level sample first
    low = np.stack([_pitched(0.3, 0.0, -70), _pitched(0.5, 0.0, -40), _pitched(0.2, 0.1, -60)])
    r = make_strategy("level_then_mean").rank(low, _ctx([cam(0, 0)], {"pointer": {"not_in_view": 0.9}}))
    assert [c.index for c in r] == [1, 2, 0] and "no sample within 25°" in r[0].reason
    # the target in view: the paper's mean of all samples
    seen = make_strategy("level_then_mean").rank(S, _ctx([cam(0, 0)], {"pointer": {"not_in_view": 0.1}}))
    np.testing.assert_allclose(seen[0].T_world_target, make_strategy("mean").rank(S, _ctx([cam(0, 0)]))[0].T_world_target)
    with pytest.raises(ValueError, match="level_deg"):
        make_strategy("level_then_mean", level_deg=0.0)


# ------------------------------------------------------------------------ explore_then_approach
def _intr():
    from lime_sim.geometry.camera import Intrinsics

    return Intrinsics(161, 91, 75.0, 75.0, 80.0, 45.0)  # the pointer (0, 0) is the principal point (80, 45)


def _depth_at(d, u=0.0, v=0.0):
    from lime_sim.geometry.camera import pointer_pixel

    img = np.zeros((91, 161), np.float32)  # no return anywhere ...
    x, y = pointer_pixel(img.shape, u, v)
    img[max(0, y - 2): y + 3, max(0, x - 2): x + 3] = d  # ... but at the pointer
    return img


def _actx(depth, ptr, at=None):
    at = cam(0, 0) if at is None else at  # at (0, 0, 1.5), looking along +x
    return SelectionContext(at, [at], np.random.default_rng(0), {}, {"pointer": ptr}, depth=depth, intrinsics=_intr())


SAMPLES = np.stack([cam(0.4, 0.1), cam(0.5, -0.1), cam(0.45, 0.0)])


def test_approach_walks_to_the_pointed_point_short_of_it():
    s = make_strategy("explore_then_approach")
    r = s.rank(SAMPLES, _actx(_depth_at(4.0), {"not_in_view": 0.1, "u": 0.0, "v": 0.0}))
    # the point: 4 m ahead on the optical axis = (4, 0, 1.5); the goal 0.6 m short of it on the floor, at
    # min(1.5, 1.5 + 0.45) = 1.5 m, looking along +x at it
    assert r[0].index is None and "approaching the pointed object (4.00 m" in r[0].reason
    np.testing.assert_allclose(r[0].T_world_target[:3, 3], [3.4, 0.0, 1.5], atol=1e-9)
    np.testing.assert_allclose(r[0].T_world_target[:3, 2], [1.0, 0.0, 0.0], atol=1e-9)
    m = make_strategy("explore_then_mean").rank(SAMPLES, _actx(_depth_at(4.0), {"not_in_view": 0.1, "u": 0.0, "v": 0.0}))
    assert [c.index for c in r[1:]] == [c.index for c in m]  # then the paper's mean and the samples, as before


def test_approach_lowers_the_eye_toward_a_low_object_and_skips_the_floor():
    s = make_strategy("explore_then_approach")
    # v = 1 is the bottom row (y = 90): 45 px below the centre; at depth 1.5 m that is 1.5 * 45 / 75 = 0.9 m below
    # the camera: the point (1.5, 0, 0.6); the goal (0.9, 0, 0.6 + 0.45)
    r = s.rank(SAMPLES, _actx(_depth_at(1.5, v=1.0), {"not_in_view": 0.1, "u": 0.0, "v": 1.0}))
    np.testing.assert_allclose(r[0].T_world_target[:3, 3], [0.9, 0.0, 1.05], atol=1e-9)
    f = r[0].T_world_target[:3, 2]
    np.testing.assert_allclose(f, np.array([0.6, 0.0, -0.45]) / 0.75, atol=1e-9)  # looking at the point
    # at 3 m the same pixel is 1.8 m below the camera: under the floor, no approach (the paper's mean leads)
    r = s.rank(SAMPLES, _actx(_depth_at(3.0, v=1.0), {"not_in_view": 0.1, "u": 0.0, "v": 1.0}))
    assert "mean of 3 samples" in r[0].reason and "approaching" not in r[0].reason


@pytest.mark.parametrize("depth, ptr", [
    (_depth_at(0.7), {"not_in_view": 0.1, "u": 0.0, "v": 0.0}),  # near enough already (0.7 ≤ 0.6 + 0.2)
    (np.zeros((91, 161), np.float32), {"not_in_view": 0.1, "u": 0.0, "v": 0.0}),  # no return at the pointer
    (None, {"not_in_view": 0.1, "u": 0.0, "v": 0.0}),  # no depth image
    (_depth_at(4.0), {"not_in_view": 0.1}),  # a pointer without a position
])
def test_approach_falls_back_to_the_mean(depth, ptr):
    r = make_strategy("explore_then_approach").rank(SAMPLES, _actx(depth, ptr))
    assert r[0].index is None and "mean of 3 samples" in r[0].reason


def test_approach_explores_while_the_target_is_out_of_view_and_checks_its_options():
    r = make_strategy("explore_then_approach").rank(SAMPLES, _actx(_depth_at(4.0), {"not_in_view": 0.9, "u": 0.0, "v": 0.0}))
    assert "exploring" in r[0].reason
    with pytest.raises(ValueError, match="approach"):
        make_strategy("explore_then_mean", approach="teleport")
    with pytest.raises(ValueError, match="standoff_m"):
        make_strategy("explore_then_approach", standoff_m=0.0)


def test_a_team_mates_sighting_comes_first_while_the_target_is_out_of_view():
    """A team-mate that stopped itself published where it saw the target: out of view, the first candidate walks
    there (1 m short on the floor, at the current height, looking at it); nearer, a turn to it when looking away;
    in view, or without a sighting, the ranking is the one without it."""
    from lime_sim.selection.explore import TEAM_REASON, TEAM_SIGHTING_KEY

    visited = [cam(0, 0), cam(1, 0)]
    S = np.stack([cam(1.5, 1.0, 90), cam(2.0, -0.5, 0)])
    out_of_view = {"pointer": {"not_in_view": 0.9, "u": 0.0, "v": 0.0}}
    plain = make_strategy("explore_then_mean").rank(S, _ctx(visited, out_of_view))
    ctx = _ctx(visited, out_of_view)
    ctx.extras[TEAM_SIGHTING_KEY] = {"point": [5.0, 3.0, 0.5], "robot": 1}
    r = make_strategy("explore_then_mean").rank(S, ctx)
    assert r[0].index is None and r[0].reason.startswith(TEAM_REASON) and "robot 1" in r[0].reason
    T = r[0].T_world_target
    # the point is 5 m away from (1, 0) along (0.8, 0.6): the camera 1 m short of it, at 1.5 m, looking at it
    assert np.allclose(T[:3, 3], [5.0 - 0.8, 3.0 - 0.6, 1.5], atol=1e-9)
    d = np.array([5.0, 3.0, 0.5]) - T[:3, 3]
    assert np.allclose(T[:3, 2], d / np.linalg.norm(d), atol=1e-9)
    team = [c for c in r if c.reason.startswith(TEAM_REASON)]
    assert r[:len(team)] == team and len(team) == 10  # from its side first, then round the point, 1 m from it
    for c in team:
        assert np.linalg.norm(c.T_world_target[:2, 3] - [5.0, 3.0]) == pytest.approx(1.0)
    assert np.allclose(team[-1].T_world_target[:3, 3], [5.8, 3.6, 1.5], atol=1e-9)  # 180°: the far side
    assert [(c.index, c.reason) for c in r[len(team):]] == [(c.index, c.reason) for c in plain]
    # near it and looking away (it is behind): a turn on the spot to it; near and facing it: nothing of the team's
    near = _ctx([cam(4.5, 4.0, 180)], out_of_view)
    near.extras[TEAM_SIGHTING_KEY] = {"point": [5.0, 4.0, 0.5], "robot": 1}
    r = make_strategy("explore_then_mean").rank(S, near)
    assert r[0].reason.startswith(TEAM_REASON) and "turning to it" in r[0].reason
    assert np.allclose(r[0].T_world_target[:3, 3], [4.5, 4.0, 1.5])
    facing = _ctx([cam(4.5, 4.0, 0)], out_of_view)
    facing.extras[TEAM_SIGHTING_KEY] = {"point": [5.0, 4.0, 0.5], "robot": 1}
    assert not make_strategy("explore_then_mean").rank(S, facing)[0].reason.startswith(TEAM_REASON)
    # in view: the paper's mean, the sighting ignored
    seen = _ctx(visited, {"pointer": {"not_in_view": 0.05, "u": 0.0, "v": 0.0}})
    seen.extras[TEAM_SIGHTING_KEY] = {"point": [5.0, 4.0, 0.5], "robot": 1}
    assert not any(c.reason.startswith(TEAM_REASON) for c in make_strategy("explore_then_mean").rank(S, seen))


def _yaw(T):
    return float(np.degrees(np.arctan2(T[1, 2], T[0, 2])))


def test_sweep_then_mean_looks_around_first_toward_the_samples_side_walking_what_the_turn_costs():
    from lime_sim.geometry.camera import Intrinsics

    absent = {"pointer": {"not_in_view": 0.995}}
    # f = 320 px on a 640 px wide image: a 90° horizontal field of view, so a turn of 0.8 × 90° = 72°, which costs
    # 7.2 units of the budget, what 0.72 m of walking costs
    K = Intrinsics.from_focal(640, 360, 320.0)
    start = camera_pose([1.0, 2.0, 1.5], yaw=0.0, pitch=np.deg2rad(-35.0))
    right = np.stack([cam(1.5, 1.5, -40), cam(1.6, 1.4, -30)])  # LIME's samples turn right; their mean 0.78 m away
    s = make_strategy("sweep_then_explore")
    ctx = SelectionContext(start, [start], np.random.default_rng(0), {}, absent, None, K)
    r = s.rank(right, ctx)
    assert r[0].index is None and r[0].reason.startswith("looking around (pointer not-in-view 0.99): turning right by "
                                                         "72°, walking 0.72 m toward the samples")
    d = np.array([0.55, -0.55]) / np.hypot(0.55, 0.55)
    np.testing.assert_allclose(r[0].T_world_target[:3, 3], [1.0 + 0.72 * d[0], 2.0 + 0.72 * d[1], 1.5], atol=1e-9)
    assert _yaw(r[0].T_world_target) == pytest.approx(-72.0)
    assert np.degrees(np.arcsin(r[0].T_world_target[2, 2])) == pytest.approx(-20.0)  # the gaze raised to 20° below level
    assert r[1].reason.startswith("exploring") and r[1].index is not None  # then explore_then_mean's ranking
    # the second turn keeps the direction even where the samples now turn left; samples nearer than the allowance:
    # the walk ends at their mean
    now = r[0].T_world_target
    p = now[:3, 3]
    left = np.stack([camera_pose(p + np.array([0.1, 0.05, 0.2]), yaw=np.deg2rad(_yaw(now) + 40)),
                     camera_pose(p + np.array([0.2, 0.1, 0.0]), yaw=np.deg2rad(_yaw(now) + 40))])
    r2 = s.rank(left, SelectionContext(now, [start, now], np.random.default_rng(0), {}, absent, None, K))
    assert "turning right" in r2[0].reason and _yaw(r2[0].T_world_target) == pytest.approx(-144.0)
    np.testing.assert_allclose(r2[0].T_world_target[:3, 3], [p[0] + 0.15, p[1] + 0.075, p[2]], atol=1e-9)  # height kept
    # on the spot
    r3 = make_strategy("sweep_then_explore", sweep_walk_m=0.0).rank(right, ctx)
    assert "on the spot" in r3[0].reason
    np.testing.assert_allclose(r3[0].T_world_target[:3, 3], [1.0, 2.0, 1.5])


def test_sweep_ends_where_every_heading_was_looked_in_then_explores_or_takes_the_mean():
    absent = {"pointer": {"not_in_view": 0.995}}
    S = np.stack([cam(0.5, 0.3, 20), cam(0.6, 0.2, 30)])  # left
    views = [cam(0, 0, 0)]
    s = make_strategy("sweep_then_explore", sweep_deg=90.0, sweep_walk_m=0.0)
    m = make_strategy("sweep_then_mean", sweep_deg=90.0, sweep_walk_m=0.0, sweeps=1)
    for want in (90.0, 180.0, -90.0):  # 0° → 90° → 180° → 270°, then 360° = 0° was looked in: done
        before = [dict(sw, heads=list(sw["heads"])) for sw in s._sweeps]
        r = s.rank(S, _ctx(views))  # a policy without a pointer: the paper's mean, the sweep untouched
        assert r[0].reason == "mean of 2 samples" and s._sweeps == before
        r = s.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.3}}))  # in view, not surely: the sweep goes on after
        assert "target in view" in r[0].reason
        r = s.rank(S, _ctx(views, absent))
        assert r[0].reason.startswith("looking around") and _yaw(r[0].T_world_target) == pytest.approx(want)
        if want == 90.0:  # a doubting pointer begins no sweep …
            fresh = make_strategy("sweep_then_mean", sweep_deg=90.0, sweep_walk_m=0.0)
            assert fresh.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.9}}))[0].reason.startswith("looked around")
        else:  # … but one begun goes on while the target is out of view
            assert s.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.6}}))[0].reason.startswith("looking around")
        np.testing.assert_allclose(m.rank(S, _ctx(views, absent))[0].T_world_target, r[0].T_world_target)
        views.append(r[0].T_world_target)
    r = s.rank(S, _ctx(views, absent))
    assert r[0].reason.startswith("exploring") and r[0].index is not None  # explore_then_mean's search
    r = m.rank(S, _ctx(views, absent))
    assert r[0].index is None and r[0].reason.startswith("looked around") and "mean of 2 samples" in r[0].reason
    np.testing.assert_allclose(r[0].T_world_target, make_strategy("mean").rank(S, _ctx(views))[0].T_world_target)
    # one sweep per episode for sweep_then_explore: it does not begin again
    assert s.rank(S, _ctx([*views, cam(1.0, 0.0, 0)], absent))[0].reason.startswith("exploring")
    two = make_strategy("sweep_then_mean", sweep_deg=90.0, sweep_walk_m=0.0, _sweeps=[dict(sw) for sw in s._sweeps])
    r = two.rank(S, _ctx([*views, cam(1.0, 0.0, 0)], absent))
    assert "view 2 of the sweep" in r[0].reason and _yaw(r[0].T_world_target) == pytest.approx(90.0)


def test_no_sweep_once_the_pointer_has_seen_the_target_surely():
    """A target lost from view on the way to it is not searched for by turning away (``seen_below``, 0.2)."""
    S = np.stack([cam(0.5, 0.3, 20), cam(0.6, 0.2, 30)])
    views = [cam(0, 0, 0)]
    s = make_strategy("sweep_then_mean", sweep_walk_m=0.0)
    assert "target in view" in s.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.3}}))[0].reason  # unsure: in view
    assert s.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.995}}))[0].reason.startswith("looking around")
    assert "target in view" in s.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.1}}))[0].reason  # seen surely
    r = s.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.995}}))
    assert r[0].reason.startswith("looked around") and "mean of 2 samples" in r[0].reason  # no more turning away
    free = make_strategy("sweep_then_mean", sweep_walk_m=0.0, seen_below=None)
    free.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.1}}))
    assert free.rank(S, _ctx(views, {"pointer": {"not_in_view": 0.995}}))[0].reason.startswith("looking around")


@pytest.mark.parametrize("bad, match", [({"seen_below": 1.5}, "seen_below"), ({"after": "walk"}, "after"), ({"sweep_deg": 5.0}, "sweep_deg"),
                                        ({"sweeps": -1}, "sweeps"), ({"sweep_walk_m": -0.1}, "sweep_walk_m"), ({"sweep_pitch_deg": (10.0, -10.0)}, "pitch")])
def test_sweep_then_mean_refuses_bad_parameters(bad, match):
    with pytest.raises(ValueError, match=match):
        make_strategy("sweep_then_mean", **bad)


def test_a_sweep_begins_after_steps_without_a_sighting_when_begin_after_is_set():
    """A doubting pointer (0.9 < 0.99) begins no sweep, unless ``begin_after`` steps in a row did not see the target;
    a step in view starts the count again."""
    S = np.stack([cam(0.5, 0.3, 20), cam(0.6, 0.2, 30)])
    views = [cam(0, 0, 0)]
    doubt, seen = {"pointer": {"not_in_view": 0.9}}, {"pointer": {"not_in_view": 0.3}}
    s = make_strategy("sweep_then_mean", sweep_walk_m=0.0, begin_after=2)
    assert s.rank(S, _ctx(views, doubt))[0].reason.startswith("looked around")  # 1 step out of view
    assert "target in view" in s.rank(S, _ctx(views, seen))[0].reason  # the count starts again
    assert s.rank(S, _ctx(views, doubt))[0].reason.startswith("looked around")  # 1
    assert s.rank(S, _ctx(views, doubt))[0].reason.startswith("looking around")  # 2 in a row: a sweep begins
    plain = make_strategy("sweep_then_mean", sweep_walk_m=0.0)
    assert all(plain.rank(S, _ctx(views, doubt))[0].reason.startswith("looked around") for _ in range(4))
    with pytest.raises(ValueError, match="begin_after"):
        make_strategy("sweep_then_mean", begin_after=0)


@pytest.mark.parametrize("verified, depth_m, within, seen", [
    (0.9, 1.0, 1.5, True),   # the verifier agrees: in view
    (0.05, 1.0, 1.5, False),  # it doubts a look-alike within reach: search on
    (0.05, 3.0, 1.5, True),  # it doubts one far off: the pointer still leads there
    (0.05, 3.0, None, False),  # without a depth limit every doubted sighting is out of view
    (None, 1.0, 1.5, True),  # no verdict (no category named): the pointer alone
])
def test_the_verifier_doubts_a_near_look_alike(verified, depth_m, within, seen):
    ptr = {"not_in_view": 0.05, "u": 0.0, "v": 0.0, **({} if verified is None else {"verified": verified})}
    s = make_strategy("explore_then_mean", min_verified=0.1, doubt_within_m=within)
    ok, why = s.target_in_view(SAMPLES, _actx(_depth_at(depth_m), ptr))
    assert ok is seen
    assert ("but the verifier" in why) is (not seen)
    # without min_verified the pointer alone decides, whatever the verifier says
    assert make_strategy("explore_then_mean").target_in_view(SAMPLES, _actx(_depth_at(depth_m), ptr))[0]


def test_the_search_walk_stretched_to_the_budget_left_per_step():
    """visited: the start at the origin, then (1, 0): 10 of a budget of 150 spent, 11 of 12 steps left, so a step
    may cost 140 / 11 = 12.73 (1.273 m of walk). A 0.5 m walk (cost 5) is stretched ×2 (the cap) to 1.0 m, a 1.0 m
    walk ×1.273; a 1.5 m walk (cost 15) and a turn of 150° (cost 15) are left as sampled. Off by default."""
    visited = [cam(0, 0), cam(1, 0)]
    info = {"pointer": {"not_in_view": 0.95, "u": 0.0, "v": 0.0}}
    st = make_strategy("explore_then_mean", stretch=(150.0, 12), stretch_max=2.0)
    for walk_m, k in ((0.5, 2.0), (1.0, 140 / 11 * 0.1 / 1.0)):
        S = np.stack([cam(1.0, walk_m)])  # sideways, away from the start
        r = st.rank(S, _ctx(visited, info))
        assert "its walk ×" in r[0].reason and r[0].index == 0
        assert np.allclose(r[0].T_world_target[:3, 3], [1.0, k * walk_m, 1.5])
        assert np.allclose(r[0].T_world_target[:3, :3], S[0][:3, :3])  # the rotation kept
        assert np.allclose(r[1].T_world_target, S[0]) and "its walk" not in r[1].reason  # then as sampled
    for S in (np.stack([cam(1.0, 1.5)]), np.stack([cam(1.0, 0.3, 150)])):
        r = st.rank(S, _ctx(visited, info))
        assert np.allclose(r[0].T_world_target, S[0]) and "its walk" not in r[0].reason
    r = make_strategy("explore_then_mean").rank(np.stack([cam(1.0, 0.5)]), _ctx(visited, info))
    assert np.allclose(r[0].T_world_target, cam(1.0, 0.5))  # no stretch unless asked
    seen = {"pointer": {"not_in_view": 0.05, "u": 0.0, "v": 0.0}}
    r = st.rank(np.stack([cam(1.0, 0.5)]), _ctx(visited, seen))
    assert all("its walk" not in c.reason for c in r)  # the target in view: the paper's mean, never stretched


def test_navigation_gives_the_stretch_only_when_its_constant_is_set(monkeypatch):
    import lime_sim.tasks.navigation as nav

    assert "stretch" not in nav.nav_strategy_params("explore_then_mean")
    monkeypatch.setattr(nav, "NAV_STRETCH", 1.5)
    p = nav.nav_strategy_params("explore_then_mean", steps=10, budget=120.0)
    assert (p["stretch"], p["stretch_max"]) == ((120.0, 10), 1.5)
    assert "stretch" not in nav.nav_strategy_params("mean")


@pytest.mark.parametrize("bad", [{"stretch": (0.0, 12)}, {"stretch": (150.0, 0)}, {"stretch": (150.0, 12), "stretch_max": 0.5}])
def test_a_bad_stretch_is_refused(bad):
    with pytest.raises(ValueError, match="stretch"):
        make_strategy("explore_then_mean", **bad)
