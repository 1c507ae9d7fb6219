"""Turning depth and segmentation into pictures people can read."""

from __future__ import annotations

import numpy as np


def depth_to_rgb(depth: np.ndarray, max_depth: float | None = None) -> np.ndarray:
    """Turbo colour map of metric depth; pixels without depth are black."""
    import matplotlib

    d = np.asarray(depth, dtype=np.float32)
    valid = d > 0
    top = max_depth or (float(np.percentile(d[valid], 99)) if valid.any() else 1.0)
    cm = matplotlib.colormaps["turbo"]
    rgb = (cm(np.clip(d / max(top, 1e-6), 0, 1))[..., :3] * 255).astype(np.uint8)
    rgb[~valid] = 0
    return rgb


def seg_to_rgb(seg: np.ndarray) -> np.ndarray:
    """A stable colour per instance id (-1 black)."""
    s = np.asarray(seg, dtype=np.int64)
    h = (s * 2654435761) & 0xFFFFFF
    rgb = np.stack([(h >> 16) & 255, (h >> 8) & 255, h & 255], axis=-1).astype(np.uint8)
    rgb = (rgb // 2 + 80).astype(np.uint8)
    rgb[s < 0] = 0
    return rgb
