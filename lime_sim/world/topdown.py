"""Top-down pictures: rooms, walls, labelled objects, robot footprints and camera frustums."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from lime_sim.geometry.camera import Intrinsics
from lime_sim.world.scene import Scene, part_local_bounds


def frustum_xy(T_world_cam: np.ndarray, intr: Intrinsics, depth: float = 0.6) -> np.ndarray:
    """Top-down triangle of a camera frustum: centre and the two far corners at ``depth`` (3, 2)."""
    c = T_world_cam[:3, 3]
    hw = intr.width / (2 * intr.fx) * depth
    pts = [c]
    for sx in (-1, 1):
        p = T_world_cam[:3, :3] @ np.array([sx * hw, 0.0, depth]) + c
        pts.append(p)
    return np.array(pts)[:, :2]


def draw_scene(ax, scene: Scene, labels: bool = True, label_small: bool = True) -> None:
    """Rooms, walls (dark), furniture (filled, coloured) and labels on a matplotlib axis."""
    for r in scene.rooms:
        x0, y0, x1, y1 = r.footprint
        ax.add_patch(Polygon([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], closed=True, fc="#f4f1ea", ec="none", zorder=0))
        ax.text((x0 + x1) / 2, y1 - 0.25, r.name, ha="center", va="top", fontsize=8, color="#777", style="italic", zorder=5)
    for inst in scene.instances:
        if inst.category in ("floor", "ceiling"):
            continue
        col = "#333333" if inst.category == "wall" else inst.rgb()
        if inst.category == "wall" and inst.aabb[0][2] > 1.0:
            continue  # lintel above a door: leave the opening visible
        for p, T in inst.parts:
            loc = part_local_bounds(p)
            lo, hi = loc.min(axis=0), loc.max(axis=0)
            quad = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])
            w = quad @ T[:3, :3].T + T[:3, 3]
            ax.add_patch(Polygon(w[:, :2], closed=True, fc=col, ec="k", lw=0.3, alpha=0.9, zorder=2 if inst.category == "wall" else 3))
        if labels and not inst.is_structure and (label_small or inst.parent is None):
            c = inst.center
            ax.text(c[0], c[1], inst.name, fontsize=5.5, ha="center", va="center", zorder=6,
                    bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.6})
    lo, hi = scene.bounds
    ax.set_xlim(lo[0] - 0.3, hi[0] + 0.3)
    ax.set_ylim(lo[1] - 0.3, hi[1] + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def pose3(p) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of a 3-sequence (tuple, list or array) as floats, for ``draw_robot(ax, *pose3(p), ...)``."""
    x, y, yaw = p
    return float(x), float(y), float(yaw)


def draw_robot(ax, x: float, y: float, yaw: float, length: float, width: float, color: Any = "#e0a800", alpha: float = 0.8, zorder: int = 7) -> None:
    c, s = np.cos(yaw), np.sin(yaw)
    loc = np.array([[-length / 2, -width / 2], [length / 2, -width / 2], [length / 2, width / 2], [-length / 2, width / 2]])
    w = loc @ np.array([[c, s], [-s, c]]) + [x, y]
    ax.add_patch(Polygon(w, closed=True, fc=color, ec="k", lw=0.8, alpha=alpha, zorder=zorder))
    ax.annotate("", xy=(x + c * length * 0.6, y + s * length * 0.6), xytext=(x, y),
                arrowprops={"arrowstyle": "->", "lw": 1.0}, zorder=zorder + 1)


def draw_frustum(ax, T_world_cam: np.ndarray, intr: Intrinsics, color: str = "#1f77b4", depth: float = 0.6, lw: float = 1.2, alpha: float = 0.35, zorder: int = 8) -> None:
    tri = frustum_xy(T_world_cam, intr, depth)
    ax.add_patch(Polygon(tri, closed=True, fc=color, ec=color, lw=lw, alpha=alpha, zorder=zorder))
    ax.plot(*T_world_cam[:2, 3], "o", color=color, ms=3, zorder=zorder + 1)


def topdown_png(path: str, scene: Scene, robots: Sequence[tuple[tuple[float, float, float], tuple[float, float]]] = (),
                cameras: Sequence[tuple[np.ndarray, Intrinsics]] = (), title: str | None = None) -> str:
    """Write a top-down map with robot footprints ((x, y, yaw), (length, width)) and camera frustums."""
    lo, hi = scene.bounds
    w, h = hi[0] - lo[0], hi[1] - lo[1]
    fig, ax = plt.subplots(figsize=(min(14, 2.0 + w * 1.1), min(12, 1.5 + h * 1.1)), dpi=130)
    draw_scene(ax, scene)
    for (x, y, yaw), (L, W) in robots:
        draw_robot(ax, x, y, yaw, L, W)
    for T, intr in cameras:
        draw_frustum(ax, T, intr)
    ax.set_title(title or scene.name, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
