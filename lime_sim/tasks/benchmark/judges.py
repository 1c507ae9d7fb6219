"""Ground-truth judges of the benchmark (and of navigation): visibility, approach, evidence, predicates.

Everything is decided from the renderer's segmentation and depth plus the scene registry, so a
verdict is reproducible and needs no network. Thresholds are module constants, documented here:

* **Recognisable** (target-approaching stage 2, exploration): at least ``MIN_VISIBLE_FRAC`` of the
  image (0.2 %, 460 px at 640×360) shows the target, at least 60 % of its camera-facing surface
  that lies in front of the camera falls inside the image (not cut off by the border), and at least
  50 % of its camera-facing surface inside the image is unoccluded.
* **Approach** (stage 1): the distance from the camera centre to the target's AABB surface is below
  an adaptive threshold: 0.8 m for targets at the 10th percentile of AABB max side over the
  benchmark's targets, 1.2 m at the 90th, linear between, clipped (the paper's rule).
* **Perspective-shift** predicates (below / behind / above / other side / closer) check the camera
  centre against the object's frame and AABB and require the object (or the region under it) in view.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from lime_sim.geometry.camera import Intrinsics, project
from lime_sim.geometry.se3 import inv

if TYPE_CHECKING:
    from lime_sim.world.scene import Instance, Scene

MIN_VISIBLE_FRAC = 0.002
MIN_IN_IMAGE = 0.6
MIN_UNOCCLUDED = 0.5
THRESHOLD_SWEEP = ((0.8, 1.2), (1.0, 1.5), (1.2, 1.8), (1.4, 2.1), (1.6, 2.4))




def surface_samples(instance: Instance, n: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """Seeded surface points and outward normals of an instance, cached on the instance itself.

    (A process-wide cache keyed by ``id(instance)`` handed a new scene's instance the samples of a
    dead one whose id Python had reused — verdicts then depended on garbage-collection timing.)
    """
    cache = instance.__dict__.setdefault("_surface_samples", {})
    if n not in cache:
        import trimesh

        m = instance.mesh()
        pts, face = trimesh.sample.sample_surface(m, n, seed=instance.id)
        cache[n] = (np.asarray(pts), np.asarray(m.face_normals[face]))
    return cache[n]


@dataclass
class Visibility:
    visible_px: int
    visible_frac: float  # of the image
    in_image: float  # camera-facing surface in front of the camera that lies inside the image
    unoccluded: float  # camera-facing surface inside the image that is not hidden

    @property
    def recognisable(self) -> bool:
        return self.visible_frac >= MIN_VISIBLE_FRAC and self.in_image >= MIN_IN_IMAGE and self.unoccluded >= MIN_UNOCCLUDED


def visibility(instance: Instance, seg: np.ndarray, depth: np.ndarray, intr: Intrinsics, T_world_cam: np.ndarray) -> Visibility:
    """How well ``instance`` is seen in a frame (see the module docstring)."""
    H, W = seg.shape
    vis_px = int((seg == instance.id).sum())
    pts, nrm = surface_samples(instance)
    cam = T_world_cam[:3, 3]
    facing = np.einsum("ij,ij->i", nrm, cam - pts) > 0
    uv, z = project(pts, intr.K, T_world_cam)
    front = facing & (z > 0.02)
    if not front.any():
        return Visibility(vis_px, vis_px / (H * W), 0.0, 0.0)
    u = np.round(uv[:, 0]).astype(np.int64)
    v = np.round(uv[:, 1]).astype(np.int64)
    inside = front & (u >= 0) & (u < W) & (v >= 0) & (v < H)
    in_image = float(inside.sum() / front.sum())
    if not inside.any():
        return Visibility(vis_px, vis_px / (H * W), in_image, 0.0)
    ui, vi, zi = u[inside], v[inside], z[inside]
    d = depth[vi, ui]
    seen = (seg[vi, ui] == instance.id) | ((d > 0) & (np.abs(d - zi) < np.maximum(0.03, 0.02 * zi)))
    return Visibility(vis_px, vis_px / (H * W), in_image, float(seen.mean()))


def aabb_distance(p: np.ndarray, aabb: tuple[np.ndarray, np.ndarray]) -> float:
    """Euclidean distance from a point to an axis-aligned box (0 inside)."""
    lo, hi = aabb
    d = np.maximum(np.maximum(lo - p, 0.0), p - hi)
    return float(np.linalg.norm(d))


def adaptive_threshold(max_side: float, p10: float, p90: float, lo: float = 0.8, hi: float = 1.2) -> float:
    """The paper's size-adaptive approach distance: ``lo`` at the 10th percentile of target size, ``hi`` at the 90th."""
    if p90 <= p10:
        return lo
    s = np.clip((max_side - p10) / (p90 - p10), 0.0, 1.0)
    return float(lo + s * (hi - lo))


