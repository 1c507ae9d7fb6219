"""The pointer's close-ups (lime_sim.policy.zoom): geometry by hand, the warp against a drawn image, and the policy
answering from a close-up only when the whole image's pointer does not see the target and a close-up does."""

import math

import numpy as np
import pytest

from lime_sim.geometry.camera import Intrinsics
from lime_sim.policy import make_policy
from lime_sim.policy.zoom import (
    close_ups,
    pixel_to_uv,
    render,
    to_camera_poses,
    to_camera_uv,
    turn_to,
    uv_to_pixel,
)
from tests.test_policy import TINY_LIME, observation

INTR = Intrinsics.from_focal(640, 360, 300.0)
GRID = (9, 16)  # the small backbone's patches at 256 × 144


def test_pointer_uv_and_pixels_round_trip_in_the_model_s_convention():
    # patch centres map to ±1: the first of 16 columns of 40 px is centred at pixel 19.5, the last at 619.5
    assert uv_to_pixel(-1.0, -1.0, GRID, 640, 360) == pytest.approx((19.5, 19.5))
    assert uv_to_pixel(1.0, 1.0, GRID, 640, 360) == pytest.approx((619.5, 339.5))
    assert uv_to_pixel(0.0, 0.0, GRID, 640, 360) == pytest.approx((319.5, 179.5))
    assert pixel_to_uv(*uv_to_pixel(0.3, -0.7, GRID, 256, 144), GRID, 256, 144) == pytest.approx((0.3, -0.7))


def test_close_ups_tile_the_image_and_map_their_centres_back():
    views = close_ups(INTR, 2.0, 256, 144)
    assert len(views) == 9  # ceil(2) + 1 = 3 per axis
    xs = sorted({v.centre[0] for v in views})
    ys = sorted({v.centre[1] for v in views})
    # half a close-up's width (640 / 2 / 2 = 160 px) from each edge, pixel centres at integers
    np.testing.assert_allclose(xs, [159.5, 319.5, 479.5])
    np.testing.assert_allclose(ys, [89.5, 179.5, 269.5])
    for v in views:
        np.testing.assert_allclose(v.R @ v.R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(v.R) == pytest.approx(1.0)
        # the close-up's optical axis passes through its centre pixel
        ray = v.R @ np.array([0.0, 0.0, 1.0])
        p = INTR.K @ (ray / ray[2])
        np.testing.assert_allclose(p[:2], v.centre, atol=1e-9)
        # the close-up's centre is its optical axis: the camera image's pixel it was aimed at
        assert to_camera_uv(0.0, 0.0, INTR, v, GRID) == pytest.approx(pixel_to_uv(*v.centre, GRID, 640, 360))
        assert v.K[0, 0] == pytest.approx(300.0 * 2 * 256 / 640)
    assert len(close_ups(INTR, 1.5, 256, 144)) == 9  # ceil(1.5) + 1 = 3
    assert len(close_ups(INTR, 3.0, 256, 144)) == 16
    with pytest.raises(ValueError, match="zoom must be > 1"):
        close_ups(INTR, 1.0, 256, 144)


def test_turn_to_has_no_roll_about_the_camera_rows():
    R = turn_to(np.array([0.3, -0.2, 1.0]))
    np.testing.assert_allclose(R @ [0, 0, 1], np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0]))
    assert (R @ [1, 0, 0])[1] == pytest.approx(0.0, abs=1e-12)  # the close-up's x axis stays in the camera's x-z plane


def test_the_warp_shows_a_drawn_square_twice_as_large_where_the_homography_says():
    rgb = np.zeros((360, 640, 3), np.uint8)
    rgb[170:190, 310:330] = 255  # 20 × 20 px at the image centre
    views = close_ups(INTR, 2.0, 256, 144)
    img = render(rgb, INTR, views[4])  # the central close-up
    ys, xs = np.nonzero(img[..., 0] > 127)
    # 20 px × zoom 2 × (256 / 640) = 16 px, centred
    assert xs.max() - xs.min() + 1 == 16 and ys.max() - ys.min() + 1 == 16
    assert xs.mean() == pytest.approx(127.5, abs=0.6) and ys.mean() == pytest.approx(71.5, abs=0.6)
    # an off-centre square: where the close-up shows it maps back to where it was drawn
    rgb2 = np.zeros_like(rgb)
    rgb2[250:262, 500:512] = 255
    best = max(views, key=lambda v: int((render(rgb2, INTR, v)[..., 0] > 127).sum()))
    im2 = render(rgb2, INTR, best)
    ys, xs = np.nonzero(im2[..., 0] > 127)
    cu, cw = to_camera_uv(*pixel_to_uv(xs.mean(), ys.mean(), GRID, 256, 144), INTR, best, GRID)
    assert uv_to_pixel(cu, cw, GRID, 640, 360) == pytest.approx((505.5, 255.5), abs=1.0)


