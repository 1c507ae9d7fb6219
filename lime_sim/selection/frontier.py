"""A floor map the robot builds from its own depth images, and the frontiers of what it has seen.

``explore_then_mean`` with ``away="frontier"`` (registered as ``frontier_then_mean`` and
``frontier_then_approach``) explores toward the nearest *frontier*: a free floor cell next to one the robot has
never seen. This is the classic frontier rule of mobile-robot exploration (Yamauchi 1997; the exploration module of
modular object-navigation systems), fed only with what the robot perceived:

* every step, the depth image of the current view (``SelectionContext.depth``, metres along the optical axis, 0 =
  no return) is back-projected with the robot's own camera pose and intrinsics;
* returns on the floor (below ``floor_m``) mark their cell free, returns between ``floor_m`` and ``top_m`` mark it
  occupied, and the floor cells along the ray up to a return (at most ``range_m`` away) are marked free; returns
  above ``top_m`` (the ceiling) mark nothing;
* a frontier is a free cell with an unknown 4-neighbour; 8-connected frontier cells form a frontier, and frontiers
  of fewer than ``min_cells`` cells are noise.

Nothing privileged is read: no scene map, no target. The planner still walks on its own collision grid (as every
strategy's candidate does); the map only chooses where to go.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: cell states
UNKNOWN, FREE, OCCUPIED = 0, 1, 2


@dataclass
class FloorMap:
    """A 2D grid (``res`` m cells, ``size_m`` square around the first view) of floor cells seen free or occupied."""

    res: float = 0.1
    size_m: float = 60.0
    floor_m: float = 0.12
    top_m: float = 1.9
    range_m: float = 6.0
    stride: int = 3
    origin: np.ndarray | None = None
    grid: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int8))

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        assert self.origin is not None
        ij = np.floor((np.asarray(xy, np.float64) - self.origin) / self.res).astype(np.int64)
        n = self.grid.shape[0]
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < n) & (ij[:, 1] >= 0) & (ij[:, 1] < n)
        return ij[:, 0], ij[:, 1], ok

    def centre(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """World xy of cells (i, j)."""
        assert self.origin is not None
        return self.origin + (np.stack([i, j], axis=-1) + 0.5) * self.res

    def integrate(self, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> None:
        """Add one view: its floor returns and the floor under its rays free, its obstacle returns occupied."""
        from lime_sim.geometry.camera import backproject

        T = np.asarray(T_world_cam, dtype=np.float64)
        if self.origin is None:
            n = round(self.size_m / self.res)
            self.origin = T[:2, 3] - self.size_m / 2
            self.grid = np.zeros((n, n), np.int8)
        d = np.asarray(depth, dtype=np.float64)
        P = backproject(d, K, T, stride=self.stride)
        if not len(P):
            return
        c = T[:3, 3]
        P = P[np.linalg.norm(P[:, :2] - c[:2], axis=1) <= self.range_m]
        P = P[P[:, 2] <= self.top_m]
        if not len(P):
            return
        # the floor under every ray, up to half a cell short of its return, is free
        v = P[:, :2] - c[:2]
        L = np.linalg.norm(v, axis=1)
        steps = np.arange(0.0, self.range_m, self.res / 2)
        s = steps[None, :] / np.maximum(L[:, None], 1e-9)
        keep = steps[None, :] < (L[:, None] - self.res / 2)
        pts = (c[None, None, :2] + s[..., None] * v[:, None, :])[keep]
        i, j, ok = self._cells(pts)
        g = self.grid
        free = (i[ok], j[ok])
        g[free] = np.where(g[free] == OCCUPIED, OCCUPIED, FREE)
        floor = P[:, 2] < self.floor_m
        i, j, ok = self._cells(P[floor, :2])
        g[i[ok], j[ok]] = np.where(g[i[ok], j[ok]] == OCCUPIED, OCCUPIED, FREE)
        i, j, ok = self._cells(P[~floor, :2])
        g[i[ok], j[ok]] = OCCUPIED

    def frontiers(self, min_cells: int = 6) -> list[np.ndarray]:
        """The frontiers (each an (k, 2) array of cell indices), largest first."""
        from scipy import ndimage

        g = self.grid
        if not g.size:
            return []
        unknown = g == UNKNOWN
        near_unknown = np.zeros_like(unknown)
        near_unknown[1:, :] |= unknown[:-1, :]
        near_unknown[:-1, :] |= unknown[1:, :]
        near_unknown[:, 1:] |= unknown[:, :-1]
        near_unknown[:, :-1] |= unknown[:, 1:]
        front = (g == FREE) & near_unknown
        lab, n = ndimage.label(front, structure=np.ones((3, 3), bool))
        if n == 0:
            return []
        sizes = np.bincount(lab.ravel())[1:]
        out = [np.argwhere(lab == k + 1) for k in np.argsort(-sizes, kind="stable") if sizes[k] >= min_cells]
        return out

    def clearance_ok(self, ij: np.ndarray, margin_m: float) -> np.ndarray:
        """For cells ``ij`` (k, 2): no occupied cell within ``margin_m``."""
        from scipy import ndimage

        occ = self.grid == OCCUPIED
        r = max(1, int(np.ceil(margin_m / self.res)))
        yy, xx = np.mgrid[-r: r + 1, -r: r + 1]
        near = ndimage.binary_dilation(occ, structure=(xx ** 2 + yy ** 2) <= r * r)
        return ~near[ij[:, 0], ij[:, 1]]


__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "FloorMap"]
