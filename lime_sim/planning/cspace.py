"""Configuration-space look-up tables for fast footprint validity on an occupancy grid.

For ``n_yaw`` yaw bins, two tables over the grid's cells are built by FFT convolution of the
occupancy with a rectangle kernel: ``free[k, iy, ix]`` is True when the footprint is certainly free
for every position inside the cell and every yaw in bin k (the kernel is the rectangle grown by the
bin's rotation sweep and the cell size), ``blocked[k, iy, ix]`` when it certainly covers an occupied
cell. Poses in neither table fall back to the exact sample-point test. This turns most of the
planner's validity calls into two array reads.

A third table, built only when asked (:meth:`CSpaceLUT.lattice`), is the walking lattice: the footprint at each
cell's centre and each bin's central yaw, free or not (exactly: every cell its rectangle touches), joined to its
face neighbours (one cell or one yaw bin apart) into components. Two poses whose lattice states lie in different
components have no walk between them on the lattice; :meth:`CSpaceLUT.walk_connected` is the test a scan's
feasibility filter makes before it sends the planner to a goal stance (a search would spend its whole budget and end
``approximate``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import fftconvolve

if TYPE_CHECKING:
    from lime_sim.world.occupancy import OccupancyGrid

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
    def __init__(self, occ: OccupancyGrid, length: float, width: float, n_yaw: int = 64) -> None:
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
        self._labels: np.ndarray | None = None
        self._lattice: np.ndarray | None = None

    def _cell(self, x: float, y: float, yaw: float) -> tuple[int, int, int] | None:
        ix = math.floor((x - self._x0) / self._res)
        iy = math.floor((y - self._y0) / self._res)
        if ix < 0 or iy < 0 or ix >= self._nx or iy >= self._ny:
            return None
        return round(yaw * self._bin) % self.n_yaw, iy, ix

    def components(self) -> np.ndarray:
        """Connected components (labels ≥ 1; 0 = certainly blocked) of the (yaw bin, y, x) boxes that are not
        certainly blocked, 26-connected, the yaw axis wrapping round (bin n_yaw − 1 touches bin 0). Built once.

        A continuous collision-free motion of the footprint passes only through boxes that hold a free pose, and
        consecutive boxes along it share a face, an edge or a corner; so two poses in different components have
        no motion between them — a proof of unreachability, not a guess (:meth:`connected`).
        """
        if self._labels is None:
            from scipy import ndimage
            from scipy.sparse import coo_matrix
            from scipy.sparse.csgraph import connected_components

            lab, n = ndimage.label(~self.blocked, structure=np.ones((3, 3, 3), dtype=bool))
            first, last = lab[0], lab[-1]
            ny, nx = first.shape
            pairs = []
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    a = last[max(0, dy): ny + min(0, dy), max(0, dx): nx + min(0, dx)]
                    b = first[max(0, -dy): ny + min(0, -dy), max(0, -dx): nx + min(0, -dx)]
                    m = (a > 0) & (b > 0)
                    pairs.append(np.stack([a[m], b[m]], axis=1))
            P = np.unique(np.concatenate(pairs), axis=0) if pairs else np.zeros((0, 2), int)
            if len(P):
                g = coo_matrix((np.ones(len(P)), (P[:, 0], P[:, 1])), shape=(n + 1, n + 1))
                _, comp = connected_components(g, directed=False)
                lab = np.where(lab > 0, comp[lab] + 1, 0).astype(np.int32)
            self._labels = lab
        return self._labels

    def connected(self, a: Sequence[float], b: Sequence[float]) -> bool:
        """False only when no collision-free motion of the footprint joins poses a and b (:meth:`components`);
        True when one may exist, or when either pose lies off the grid or in a box the table calls blocked
        (no proof then: the planner searches)."""
        ca, cb = self._cell(*a), self._cell(*b)
        if ca is None or cb is None:
            return True
        lab = self.components()
        la, lb = int(lab[ca]), int(lab[cb])
        return la == 0 or lb == 0 or la == lb

    def lattice(self) -> np.ndarray:
        """Components (labels ≥ 1; 0 = the footprint collides there) of the walking lattice (module docstring), the
        yaw axis wrapping round. Built once, on first use."""
        if self._lattice is None:
            from scipy import ndimage

            occ, res = self.occ, self._res
            hl, hw = self.L / 2, self.W / 2
            R = math.ceil(math.hypot(hl, hw) / res) + 1
            off = np.arange(-R, R + 1) * res
            ox, oy = np.meshgrid(off, off)
            occ_p = np.pad(occ.occ.astype(np.float32), R, constant_values=1.0)
            h = res / 2
            free = np.zeros((self.n_yaw, self._ny, self._nx), dtype=bool)
            for k in range(self.n_yaw):
                yaw = k * 2 * math.pi / self.n_yaw
                c, s = math.cos(yaw), math.sin(yaw)
                # the cell at offset (ox, oy) meets the rectangle: separating axes of both (as checks.footprint_cells)
                pu = np.abs(ox * c + oy * s) - h * (abs(c) + abs(s))
                pv = np.abs(-ox * s + oy * c) - h * (abs(s) + abs(c))
                ex, ey = hl * abs(c) + hw * abs(s), hl * abs(s) + hw * abs(c)
                kern = (pu < hl) & (pv < hw) & (np.abs(ox) - h < ex) & (np.abs(oy) - h < ey)
                free[k] = ~(fftconvolve(occ_p, kern.astype(np.float32), mode="same")[R:-R, R:-R] > 0.5)
            cross = ndimage.generate_binary_structure(3, 1)
            lab, n = ndimage.label(free, structure=cross)
            a, b = lab[0], lab[-1]
            m = (a > 0) & (b > 0)
            if n and m.any():
                from scipy.sparse import coo_matrix
                from scipy.sparse.csgraph import connected_components

                P = np.unique(np.stack([a[m], b[m]], axis=1), axis=0)
                g = coo_matrix((np.ones(len(P)), (P[:, 0], P[:, 1])), shape=(n + 1, n + 1))
                _, comp = connected_components(g, directed=False)
                lab = np.where(lab > 0, comp[lab] + 1, 0).astype(np.int32)
            self._lattice = lab
        return self._lattice

    def lattice_labels(self, x: float, y: float, yaw: float) -> set[int]:
        """The lattice components of the free lattice states next to a pose: its cell and yaw bin and their
        neighbours (one cell, one bin); empty when none is free or the pose is off the grid."""
        c = self._cell(x, y, yaw)
        if c is None:
            return set()
        lab = self.lattice()
        k, iy, ix = c
        ks = [(k + d) % self.n_yaw for d in (-1, 0, 1)]
        win = lab[np.ix_(ks, range(max(0, iy - 1), min(self._ny, iy + 2)), range(max(0, ix - 1), min(self._nx, ix + 2)))]
        return {int(v) for v in np.unique(win) if v > 0}

    def walk_connected(self, a: Sequence[float], b: Sequence[float]) -> bool | None:
        """Whether the walking lattice joins poses a and b (:meth:`lattice`): True or False, or None when either pose
        has no free lattice state next to it (standing closer to furniture than the lattice resolves: no verdict).

        Unlike :meth:`connected` this is no proof: the lattice's states are 5 cm and one yaw bin apart, so a passage
        narrower than that can be missed (and a pose between free states be blocked)."""
        la, lb = self.lattice_labels(*a), self.lattice_labels(*b)
        if not la or not lb:
            return None
        return bool(la & lb)

    def query(self, x: float, y: float, yaw: float) -> int:
        """1 certainly free, 0 certainly blocked (or off the grid), -1 undecided."""
        c = self._cell(x, y, yaw)
        if c is None:
            return 0
        k, iy, ix = c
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


def cspace_lut(occ: OccupancyGrid, length: float, width: float, n_yaw: int = 64) -> CSpaceLUT:
    """The table for this grid and footprint, built once per process."""
    key = (id(occ), round(length, 4), round(width, 4), n_yaw)
    hit = _CACHE.get(key)
    if hit is None or hit[0] is not occ:
        if len(_CACHE) > 8:
            _CACHE.clear()
        hit = (occ, CSpaceLUT(occ, length, width, n_yaw))
        _CACHE[key] = hit
    return hit[1]
