"""The robot's own scan region: a box seeded from its start view and grown from what it has fused.

The scanning task gives a non-privileged method no target box: the region it fuses, and whose unknown voxels the
``infogain`` strategies count, comes from the robot's own perception.

* **Seed** (:func:`seed_region`): the start view's depth, the robot's camera pose and intrinsics, and one pixel
  where the named object is (the image centre: the scan's start view is aimed at the object; or the policy's
  target pointer). The support under the object is the most common height of the upward-facing surfaces within
  ``support_radius_m`` around the seed pixel's point and below it (a table top, the floor) whose seen patch lies
  under that point (a chair seat beside a desk is below the desk's top and near it, but holds no part of it); without
  one in view, or when the object's name says it is furniture (``on_floor``: a bookcase, a bed, an armchair), the
  object stands on the floor the robot stands on (the world's z = 0). The object's segment
  is the connected region of pixels above that support, split at depth discontinuities, that holds the seed pixel
  (or the nearest such pixel). When the seed pixel lies on an upward-facing surface itself (the pointer, or the
  image centre, landed on the table top, counter or shelf at the object's foot), that reading takes the table or
  counter for the object and the floor for its support; the surface at the seed is the support instead when a
  compact segment stands on it within ``near_m`` of the seed point, small next to both that surface and the
  first reading's segment, which must be furniture-sized (:func:`seed_on_support`; a chair's seat under its back
  and a toy brick's top under its studs are no supports). The segment's back-projected points give a box
  standing on the support; the side the camera cannot see is assumed as deep as the visible part is wide (the
  box is extended away from the camera by that width). The region may never grow past a cap box:
  ``max_factor`` × the seed's largest side (clipped to ``[min_cap_m, max_cap_m]``) around the seed's centre, moved
  toward the camera where it would cut what the camera saw of the object (a large seed whose guessed hidden depth
  runs behind a wall), so that only the guess is cut.
* **Growth** (:meth:`OwnRegion.grow`): after every view, the fused surface points inside the fusion box (the region
  grown by ``margin()``), above the support, are voxelised; the 26-connected clusters that reach into the region
  are the object's surface, and the region grows to hold them (never past the cap; it never shrinks). A separate
  object, the support plane, the floor or a wall that does not touch the object's surface is not taken in.

Nothing here reads a scene, a segmentation or a ground-truth box: only depth images, camera poses and
intrinsics, and fused points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

UP = np.array([0.0, 0.0, 1.0])


class NoSeedError(ValueError):
    """The start view shows nothing to scan at the seed pixel (no depth, or nothing above a support)."""


def _points_image(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points (H, W, 3) of every pixel (NaN without depth) and the valid mask (H, W)."""
    d = np.asarray(depth, dtype=np.float64)
    H, W = d.shape
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    K = np.asarray(K, dtype=np.float64)
    valid = np.isfinite(d) & (d > 0)
    z = np.where(valid, d, np.nan)
    pc = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], -1)
    T = np.asarray(T_world_cam, dtype=np.float64)
    return pc @ T[:3, :3].T + T[:3, 3], valid


