"""Close-up views for LIME's target pointer: a small object the whole image shows too small is looked for in zoomed
virtual views of the same image.

The compact LIME sees its camera image at 256×144 pixels, 16 × 9 patches of 16 pixels. An object a few metres off
covers less than a patch there, and the pointer calls it absent: on the val benchmark's target-approaching start views
the pointer said "not in view" for 39 of the 130 views that show the target, mostly targets under one patch. The
camera's own image has 2.5 times that resolution. A *close-up* is what a camera at the same place, turned toward one
part of the image and with a ``zoom`` times longer focal length, would see: the camera image warped by the pure
rotation's homography ``K_v R^T K^-1`` (no depth needed, exact for a pinhole camera), at the model's input size. The
close-ups tile the field of view: ``n = ceil(zoom) + 1`` centres per axis, from half a close-up's width from one edge
to the other (3 × 3 at zoom 2).

When the whole image's pointer says "not in view" (its probability at least ``LimePolicyConfig.zoom_below``, 0.5), the
policy asks the pointer in every close-up and, if one of them sees the target (below ``zoom_accept``, 0.05; the most
confident one when several do), answers from that close-up: its gain text and
its pose samples, each turned back into the camera's frame by the close-up's rotation; the pointer it reports is the
close-up's, mapped back to the camera image's (u, v). An object seen through a longer lens looks nearer than it is,
so the move a close-up proposes toward it is a part of the way, and the next view (where it is larger) continues.

When the whole image's pointer does see the target, it may see it in the wrong place (a look-alike, a patch of
wall): the close-ups are looked at as well, and one that sees the target more confidently than the whole image (below
``zoom_accept`` and below the whole image's probability) and points more than ``LimePolicyConfig.zoom_overrule``
pixels of the camera image (40) away from where the whole image points overrules it, with the same answer as above.
A close-up pointing where the whole image points changes nothing.

What this reads: the camera image and its intrinsics — nothing else (no depth, segmentation or target).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lime_sim.geometry.camera import Intrinsics


@dataclass(frozen=True)
class CloseUp:
    """One virtual view: ``R`` (3×3) turns its camera frame into the real camera's; ``K`` its intrinsics at
    ``width`` × ``height``; ``centre`` the real image pixel its optical axis passes through."""

    R: np.ndarray
    K: np.ndarray
    width: int
    height: int
    centre: tuple[float, float]


def turn_to(ray: np.ndarray) -> np.ndarray:
    """The rotation (3×3, OpenCV camera axes) that takes the optical axis (0, 0, 1) to ``ray`` by a turn about the
    camera's x axis (pitch) then its y axis (yaw): no roll about the new axis relative to the camera's rows."""
    r = np.asarray(ray, dtype=np.float64)
    r = r / np.linalg.norm(r)
    a = math.atan2(r[0], r[2])
    b = math.asin(float(np.clip(-r[1], -1.0, 1.0)))
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    Ry = np.array([[ca, 0.0, sa], [0.0, 1.0, 0.0], [-sa, 0.0, ca]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cb, -sb], [0.0, sb, cb]])
    return Ry @ Rx


def close_ups(intr: Intrinsics, zoom: float, width: int, height: int) -> list[CloseUp]:
    """The close-ups that tile the camera's image at magnification ``zoom`` (> 1), each ``width`` × ``height``."""
    if not zoom > 1.0:
        raise ValueError(f"close-up zoom must be > 1, got {zoom}")
    n = math.ceil(zoom) + 1
    W, H = intr.width, intr.height
    # the virtual focal length: ``zoom`` times the camera's, at the close-up's resolution
    s = width / W
    K = np.array([[intr.fx * zoom * s, 0.0, (width - 1) / 2.0], [0.0, intr.fy * zoom * s, (height - 1) / 2.0],
                  [0.0, 0.0, 1.0]])
    xs = np.linspace(W / (2 * zoom), W - W / (2 * zoom), n) - 0.5
    ys = np.linspace(H / (2 * zoom), H - H / (2 * zoom), n) - 0.5
    Kinv = np.linalg.inv(intr.K)
    out = []
    for y in ys:
        for x in xs:
            R = turn_to(Kinv @ np.array([x, y, 1.0]))
            out.append(CloseUp(R, K, width, height, (float(x), float(y))))
    return out


def render(rgb: np.ndarray, intr: Intrinsics, view: CloseUp) -> np.ndarray:
    """The close-up image (height, width, 3) uint8: the camera image warped by the rotation's homography."""
    import cv2

    Hm = view.K @ view.R.T @ np.linalg.inv(intr.K)  # real pixel → close-up pixel
    return cv2.warpPerspective(np.ascontiguousarray(rgb), Hm, (view.width, view.height), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)


def uv_to_pixel(u: float, v: float, grid: tuple[int, int], width: int, height: int) -> tuple[float, float]:
    """A pointer's (u, v) in [−1, 1] (the centres of a ``grid`` = (rows, cols) of patches map to ±1, the model's
    convention) as a pixel (x, y) of an image ``width`` × ``height``."""
    rows, cols = grid
    return (((u + 1) * (cols - 1) / 2 + 0.5) * width / cols - 0.5,
            ((v + 1) * (rows - 1) / 2 + 0.5) * height / rows - 0.5)


def pixel_to_uv(x: float, y: float, grid: tuple[int, int], width: int, height: int) -> tuple[float, float]:
    """The inverse of :func:`uv_to_pixel`."""
    rows, cols = grid
    return (2 * ((x + 0.5) * cols / width - 0.5) / (cols - 1) - 1,
            2 * ((y + 0.5) * rows / height - 0.5) / (rows - 1) - 1)


def to_camera_uv(u: float, v: float, intr: Intrinsics, view: CloseUp, grid: tuple[int, int]) -> tuple[float, float]:
    """A pointer's (u, v) over a close-up as the (u, v) a pointer over the whole camera image would have for the same
    ray (both in the model's convention over its patch ``grid``, :func:`uv_to_pixel`)."""
    x, y = uv_to_pixel(u, v, grid, view.width, view.height)
    ray = view.R @ np.linalg.inv(view.K) @ np.array([x, y, 1.0])
    p = intr.K @ (ray / ray[2])
    return pixel_to_uv(float(p[0]), float(p[1]), grid, intr.width, intr.height)


def to_camera_poses(T_view_target: np.ndarray, view: CloseUp) -> np.ndarray:
    """Relative target poses (n, 4, 4) in a close-up's camera frame as relative poses in the real camera's."""
    T = np.eye(4)
    T[:3, :3] = view.R
    return np.einsum("ij,njk->nik", T, np.asarray(T_view_target, dtype=np.float64))


__all__ = ["CloseUp", "close_ups", "pixel_to_uv", "render", "to_camera_poses", "to_camera_uv", "turn_to", "uv_to_pixel"]
