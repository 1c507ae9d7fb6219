"""Arrival framing: where to stand to see the object the pointer shows whole and near, from the robot's own depth.

A robot that has come near the named object (its own stop's rule holds: LIME's pointer says the object is in view
and the robot's depth at the pointed pixel is near) may still stand where the object is not *seen*: too far for a
small object, or so close to a large one that the frame cuts it off. On 90 val navigation episodes (v12, the look-only
run of ``docs/results/navigation-v12-own-stop.md``) 11 of the 19 own stops that failed stood at the right object:
5 stopped 1.0–1.15 m from it with the object whole in view, 6 stood 0.4–0.8 m from it with the object cut off by the
border. :func:`framing_pose` turns the stop's view into the one step that frames the object:

1. the pointed pixel's world point (the median depth of a small window, :func:`~lime_sim.geometry.camera.
   pointed_point`); none when there is no return or it is the floor;
2. the object's pixels: the connected region of the depth image around that pixel, cut at depth jumps (neighbours
   whose depths differ by more than ``jump_rel`` of the depth plus ``jump_m``), without the floor (world z below
   ``floor_m``), without what lies farther than ``reach_m`` from the pointed point, and without what stands behind
   it: the depth image is also cut at concave creases (neighbours whose normals turn toward each other by more than
   ``crease_deg``), and of the parts that leaves, the vertical ones that rise out of the top of the image, above
   ``wall_z`` or wider than ``wall_w`` (a wall the object stands against) are left out; the object's own parts (a
   chair's seat and back also meet at a concave crease) stay joined to it;
3. its extent seen from here: the centre of the part seen, the direction from it to the robot on the floor, how far
   its surface reaches toward the robot, its half width across that direction, its height range, its nearest point
   (in 3D; or the nearest non-floor point within the region's box in the image, widened by ``box_margin`` of its
   size on every side, when that is nearer: the object's
   own parts a depth jump cut off, a shelf's boards in front of its back panel, or something in front of it), whether it touches the image border (then the object is larger than what is seen), its size (the
   largest of width, height and twice the depth toward the robot);
4. the stand-off: the distance at which that extent fills at most ``fill`` of the horizontal and the vertical field
   of view, at least ``min_m``, at most the size's cap (``near_m`` for an object of ``small_m`` or less, ``far_m``
   for one of ``large_m`` or more, linear between: a larger object is seen whole only from farther);
5. the camera on the line from the object's centre toward the robot, ``above_m`` above the object's top (within
   ``min_z`` … ``max_z``), that stand-off from its surface (the height above the top counted in), looking at the
   centre.

None (no framing step) when the region touches the image border (the object is cut off, or what was taken for it
runs on out of view: on val, backing off from such views broke more stops than it mended, and turning to the
region's centre from where the robot stands mended as many as it broke), when its nearest point is
within the cap (plus ``slack_m``) already, when the step would move the camera by less than ``min_move_m`` and turn it
by less than 10°, or when the region holds fewer than ``min_px`` pixels or more than ``max_frac`` of the image.

What it reads: the robot's own depth image, its camera intrinsics and pose (its own odometry), and the pointer LIME
gave for that view. Never a target box, pose or segmentation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lime_sim.geometry.camera import Intrinsics, pointed_point, pointer_pixel
from lime_sim.geometry.se3 import look_at

#: how a framing step's chosen reason begins (what the own stop recognises a framing step by)
FRAMING_REASON = "framing the pointed object"
#: the key under which the own stop publishes the framing step (``EpisodeContext.obs_extras``) for the next selection
FRAMING_KEY = "arrival_framing"


@dataclass(frozen=True)
class Framing:
    """The parameters of :func:`framing_pose` (see the module docstring)."""

    floor_m: float = 0.05
    reach_m: float = 1.5
    jump_rel: float = 0.04
    jump_m: float = 0.02
    fill: float = 0.8
    min_m: float = 0.6
    near_m: float = 0.7
    far_m: float = 1.05
    small_m: float = 0.4
    large_m: float = 1.6
    slack_m: float = 0.05
    above_m: float = 0.3
    min_z: float = 0.5
    max_z: float = 1.6
    min_move_m: float = 0.12
    min_px: int = 12
    max_frac: float = 0.95
    crease_deg: float = 30.0
    wall_z: float = 1.9
    box_margin: float = 0.25
    wall_w: float = 2.0

    def __post_init__(self) -> None:
        for k in ("reach_m", "fill", "min_m", "near_m", "far_m", "small_m", "large_m"):
            if not (np.isfinite(getattr(self, k)) and getattr(self, k) > 0):
                raise ValueError(f"Framing.{k} must be > 0, got {getattr(self, k)}")
        if not self.min_m <= self.near_m <= self.far_m:
            raise ValueError(f"Framing: need min_m ≤ near_m ≤ far_m, got {self.min_m}, {self.near_m}, {self.far_m}")
        if not self.small_m < self.large_m:
            raise ValueError(f"Framing: need small_m < large_m, got {self.small_m}, {self.large_m}")
        if not 0 < self.fill <= 1:
            raise ValueError(f"Framing.fill must be in (0, 1], got {self.fill}")
        if not self.min_z < self.max_z:
            raise ValueError(f"Framing: need min_z < max_z, got {self.min_z}, {self.max_z}")


def object_region(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, u: float, v: float,
                  f: Framing = Framing()) -> tuple[np.ndarray, np.ndarray] | None:
    """(mask (H, W) of the pointed object's pixels, the world point of every pixel (H, W, 3)) in a depth image, or
    None (no return at the pointer, the floor there, too few pixels or too many)."""
    from scipy import ndimage

    d = np.asarray(depth, dtype=np.float64)
    p = pointed_point(d, K, T_world_cam, u, v)
    if p is None or p[2] < f.floor_m:
        return None
    H, W = d.shape
    ok = np.isfinite(d) & (d > 0)
    vv, uu = np.mgrid[0:H, 0:W]
    Kt = np.asarray(K, dtype=np.float64)
    z = np.where(ok, d, 0.0)
    pc = np.stack([(uu - Kt[0, 2]) / Kt[0, 0] * z, (vv - Kt[1, 2]) / Kt[1, 1] * z, z], axis=-1)
    T = np.asarray(T_world_cam, dtype=np.float64)
    P = pc @ T[:3, :3].T + T[:3, 3]
    keep = ok & (P[..., 2] >= f.floor_m) & (np.linalg.norm(P - p, axis=-1) <= f.reach_m)
    tol = f.jump_rel * z + f.jump_m  # a depth jump to a neighbour cuts the region there
    jump = _mark(np.abs(np.diff(z, axis=1)) > np.minimum(tol[:, 1:], tol[:, :-1]),
                 np.abs(np.diff(z, axis=0)) > np.minimum(tol[1:, :], tol[:-1, :]))
    N = _normals(P, T[:3, 3])
    crease = _mark(_concave(P[:, 1:] - P[:, :-1], N[:, 1:] - N[:, :-1], f.crease_deg),
                   _concave(P[1:, :] - P[:-1, :], N[1:, :] - N[:-1, :], f.crease_deg))
    x, y = pointer_pixel(d.shape, u, v)
    h = max(1, round(0.03 * W))

    def pointed(lab: np.ndarray) -> int:
        win = lab[max(0, y - h): y + h + 1, max(0, x - h): x + h + 1]
        ids = win[win > 0]
        return int(np.bincount(ids).argmax()) if ids.size else 0

    # the parts between depth jumps and concave creases; the ones behind the object — a wall it stands against —
    # are left out, the others (a chair's seat and back meet at a concave crease too) stay joined to it
    parts, n_parts = ndimage.label(keep & ~jump & ~crease)
    own = pointed(parts)
    if own == 0:
        return None
    back = np.zeros(n_parts + 1, bool)
    for k, sl in enumerate(ndimage.find_objects(parts), start=1):
        if k == own or sl is None:
            continue
        m = parts[sl] == k
        nz = np.abs(N[sl][..., 2][m])
        zs = P[sl][..., 2][m]
        wide = float(np.ptp(P[sl][..., 0][m])) > f.wall_w or float(np.ptp(P[sl][..., 1][m])) > f.wall_w
        back[k] = bool(np.median(nz) < 0.25 and (sl[0].start == 0 or float(zs.max()) > f.wall_z or wide))
    behind = ndimage.binary_dilation(back[parts], iterations=2) & (parts != own)
    lab, _ = ndimage.label(keep & ~jump & ~behind)
    ids_k = pointed(lab)
    if ids_k == 0:
        return None
    mask = lab == ids_k
    if int(mask.sum()) < f.min_px or mask.mean() > f.max_frac:
        return None
    return mask, np.where(ok[..., None], P, np.nan)


def _mark(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Both pixels of every horizontal (``dx``, (H, W-1)) and vertical (``dy``, (H-1, W)) neighbour pair marked."""
    out = np.zeros((dy.shape[0] + 1, dx.shape[1] + 1), bool)
    out[:, 1:] |= dx
    out[:, :-1] |= dx
    out[1:, :] |= dy
    out[:-1, :] |= dy
    return out


def _normals(P: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Unit surface normals (H, W, 3) of a grid of world points from central differences, turned toward ``eye``;
    zero where undefined."""
    du = np.zeros_like(P)
    dv = np.zeros_like(P)
    du[:, 1:-1] = P[:, 2:] - P[:, :-2]
    dv[1:-1, :] = P[2:, :] - P[:-2, :]
    n = np.cross(du, dv)
    ln = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(ln > 1e-12, n / np.maximum(ln, 1e-12), 0.0)
    flip = np.sum(n * (eye - P), axis=-1, keepdims=True) < 0
    return np.where(flip, -n, n)


def _concave(dP: np.ndarray, dN: np.ndarray, crease_deg: float) -> np.ndarray:
    """Whether each neighbour pair meets at a concave crease: normals that turn toward each other (the displacement
    and the change of normal point against each other) by more than ``crease_deg``."""
    ln = np.linalg.norm(dP, axis=-1)
    turn = np.linalg.norm(dN, axis=-1)  # |n_j - n_i| = 2 sin(angle / 2)
    big = turn > 2 * np.sin(np.radians(crease_deg) / 2)
    return big & (np.sum(dP * dN, axis=-1) < -0.25 * ln * turn)


def framing_pose(depth: np.ndarray, intrinsics: Intrinsics, T_world_cam: np.ndarray, u: float, v: float,
                 f: Framing = Framing()) -> tuple[np.ndarray, dict] | None:
    """(the camera pose that frames the pointed object, what it was computed from) or None (see the module
    docstring)."""
    K = intrinsics.K
    reg = object_region(depth, K, T_world_cam, u, v, f)
    if reg is None:
        return None
    mask, P = reg
    Q = P[mask]
    T = np.asarray(T_world_cam, dtype=np.float64)
    cam = T[:3, 3]
    lo, hi = np.percentile(Q, 2, axis=0), np.percentile(Q, 98, axis=0)
    centre = (lo + hi) / 2.0  # of the part seen from here
    w = cam[:2] - centre[:2]  # from the object toward the robot, on the floor
    if np.linalg.norm(w) < 1e-6:
        w = -T[:2, 2]
    w = w / np.linalg.norm(w)
    n = np.array([-w[1], w[0]])
    toward = (Q[:, :2] - centre[:2]) @ w
    across = (Q[:, :2] - centre[:2]) @ n
    front = float(np.percentile(toward, 98))  # the surface facing the robot, ahead of the centre
    half_w = float(np.percentile(np.abs(across), 98))
    half_h = (float(hi[2]) - float(lo[2])) / 2.0
    near3d = float(np.percentile(np.linalg.norm(Q - cam, axis=1), 2))
    # anything nearer within the region's box in the image (the object's own nearer parts that a depth jump cut off,
    # e.g. a shelf's boards in front of its back panel, or something in front of it) counts as near as well
    ys, xs = np.nonzero(mask)
    W = mask.shape[1]
    my = max(round(f.box_margin * (ys.max() - ys.min() + 1)), round(0.05 * W))
    mx = max(round(f.box_margin * (xs.max() - xs.min() + 1)), round(0.05 * W))
    box = P[max(0, ys.min() - my): ys.max() + my + 1, max(0, xs.min() - mx): xs.max() + mx + 1].reshape(-1, 3)
    box = box[np.isfinite(box).all(axis=1) & (box[:, 2] >= f.floor_m)]
    near3d = min(near3d, float(np.percentile(np.linalg.norm(box - cam, axis=1), 2)))
    border = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    size = float(max(2 * half_w, 2 * half_h, 2 * front))
    t = float(np.clip((size - f.small_m) / (f.large_m - f.small_m), 0.0, 1.0))
    cap = f.near_m + t * (f.far_m - f.near_m)
    # the distance at which the seen extent fills ``fill`` of each field of view
    fit = max(half_w / (np.tan(intrinsics.hfov / 2) * f.fill), half_h / (np.tan(intrinsics.vfov / 2) * f.fill))
    stand = float(np.clip(fit, f.min_m, cap))
    eye_z = float(np.clip(hi[2] + f.above_m, f.min_z, f.max_z))
    rise = max(eye_z - float(hi[2]), 0.0)  # the eye above the object's top: part of the stand-off is height
    on_floor = float(np.sqrt(max(stand**2 - rise**2, 0.04)))
    eye = np.array([*(centre[:2] + w * (front + on_floor)), eye_z])
    goal = look_at(eye, centre)
    move = float(np.linalg.norm(goal[:3, 3] - cam))
    turn = float(np.degrees(np.arccos(np.clip(goal[:3, 2] @ T[:3, 2], -1.0, 1.0))))
    info = {"near3d_m": round(near3d, 3), "stand_m": round(stand, 3), "size_m": round(size, 3), "border": border,
            "pixels": int(mask.sum()), "move_m": round(move, 3), "turn_deg": round(turn, 1),
            "centre": np.round(centre, 3).tolist()}
    if move < f.min_move_m and turn < 10.0:
        return None
    if border or near3d <= cap + f.slack_m:  # cut off by the frame (or not all of it seen), or near enough already
        return None
    return goal, info


__all__ = ["FRAMING_KEY", "FRAMING_REASON", "Framing", "framing_pose", "object_region"]
