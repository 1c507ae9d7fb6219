"""Which occupancy grid and which exact shapes a planning configuration plans and re-checks on."""

from __future__ import annotations

from lime_sim.planning.result import PlanningConfig


def planning_occupancy(scene, cfg: PlanningConfig | None = None):
    """The base planner's grid: the scene's default (centre-sampled) one, or the conservative one of ``cfg.grid_band_m``."""
    cfg = cfg or PlanningConfig()
    if cfg.grid == "conservative":
        return scene.occupancy(band=tuple(cfg.grid_band_m), conservative=True)
    return scene.occupancy()


def planning_shapes(scene, cfg: PlanningConfig | None = None):
    """The exact floor shapes of the base re-check (``cfg.recheck_exact``), or None."""
    cfg = cfg or PlanningConfig()
    return scene.floor_shapes(tuple(cfg.grid_band_m)) if cfg.recheck_exact else None


__all__ = ["planning_occupancy", "planning_shapes"]