def _normals_z(P: np.ndarray) -> np.ndarray:
    """|z| component of the unit surface normal of each pixel (from the points' image gradients; NaN at edges)."""
    du = np.full_like(P, np.nan)
    dv = np.full_like(P, np.nan)
    du[:, 1:-1] = P[:, 2:] - P[:, :-2]
    dv[1:-1] = P[2:] - P[:-2]
    n = np.cross(du, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.abs(n[..., 2]) / np.linalg.norm(n, axis=-1)


def _seed_pixel(valid: np.ndarray, pixel: tuple[float, float] | None) -> tuple[int, int]:
    H, W = valid.shape
    if pixel is None:
        return H // 2, W // 2
    u, v = pixel  # in [-1, 1], x right, y down (the policy pointer's convention)
    return round((float(np.clip(v, -1, 1)) + 1) / 2 * (H - 1)), round((float(np.clip(u, -1, 1)) + 1) / 2 * (W - 1))


def support_height(P: np.ndarray, valid: np.ndarray, p0: np.ndarray, radius: float = 0.5, bin_m: float = 0.01,
                   min_nz: float = 0.95, hold_m: float = 0.1) -> float | None:
    """Height of the support under the point ``p0``: the most common height (``bin_m`` bins, refined to the median
    of its bin) of upward-facing pixels within ``radius`` horizontally of ``p0`` and below it, among the heights
    whose surface *holds* ``p0``: ``p0`` lies over the surface's seen patch (within ``hold_m`` of the convex hull of
    its pixels' floor positions). A chair seat beside a desk is below the desk's top and near it, but the desk does
    not stand on it. None when no height holds ``p0``."""
    nz = _normals_z(P)
    with np.errstate(invalid="ignore"):
        near = valid & (nz >= min_nz) & (np.linalg.norm(P[..., :2] - p0[:2], axis=-1) <= radius) & (P[..., 2] < p0[2] - 0.005)
    z = P[..., 2][near]
    xy = P[..., :2][near]
    if z.size < 10:
        return None
    lo = float(z.min())
    idx = np.floor((z - lo) / bin_m).astype(np.int64)
    counts = np.bincount(idx)
    for best in np.argsort(-counts, kind="stable"):
        best = int(best)
        if counts[best] < 10:
            return None
        # a height exactly on a bin edge splits between two bins: take the pair's points
        sel = (idx == best) | (idx == best + 1) if best + 1 < len(counts) and counts[best + 1] > counts[best] / 2 else idx == best
        zb = float(np.median(z[sel]))
        patch = np.abs(z - zb) <= 1.5 * bin_m
        if hull_distance(xy[patch], p0[:2]) <= hold_m:
            return zb
    return None


def hull_distance(points: np.ndarray, q: np.ndarray) -> float:
    """Distance (m) from the 2D point ``q`` to the convex hull of ``points`` (N, 2); 0 inside it, inf without
    points. Degenerate hulls (collinear points, fewer than three) count as the segment or point they are."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(q, dtype=np.float64)
    if not len(pts):
        return float("inf")
    try:
        hull = ConvexHull(pts)
        eq = hull.equations  # n·x + d ≤ 0 inside
        if np.all(eq[:, :2] @ q + eq[:, 2] <= 1e-12):
            return 0.0
        ring = pts[hull.vertices]
    except (QhullError, ValueError):
        ring = pts[np.unique(np.lexsort(pts.T)[[0, -1]])] if len(pts) > 1 else pts
    a, b = ring, np.roll(ring, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - q, axis=1)))


def object_segment(P: np.ndarray, valid: np.ndarray, depth: np.ndarray, support_z: float, seed: tuple[int, int],
                   above_m: float = 0.01, jump: float = 0.03, jump_rel: float = 0.04, search: int = 12) -> np.ndarray:
    """Mask (H, W) of the connected region of pixels above ``support_z + above_m`` holding ``seed`` (or the nearest
    such pixel within ``search`` pixels), split where the depth of neighbours jumps by more than
    ``jump + jump_rel · depth`` metres. Empty when there is none."""
    lab, n = _segments(P, valid, depth, support_z, above_m, jump, jump_rel)
    if n == 0:
        return np.zeros_like(valid)
    r, c = seed
    H, W = lab.shape
    r0, r1, c0, c1 = max(0, r - search), min(H, r + search + 1), max(0, c - search), min(W, c + search + 1)
    win = lab[r0:r1, c0:c1]
    if not (win > 0).any():
        return np.zeros_like(valid)
    rr, cc = np.nonzero(win > 0)
    k = int(np.argmin((rr + r0 - r) ** 2 + (cc + c0 - c) ** 2))
    return lab == win[rr[k], cc[k]]


def _segments(P: np.ndarray, valid: np.ndarray, depth: np.ndarray, support_z: float, above_m: float, jump: float,
              jump_rel: float) -> tuple[np.ndarray, int]:
    """Labels (H, W) of the connected regions of pixels above ``support_z + above_m``, split at depth jumps
    (:func:`object_segment`), and their number."""
    from scipy import ndimage

    d = np.where(valid, np.asarray(depth, dtype=np.float64), np.nan)
    with np.errstate(invalid="ignore"):
        above = valid & (P[..., 2] > support_z + above_m)
        tol = jump + jump_rel * np.nan_to_num(d, nan=0.0)
        edge = np.zeros_like(valid)
        jx = ~(np.abs(d[:, 1:] - d[:, :-1]) <= np.minimum(tol[:, 1:], tol[:, :-1]))
        jy = ~(np.abs(d[1:] - d[:-1]) <= np.minimum(tol[1:], tol[:-1]))
    # a pixel next to a depth jump belongs to neither side: the farther side loses it (the occluded one)
    far_x = jx & (np.nan_to_num(d[:, 1:], nan=np.inf) > np.nan_to_num(d[:, :-1], nan=np.inf))
    edge[:, 1:] |= far_x
    edge[:, :-1] |= jx & ~far_x
    far_y = jy & (np.nan_to_num(d[1:], nan=np.inf) > np.nan_to_num(d[:-1], nan=np.inf))
    edge[1:] |= far_y
    edge[:-1] |= jy & ~far_y
    lab, n = ndimage.label(above & ~edge)
    return lab, int(n)


def seed_on_support(P: np.ndarray, valid: np.ndarray, depth: np.ndarray, seed: tuple[int, int], p0: np.ndarray,
                    first: np.ndarray, radius: float = 0.5, near_m: float = 0.15, win: int = 6, min_frac: float = 0.25,
                    min_nz: float = 0.95, plane_tol: float = 0.01, touch_m: float = 0.03, compact: float = 3.0,
                    support_min_m: float = 0.5, above_m: float = 0.01, jump: float = 0.03,
                    jump_rel: float = 0.04) -> tuple[float, np.ndarray] | None:
    """The seed pixel on a support: (support height, object mask), or None when the seed is not on one.

    The seed pixel (``seed``, its point ``p0``) is on an upward-facing surface when at least ``min_frac`` of the
    valid pixels within ``win`` pixels of it face up (|n_z| ≥ ``min_nz``) within 2 cm of ``p0``'s height. That
    surface is the support (its height: the median of the upward-facing pixels within ``plane_tol`` of it and
    ``radius`` of ``p0``) when a segment above it (:func:`object_segment`'s split) comes within ``near_m``
    horizontally of ``p0``, reaches down to within ``touch_m`` of it, and the nearest such segment is compact:
    ``compact`` × its largest side at most the largest side of ``first`` (the segment the support below the seed
    gives: the table or counter itself, which must be at least ``support_min_m`` across) and half the surface's
    extent around ``p0`` at most its largest side. The object's own top is no support: a chair's seat is not
    wide next to the back standing on it, and a toy brick (its studs on its top) is smaller than a table."""
    from scipy import ndimage

    nz = _normals_z(P)
    z = P[..., 2]
    r, c = seed
    H, W = valid.shape
    r0, r1, c0, c1 = max(0, r - win), min(H, r + win + 1), max(0, c - win), min(W, c + win + 1)
    with np.errstate(invalid="ignore"):
        up = valid & (nz >= min_nz)
        at = up[r0:r1, c0:c1] & (np.abs(z[r0:r1, c0:c1] - p0[2]) <= 0.02)
    n_valid = int(valid[r0:r1, c0:c1].sum())
    if at.sum() < max(5, min_frac * n_valid):
        return None
    z_plane = float(np.median(z[r0:r1, c0:c1][at]))
    with np.errstate(invalid="ignore"):
        dh = np.linalg.norm(P[..., :2] - p0[:2], axis=-1)
        plane = up & (np.abs(z - z_plane) <= plane_tol) & (dh <= radius)
    if not plane.any():
        return None
    z_plane = float(np.median(z[plane]))
    lab, n = _segments(P, valid, depth, z_plane, above_m, jump, jump_rel)
    if n == 0:
        return None
    idx = np.arange(1, n + 1)
    dist = np.asarray(ndimage.minimum(np.nan_to_num(dh, nan=np.inf), lab, idx))
    low = np.asarray(ndimage.minimum(np.nan_to_num(z, nan=np.inf), lab, idx))
    ok = (dist <= near_m) & (low <= z_plane + touch_m)
    if not ok.any():
        return None
    k = int(idx[ok][np.argmin(dist[ok])])
    seg = lab == k
    side = float(np.ptp(P[seg], axis=0).max())
    first_side = float(np.ptp(P[first], axis=0).max()) if first.any() else np.inf
    extent = float(np.ptp(P[plane][:, :2], axis=0).max())
    if first_side < support_min_m or compact * side > first_side or 2.0 * side > extent:
        return None
    return z_plane, seg


@dataclass
class OwnRegion:
    """The robot's scan region: an axis-aligned box standing on its support, growing within ``cap``."""

    lo: np.ndarray
    hi: np.ndarray
    support_z: float
    cap_lo: np.ndarray
    cap_hi: np.ndarray
    #: the seed's largest side (m): what the fusion voxel and the volume's voxel are chosen from
    seed_side: float
    #: voxel (m) of the growth's clustering
    cluster_voxel: float = 0.02
    #: how the region was seeded and how it grew (views at which it grew, with its box)
    log: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.lo = np.asarray(self.lo, dtype=np.float64)
        self.hi = np.asarray(self.hi, dtype=np.float64)
        self.cap_lo = np.asarray(self.cap_lo, dtype=np.float64)
        self.cap_hi = np.asarray(self.cap_hi, dtype=np.float64)

    @property
    def side(self) -> float:
        return float((self.hi - self.lo).max())

    def margin(self) -> float:
        """How far past the region the robot fuses, so that the surface it grows into is there to see."""
        return float(max(0.05, 0.25 * self.side))

    def fusion_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The region grown by :meth:`margin` (within the cap; never below the support)."""
        m = self.margin()
        lo = np.maximum(self.lo - m, self.cap_lo)
        hi = np.minimum(self.hi + m, self.cap_hi)
        lo[2] = self.lo[2]
        return lo, hi

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lo.copy(), self.hi.copy()

    def grow(self, points: np.ndarray, above_m: float = 0.02, step: float | None = None, view: int | None = None) -> bool:
        """Grow to hold the fused surface connected to the object (module docstring); True when the box grew.

        ``points``: fused surface points (N, 3); those outside the fusion box or within ``above_m`` of the support
        are left out. The box grows in steps of ``step`` metres (default the clustering voxel), so that a
        centimetre's difference does not grow it view after view."""
        from scipy import ndimage

        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        flo, fhi = self.fusion_box()
        p = p[np.all((p >= flo) & (p <= fhi), axis=1) & (p[:, 2] > self.support_z + above_m)]
        if not len(p):
            return False
        g = self.cluster_voxel
        idx = np.floor((p - flo) / g).astype(np.int64)
        shape = tuple(int(s) for s in idx.max(axis=0) + 1)
        occ = np.zeros(shape, dtype=bool)
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        lab, n = ndimage.label(occ, structure=np.ones((3, 3, 3), dtype=bool))
        if n == 0:
            return False
        plab = lab[idx[:, 0], idx[:, 1], idx[:, 2]]
        inside = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        keep = np.isin(plab, np.unique(plab[inside]))
        if not keep.any():
            return False
        q = p[keep]
        step = g if step is None else step
        lo = np.maximum(np.minimum(self.lo, q.min(axis=0)), self.cap_lo)
        hi = np.minimum(np.maximum(self.hi, q.max(axis=0)), self.cap_hi)
        # grow in whole steps beyond the old box
        lo = np.where(lo < self.lo - 1e-9, self.lo - np.ceil((self.lo - lo) / step) * step, self.lo)
        hi = np.where(hi > self.hi + 1e-9, self.hi + np.ceil((hi - self.hi) / step) * step, self.hi)
        lo, hi = np.maximum(lo, self.cap_lo), np.minimum(hi, self.cap_hi)
        lo[2] = self.lo[2]
        if np.allclose(lo, self.lo) and np.allclose(hi, self.hi):
            return False
        self.lo, self.hi = lo, hi
        self.log.append({"view": view, "lo": [round(float(x), 4) for x in lo], "hi": [round(float(x), 4) for x in hi]})
        return True

    def to_dict(self) -> dict:
        r = lambda a: [round(float(x), 4) for x in a]  # noqa: E731
        return {"lo": r(self.lo), "hi": r(self.hi), "support_z": round(float(self.support_z), 4), "cap_lo": r(self.cap_lo),
                "cap_hi": r(self.cap_hi), "seed_side": round(float(self.seed_side), 4), "grew": list(self.log)}


def seed_region(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, pixel: tuple[float, float] | None = None,
                support_radius_m: float = 0.5, margin_m: float = 0.02, max_factor: float = 3.0, min_cap_m: float = 0.6,
                max_cap_m: float = 3.0, floor_cut: float = 0.004, near_m: float = 0.15, floor_z: float = 0.0,
                on_floor: bool = False) -> OwnRegion:
    """The region seeded from one depth frame (module docstring). ``pixel``: where the object is, (u, v) in [−1, 1]
    (x right, y down); None: the image centre. ``on_floor``: the object is furniture that stands on the floor (what
    its name says, :func:`lime_sim.world.assets.category_named`), so its support is the floor at ``floor_z``, never
    a surface seen at the seed (a shelf board inside a bookcase seen from close by). Raises :class:`NoSeedError` when
    the frame shows nothing there."""
    P, valid = _points_image(depth, K, T_world_cam)
    r, c = _seed_pixel(valid, pixel)
    s = 6
    win = valid[max(0, r - s): r + s + 1, max(0, c - s): c + s + 1]
    if not win.any():
        raise NoSeedError("the start view has no depth at the object's pixel: nothing to seed the scan region from")
    rr, cc = np.nonzero(win)
    k = int(np.argmin((rr + max(0, r - s) - r) ** 2 + (cc + max(0, c - s) - c) ** 2))
    p0 = P[rr[k] + max(0, r - s), cc[k] + max(0, c - s)]
    zs = None if on_floor else support_height(P, valid, p0, support_radius_m)
    if zs is None:  # no surface under it in view (or furniture): it stands on the floor the robot stands on
        zs = floor_z
    seg = object_segment(P, valid, depth, zs, (r, c))
    on = None if on_floor else seed_on_support(P, valid, depth, (r, c), p0, seg, support_radius_m, near_m)
    if on is not None:  # the seed is on the table top, counter or shelf beside the object: that is its support
        zs, seg = on
    if not seg.any():
        raise NoSeedError("the start view shows nothing above the support at the object's pixel")
    pts = P[seg]
    # a segment running into a wall or a larger piece of furniture: keep what lies near the seed point
    first_side = float(np.ptp(pts, axis=0).max())
    cap = float(np.clip(max_factor * min(first_side, max_cap_m), min_cap_m, max_cap_m))
    pts = pts[np.linalg.norm(pts[:, :2] - p0[:2], axis=1) <= cap / 2]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    seen_lo, seen_hi = lo - margin_m, hi + margin_m  # what the camera saw: the cap never cuts it
    # the unseen depth: as deep as the visible part is wide, away from the camera
    view = np.asarray(T_world_cam, dtype=np.float64)[:3, 2].copy()
    view[2] = 0.0
    if np.linalg.norm(view) > 1e-6:
        view /= np.linalg.norm(view)
        across = np.array([-view[1], view[0], 0.0])
        width = float(np.ptp(pts @ across))
        lo, hi = np.minimum(lo, lo + width * view), np.maximum(hi, hi + width * view)
    lo, hi = lo - margin_m, hi + margin_m
    lo[2] = zs + floor_cut
    side = float((hi - lo).max())
    cap = float(np.clip(max_factor * side, min_cap_m, max_cap_m))
    centre = (lo + hi) / 2
    # a furniture-sized seed fills its cap: centred on the box with its guessed hidden depth, the cap could cut off
    # the near side the camera saw (a bed against a wall, seen from its foot); it moves toward the camera until it
    # holds what was seen, so that only the guess behind is cut
    for i in (0, 1):
        centre[i] += max(0.0, seen_hi[i] - (centre[i] + cap / 2)) - max(0.0, (centre[i] - cap / 2) - seen_lo[i])
    cap_lo = np.array([centre[0] - cap / 2, centre[1] - cap / 2, lo[2]])
    cap_hi = np.array([centre[0] + cap / 2, centre[1] + cap / 2, lo[2] + cap])
    lo, hi = np.maximum(lo, cap_lo), np.minimum(hi, cap_hi)
    return OwnRegion(lo, hi, zs, cap_lo, cap_hi, side, cluster_voxel=float(np.clip(side / 20, 0.01, 0.04)),
                     log=[{"view": 1, "seed_pixel": [int(r), int(c)], "lo": [round(float(x), 4) for x in lo],
                           "hi": [round(float(x), 4) for x in hi]}])
