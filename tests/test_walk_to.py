"""The walk-to clip: walk to an object from afar along the shortest walk, looking where it goes and turning to the
object at the end; every pair of it says "go to <that object>", in view or not (navigation's repeated intent)."""

from __future__ import annotations

import numpy as np
import pytest

from lime_sim.data.labellers.base import PairContext
from lime_sim.data.labellers.privileged import PrivilegedLabeller
from lime_sim.data.mining import WALK_TO_MAX_GAP, select_pairs
from lime_sim.data.pose import DisplacementFilter, pose_summary
from lime_sim.data.trajectories import (
    INTERACTIONS,
    WALK_TO_GAZE_BACK_FRAMES,
    WALK_TO_MAX_FRAMES,
    WALK_TO_RANGE,
    WALK_TO_STEP,
    Trajectory,
    TrajectoryConfig,
    _Nav,
    walk_to,
)
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import relative, wrap_angle, yaw_pitch_of

INTR = Intrinsics.from_focal(192, 108, 300 * 192 / 640)


@pytest.fixture(scope="module")
def flat():
    from lime_sim.world.generator import generate_apartment
    from lime_sim.world.scene import build_scene

    return build_scene(generate_apartment(1801, "apartment"))


def _walks(scene, n_objects: int = 6, seeds: int = 3):
    nav = _Nav(scene)
    objs = [o for o in scene.objects if o.parent is None][:n_objects]
    for inst in objs:
        for seed in range(seeds):
            Ts = walk_to(scene, nav, inst, np.random.default_rng(seed), TrajectoryConfig(), 9)
            if Ts is not None:
                yield inst, Ts


def test_walk_to_follows_the_way_and_ends_facing_the_object(flat):
    made = other_room = down = 0
    for inst, Ts in _walks(flat):
        made += 1
        xy = Ts[:, :2, 3]
        steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        assert len(Ts) <= WALK_TO_MAX_FRAMES
        assert np.all(np.abs(steps - WALK_TO_STEP) < 0.02)  # evenly spaced along the walk
        assert steps.sum() <= WALK_TO_RANGE[1] + 0.1
        # free standing at every frame and the end near the object
        assert (flat.occupancy().clearance(xy) > 0.2).all()
        lo, hi = inst.aabb
        gap = np.linalg.norm(np.maximum(0, np.maximum(lo[:2] - xy[-1], xy[-1] - hi[:2])))
        assert gap <= 1.2 + WALK_TO_STEP + 0.05  # the stand-off (0.5–1.2 m) or the last whole step before it
        # ends looking at the object, walks looking where it goes (not at the object) early on
        yaws = np.array([yaw_pitch_of(T)[0] for T in Ts])
        d = inst.center[:2] - xy[-1]
        assert abs(np.degrees(wrap_angle(yaws[-1] - np.arctan2(d[1], d[0])))) < 10
        k = WALK_TO_GAZE_BACK_FRAMES
        if len(Ts) > k + 3:  # once the gaze is back (k frames), it looks along the way
            head = np.arctan2(*(xy[k + 2] - xy[k])[::-1])
            assert abs(np.degrees(wrap_angle(yaws[k + 1] - head))) < 35
            pitches = np.array([yaw_pitch_of(T)[1] for T in Ts])
            assert np.degrees(pitches[k]) > -20  # about level again
            down += int(np.degrees(pitches[0]) < -14)
        r0, r1 = flat.room_of(xy[0]), flat.room_of(inst.center[:2])
        other_room += int(r0 is not None and r1 is not None and r0.name != r1.name)
    assert made >= 10
    assert other_room >= made // 2  # from another room when one is reachable
    assert made // 5 <= down <= made - made // 5  # some start with the gaze down (WALK_TO_GAZE_OFF_P), most not all
    assert "walk_to" in INTERACTIONS


def test_walk_to_pairs_are_short_steps_and_arrivals():
    Ts = np.stack([np.eye(4) for _ in range(20)])
    Ts[:, 2, 3] = np.arange(20) * WALK_TO_STEP  # walking forward (OpenCV +z)
    traj = Trajectory("interaction", "walk_to", Ts, INTR, target="x")
    pairs = select_pairs(traj, np.ones(20, bool), DisplacementFilter(), 16, np.random.default_rng(0))
    assert len(pairs) == 16
    assert all(0 < j - i <= WALK_TO_MAX_GAP for i, j in pairs)
    assert any(j == 19 for _, j in pairs)  # arrivals are always in
    assert any(i == 0 for i, _ in pairs)  # and the first steps (a gaze brought back to the way)
    assert (0, 19) not in pairs  # never the whole walk in one step