def test_close_up_poses_turn_back_into_the_camera_frame():
    v = close_ups(INTR, 2.0, 256, 144)[2]  # top right
    T = np.eye(4)[None].repeat(2, 0)
    T[0, :3, 3] = [0.0, 0.0, 1.0]  # 1 m along the close-up's optical axis
    out = to_camera_poses(T, v)
    ray = v.R @ [0.0, 0.0, 1.0]
    np.testing.assert_allclose(out[0, :3, 3], ray)
    np.testing.assert_allclose(out[1, :3, :3], v.R)  # "stay" turns the camera to look where the close-up looks
    assert ray[0] > 0 and ray[1] < 0  # right of and above the camera's axis


def _policy(**kw):
    return make_policy("lime", **{**TINY_LIME, **kw})


def test_the_policy_answers_from_a_close_up_only_when_the_whole_image_misses_the_target(monkeypatch):
    obs = observation()
    plain = _policy(zoom=0)
    zoomed = _policy(zoom=2.0, zoom_overrule=0.0)  # the overrule has its own test below
    a = plain.propose(obs, "go to the red bowl", 3, np.random.default_rng(1))
    model = zoomed.model
    calls = []

    def pointer(prefix):  # the whole image first, then the close-ups in order
        k = len(calls)
        calls.append(k)
        if k == 0:
            return {"not_in_view": whole, "u": 0.0, "v": 0.0}
        return {"not_in_view": 0.01 if k == 3 else 0.9, "u": 0.0, "v": 0.0}

    # the whole image sees it: no close-up is looked at, the answer is the plain policy's
    whole = 0.1
    monkeypatch.setattr(model, "pointer_of", pointer)
    b = zoomed.propose(obs, "go to the red bowl", 3, np.random.default_rng(1))
    np.testing.assert_allclose(b.T_cam_target, a.T_cam_target)
    assert len(calls) == 2 and "close_up" not in b.info["pointer"]  # once in _close_up, once in predict
    # the whole image says absent, the 3rd close-up (top right) sees it
    calls.clear()
    whole = 0.8
    c = zoomed.propose(obs, "go to the red bowl", 3, np.random.default_rng(1))
    bc = model.backbone.config
    views = close_ups(obs.intrinsics, 2.0, bc.image_width, bc.image_height)
    assert len(calls) == 1 + len(views) + 1  # the whole image, every close-up, the chosen one again in predict
    info = c.info["pointer"]["close_up"]
    assert info["view"] == 2 and info["not_in_view_whole"] == 0.8
    u, w = to_camera_uv(0.0, 0.0, obs.intrinsics, views[2], bc.grid)
    assert c.info["pointer"]["u"] == pytest.approx(u) and c.info["pointer"]["v"] == pytest.approx(w)
    # no close-up sees it either: the plain answer
    calls.clear()
    monkeypatch.setattr(model, "pointer_of", lambda prefix: {"not_in_view": 0.9, "u": 0.0, "v": 0.0})
    d = zoomed.propose(obs, "go to the red bowl", 3, np.random.default_rng(1))
    np.testing.assert_allclose(d.T_cam_target, a.T_cam_target)


def test_the_close_up_answer_is_the_close_up_image_s_prediction_turned_back(monkeypatch):
    obs = observation()
    zoomed = _policy(zoom=2.0)
    model = zoomed.model
    bc = model.backbone.config
    w, h = bc.image_width, bc.image_height
    views = close_ups(obs.intrinsics, 2.0, w, h)
    from lime_sim.policy.zoom import render as render_view

    target = render_view(obs.rgb, obs.intrinsics, views[7])
    real_pointer = model.pointer_of

    def pointer(prefix):
        p = real_pointer(prefix)
        img_is_target = getattr(prefix, "_is_target", False)
        return {**p, "not_in_view": 0.01 if img_is_target else 0.99}

    real_encode = model.encode

    def encode(image, intent):
        pre = real_encode(image, intent)
        pre._is_target = np.array_equal(np.asarray(image), target)
        return pre

    monkeypatch.setattr(model, "pointer_of", pointer)
    monkeypatch.setattr(model, "encode", encode)
    got = zoomed.propose(obs, "go to the red bowl", 4, np.random.default_rng(5))
    # what the plain policy answers for the close-up image itself, as a camera at the close-up's pose
    plain = _policy(zoom=0)
    from lime_sim.geometry.camera import Intrinsics as I
    from lime_sim.observation import Observation

    vobs = Observation(rgb=target, depth=np.zeros((h, w), np.float32), seg=np.zeros((h, w), np.int32),
                       intrinsics=I.from_K(views[7].K, w, h), T_world_cam=obs.T_world_cam, extras={})
    ref = plain.propose(vobs, "go to the red bowl", 4, np.random.default_rng(5))
    assert got.info["pointer"]["close_up"]["view"] == 7
    # the pointer alone (what the error budget checks) says the same as the proposal
    p = zoomed.pointer(obs, "go to the red bowl")
    assert p["close_up"]["view"] == 7 and p["u"] == pytest.approx(got.info["pointer"]["u"])
    assert p["not_in_view"] == pytest.approx(got.info["pointer"]["not_in_view"])
    np.testing.assert_allclose(got.T_cam_target, to_camera_poses(ref.T_cam_target, views[7]), atol=1e-9)


