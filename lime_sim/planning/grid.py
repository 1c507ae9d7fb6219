"""Which occupancy grid and which exact shapes a planning configuration plans and re-checks on."""

from __future__ import annotations

from typing import TYPE_CHECKING

from lime_sim.planning.result import PlanningConfig

if TYPE_CHECKING:
    from lime_sim.world.footprints import FloorShapes
    from lime_sim.world.occupancy import OccupancyGrid
    from lime_sim.world.scene import Scene


def planning_occupancy(scene: Scene, cfg: PlanningConfig | None = None) -> OccupancyGrid:
    """The base planner's grid: the scene's default (centre-sampled) one, or the conservative one of ``cfg.grid_band_m``."""
    cfg = cfg or PlanningConfig()
    if cfg.grid == "conservative":
        return scene.occupancy(band=_band(cfg), conservative=True)
    return scene.occupancy()


def planning_shapes(scene: Scene, cfg: PlanningConfig | None = None) -> FloorShapes | None:
    """The exact floor shapes of the base re-check (``cfg.recheck_exact``), or None."""
    cfg = cfg or PlanningConfig()
    return scene.floor_shapes(_band(cfg)) if cfg.recheck_exact else None


def _band(cfg: PlanningConfig) -> tuple[float, float]:
    """``cfg.grid_band_m`` as the (low, high) tuple the scene caches its grids and shapes by."""
    lo, hi = cfg.grid_band_m
    return lo, hi


__all__ = ["planning_occupancy", "planning_shapes"]
