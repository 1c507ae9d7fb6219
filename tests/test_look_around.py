"""The look-around search clip: turn on the spot, always to the left, until the named object is centred; its
"find" pairs then all turn the same way (what a memoryless searcher can learn)."""

from __future__ import annotations

import numpy as np

from lime_sim.data.labellers.base import PairContext
from lime_sim.data.labellers.privileged import PrivilegedLabeller
from lime_sim.data.pose import pose_summary
from lime_sim.data.trajectories import INTERACTIONS, SEARCH_TURN_SIGN, TrajectoryConfig, _Nav, look_around
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import relative, wrap_angle, yaw_pitch_of

INTR = Intrinsics.from_focal(192, 108, 300 * 192 / 640)


def test_look_around_turns_left_on_the_spot_until_the_object_is_centred(studio_scene):
    nav = _Nav(studio_scene)
    inst = studio_scene.by_name("grey sofa")
    made = 0
    for seed in range(8):
        Ts = look_around(studio_scene, nav, inst, np.random.default_rng(seed), TrajectoryConfig(), 9)
        if Ts is None:
            continue
        made += 1
        eyes = Ts[:, :3, 3]
        assert np.allclose(eyes, eyes[0])  # on the spot
        yaws = np.array([yaw_pitch_of(T)[0] for T in Ts])
        steps = wrap_angle(np.diff(yaws))
        assert SEARCH_TURN_SIGN == 1.0 and (steps >= -1e-9).all()  # always to the left (counter-clockwise)
        total = np.degrees(steps.sum())
        assert 60 - 1e-6 <= total <= 140 + 1e-6
        d = inst.center - eyes[0]
        yaw_t = np.arctan2(d[1], d[0])
        assert abs(np.degrees(wrap_angle(yaws[-1] - yaw_t))) <= 8 + 1e-6  # ends facing the object
        assert abs(np.degrees(wrap_angle(yaws[0] - yaw_t))) >= 52  # started looking elsewhere
    assert made >= 6
    assert "look_around" in INTERACTIONS


def test_look_around_pairs_are_find_intents_that_turn_left(studio_scene, studio_backend):
    nav = _Nav(studio_scene)
    lab = PrivilegedLabeller()
    finds = 0
    for name in ("grey sofa", "bookshelf", "white bed", "dining table"):
        inst = studio_scene.by_name(name)
        for seed in range(4):
            Ts = look_around(studio_scene, nav, inst, np.random.default_rng(seed), TrajectoryConfig(), 9)
            if Ts is None:
                continue
            Ta, Tb = Ts[0], Ts[-1]
            fa, fb = studio_backend.render(INTR, Ta), studio_backend.render(INTR, Tb)
            T_ab = relative(Ta, Tb)
            ctx = PairContext(fa.rgb, fb.rgb, Ta, Tb, INTR, pose_summary(T_ab), fa.depth, fb.depth, fa.seg, fb.seg,
                              studio_scene)
            label = lab.label(ctx, np.random.default_rng(seed))
            metas = [m for m in ctx.extras["intent_meta"] if m["kind"] == "find"]
            for m in metas:
                finds += 1
                assert not m["target"]["visible"]  # a find target is out of the start view
                assert "left" not in m["caption"] and "right" not in m["caption"]  # no side word the start can't support
            if metas:
                # in the start camera (OpenCV: x right, z forward) the goal's optical axis points to the left
                assert T_ab[0, 2] < 0
                assert label.motion_type in ("turn_left", "compound")
    assert finds >= 3
