"""TSDF fusion of RGB-D frames with known poses (Open3D's VoxelBlockGrid, CPU or CUDA)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _o3d():
    import open3d as o3d

    return o3d


@dataclass(frozen=True)
class FusionConfig:
    """TSDF parameters. ``voxel_size`` in metres (5 mm suits tabletop objects, 2 cm furniture);
    truncation is ``trunc_voxels`` voxels; depth beyond ``depth_max`` is ignored."""

    voxel_size: float = 0.005
    trunc_voxels: float = 4.0
    depth_max: float = 3.0
    block_resolution: int = 8
    block_count: int = 60000
    device: str = "CPU:0"

    def __post_init__(self) -> None:
        if not (0.0005 <= self.voxel_size <= 0.2):
            raise ValueError(f"FusionConfig.voxel_size must be in [0.0005, 0.2] m, got {self.voxel_size}")
        if self.trunc_voxels < 1:
            raise ValueError(f"FusionConfig.trunc_voxels must be ≥ 1, got {self.trunc_voxels}")

    @classmethod
    def for_object(cls, max_side: float, **kw) -> FusionConfig:
        """Voxel size for an object of the given largest side: 5 mm small objects … 2 cm furniture."""
        vs = float(np.clip(max_side / 80.0, 0.004, 0.02))
        kw.setdefault("depth_max", float(max(3.0, 5.0 * max_side)))
        return cls(voxel_size=vs, **kw)


class TSDFFusion:
    """Integrate frames (rgb uint8 (H,W,3), depth float32 metres, K, T_world_cam OpenCV) into a TSDF."""

    def __init__(self, config: FusionConfig | None = None) -> None:
        o3d = _o3d()
        self.config = cfg = config or FusionConfig()
        self.device = o3d.core.Device(cfg.device)
        self.vbg = o3d.t.geometry.VoxelBlockGrid(
            attr_names=("tsdf", "weight", "color"),
            attr_dtypes=(o3d.core.float32, o3d.core.float32, o3d.core.float32),
            attr_channels=((1), (1), (3)),
            voxel_size=cfg.voxel_size, block_resolution=cfg.block_resolution, block_count=cfg.block_count,
            device=self.device,
        )
        self.n_frames = 0
        self.skipped = 0

    def integrate(self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                  mask: np.ndarray | None = None) -> None:
        """Fuse one frame; pixels outside ``mask`` (if given) or without depth are skipped."""
        o3d = _o3d()
        d = np.asarray(depth, dtype=np.float32).copy()
        if d.shape != rgb.shape[:2]:
            raise ValueError(f"integrate: depth {d.shape} and rgb {rgb.shape[:2]} differ")
        if not np.all(np.isfinite(T_world_cam)):
            raise ValueError("integrate: non-finite camera pose")
        if mask is not None:
            d[~mask] = 0.0
        d[~np.isfinite(d)] = 0.0
        d[d > self.config.depth_max] = 0.0
        if not (d > 0).any():
            self.skipped += 1
            return  # nothing to fuse (e.g. the target is out of view)
        dev = self.device
        depth_img = o3d.t.geometry.Image(o3d.core.Tensor(d)).to(dev)
        color_img = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(rgb, dtype=np.float32) / 255.0)).to(dev)
        intr = o3d.core.Tensor(np.asarray(K, dtype=np.float64))
        extr = o3d.core.Tensor(np.linalg.inv(np.asarray(T_world_cam, dtype=np.float64)))
        cfg = self.config
        try:
            coords = self.vbg.compute_unique_block_coordinates(depth_img, intr, extr, 1.0, cfg.depth_max, cfg.trunc_voxels)
        except RuntimeError as e:
            if "No block is touched" in str(e):
                self.skipped += 1
                return
            raise
        self.vbg.integrate(coords, depth_img, color_img, intr, extr, 1.0, cfg.depth_max, cfg.trunc_voxels)
        self.n_frames += 1

    def point_cloud(self, crop: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Surface points (N, 3) and colours (N, 3) in [0, 1], optionally cropped to an AABB."""
        if self.n_frames == 0:
            return np.zeros((0, 3)), np.zeros((0, 3))
        pcd = self.vbg.extract_point_cloud(weight_threshold=0.5)
        if "positions" not in pcd.point or len(pcd.point.positions) == 0:
            return np.zeros((0, 3)), np.zeros((0, 3))
        pts = pcd.point.positions.cpu().numpy().astype(np.float64)
        cols = pcd.point.colors.cpu().numpy().astype(np.float64) if "colors" in pcd.point else np.full_like(pts, 0.7)
        if crop is not None:
            m = np.all((pts >= crop[0]) & (pts <= crop[1]), axis=1)
            pts, cols = pts[m], cols[m]
        return pts, np.clip(cols, 0, 1)

    def mesh(self, crop: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Marching-cubes mesh: vertices (V, 3), faces (F, 3), vertex colours (V, 3); cropped to an AABB."""
        if self.n_frames == 0:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3))
        m = self.vbg.extract_triangle_mesh(weight_threshold=0.5)
        v = m.vertex.positions.cpu().numpy().astype(np.float64) if "positions" in m.vertex else np.zeros((0, 3))
        if len(v) == 0:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 3))
        f = m.triangle.indices.cpu().numpy().astype(np.int64)
        c = m.vertex.colors.cpu().numpy().astype(np.float64) if "colors" in m.vertex else np.full_like(v, 0.7)
        if crop is not None:
            keep_v = np.all((v >= crop[0]) & (v <= crop[1]), axis=1)
            keep_f = keep_v[f].all(axis=1)
            f = f[keep_f]
            used = np.unique(f)
            remap = -np.ones(len(v), dtype=np.int64)
            remap[used] = np.arange(len(used))
            v, c, f = v[used], c[used], remap[f]
        return v, f, np.clip(c, 0, 1)


def crop_box(aabb: tuple[np.ndarray, np.ndarray], margin: float = 0.02, floor_cut: float = 0.004) -> tuple[np.ndarray, np.ndarray]:
    """Crop region for a target: its AABB grown by ``margin``, minus the supporting surface below it."""
    lo = np.asarray(aabb[0], dtype=np.float64) - margin
    hi = np.asarray(aabb[1], dtype=np.float64) + margin
    lo[2] = float(aabb[0][2]) + floor_cut
    return lo, hi
