"""A voxel visibility volume over a target region: unknown / free / occupied, from depth frames.

Used by the volumetric next-best-view baselines (Isler et al. 2016 style: among candidate views,
pick the one that would observe the most unknown voxels of the region), by the ``infogain`` selection
strategy (which of a policy's samples would reveal the most unknown space) and for coverage pictures.
Built only from the robot's own depth frames and poses.
"""

from __future__ import annotations

import numpy as np

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


class VisibilityVolume:
    """Dense voxel grid over an axis-aligned box; updated by ray-marching depth frames."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, voxel: float = 0.02) -> None:
        self.lo = np.asarray(lo, dtype=np.float64)
        self.voxel = float(voxel)
        self.shape = tuple(np.maximum(1, np.ceil((np.asarray(hi) - self.lo) / voxel).astype(int)))
        self.hi = self.lo + np.array(self.shape) * voxel
        self.state = np.zeros(self.shape, dtype=np.uint8)
        #: (K, (width, height)) of the frames fused so far (None before the first): the camera whose next views
        #: a strategy predicts with
        self.camera: tuple[np.ndarray, tuple[int, int]] | None = None

    def rebound(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Cover a new box with the same voxel size, every voxel unknown again (in place, so that whoever holds the
        volume sees the new one; the caller integrates its frames again)."""
        self.lo = np.asarray(lo, dtype=np.float64)
        self.shape = tuple(np.maximum(1, np.ceil((np.asarray(hi) - self.lo) / self.voxel).astype(int)))
        self.hi = self.lo + np.array(self.shape) * self.voxel
        self.state = np.zeros(self.shape, dtype=np.uint8)

    def _index(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        idx = np.floor((p - self.lo) / self.voxel).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < np.array(self.shape)), axis=-1)
        return idx, ok

    def _ray_box(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t1 = (self.lo - o) * inv
            t2 = (self.hi - o) * inv
        tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
        return np.maximum(tmin, 0.0), tmax

    def integrate(self, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, stride: int = 4) -> None:
        """Mark voxels before each depth return free and the return's voxel occupied."""
        self.camera = (np.asarray(K, dtype=np.float64).copy(), (int(np.shape(depth)[1]), int(np.shape(depth)[0])))
        d = np.asarray(depth)[::stride, ::stride]
        H, W = d.shape
        v, u = np.mgrid[0:H, 0:W]
        u, v = u * stride, v * stride
        rays_c = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, dtype=float)], -1).reshape(-1, 3)
        z = d.reshape(-1).astype(np.float64)
        R, o = T_world_cam[:3, :3], T_world_cam[:3, 3]
        dirs = rays_c @ R.T  # unnormalised: point = o + dirs * z
        t0, t1 = self._ray_box(np.broadcast_to(o, dirs.shape), dirs)
        hit = z > 0
        tend = np.where(hit, np.minimum(t1, z - 0.5 * self.voxel / np.linalg.norm(rays_c, axis=1)), t1)
        m = tend > t0
        if m.any():
            step = 0.5 * self.voxel / np.linalg.norm(dirs[m], axis=1)
            n = int(np.ceil(((tend[m] - t0[m]) / step).max())) + 1
            ts = t0[m][:, None] + np.arange(min(n, 400))[None] * step[:, None]
            valid = ts < tend[m][:, None]
            pts = o + dirs[m][:, None, :] * ts[..., None]
            idx, ok = self._index(pts[valid])
            idx = idx[ok]
            free = self.state[idx[:, 0], idx[:, 1], idx[:, 2]] != OCCUPIED
            self.state[idx[free, 0], idx[free, 1], idx[free, 2]] = FREE
        endp = o + dirs[hit] * z[hit, None]
        idx, ok = self._index(endp)
        idx = idx[ok]
        self.state[idx[:, 0], idx[:, 1], idx[:, 2]] = OCCUPIED

    def _rays(self, T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int,
              rays: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Camera centre (3,) and unit world ray directions (rays[0]·rays[1], 3) on a pixel grid."""
        us = (np.arange(rays[0]) + 0.5) * width / rays[0]
        vs = (np.arange(rays[1]) + 0.5) * height / rays[1]
        U, V = np.meshgrid(us, vs)
        rc = np.stack([(U - K[0, 2]) / K[0, 0], (V - K[1, 2]) / K[1, 1], np.ones_like(U)], -1).reshape(-1, 3)
        rc /= np.linalg.norm(rc, axis=1, keepdims=True)
        return np.asarray(T_world_cam[:3, 3], dtype=np.float64), rc @ np.asarray(T_world_cam[:3, :3]).T

    def cast(self, T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int, rays: tuple[int, int] = (32, 18),
             max_range: float = 4.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """March rays of a camera at ``T_world_cam`` through the grid, half a voxel per step.

        Returns ``flat`` (R, n) voxel indices (−1 outside the ray's span in the box), ``state`` (R, n)
        their states (UNKNOWN where ``flat`` is −1: never counted, see ``visible``) and ``visible``
        (R, n): inside the span and not behind the ray's first occupied voxel.
        """
        o, dirs = self._rays(T_world_cam, K, width, height, rays)
        t0, t1 = self._ray_box(np.broadcast_to(o, dirs.shape), dirs)
        t1 = np.minimum(t1, max_range)
        step = 0.5 * self.voxel
        live = t1 > t0
        R = len(dirs)
        if not live.any():
            z = np.zeros((R, 0), dtype=np.int64)
            return z, z.astype(np.uint8), z.astype(bool)
        n = int(np.ceil(((t1 - t0)[live] / step).max()))
        ts = t0[:, None] + np.arange(n)[None] * step  # (R, n)
        span = live[:, None] & (ts < t1[:, None])
        idx, ok = self._index(o + dirs[:, None, :] * ts[..., None])
        ok &= span
        flat = np.where(ok, np.ravel_multi_index(tuple(np.clip(idx, 0, np.array(self.shape) - 1).transpose(2, 0, 1)),
                                                 self.shape), -1)
        st = np.where(ok, self.state.reshape(-1)[np.maximum(flat, 0)], UNKNOWN).astype(np.uint8)
        occ = ok & (st == OCCUPIED)
        # a ray sees up to and including its first occupied voxel, nothing behind it
        behind = (np.cumsum(occ, axis=1) - occ) > 0
        return flat, st, ok & ~behind

    def view_gain(self, T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int, rays: tuple[int, int] = (32, 18),
                  max_range: float = 4.0) -> int:
        """Unknown voxels a camera at ``T_world_cam`` would see (rays stop at occupied voxels)."""
        flat, st, vis = self.cast(T_world_cam, K, width, height, rays, max_range)
        return len(np.unique(flat[vis & (st == UNKNOWN)]))

    def frontier_gain(self, T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int,
                      rays: tuple[int, int] = (64, 36), max_range: float = 4.0) -> int:
        """Where new surface can appear: the distinct unknown voxels at which the camera's rays first leave
        observed free space (each ray stops at its first unknown or occupied voxel).

        Unknown space inside the scanned region is either unseen surface or the interior behind it, so a
        ray that reaches unknown space before any observed surface will, in expectation, show new surface
        there; counting the voxels where rays enter unknown space measures the unseen area in view (in
        voxels) without rewarding rays that run on through an object's unknown interior.
        """
        flat, st, vis = self.cast(T_world_cam, K, width, height, rays, max_range)
        if flat.shape[1] == 0:
            return 0
        stop = vis & (st != FREE)
        first = np.argmax(stop, axis=1)
        hit = stop[np.arange(len(flat)), first]
        unk = hit & (st[np.arange(len(flat)), first] == UNKNOWN)
        return len(np.unique(flat[np.arange(len(flat)), first][unk]))

    def fractions(self) -> dict[str, float]:
        n = self.state.size
        return {"unknown": float((self.state == UNKNOWN).sum() / n), "free": float((self.state == FREE).sum() / n),
                "occupied": float((self.state == OCCUPIED).sum() / n)}
