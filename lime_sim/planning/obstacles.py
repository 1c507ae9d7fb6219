"""Other robots as base-planning obstacles: their current footprints and their reserved swept paths.

A multi-robot scene gives each robot's base planner the other robots as oriented rectangles on the
floor (:class:`RobotObstacles`): each one's current footprint (grown to cover an arm reaching out of
it) and, when reservations are on, the footprint swept along the path it last committed to.

**Time-agnostic reservation.** A robot that commits to a path reserves its whole swept footprint
(path, start and goal stances) until its next turn, when it releases it and reserves the next one;
a plan is valid only when it overlaps no other robot's reservation or current footprint. Because a
robot is always inside its own reservation and reservations are pairwise disjoint, the robots cannot
meet whatever the timing of their executions (no velocities or time windows are reasoned about: a
doorway reserved by one robot is simply closed to the others until that robot has passed and moved
on). The price is conservatism: a robot waits (its plans fail, it stays put) where a time-aware
planner would let it follow.

The planner tests poses against the rectangles analytically (separating-axis test); the independent
re-check rasterises them into a copy of the occupancy grid and runs the exact cell check of
:mod:`lime_sim.planning.checks` — two different codes, as for the static scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lime_sim.planning import checks

if TYPE_CHECKING:
    from lime_sim.world.occupancy import OccupancyGrid


def oriented_rect(x: float, y: float, yaw: float, x_lo: float, x_hi: float, y_lo: float, y_hi: float) -> np.ndarray:
    """(cx, cy, yaw, half length, half width) of a box given in the body frame [x_lo, x_hi] × [y_lo, y_hi]."""
    c, s = np.cos(yaw), np.sin(yaw)
    mx, my = (x_lo + x_hi) / 2, (y_lo + y_hi) / 2
    return np.array([x + c * mx - s * my, y + s * mx + c * my, yaw, (x_hi - x_lo) / 2, (y_hi - y_lo) / 2])


def rects_overlap(q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Separating-axis test of one rectangle ``q`` (5,) against many ``R`` (N, 5): True where they overlap."""
    R = np.asarray(R, dtype=np.float64).reshape(-1, 5)
    if len(R) == 0:
        return np.zeros(0, dtype=bool)
    d = R[:, :2] - q[:2]
    # bounding circles first: most pairs are far apart
    near = np.hypot(d[:, 0], d[:, 1]) < np.hypot(q[3], q[4]) + np.hypot(R[:, 3], R[:, 4])
    out = np.zeros(len(R), dtype=bool)
    if not near.any():
        return out
    Rn, dn = R[near], d[near]
    ua = np.array([np.cos(q[2]), np.sin(q[2])])
    va = np.array([-ua[1], ua[0]])
    ub = np.stack([np.cos(Rn[:, 2]), np.sin(Rn[:, 2])], axis=1)
    vb = np.stack([-ub[:, 1], ub[:, 0]], axis=1)
    sep = np.zeros(len(Rn), dtype=bool)
    for axis in (np.broadcast_to(ua, ub.shape), np.broadcast_to(va, ub.shape), ub, vb):
        ra = q[3] * np.abs(axis @ ua) + q[4] * np.abs(axis @ va)
        rb = Rn[:, 3] * np.abs(np.einsum("ij,ij->i", axis, ub)) + Rn[:, 4] * np.abs(np.einsum("ij,ij->i", axis, vb))
        sep |= np.abs(np.einsum("ij,ij->i", dn, axis)) > ra + rb
    out[np.flatnonzero(near)] = ~sep
    return out


def swept_rects(path: np.ndarray, length: float, width: float, step_m: float = 0.1, step_yaw: float = 0.2) -> np.ndarray:
    """Footprint rectangles along an SE(2) path, dense enough that consecutive ones overlap (the swept area)."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    if len(path) == 0:
        return np.zeros((0, 5))
    # consecutive rectangles ≤ step apart and grown by the step so the union covers the continuous sweep
    grow = step_m / 2 + max(length, width) / 2 * step_yaw / 2
    dense = checks.densify_se2(path, step_m, step_yaw)
    return np.array([[x, y, yaw, length / 2 + grow, width / 2 + grow] for x, y, yaw in dense])


@dataclass
class RobotObstacles:
    """Oriented rectangles (N, 5: cx, cy, yaw, half length, half width) the base planner must avoid."""

    rects: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    margin: float = 0.05  # added to every rectangle: a gap kept between robots
    _grid: tuple[OccupancyGrid, OccupancyGrid] | None = field(default=None, repr=False)  # (grid, rasterised copy)

    def __post_init__(self) -> None:
        self.rects = np.asarray(self.rects, dtype=np.float64).reshape(-1, 5).copy()
        self.rects[:, 3:] += self.margin

    def __len__(self) -> int:
        return len(self.rects)

    def free(self, x: float, y: float, yaw: float, length: float, width: float) -> bool:
        """True when the footprint at (x, y, yaw) overlaps none of the rectangles."""
        if not len(self.rects):
            return True
        return not bool(rects_overlap(np.array([x, y, yaw, length / 2, width / 2]), self.rects).any())

    def point_free(self, x: float, y: float) -> bool:
        """True when the floor point (x, y) lies in none of the rectangles (a free camera below the robots' tops)."""
        if not len(self.rects):
            return True
        R = self.rects
        dx, dy = x - R[:, 0], y - R[:, 1]
        c, s = np.cos(R[:, 2]), np.sin(R[:, 2])
        return not bool(((np.abs(c * dx + s * dy) <= R[:, 3]) & (np.abs(-s * dx + c * dy) <= R[:, 4])).any())

    def rasterize(self, occ: OccupancyGrid) -> OccupancyGrid:
        """A copy of ``occ`` with every cell a rectangle touches marked occupied (exact cell intersection)."""
        from lime_sim.world.occupancy import OccupancyGrid

        if self._grid is not None and self._grid[0] is occ:
            return self._grid[1]
        grid = occ.occ.copy()
        ny, nx = grid.shape
        for cx, cy, yaw, hl, hw in self.rects:
            cells = checks.footprint_cells(occ, cx, cy, yaw, 2 * hl, 2 * hw)
            if len(cells):
                ok = (cells[:, 0] >= 0) & (cells[:, 0] < nx) & (cells[:, 1] >= 0) & (cells[:, 1] < ny)
                grid[cells[ok, 1], cells[ok, 0]] = True
        out = OccupancyGrid(occ.x0, occ.y0, occ.resolution, grid, occ.band)
        self._grid = (occ, out)
        return out


#: A free camera above this height passes over the robots (the legged robot's raised hand camera tops out near 1.9 m).
ROBOT_TOP_M = 2.0

__all__ = ["ROBOT_TOP_M", "RobotObstacles", "oriented_rect", "rects_overlap", "swept_rects"]
