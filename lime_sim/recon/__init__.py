"""Reconstruction: TSDF fusion (Open3D), export, metrics against ground-truth meshes, pictures."""

from lime_sim.recon.export import read_mesh, read_point_cloud, write_mesh, write_point_cloud
from lime_sim.recon.fusion import FusionConfig, TSDFFusion, crop_box
from lime_sim.recon.metrics import (
    ReconMetrics,
    coverage_of,
    exterior_surface_points,
    instance_gt_points,
    recon_metrics,
    sample_surface,
)

__all__ = [
    "FusionConfig",
    "ReconMetrics",
    "TSDFFusion",
    "coverage_of",
    "crop_box",
    "exterior_surface_points",
    "instance_gt_points",
    "read_mesh",
    "read_point_cloud",
    "recon_metrics",
    "sample_surface",
    "write_mesh",
    "write_point_cloud",
]
