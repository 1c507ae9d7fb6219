"""Off-screen pictures of point clouds (matplotlib; no display or GPU needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def point_cloud_png(path: str, points: np.ndarray, colors: np.ndarray | None = None, title: str = "",
                    gt_points: np.ndarray | None = None, max_points: int = 25000, seed: int = 0) -> str:
    """Three views (front, side, top) of a coloured point cloud, with the GT in grey behind if given."""
    rng = np.random.default_rng(seed)
    P = np.asarray(points)
    C = np.asarray(colors) if colors is not None and len(colors) == len(P) else np.full((len(P), 3), 0.3)
    if len(P) > max_points:
        k = rng.choice(len(P), max_points, replace=False)
        P, C = P[k], C[k]
    fig = plt.figure(figsize=(12, 4.2), dpi=110)
    views = [(15, -90, "front"), (15, 0, "side"), (80, -90, "top")]
    ref = P if gt_points is None or len(gt_points) == 0 else np.asarray(gt_points)
    if len(ref):
        c = (ref.min(axis=0) + ref.max(axis=0)) / 2
        r = float((ref.max(axis=0) - ref.min(axis=0)).max()) / 2 * 1.1 + 1e-3
    else:
        c, r = np.zeros(3), 1.0
    for i, (el, az, name) in enumerate(views):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        if gt_points is not None and len(gt_points):
            G = np.asarray(gt_points)
            if len(G) > 8000:
                G = G[rng.choice(len(G), 8000, replace=False)]
            ax.scatter(G[:, 0], G[:, 1], G[:, 2], s=0.3, c="#cccccc", alpha=0.3, depthshade=False)
        if len(P):
            ax.scatter(P[:, 0], P[:, 1], P[:, 2], s=0.6, c=C, depthshade=False)
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.view_init(elev=el, azim=az)
        ax.set_title(name, fontsize=9)
        ax.set_axis_off()
    fig.suptitle(title or f"{len(points)} points", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
