"""2-D occupancy grid at the robot's body height, for base planning and footprint checks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage


@dataclass
class OccupancyGrid:
    """``occ[iy, ix]`` is True where the floor is blocked (or outside every room).

    Cell (ix, iy) covers x ∈ [x0 + ix·res, x0 + (ix+1)·res), likewise y. ``band`` is the height
    interval (metres) whose obstacles were rasterised.
    """

    x0: float
    y0: float
    resolution: float
    occ: np.ndarray
    band: tuple[float, float] = (0.05, 1.0)
    _dist: np.ndarray | None = field(default=None, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.occ.shape  # (ny, nx)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        ny, nx = self.occ.shape
        return (self.x0, self.x0 + nx * self.resolution, self.y0, self.y0 + ny * self.resolution)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return np.floor((xy - [self.x0, self.y0]) / self.resolution).astype(np.int64)

    def cell_centers(self, cells: np.ndarray) -> np.ndarray:
        return (np.asarray(cells, dtype=np.float64) + 0.5) * self.resolution + [self.x0, self.y0]

    def occupied(self, xy: np.ndarray) -> np.ndarray:
        """Occupancy at world points (N, 2); points off the grid count as occupied."""
        c = self.world_to_cell(xy)
        ny, nx = self.occ.shape
        inside = (c[:, 0] >= 0) & (c[:, 0] < nx) & (c[:, 1] >= 0) & (c[:, 1] < ny)
        out = np.ones(len(c), dtype=bool)
        out[inside] = self.occ[c[inside, 1], c[inside, 0]]
        return out

    @property
    def distance(self) -> np.ndarray:
        """Distance (metres) from each cell centre to the nearest occupied cell (cached)."""
        if self._dist is None:
            self._dist = ndimage.distance_transform_edt(~self.occ) * self.resolution
        return self._dist

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        c = self.world_to_cell(xy)
        ny, nx = self.occ.shape
        inside = (c[:, 0] >= 0) & (c[:, 0] < nx) & (c[:, 1] >= 0) & (c[:, 1] < ny)
        out = np.zeros(len(c))
        out[inside] = self.distance[c[inside, 1], c[inside, 0]]
        return out

    def footprint_points(self, x: float, y: float, yaw: float, length: float, width: float, step: float | None = None) -> np.ndarray:
        """World sample points covering a rectangle of ``length`` × ``width`` centred at (x, y), rotated by yaw."""
        step = step or self.resolution * 0.7
        nx = max(2, int(np.ceil(length / step)) + 1)
        ny = max(2, int(np.ceil(width / step)) + 1)
        gx, gy = np.meshgrid(np.linspace(-length / 2, length / 2, nx), np.linspace(-width / 2, width / 2, ny))
        c, s = np.cos(yaw), np.sin(yaw)
        px = x + c * gx - s * gy
        py = y + s * gx + c * gy
        return np.stack([px.ravel(), py.ravel()], axis=1)

    def footprint_free(self, x: float, y: float, yaw: float, length: float, width: float) -> bool:
        """True when no cell under the rotated rectangle is occupied."""
        return not bool(self.occupied(self.footprint_points(x, y, yaw, length, width)).any())

    def free_cells(self) -> np.ndarray:
        iy, ix = np.nonzero(~self.occ)
        return np.stack([ix, iy], axis=1)