def test_a_confident_close_up_overrules_the_whole_image_only_where_it_points_elsewhere(monkeypatch):
    obs = observation()
    bc = _policy(zoom=0).model.backbone.config
    views = close_ups(obs.intrinsics, 2.0, bc.image_width, bc.image_height)
    # the whole image points where close-up 2 (top right) looks: (u, v) of its centre over the camera image
    u2, v2 = to_camera_uv(0.0, 0.0, obs.intrinsics, views[2], bc.grid)
    u6, v6 = to_camera_uv(0.0, 0.0, obs.intrinsics, views[6], bc.grid)  # bottom left, far from it

    def run(whole_nv, whole_uv, seeing, overrule):
        pol = _policy(zoom=2.0, zoom_overrule=overrule)
        calls = []

        def pointer(prefix):
            k = len(calls)
            calls.append(k)
            if k == 0:
                return {"not_in_view": whole_nv, "u": whole_uv[0], "v": whole_uv[1]}
            return {"not_in_view": 0.01 if k - 1 == seeing else 0.9, "u": 0.0, "v": 0.0}

        monkeypatch.setattr(pol.model, "pointer_of", pointer)
        return pol.propose(obs, "go to the red bowl", 3, np.random.default_rng(1)).info["pointer"].get("close_up")

    assert run(0.1, (u2, v2), 6, 0.0) is None  # overruling off: the whole image's answer
    got = run(0.1, (u2, v2), 6, 40.0)  # close-up 6 sees it, far from where the whole image points
    assert got is not None and got["view"] == 6 and got["not_in_view_whole"] == 0.1
    assert run(0.1, (u6, v6), 6, 40.0) is None  # it sees it where the whole image points: no overrule
    assert run(0.005, (u2, v2), 6, 40.0) is None  # the whole image is the more confident
    assert run(0.1, (u2, v2), None, 40.0) is None  # no close-up sees it
    # the pixel distance decides: close-up 6's centre lies this far from close-up 2's
    from lime_sim.policy.zoom import uv_to_pixel

    gap = math.dist(uv_to_pixel(u2, v2, bc.grid, obs.intrinsics.width, obs.intrinsics.height),
                    uv_to_pixel(u6, v6, bc.grid, obs.intrinsics.width, obs.intrinsics.height))
    assert run(0.1, (u2, v2), 6, gap - 1.0) is not None and run(0.1, (u2, v2), 6, gap + 1.0) is None


def test_zoom_settings_are_checked():
    with pytest.raises(ValueError, match="zoom must be 0"):
        _policy(zoom=1.0)
    with pytest.raises(ValueError, match="zoom_accept"):
        _policy(zoom=2.0, zoom_accept=0.6, zoom_below=0.5)
    with pytest.raises(ValueError, match="zoom_overrule"):
        _policy(zoom=2.0, zoom_overrule=-1.0)


def test_navigation_looks_without_close_ups_unless_told_and_other_tasks_keep_the_default():
    from lime_sim.tasks.mission import MissionConfig
    from lime_sim.tasks.navigation import NAV_CLOSE_UPS, draw_episode, nav_episode_config
    from lime_sim.world.catalog import load_scene

    d = draw_episode(load_scene("two_rooms"), np.random.default_rng(0), target="silver fridge")
    assert NAV_CLOSE_UPS == 0.0
    assert nav_episode_config("two_rooms", 0, d, "lime").policy.params == {"zoom": 0.0}
    given = nav_episode_config("two_rooms", 0, d, "lime", {"checkpoint": "ck", "zoom": 2.0}).policy.params
    assert given == {"checkpoint": "ck", "zoom": 2.0}
    assert nav_episode_config("two_rooms", 0, d, "oracle").policy.params == {}
    # the policy's own default (the benchmark, scanning, serving) keeps its close-ups
    from lime_sim.policy.lime import LimePolicyConfig

    assert LimePolicyConfig().zoom == 2.0 and LimePolicyConfig().zoom_accept == 0.05
    assert LimePolicyConfig().zoom_overrule == 40.0
    assert "zoom" not in MissionConfig(scene="two_rooms", target="red bowl").policy_params()


def test_scanning_keeps_its_close_ups_without_the_overrule_unless_told():
    from lime_sim.tasks.scan import SCAN_CLOSE_UP_OVERRULE, scan_episode_config

    assert SCAN_CLOSE_UP_OVERRULE == 0.0
    assert scan_episode_config("studio", 0, "teddy bear", "lime").policy.params == {"zoom_overrule": 0.0}
    given = scan_episode_config("studio", 0, "teddy bear", "lime", {"zoom_overrule": 40.0}).policy.params
    assert given == {"zoom_overrule": 40.0}
    assert scan_episode_config("studio", 0, "teddy bear", "nbv").policy.params == {}
