"""A voxel visibility volume over a target region: unknown / free / occupied, from depth frames.

Used by the volumetric next-best-view baseline (Isler et al. 2016 style: among candidate views,
pick the one that would observe the most unknown voxels of the region) and for coverage pictures.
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

    def view_gain(self, T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int, rays: tuple[int, int] = (32, 18),
                  max_range: float = 4.0) -> int:
        """Unknown voxels a camera at ``T_world_cam`` would see (rays stop at occupied voxels)."""
        us = (np.arange(rays[0]) + 0.5) * width / rays[0]
        vs = (np.arange(rays[1]) + 0.5) * height / rays[1]
        U, V = np.meshgrid(us, vs)
        rc = np.stack([(U - K[0, 2]) / K[0, 0], (V - K[1, 2]) / K[1, 1], np.ones_like(U)], -1).reshape(-1, 3)
        rc /= np.linalg.norm(rc, axis=1, keepdims=True)
        dirs = rc @ T_world_cam[:3, :3].T
        o = T_world_cam[:3, 3]
        t0, t1 = self._ray_box(np.broadcast_to(o, dirs.shape), dirs)
        t1 = np.minimum(t1, max_range)
        seen: set[int] = set()
        step = 0.5 * self.voxel
        for k in np.nonzero(t1 > t0)[0]:
            ts = np.arange(t0[k], t1[k], step)
            idx, ok = self._index(o + dirs[k] * ts[:, None])
            idx = idx[ok]
            if len(idx) == 0:
                continue
            st = self.state[idx[:, 0], idx[:, 1], idx[:, 2]]
            occ = np.nonzero(st == OCCUPIED)[0]
            end = occ[0] if len(occ) else len(st)
            unk = idx[:end][st[:end] == UNKNOWN]
            flat = np.ravel_multi_index(unk.T, self.shape) if len(unk) else np.zeros(0, dtype=np.int64)
            seen.update(flat.tolist())
        return len(seen)

    def fractions(self) -> dict[str, float]:
        n = self.state.size
        return {"unknown": float((self.state == UNKNOWN).sum() / n), "free": float((self.state == FREE).sum() / n),
                "occupied": float((self.state == OCCUPIED).sum() / n)}