def _labelled_walk_pairs(flat, extras: dict):
    """(object, pair context, label) of pairs 3 frames apart along the first walks of ``_walks``, labelled with the
    walk's object as the route target (``extras`` adds e.g. its route kind)."""
    from lime_sim.world.backend import make_backend

    lab = PrivilegedLabeller()
    be = make_backend("pybullet", renderer="tiny")
    be.load_scene(flat)
    try:
        for inst, Ts in list(_walks(flat, n_objects=4, seeds=2))[:5]:
            for i in range(0, len(Ts) - 3, 4):
                Ta, Tb = Ts[i], Ts[i + 3]
                fa, fb = be.render(INTR, Ta), be.render(INTR, Tb)
                ctx = PairContext(fa.rgb, fb.rgb, Ta, Tb, INTR, pose_summary(relative(Ta, Tb)), fa.depth, fb.depth,
                                  fa.seg, fb.seg, flat, extras={"route_target": inst, **extras})
                yield inst, ctx, lab.label(ctx, np.random.default_rng(i))
    finally:
        be.close()


def test_every_walk_to_pair_asks_to_go_to_its_object_even_out_of_view(flat):
    named = unseen = 0
    for inst, ctx, label in _labelled_walk_pairs(flat, {}):
        nav = [m for m in ctx.extras["intent_meta"] if m["kind"] == "navigate"]
        if not label.info_gain_present:
            continue
        assert len(nav) == 1 and nav[0]["target"]["id"] == inst.id  # only the walk's own object
        named += 1
        unseen += int(not nav[0]["target"]["visible"])
        texts = [it.text for it in label.intentions if it.kind == "navigate"]
        assert texts and all(inst.category in t or any(s in t for s in _synonyms(inst.category)) for t in texts)
    assert named >= 8 and unseen >= 1


def test_every_search_to_pair_asks_to_find_its_object_and_nothing_else_of_the_way(flat):
    """A search that knows where the object is (route kind "find"): every informative pair asks "find <it>" — "the
    way to it" while it is out of view, "it comes into view" once it is — and "go to" nothing but it (its arrival)."""
    from lime_sim.language.intents import TEMPLATES

    named = unseen = 0
    for inst, ctx, label in _labelled_walk_pairs(flat, {"route_kind": "find"}):
        if not label.info_gain_present:
            continue
        metas = ctx.extras["intent_meta"]
        assert all(m["target"]["id"] == inst.id for m in metas if m["kind"] == "navigate")  # its arrival only
        mine = [m for m in metas if m["kind"] == "find" and m["target"]["id"] == inst.id]
        assert len(mine) == 1
        named += 1
        if mine[0]["situation"] == "route":
            unseen += 1
            assert mine[0]["caption"].startswith("the way to ")
        heads = {t.split("{obj}")[0] for t in TEMPLATES["find"]["object"]}
        texts = [it.text for it in label.intentions if it.kind == "find" and it.anchor == mine[0]["anchor"]]
        assert texts and all(any(t.startswith(h) for h in heads) for t in texts)
    assert named >= 8 and unseen >= 1


def _synonyms(category: str) -> tuple[str, ...]:
    from lime_sim.world.assets import ASSETS

    return ASSETS[category].synonyms if category in ASSETS else ()


