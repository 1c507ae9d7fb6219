"""Arrival framing from the robot's own depth: the pointed object's region, the stand-off, the framing pose.

Depth images are ray-cast here by hand (a floor at z = 0, a wall at x = WALL_X, axis-aligned boxes), so the
expected region and distances are known exactly."""

from __future__ import annotations

import numpy as np
import pytest

from lime_sim.embodiment.base import default_camera
from lime_sim.geometry.camera import project
from lime_sim.geometry.se3 import camera_pose
from lime_sim.selection.framing import Framing, framing_pose, object_region

WALL_X = 4.0
INTR = default_camera(320, 180)


def _aabb_distance(p, lo, hi):
    return float(np.linalg.norm(np.maximum(np.maximum(lo - p, 0), p - hi)))


def raycast(T_world_cam: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray]], wall: bool = True):
    """(depth along the optical axis, index of what each pixel sees: -2 floor, -1 wall, k box k, -3 nothing)."""
    H, W = INTR.height, INTR.width
    v, u = np.mgrid[0:H, 0:W]
    dc = np.stack([(u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy, np.ones_like(u, float)], axis=-1)
    R, o = T_world_cam[:3, :3], T_world_cam[:3, 3]
    d = dc @ R.T  # world ray per pixel, its camera z component is 1
    t = np.full((H, W), np.inf)
    hit = np.full((H, W), -3)
    with np.errstate(divide="ignore", invalid="ignore"):
        tf = -o[2] / d[..., 2]
        m = (tf > 0) & (tf < t)
        t[m], hit[m] = tf[m], -2
        if wall:
            tw = (WALL_X - o[0]) / d[..., 0]
            m = (tw > 0) & (tw < t)
            t[m], hit[m] = tw[m], -1
        for k, (lo, hi) in enumerate(boxes):
            t1, t2 = (lo - o) / d, (hi - o) / d
            tn = np.nanmax(np.minimum(t1, t2), axis=-1)
            tx = np.nanmin(np.maximum(t1, t2), axis=-1)
            m = (tx >= tn) & (tn > 0) & (tn < t)
            t[m], hit[m] = tn[m], k
    depth = np.where(np.isfinite(t), t, 0.0).astype(np.float32)  # t is the depth: the ray's camera z is 1
    return depth, hit


def pointer_at(point, T):
    uv, _ = project(np.asarray(point)[None], INTR.K, T)
    return 2 * uv[0, 0] / (INTR.width - 1) - 1, 2 * uv[0, 1] / (INTR.height - 1) - 1


def _box(cx, cy, sx, sy, sz):
    return np.array([cx - sx / 2, cy - sy / 2, 0.0]), np.array([cx + sx / 2, cy + sy / 2, sz])


def test_the_region_is_the_pointed_box_without_the_floor_and_the_wall_it_stands_against():
    box = _box(WALL_X - 0.25, 0.0, 0.5, 0.8, 0.6)  # against the wall: the wall meets it at a concave crease
    T = camera_pose([1.6, 0.3, 1.2], 0.0, -0.35)
    depth, hit = raycast(T, [box])
    u, v = pointer_at([box[0][0], 0.0, 0.4], T)
    mask, P = object_region(depth, INTR.K, T, u, v)
    Q = P[mask]
    assert (hit[mask] == 0).mean() > 0.98  # the box's pixels only
    assert mask.sum() > 0.9 * (hit == 0).sum()  # and nearly all of them (the crease's own pixels are cut)
    assert Q[:, 2].min() >= 0.05 - 1e-6 and Q[:, 0].max() <= WALL_X - 1e-3
    # the floor under the pointer is nothing to frame
    assert object_region(depth, INTR.K, T, *pointer_at([2.5, 0.3, 0.0], T)) is None


def test_a_small_object_seen_from_afar_is_framed_nearer_and_whole():
    box = _box(2.6, 0.2, 0.4, 0.4, 0.5)
    T = camera_pose([1.2, 0.0, 1.2], 0.0, -0.3)  # 1.2 m from the box's near face
    depth, _ = raycast(T, [box], wall=False)
    out = framing_pose(depth, INTR, T, *pointer_at([2.4, 0.2, 0.3], T))
    assert out is not None
    goal, info = out
    d_goal = _aabb_distance(goal[:3, 3], *box)
    assert d_goal < _aabb_distance(T[:3, 3], *box) - 0.3 and d_goal <= Framing().near_m + Framing().above_m
    corners = np.array([[x, y, z] for x in (box[0][0], box[1][0]) for y in (box[0][1], box[1][1])
                        for z in (0.0, box[1][2])])
    uv, zc = project(corners, INTR.K, goal)  # the whole box in the framed view
    assert (zc > 0).all() and (uv[:, 0] >= 0).all() and (uv[:, 0] <= INTR.width - 1).all()
    assert (uv[:, 1] >= 0).all() and (uv[:, 1] <= INTR.height - 1).all()
    assert not info["border"] and info["size_m"] == pytest.approx(0.5, abs=0.1)


def test_an_object_cut_off_by_the_border_gets_no_framing_step():
    box = _box(2.0, 0.0, 0.9, 2.4, 0.5)  # a bed-sized box 0.55 m ahead: the frame cuts it at both sides
    T = camera_pose([1.0, 0.0, 1.0], 0.0, -0.6)
    depth, hit = raycast(T, [box], wall=False)
    assert (hit[:, 0] == 0).any() and (hit[:, -1] == 0).any()
    mask, _ = object_region(depth, INTR.K, T, *pointer_at([1.6, 0.0, 0.5], T))
    assert (hit[mask] == 0).all() and mask[:, 0].any()
    assert framing_pose(depth, INTR, T, *pointer_at([1.6, 0.0, 0.5], T)) is None


def test_a_chair_is_one_region_though_its_seat_and_back_meet_at_a_concave_crease():
    seat, back = _box(2.5, 0.0, 0.5, 0.5, 0.45), _box(2.7, 0.0, 0.1, 0.5, 0.95)
    T = camera_pose([1.2, 0.0, 1.2], 0.0, -0.4)
    depth, hit = raycast(T, [seat, back])
    mask, _ = object_region(depth, INTR.K, T, *pointer_at([2.3, 0.0, 0.45], T))  # pointed at the seat
    assert mask[hit == 1].mean() > 0.9 and mask[hit == 0].mean() > 0.9 and not mask[hit == -1].any()


def test_an_object_seen_whole_and_near_needs_no_framing():
    box = _box(2.0, 0.0, 0.4, 0.4, 0.5)
    T = camera_pose([1.25, 0.0, 0.8], 0.0, -0.5)  # 0.63 m from its nearest edge, looking at it
    depth, hit = raycast(T, [box], wall=False)
    assert not ((hit[0] == 0).any() or (hit[-1] == 0).any() or (hit[:, 0] == 0).any() or (hit[:, -1] == 0).any())
    assert framing_pose(depth, INTR, T, *pointer_at([1.8, 0.0, 0.4], T)) is None
    T_far = camera_pose([0.85, 0.0, 0.8], 0.0, -0.35)  # the same box from 1.0 m is framed
    depth, _ = raycast(T_far, [box], wall=False)
    assert framing_pose(depth, INTR, T_far, *pointer_at([1.8, 0.0, 0.4], T_far)) is not None


def test_bad_framing_parameters_are_refused():
    with pytest.raises(ValueError, match="near_m"):
        Framing(near_m=2.0)
    with pytest.raises(ValueError, match="fill"):
        Framing(fill=1.5)
