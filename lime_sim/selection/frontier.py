"""A floor map the robot builds from its own depth images, and the frontiers of what it has seen.

``explore_then_mean`` with ``away="frontier"`` (registered as ``frontier_then_mean`` and
``frontier_then_approach``) explores toward the nearest *frontier*: a free floor cell next to one the robot has
never seen; ``sweep_then_frontier`` (the benchmark's strategy for ``lime``) walks toward one a metre at a time once
it has looked around. This is the classic frontier rule of mobile-robot exploration (Yamauchi 1997; the exploration module of
modular object-navigation systems), fed only with what the robot perceived:

* every step, the depth image of the current view (``SelectionContext.depth``, metres along the optical axis, 0 =
  no return) is back-projected with the robot's own camera pose and intrinsics;
* the view becomes a laser scan: in each image column the floor is free from the camera up to the nearest return
  between ``floor_m`` and ``top_m`` (an obstacle, whose cell is occupied) or, without one, up to the farthest floor
  return (at most ``range_m`` away); returns above ``top_m`` (the ceiling) mark nothing;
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
    stride: int = 2  # rows: every ``stride``-th image row is read (every column is)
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
        """Add one view, as a laser scan made of it: in every image column, the floor is free from the camera up to
        the nearest obstacle return (or, without one, the farthest floor return; at most ``range_m``); obstacle
        returns are occupied; columns without a return add nothing."""
        T = np.asarray(T_world_cam, dtype=np.float64)
        if self.origin is None:
            n = round(self.size_m / self.res)
            self.origin = T[:2, 3] - self.size_m / 2
            self.grid = np.zeros((n, n), np.int8)
        d = np.asarray(depth, dtype=np.float64)[:: self.stride]
        H, W = d.shape
        Kt = np.asarray(K, dtype=np.float64)
        u = np.arange(W, dtype=np.float64)[None, :]
        v = (np.arange(H, dtype=np.float64) * self.stride)[:, None]
        pc = np.stack([(u - Kt[0, 2]) / Kt[0, 0] * d, (v - Kt[1, 2]) / Kt[1, 1] * d, d], axis=-1)
        P = pc @ T[:3, :3].T + T[:3, 3]  # (H, W, 3) world points
        c = T[:3, 3]
        rng = np.linalg.norm(P[..., :2] - c[:2], axis=-1)
        ok = np.isfinite(d) & (d > 0) & (P[..., 2] <= self.top_m) & (rng <= self.range_m)
        if not ok.any():
            return
        obst = ok & (P[..., 2] >= self.floor_m)
        floor = ok & ~obst
        inf = np.inf
        r_obs = np.where(obst, rng, inf).min(axis=0)
        r_floor = np.where(floor, rng, -inf).max(axis=0)
        r_free = np.where(np.isfinite(r_obs), r_obs, np.where(np.isfinite(r_floor), r_floor, 0.0))
        # the column's bearing: the direction of its returns (the same for every row of a camera without roll)
        vx = np.where(ok, P[..., 0] - c[0], 0.0).sum(axis=0)
        vy = np.where(ok, P[..., 1] - c[1], 0.0).sum(axis=0)
        norm = np.hypot(vx, vy)
        cols = (r_free > 0) & (norm > 1e-9)
        if cols.any():
            dirs = np.stack([vx[cols], vy[cols]], axis=1) / norm[cols, None]
            steps = np.arange(0.0, self.range_m, self.res / 2)
            keep = steps[None, :] < (r_free[cols, None] - self.res / 2)
            pts = (c[None, None, :2] + steps[None, :, None] * dirs[:, None, :])[keep]
            i, j, inside = self._cells(pts)
            g = self.grid
            g[i[inside], j[inside]] = np.where(g[i[inside], j[inside]] == OCCUPIED, OCCUPIED, FREE)
        i, j, inside = self._cells(P[floor][:, :2])
        self.grid[i[inside], j[inside]] = np.where(self.grid[i[inside], j[inside]] == OCCUPIED, OCCUPIED, FREE)
        i, j, inside = self._cells(P[obst][:, :2])
        self.grid[i[inside], j[inside]] = OCCUPIED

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

    def clear(self, margin_m: float) -> np.ndarray:
        """The grid's cells with no occupied cell within ``margin_m`` (a bool grid)."""
        from scipy import ndimage

        r = max(1, int(np.ceil(margin_m / self.res)))
        yy, xx = np.mgrid[-r: r + 1, -r: r + 1]
        return ~ndimage.binary_dilation(self.grid == OCCUPIED, structure=(xx ** 2 + yy ** 2) <= r * r)

    def clearance_ok(self, ij: np.ndarray, margin_m: float) -> np.ndarray:
        """For cells ``ij`` (k, 2): no occupied cell within ``margin_m``."""
        return self.clear(margin_m)[ij[:, 0], ij[:, 1]]


__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "FloorMap"]