def object_frame(instance: Instance) -> np.ndarray:
    return instance.T_world_obj


def in_view(point: np.ndarray, intr: Intrinsics, T_world_cam: np.ndarray, margin: float = 0.05) -> bool:
    uv, z = project(point[None], intr.K, T_world_cam)
    if z[0] <= 0.05:
        return False
    mu, mv = margin * intr.width, margin * intr.height
    return bool(mu <= uv[0, 0] <= intr.width - mu and mv <= uv[0, 1] <= intr.height - mv)


def perspective_ok(kind: str, instance: Instance, T_world_cam: np.ndarray, T_start: np.ndarray, vis: Visibility,
                   intr: Intrinsics, seg: np.ndarray | None = None, depth: np.ndarray | None = None) -> bool:
    """Machine-checkable perspective-shift predicates."""
    c = T_world_cam[:3, 3]
    lo, hi = instance.aabb
    ctr = (lo + hi) / 2
    size = hi - lo
    if kind == "under":
        # camera below the top surface, looking at the free region under it, which must be visible
        region = np.array([ctr[0], ctr[1], lo[2] + 0.5 * (hi[2] - lo[2])])
        if not (c[2] < hi[2] - 0.08 and in_view(region, intr, T_world_cam, 0.1)):
            return False
        if depth is None:
            return True
        uv, z = project(region[None], intr.K, T_world_cam)
        u, v = int(np.rint(uv[0, 0])), int(np.rint(uv[0, 1]))
        d = depth[v, u]
        # the view reaches the region under the object (nothing nearer than it blocks the line of sight)
        return bool(d == 0 or d > z[0] - max(size[0], size[1]) / 2 - 0.05)
    if not vis.visible_px:
        return False
    if kind == "behind":
        T_o = instance.T_world_obj
        back = -T_o[:3, 0]  # objects face local +x
        rel = c - T_o[:3, 3]
        return bool(rel @ back > size[:2].max() / 2 + 0.1 and vis.visible_frac >= MIN_VISIBLE_FRAC)
    if kind == "above":
        # over (or within 0.5 m of) the object's footprint, at least 0.4 m above it, looking down ≥ 45°
        fwd = T_world_cam[:3, 2]
        dxy = aabb_distance(np.array([c[0], c[1], 0.0]), (np.array([lo[0], lo[1], 0.0]), np.array([hi[0], hi[1], 0.0])))
        return bool(c[2] > hi[2] + 0.4 and dxy <= 0.5 and fwd[2] < -np.sin(np.deg2rad(45)) and vis.recognisable)
    if kind == "other_side":
        s = T_start[:3, 3] - ctr
        r = c - ctr
        s[2] = r[2] = 0.0
        return bool(s @ r < 0 and np.linalg.norm(r) > 0.3 and vis.recognisable)
    if kind == "closer":
        d0 = aabb_distance(T_start[:3, 3], (lo, hi))
        return bool(aabb_distance(c, (lo, hi)) < 0.5 * d0 and vis.recognisable)
    raise ValueError(f"unknown perspective predicate {kind!r} (under, behind, above, other_side, closer)")


def clearance_ok(scene: Scene, T_world_cam: np.ndarray, margin: float = 0.15) -> bool:
    """The paper's collision-aware criterion for one camera centre."""
    return bool(scene.clearance(T_world_cam[None, :3, 3])[0] >= margin)


def relative_to(T_world_a: np.ndarray, T_world_b: np.ndarray) -> np.ndarray:
    return inv(T_world_a) @ T_world_b
