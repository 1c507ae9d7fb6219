"""Independent dense path checkers, run on every planned path before it is executed.

They deliberately share no code with the planners' validity functions: the base planner tests
sample points of an inflated footprint; the checker here intersects the true footprint rectangle
exactly with every grid cell (separating-axis test) and, where the planning config asks for it
(``recheck_exact``), with the scene's own floor shapes, which share nothing with the grid. The arm planner asks the embodiment's
``in_collision`` (1 cm margin); the checker queries the backend's contact lists itself, at a finer
joint-space step. The free-camera planner tests clearance at states; the checker computes the
exact distance from each straight path segment to the scene point cloud.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from lime_sim.geometry.se3 import wrap_angle

if TYPE_CHECKING:
    from lime_sim.embodiment.legged_arm import LeggedArm, LeggedArmState
    from lime_sim.world.footprints import FloorShapes
    from lime_sim.world.occupancy import OccupancyGrid
    from lime_sim.world.scene import Scene


# ------------------------------------------------------------------------------ base, on the grid
def footprint_cells(occ: OccupancyGrid, x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """(K, 2) grid cells (ix, iy) whose square intersects the rotated rectangle (exact, SAT)."""
    c, s = np.cos(yaw), np.sin(yaw)
    u, v = np.array([c, s]), np.array([-s, c])
    hl, hw = length / 2, width / 2
    corners = np.array([[x, y]]) + np.array([[sx * hl, sy * hw] for sx in (-1, 1) for sy in (-1, 1)]) @ np.stack([u, v])
    res = occ.resolution
    lo = np.floor((corners.min(axis=0) - [occ.x0, occ.y0]) / res).astype(int)
    hi = np.floor((corners.max(axis=0) - [occ.x0, occ.y0]) / res).astype(int)
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    ix, iy = gx.ravel(), gy.ravel()
    cx = occ.x0 + (ix + 0.5) * res - x
    cy = occ.y0 + (iy + 0.5) * res - y
    h = res / 2
    # axes of the rectangle: cell centre projection ± cell half-extent projection vs rectangle half size
    pu = np.abs(cx * u[0] + cy * u[1]) - h * (abs(u[0]) + abs(u[1]))
    pv = np.abs(cx * v[0] + cy * v[1]) - h * (abs(v[0]) + abs(v[1]))
    # axes of the cell (x, y): rectangle's half extent along x / y
    ex = hl * abs(u[0]) + hw * abs(v[0])
    ey = hl * abs(u[1]) + hw * abs(v[1])
    hit = (pu < hl) & (pv < hw) & (np.abs(cx) - h < ex) & (np.abs(cy) - h < ey)
    return np.stack([ix[hit], iy[hit]], axis=1)


def footprint_collides(occ: OccupancyGrid, x: float, y: float, yaw: float, length: float, width: float) -> bool:
    """True when any cell under the footprint is occupied or off the grid."""
    cells = footprint_cells(occ, x, y, yaw, length, width)
    ny, nx = occ.occ.shape
    if len(cells) == 0:
        return False
    if cells.min() < 0 or cells[:, 0].max() >= nx or cells[:, 1].max() >= ny:
        return True
    return bool(occ.occ[cells[:, 1], cells[:, 0]].any())


def densify_se2(path: np.ndarray, step_m: float, step_yaw: float) -> np.ndarray:
    """Poses along an SE(2) path (N, 3) at most ``step_m`` / ``step_yaw`` apart (yaw the short way)."""
    path = np.asarray(path, dtype=np.float64).reshape(-1, 3)
    out = [path[0]]
    for a, b in itertools.pairwise(path):
        dyaw = float(wrap_angle(b[2] - a[2]))
        n = max(1, int(np.ceil(max(np.hypot(*(b[:2] - a[:2])) / step_m, abs(dyaw) / step_yaw))))
        for s in np.linspace(0, 1, n + 1)[1:]:
            out.append(np.array([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), float(wrap_angle(a[2] + s * dyaw))]))
    return np.array(out)


def check_base_path(occ: OccupancyGrid, path: np.ndarray, length: float, width: float, step_m: float = 0.02,
                    step_yaw: float = 0.05) -> tuple[bool, int]:
    """Dense exact footprint check of an SE(2) path; returns (free, index of the first bad pose or -1)."""
    for i, (x, y, yaw) in enumerate(densify_se2(path, step_m, step_yaw)):
        if footprint_collides(occ, x, y, yaw, length, width):
            return False, i
    return True, -1


# ------------------------------------------------------------------------------ base, on the scene's shapes
def check_base_path_exact(shapes: FloorShapes, path: np.ndarray, length: float, width: float, step_m: float = 0.02,
                          step_yaw: float = 0.05) -> tuple[bool, int, str]:
    """Dense footprint check of an SE(2) path against the scene's exact floor shapes (no grid).

    ``shapes``: :class:`~lime_sim.world.footprints.FloorShapes`. Returns (free, index of the first bad
    pose or -1, what it hits: an instance name, ``'outside the rooms'`` or ``''``).
    """
    for i, (x, y, yaw) in enumerate(densify_se2(path, step_m, step_yaw)):
        if not shapes.rect_inside_rooms(x, y, yaw, length, width):
            return False, i, "outside the rooms"
        hits = shapes.rect_hits(x, y, yaw, length, width)
        if hits:
            return False, i, hits[0]
    return True, -1, ""


# ------------------------------------------------------------------------------ arm, in PyBullet
def densify_joints(path: np.ndarray, step: float) -> np.ndarray:
    """Joint configurations along a path (N, d), consecutive ones at most ``step`` apart in every joint."""
    path = np.asarray(path, dtype=np.float64)
    out = [path[0]]
    for a, b in itertools.pairwise(path):
        n = max(1, int(np.ceil(np.abs(b - a).max() / step)))
        out.extend(a + s * (b - a) for s in np.linspace(0, 1, n + 1)[1:])
    return np.array(out)


def robot_state_collides(robot: LeggedArm, state: LeggedArmState) -> bool:
    """Contacts of a state straight from the backend (no margin): scene, other robots and self
    (the embodiment's own exact check, :meth:`~lime_sim.embodiment.legged_arm.LeggedArm.collides_exactly`)."""
    return bool(robot.collides_exactly(state))


def check_arm_path(robot: LeggedArm, body_state: LeggedArmState, path: np.ndarray, step: float = 0.05) -> tuple[bool, int]:
    """Dense contact check of an arm path at a fixed body; (free, first bad index or -1)."""
    st = body_state.copy()
    for i, q in enumerate(densify_joints(path, step)):
        st.arm = q
        if robot_state_collides(robot, st):
            return False, i
    return True, -1


# ------------------------------------------------------------------------------ free camera
def segment_clearance(scene: Scene, a: np.ndarray, b: np.ndarray) -> float:
    """Exact distance from the segment [a, b] to the scene point cloud."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    mid, half = (a + b) / 2, np.linalg.norm(b - a) / 2
    d_mid = float(scene.clearance(mid[None])[0])
    # any point closer to the segment than d_mid - half lies within d_mid + half of the midpoint
    pts = scene.point_cloud()[scene.kdtree().query_ball_point(mid, d_mid + half + 1e-9)]
    if len(pts) == 0:
        return max(d_mid - float(half), 0.0)
    ab = b - a
    L2 = float(ab @ ab)
    t = np.clip(((pts - a) @ ab) / L2, 0.0, 1.0) if L2 > 1e-12 else np.zeros(len(pts))
    return float(np.linalg.norm(pts - (a + t[:, None] * ab), axis=1).min())


def check_camera_path(scene: Scene, positions: np.ndarray, clearance: float) -> tuple[bool, int]:
    """Every straight segment of a camera path keeps ``clearance`` from the point cloud and stays in a room."""
    P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    for i in range(len(P)):
        if scene.room_of(P[i, :2]) is None or not 0.0 < P[i, 2] < scene.wall_height:
            return False, i
    for i in range(len(P) - 1):
        if segment_clearance(scene, P[i], P[i + 1]) < clearance - 1e-6:
            return False, i
    return True, -1