def test_walks_arrive_where_the_navigation_judge_calls_the_object_reached(flat):
    """The arrival of a walk (walk_to, and walk_from from a visited pose) lies inside the task's approach threshold,
    with the eye lowered toward low objects, and the rendered arrival shows the object the way the judge asks for
    (before: 43 of 94 train-scene walks ended beyond the threshold — tv stands and coffee tables all of them)."""
    from lime_sim.data.trajectories import ARRIVE_EYE_MIN_Z, ARRIVE_THRESHOLD_SHARE, walk_from
    from lime_sim.geometry.se3 import camera_pose
    from lime_sim.tasks.benchmark.judges import aabb_distance, visibility
    from lime_sim.tasks.navigation import target_threshold
    from lime_sim.world.backend import make_backend

    intr = Intrinsics.from_focal(320, 180, 150)
    be = make_backend("pybullet", renderer="tiny")
    be.load_scene(flat)
    nav = _Nav(flat)
    ends, low_lowered, seen = [], 0, 0
    try:
        for k, (inst, Ts) in enumerate(_walks(flat, n_objects=8, seeds=2)):
            ends.append((inst, Ts[-1]))
            if k % 2 == 0:  # the same rule from a visited pose, when the walk is not cut
                p = nav.random_free(np.random.default_rng(k), min_clear=0.5)
                Tf = walk_from(nav, inst, np.random.default_rng(k), TrajectoryConfig(), camera_pose([p[0], p[1], 1.5], 0.0, 0.0))
                if Tf is not None and len(Tf) < WALK_TO_MAX_FRAMES:
                    ends.append((inst, Tf[-1]))
        assert len(ends) >= 12
        for inst, T in ends:
            lo, hi = inst.aabb
            eye = T[:3, 3]
            assert aabb_distance(eye, (lo, hi)) <= ARRIVE_THRESHOLD_SHARE * target_threshold(inst) + 1e-9, inst.category
            assert ARRIVE_EYE_MIN_Z - 1e-9 <= eye[2] <= TrajectoryConfig().eye_height[1] + 1e-9
            low_lowered += int(hi[2] < 0.8 and eye[2] < TrajectoryConfig().eye_height[0])
            f = be.render(intr, T)
            seen += int(visibility(inst, f.seg, f.depth, intr, T).recognisable)
    finally:
        be.close()
    assert low_lowered >= 1  # some low object was walked up to with the eye lowered
    assert seen >= 0.8 * len(ends), (seen, len(ends))


def test_look_alikes_share_the_colour_or_the_category_and_never_are_the_object(flat):
    from lime_sim.data.trajectories import look_alikes

    n = 0
    for inst in [o for o in flat.objects if not o.is_structure]:
        la = look_alikes(flat, inst)
        for o in la:
            assert o.id != inst.id and not o.is_structure
            assert o.color == inst.color or o.category == inst.category
        # and every object left out matches neither
        names = {o.name for o in la}
        for o in flat.objects:
            if o.id != inst.id and not o.is_structure and o.name not in names:
                assert o.color != inst.color and o.category != inst.category
        n += len(la)
    assert n > 0


def test_walk_past_starts_looking_at_a_look_alike_and_walks_on_to_the_object(flat):
    """The hard negatives of "go to": the first frame faces an object of the target's colour or category (at least
    WALK_PAST_APART_M from it, 0.6–2.2 m off), the last faces the target at arrival; every pair names the target,
    so the look-alike frames teach "not in view, walk on"."""
    from lime_sim.data.trajectories import WALK_PAST_APART_M, WALK_PAST_START_M, look_alikes, walk_past
    from lime_sim.geometry.se3 import yaw_pitch_of

    nav = _Nav(flat)
    made = 0
    for inst in [o for o in flat.objects if o.parent is None and look_alikes(flat, o)][:6]:
        for seed in range(2):
            Ts = walk_past(flat, nav, inst, np.random.default_rng(seed), TrajectoryConfig(), 9)
            if Ts is None:
                continue
            made += 1
            xy = Ts[:, :2, 3]
            assert (flat.occupancy().clearance(xy) > 0.2).all()
            yaw0 = yaw_pitch_of(Ts[0])[0]
            faced = []
            for o in look_alikes(flat, inst):
                d = o.center[:2] - xy[0]
                lo, hi = o.aabb
                gap = np.linalg.norm(np.maximum(0, np.maximum(lo[:2] - xy[0], xy[0] - hi[:2])))
                if abs(np.degrees(wrap_angle(yaw0 - np.arctan2(d[1], d[0])))) < 1.0 and gap <= WALK_PAST_START_M[1] + 0.05:
                    faced.append(o)
            assert faced, "the first frame faces no look-alike"
            assert any(np.linalg.norm(o.center[:2] - inst.center[:2]) >= WALK_PAST_APART_M for o in faced)
            d = inst.center[:2] - xy[-1]
            assert abs(np.degrees(wrap_angle(yaw_pitch_of(Ts[-1])[0] - np.arctan2(d[1], d[0])))) < 10
    assert made >= 4
    assert INTERACTIONS["walk_past"][0] is walk_past
