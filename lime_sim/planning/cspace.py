"""Configuration-space look-up tables for fast footprint validity on an occupancy grid.

For ``n_yaw`` yaw bins, two tables over the grid's cells are built by FFT convolution of the
occupancy with a rectangle kernel: ``free[k, iy, ix]`` is True when the footprint is certainly free
for every position inside the cell and every yaw in bin k (the kernel is the rectangle grown by the
bin's rotation sweep and the cell size), ``blocked[k, iy, ix]`` when it certainly covers an occupied
cell. Poses in neither table fall back to the exact sample-point test. This turns most of the
planner's validity calls into two array reads.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import fftconvolve

_CACHE: dict[tuple, tuple[object, CSpaceLUT]] = {}


def _rect_distance(px: np.ndarray, py: np.ndarray, yaw: float, hl: float, hw: float) -> tuple[np.ndarray, np.ndarray]:
    """Outside distance (0 inside) and inside depth (0 outside) of points to a centred rotated rectangle."""
    c, s = math.cos(yaw), math.sin(yaw)
    u = np.abs(c * px + s * py) - hl
    v = np.abs(-s * px + c * py) - hw
    outside = np.hypot(np.maximum(u, 0), np.maximum(v, 0))
    depth = np.maximum(-np.maximum(u, v), 0.0)
    return outside, depth


class CSpaceLUT:
    def __init__(self, occ, length: float, width: float, n_yaw: int = 64) -> None:
        self.occ = occ
        self.L, self.W, self.n_yaw = length, width, n_yaw
        res = occ.resolution
        hl, hw = length / 2, width / 2
        delta = math.pi / n_yaw
        pad = math.hypot(hl, hw) * delta + res * math.sqrt(2)
        R = math.ceil((math.hypot(hl, hw) + pad) / res) + 1
        off = np.arange(-R, R + 1) * res
        ox, oy = np.meshgrid(off, off)
        occ_p = np.pad(occ.occ.astype(np.float32), R, constant_values=1.0)  # off the grid counts as occupied
        ny, nx = occ.occ.shape
        self.free = np.zeros((n_yaw, ny, nx), dtype=bool)
        self.blocked = np.zeros((n_yaw, ny, nx), dtype=bool)
        for k in range(n_yaw):
            out, depth = _rect_distance(ox, oy, k * 2 * math.pi / n_yaw, hl, hw)
            for table, kern in ((self.free, out <= pad), (self.blocked, depth >= pad)):
                if not kern.any():
                    continue
                hit = fftconvolve(occ_p, kern.astype(np.float32), mode="same")[R:-R, R:-R] > 0.5
                table[k] = ~hit if table is self.free else hit
        self._x0, self._y0, self._res = float(occ.x0), float(occ.y0), float(res)
        self._nx, self._ny = nx, ny
        self._bin = n_yaw / (2 * math.pi)

    def query(self, x: float, y: float, yaw: float) -> int:
        """1 certainly free, 0 certainly blocked (or off the grid), -1 undecided."""
        ix = math.floor((x - self._x0) / self._res)
        iy = math.floor((y - self._y0) / self._res)
        if ix < 0 or iy < 0 or ix >= self._nx or iy >= self._ny:
            return 0
        k = round(yaw * self._bin) % self.n_yaw
        if self.free[k, iy, ix]:
            return 1
        if self.blocked[k, iy, ix]:
            return 0
        return -1

    def valid(self, x: float, y: float, yaw: float) -> bool:
        q = self.query(x, y, yaw)
        if q >= 0:
            return bool(q)
        return self.occ.footprint_free(x, y, yaw, self.L, self.W)


def cspace_lut(occ, length: float, width: float, n_yaw: int = 64) -> CSpaceLUT:
    """The table for this grid and footprint, built once per process."""
    key = (id(occ), round(length, 4), round(width, 4), n_yaw)
    hit = _CACHE.get(key)
    if hit is None or hit[0] is not occ:
        if len(_CACHE) > 8:
            _CACHE.clear()
        hit = (occ, CSpaceLUT(occ, length, width, n_yaw))
        _CACHE[key] = hit
    return hit[1]
