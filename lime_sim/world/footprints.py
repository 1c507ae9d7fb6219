"""The scene's obstacles as exact shapes on the floor plane, for base planning and its second opinion.

:class:`FloorShapes` holds the footprint of every part (walls included, floors and ceilings not)
whose height range meets a band: circles for upright cylinders and spheres, convex polygons for
boxes (their rotated rectangle), meshes (the convex hull of their vertices) and tilted parts (the
hull of their bounding box's corners). Two users:

* :func:`conservative_grid` rasterises them onto an occupancy grid marking *every* cell a footprint
  touches (a 1.5 cm lamp pole marks its cell even when it misses the cell's centre);
* :meth:`FloorShapes.rect_hits` tests a rotated rectangle (the robot's footprint) against the shapes
  themselves, with no grid at all: the base planner's independent re-check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Height band (metres) the legged robot's body, legs and feet sweep while walking: feet on the
#: floor, body centre up to 0.66 m, the stowed arm ≈ 0.4 m above it, ± 0.25 rad of pitch.
BODY_BAND = (0.0, 1.2)
#: Projections must overlap by more than this to count as touching (shapes flush with a cell border
#: do not mark the neighbour cell).
_EPS = 1e-6


@dataclass
class FloorShapes:
    """Obstacle footprints in the world xy plane.

    ``circles``: (N, 3) centre x, y and radius; ``polys``: convex polygons, each (K, 2) counter-clockwise;
    ``names``: the instance name of each circle then each polygon (for messages); ``rooms``: (R, 4) room
    footprints x0, y0, x1, y1 (outside every room counts as blocked).
    """

    circles: np.ndarray
    polys: list[np.ndarray]
    names: list[str]
    rooms: np.ndarray
    band: tuple[float, float] = BODY_BAND

    def __post_init__(self) -> None:
        self.circles = np.asarray(self.circles, dtype=np.float64).reshape(-1, 3)
        self._pc = np.array([p.mean(axis=0) for p in self.polys]).reshape(-1, 2)
        self._pr = np.array([np.linalg.norm(p - c, axis=1).max() for p, c in zip(self.polys, self._pc, strict=True)])

    def __len__(self) -> int:
        return len(self.circles) + len(self.polys)

    def rect_hits(self, x: float, y: float, yaw: float, length: float, width: float) -> list[str]:
        """Names of the shapes a rotated rectangle overlaps (touching within 1 µm does not count)."""
        hl, hw = length / 2, width / 2
        c, s = np.cos(yaw), np.sin(yaw)
        out: list[str] = []
        if len(self.circles):
            dx, dy = self.circles[:, 0] - x, self.circles[:, 1] - y
            u, v = c * dx + s * dy, -s * dx + c * dy
            ex, ey = np.maximum(np.abs(u) - hl, 0.0), np.maximum(np.abs(v) - hw, 0.0)
            hit = np.hypot(ex, ey) < self.circles[:, 2] - _EPS
            out += [self.names[i] for i in np.flatnonzero(hit)]
        if self.polys:
            near = np.hypot(self._pc[:, 0] - x, self._pc[:, 1] - y) < np.hypot(hl, hw) + self._pr
            rect = np.array([[x, y]]) + np.array([[a * hl, b * hw] for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]) @ np.array([[c, s], [-s, c]])
            for i in np.flatnonzero(near):
                if convex_overlap(rect, self.polys[i]):
                    out.append(self.names[len(self.circles) + i])
        return out

    def rect_inside_rooms(self, x: float, y: float, yaw: float, length: float, width: float) -> bool:
        """Every corner of the rectangle lies in some room's footprint."""
        hl, hw = length / 2, width / 2
        c, s = np.cos(yaw), np.sin(yaw)
        for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            px, py = x + c * a * hl - s * b * hw, y + s * a * hl + c * b * hw
            R = self.rooms
            if not ((R[:, 0] <= px) & (px <= R[:, 2]) & (R[:, 1] <= py) & (py <= R[:, 3])).any():
                return False
        return True


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons (K, 2): True when they overlap by more than 1 µm."""
    for poly in (a, b):
        e = np.roll(poly, -1, axis=0) - poly
        n = np.stack([-e[:, 1], e[:, 0]], axis=1)
        n = n[np.linalg.norm(n, axis=1) > 1e-12]
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        pa, pb = a @ n.T, b @ n.T
        if ((pa.max(axis=0) <= pb.min(axis=0) + _EPS) | (pb.max(axis=0) <= pa.min(axis=0) + _EPS)).any():
            return False
    return True


def _hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of (N, 2) points (a degenerate set: its bounding rectangle)."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    try:
        return pts[ConvexHull(pts).vertices]  # 2-D hulls come counter-clockwise
    except (QhullError, ValueError):
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def floor_shapes(scene, band: tuple[float, float] = BODY_BAND) -> FloorShapes:
    """Footprints of every part of ``scene`` (walls included, floors and ceilings not) that meets ``band``."""
    from lime_sim.world.scene import load_mesh_asset, part_local_bounds

    circles: list[tuple[float, float, float]] = []
    cnames: list[str] = []
    polys: list[np.ndarray] = []
    pnames: list[str] = []
    for inst in scene.instances:
        if inst.category in ("floor", "ceiling"):
            continue
        for p, T in inst.parts:
            corners = part_local_bounds(p) @ T[:3, :3].T + T[:3, 3]
            if corners[:, 2].max() <= band[0] or corners[:, 2].min() >= band[1]:
                continue
            upright = abs(T[2, 2]) > 0.999
            if p.kind in ("cylinder", "sphere") and (upright or p.kind == "sphere"):
                circles.append((float(T[0, 3]), float(T[1, 3]), p.size[0] / 2))
                cnames.append(inst.name)
            elif p.kind == "mesh":
                v = np.asarray(load_mesh_asset(p.mesh_path).vertices) * p.size[2]
                polys.append(_hull(v @ T[:3, :3].T[:, :2] + T[:2, 3]))
                pnames.append(inst.name)
            elif p.kind == "box" and upright:
                polys.append(_hull(corners[:, :2]))
                pnames.append(inst.name)
            else:  # tilted boxes and cylinders: the hull of their bounding box (a superset of the true footprint)
                polys.append(_hull(corners[:, :2]))
                pnames.append(inst.name)
    rooms = np.array([r.footprint for r in scene.rooms], dtype=np.float64).reshape(-1, 4)
    return FloorShapes(np.array(circles).reshape(-1, 3), polys, cnames + pnames, rooms, tuple(band))  # type: ignore[arg-type]


def conservative_grid(scene, shapes: FloorShapes, res: float):
    """An :class:`~lime_sim.world.occupancy.OccupancyGrid` marking every cell a shape touches, and everything outside the rooms."""
    from lime_sim.world.occupancy import OccupancyGrid
    from lime_sim.world.scene import grid_frame

    x0, y0, occ, X, Y = grid_frame(scene, res)
    ny, nx = occ.shape
    for a, b, c, d in shapes.rooms:  # room interiors are free (as in the centre-sampled grid) …
        occ[(a <= X) & (c >= X) & (b <= Y) & (d >= Y)] = False
    h = res / 2

    def window(xlo, ylo, xhi, yhi):
        i0 = max(int(np.floor((xlo - x0) / res)), 0)
        j0 = max(int(np.floor((ylo - y0) / res)), 0)
        i1 = min(int(np.floor((xhi - x0) / res)) + 1, nx)
        j1 = min(int(np.floor((yhi - y0) / res)) + 1, ny)
        return slice(j0, j1), slice(i0, i1)

    for px, py, r in shapes.circles:  # … except every cell whose square meets a shape
        sl = window(px - r, py - r, px + r, py + r)
        ex = np.maximum(np.abs(X[sl] - px) - h, 0.0)
        ey = np.maximum(np.abs(Y[sl] - py) - h, 0.0)
        occ[sl] |= np.hypot(ex, ey) < r - _EPS
    for poly in shapes.polys:
        (xlo, ylo), (xhi, yhi) = poly.min(axis=0), poly.max(axis=0)
        sl = window(xlo, ylo, xhi, yhi)
        Xs, Ys = X[sl], Y[sl]
        # cell axes: the windows' bounds already overlap the polygon's box; refine with them
        hit = (Xs + h > xlo + _EPS) & (Xs - h < xhi - _EPS) & (Ys + h > ylo + _EPS) & (Ys - h < yhi - _EPS)
        e = np.roll(poly, -1, axis=0) - poly
        for (ex_, ey_), p0 in zip(e, poly, strict=True):  # polygon edge normals (outward for a ccw polygon)
            nrm = np.hypot(ex_, ey_)
            if nrm < 1e-12:
                continue
            nx_, ny_ = ey_ / nrm, -ex_ / nrm
            # the cell's nearest extent along the outward normal must not lie beyond the edge
            cmin = (Xs - p0[0]) * nx_ + (Ys - p0[1]) * ny_ - h * (abs(nx_) + abs(ny_))
            hit &= cmin < -_EPS
        occ[sl] |= hit
    return OccupancyGrid(x0, y0, res, occ, tuple(shapes.band))  # type: ignore[arg-type]


__all__ = ["BODY_BAND", "FloorShapes", "conservative_grid", "convex_overlap", "floor_shapes"]
