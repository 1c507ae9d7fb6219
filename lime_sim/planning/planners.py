"""OMPL planners: base SE(2) on the occupancy grid, arm joint space in PyBullet, free camera SE(3).

Each ``plan`` builds a fresh ``SimpleSetup``, seeds OMPL, solves within a time limit or (the
config's ``*_iterations``) a fixed number of planner iterations — the deterministic choice: the same
problem and seed then give the same path under any load — optionally simplifies, and re-checks the
result with the independent checkers of :mod:`.checks`. None of them raises on a planning failure:
the status says what went wrong.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from lime_sim.geometry.se3 import make_T
from lime_sim.planning import checks
from lime_sim.planning.ompl_util import OPTIMAL, make_planner, ompl_modules, seed_ompl, status_name
from lime_sim.planning.result import PlanningConfig, PlanResult

if TYPE_CHECKING:
    from lime_sim.embodiment.legged_arm import LeggedArm, LeggedArmState
    from lime_sim.planning.cspace import CSpaceLUT
    from lime_sim.planning.obstacles import RobotObstacles
    from lime_sim.world.footprints import FloorShapes
    from lime_sim.world.occupancy import OccupancyGrid
    from lime_sim.world.scene import Scene


def _solve(ss: Any, planner_name: str, time_s: float, simplify: bool, planner_range: float = 0.0,
           iterations: int = 0, info: dict[str, Any] | None = None, simplify_max: bool = False) -> tuple[str, float]:
    """Solve with a time limit, or (``iterations`` > 0) for a fixed number of planner iterations.

    An iteration is one evaluation of the termination condition, which OMPL's planners make once per
    pass of their main loop (OMPL's own ``IterationTerminationCondition``): a function of the seeded
    search alone, so the same problem and seed give the same path whatever the machine's load. The
    iterations used go to ``info['iterations']``.
    """
    ob, _, _ = ompl_modules()
    si = ss.getSpaceInformation()
    planner = make_planner(planner_name, si)
    if planner_range > 0 and hasattr(planner, "setRange"):
        planner.setRange(float(planner_range))
    ss.setPlanner(planner)
    if planner_name in OPTIMAL:
        ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    t0 = time.perf_counter()
    if iterations > 0:
        used = [0]

        def done() -> bool:
            used[0] += 1
            return used[0] > iterations

        st = ss.solve(ob.PlannerTerminationCondition(done))
        if info is not None:
            info["iterations"] = min(used[0], iterations)
    else:
        st = ss.solve(float(time_s))
    status = status_name(st)
    if status == "exact" and not ss.haveExactSolutionPath():
        status = "approximate"
    if status == "exact" and simplify and simplify_max:
        # OMPL's full simplification until it stops gaining (no time limit: seeded, so deterministic)
        ss.getPathSimplifier().simplifyMax(ss.getSolutionPath())
    elif status == "exact" and simplify:
        # shortcutting (reduceVertices) then dropping near-duplicate vertices: most of the gain of
        # OMPL's full simplifySolution at a fraction of its validity checks
        ps = ss.getPathSimplifier()
        path = ss.getSolutionPath()
        ps.reduceVertices(path, 0, 0, 0.33)
        ps.collapseCloseVertices(path)
        ps.reduceVertices(path, 0, 0, 0.33)
    return status, (time.perf_counter() - t0) * 1e3


class BasePlanner:
    """SE(2) planning of a rectangular footprint on an :class:`~lime_sim.world.occupancy.OccupancyGrid`.

    The validity function tests the footprint inflated by ``margin`` (the grid's sample-point test). Paths are re-checked exactly with the
    uninflated footprint: on the grid (every cell under the rectangle) and, given ``shapes``, against the
    scene's exact floor shapes, which share nothing with the grid.
    """

    def __init__(self, occ: OccupancyGrid, footprint: tuple[float, float], config: PlanningConfig | None = None,
                 obstacles: RobotObstacles | None = None, shapes: FloorShapes | None = None) -> None:
        self.occ = occ
        self.L, self.W = footprint
        self.cfg = config or PlanningConfig()
        self.n_checks = 0
        # the scene's exact floor shapes (lime_sim.world.footprints.FloorShapes): the re-check's second
        # opinion, independent of the grid the planner searched on (None: grid re-check only)
        self.shapes = shapes
        # multi-robot: other robots' footprints and reserved paths (RobotObstacles), or None when alone
        self.obstacles = obstacles if obstacles is not None and len(obstacles) else None
        self._freed_start = False  # a planner on a grid whose start cells were freed (never frees twice)

    def lut(self, margin: float | None = None) -> CSpaceLUT:
        from lime_sim.planning.cspace import cspace_lut

        m = self.cfg.base_margin_m if margin is None else margin
        return cspace_lut(self.occ, self.L + m, self.W + m)

    def valid(self, x: float, y: float, yaw: float, margin: float | None = None) -> bool:
        self.n_checks += 1
        m = self.cfg.base_margin_m if margin is None else margin
        return self.lut(margin).valid(x, y, yaw) and self._robots_free(x, y, yaw, m)

    def _robots_free(self, x: float, y: float, yaw: float, margin: float) -> bool:
        return self.obstacles is None or self.obstacles.free(x, y, yaw, self.L + margin, self.W + margin)

    def clear_of_others(self, x: float, y: float, yaw: float) -> bool:
        """The footprint at (x, y, yaw), inflated by the planner's margin, overlaps no other robot (body, reserved
        path, arm's reach): the goal test :meth:`plan` makes besides the grid's (True when alone)."""
        return self._robots_free(x, y, yaw, self.cfg.base_margin_m)

    def walkable(self, start: Sequence[float], goal: Sequence[float]) -> bool | None:
        """Whether a walk from ``start`` can reach ``goal`` on the walking lattice of the footprint the planner would
        plan with (inflated by the margin when the start allows it, as :meth:`plan` does;
        :meth:`~lime_sim.planning.cspace.CSpaceLUT.walk_connected`): False when the lattice joins them nowhere, None
        when it has no verdict (either pose stands closer to furniture than the lattice resolves)."""
        margin = self.cfg.base_margin_m if self.valid(*start) else 0.0
        ok = self.lut(margin).walk_connected(tuple(start), tuple(goal))
        if ok is False and margin > 0 and self.cfg.base_margin_fallback:
            return self.lut(0.0).walk_connected(tuple(start), tuple(goal))
        return ok

    def _margin_for(self, start: Sequence[float], goal: Sequence[float], margin: float) -> float:
        """``margin``, or 0 when ``base_margin_fallback`` is on and only the true footprint's lattice joins start and
        goal (a crowded bedroom: with 6 cm all round the legged robot's body was shut in between the bed, a lamp and
        a chair, 2 742 lattice states, against 8 608 without)."""
        if not (margin > 0 and self.cfg.base_margin_fallback) or self.lut(margin).walk_connected(start, goal) is not False:
            return margin
        if self.valid(goal[0], goal[1], goal[2], 0.0) and self.lut(0.0).walk_connected(start, goal) is not False:
            return 0.0
        return margin

    def _start_freed(self, occ: OccupancyGrid, start: Iterable[float], info: dict[str, Any]) -> OccupancyGrid:
        """The grid the re-check walks on, with the cells under the start footprint freed when the robot stands on
        occupied cells there that the scene's exact shapes say are free.

        The conservative grid marks every cell a part touches, so a robot can stand (spawned, or stopped by an
        earlier walk) with its footprint over a cell that only a lamp's round base grazes. The planner's footprint
        test accepted that start, but a grid re-check from it rejected every path at its first pose, and the robot
        never moved (val scene 5658: all 36 attempts). The cells it already covers cannot stop it from leaving;
        the exact-shapes re-check and the whole-body contact check still judge the whole path. Without exact shapes,
        or when they confirm the contact, the grid is returned unchanged."""
        x, y, yaw = (float(v) for v in start)
        if self.shapes is None or not checks.footprint_collides(occ, x, y, yaw, self.L, self.W):
            return occ
        if not self.shapes.rect_inside_rooms(x, y, yaw, self.L, self.W) or self.shapes.rect_hits(x, y, yaw, self.L, self.W):
            return occ
        from lime_sim.world.occupancy import OccupancyGrid

        cells = checks.footprint_cells(occ, x, y, yaw, self.L, self.W)
        grid = occ.occ.copy()
        ny, nx = grid.shape
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < nx) & (cells[:, 1] >= 0) & (cells[:, 1] < ny)
        info["recheck_start_cells_freed"] = int(grid[cells[ok, 1], cells[ok, 0]].sum())
        grid[cells[ok, 1], cells[ok, 0]] = False
        return OccupancyGrid(occ.x0, occ.y0, occ.resolution, grid, occ.band)

    def _search(self, start: tuple[float, float, float], goal: tuple[float, float, float], seed: int,
                margin: float) -> tuple[str, np.ndarray | None, dict[str, Any]]:
        """One seeded OMPL search with a fresh ``SimpleSetup``: (status, (N, 3) path or None, info)."""
        ob, og, _ = ompl_modules()
        cfg = self.cfg
        seed_ompl(seed)
        space = ob.SE2StateSpace()
        x0, x1, y0, y1 = self.occ.extent
        b = ob.RealVectorBounds(2)
        b.setLow(0, x0)
        b.setHigh(0, x1)
        b.setLow(1, y0)
        b.setHigh(1, y1)
        space.setBounds(b)
        ss = og.SimpleSetup(space)
        lut = self.lut(margin)

        def valid_state(s: Any) -> bool:  # an OMPL SE2 state
            self.n_checks += 1
            x, y, yaw = s.getX(), s.getY(), s.getYaw()
            return lut.valid(x, y, yaw) and self._robots_free(x, y, yaw, margin)

        ss.setStateValidityChecker(valid_state)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(min(0.5, cfg.base_step_m / space.getMaximumExtent()))
        s, g = space.allocState(), space.allocState()
        for st, v in ((s, start), (g, goal)):
            st.setX(float(v[0]))
            st.setY(float(v[1]))
            st.setYaw(float(v[2]))
        ss.setStartAndGoalStates(s, g)
        info: dict = {}
        status, _solve_ms = _solve(ss, cfg.base_planner, cfg.base_time_s, cfg.simplify, cfg.base_range_m, cfg.base_iterations, info,
                                   simplify_max=cfg.base_simplify_max)
        if status != "exact":
            return status, None, info
        p = ss.getSolutionPath()
        path = np.array([[p.getState(i).getX(), p.getState(i).getY(), p.getState(i).getYaw()] for i in range(p.getStateCount())])
        path[0], path[-1] = start, goal
        return status, path, info

    def plan(self, start: tuple[float, float, float], goal: tuple[float, float, float], seed: int = 0) -> PlanResult:
        cfg = self.cfg
        t0 = time.perf_counter()
        margin = cfg.base_margin_m
        if not self.valid(*start, margin):
            if not self.valid(*start, 0.0):
                freed = self.occ if self._freed_start else self._start_freed(self.occ, start, {})
                if freed is not self.occ:
                    # the robot stands over cells the conservative grid marks but the exact shapes call free (a
                    # spawn 2 cm from a table): plan on the grid with those cells freed, or it never moves (4 of
                    # 200 train rollouts); the exact-shapes and whole-body re-checks still judge the whole path
                    sub = BasePlanner(freed, (self.L, self.W), cfg, self.obstacles, self.shapes)
                    sub._freed_start = True
                    res = sub.plan(start, goal, seed)
                    self.n_checks += sub.n_checks
                    res.info["start_cells_freed"] = int(self.occ.occ.sum() - freed.occ.sum())
                    return res
                return PlanResult("invalid_start", np.array([start]), (time.perf_counter() - t0) * 1e3, cfg.base_planner)
            margin = 0.0  # standing closer to furniture than the margin (e.g. a scene's spawn): plan without it
        margin = self._margin_for(tuple(start), tuple(goal), margin)
        if not self.valid(*goal, margin):
            return PlanResult("invalid_goal", np.array([start]), (time.perf_counter() - t0) * 1e3, cfg.base_planner)
        if not self.lut(margin).connected(start, goal):
            # the goal lies in another component of the footprint's free space: no search can reach it (a search
            # would spend its whole budget and end 'approximate')
            return PlanResult("unreachable", np.array([start]), (time.perf_counter() - t0) * 1e3, cfg.base_planner,
                              info={"margin": margin, "proof": "cspace_components"})
        status, path, info = self._search(start, goal, seed, margin)
        if status != "exact" or path is None:
            return PlanResult(status, np.array([start]), (time.perf_counter() - t0) * 1e3, cfg.base_planner, info=info)
        if cfg.base_restarts > 1:
            # a fixed, seeded schedule of further searches; the shortest path wins (a first search that
            # fails ends the schedule: the problem is hard, not the path long)
            best, chosen = _xy_length(path), 0
            for k in range(1, cfg.base_restarts):
                st_k, path_k, info_k = self._search(start, goal, seed + 104_729 * k, margin)
                if "iterations" in info_k:
                    info["iterations"] = info.get("iterations", 0) + info_k["iterations"]
                if st_k == "exact" and path_k is not None and _xy_length(path_k) < best - 1e-9:
                    best, chosen, path = _xy_length(path_k), k, path_k
            info.update(restarts=cfg.base_restarts, chosen_restart=chosen)
        ms = (time.perf_counter() - t0) * 1e3
        res = PlanResult("exact", path, ms, cfg.base_planner, length=_xy_length(path), info={"margin": margin, **info})
        def recheck() -> tuple[bool, int]:
            # other robots re-checked on the grid with their rectangles rasterised (not the planner's SAT test)
            occ = self.obstacles.rasterize(self.occ) if self.obstacles is not None else self.occ
            occ = self._start_freed(occ, path[0], res.info)
            ok, bad = checks.check_base_path(occ, path, self.L, self.W, cfg.recheck_base_step_m, cfg.recheck_yaw_step_rad)
            if self.shapes is None:
                return ok, bad
            if not ok:
                res.info["recheck_by"] = "grid"
                return ok, bad
            # the second opinion: the scene's own shapes, no grid
            ok, bad, hit = checks.check_base_path_exact(self.shapes, path, self.L, self.W, cfg.recheck_base_step_m,
                                                        cfg.recheck_yaw_step_rad)
            if not ok:
                res.info.update(recheck_by="shapes", recheck_hit=hit)
            return ok, bad

        return _apply_recheck(res, cfg.recheck, recheck)


class ArmPlanner:
    """Joint-space RRTConnect for the legged robot's arm at a fixed body pose, PyBullet collision checks."""

    def __init__(self, robot: LeggedArm, config: PlanningConfig | None = None) -> None:
        self.robot = robot
        self.cfg = config or PlanningConfig()
        self.limits = np.array(robot.params.arm_limits, dtype=np.float64)

    def plan(self, body_state: LeggedArmState, q_start: np.ndarray, q_goal: np.ndarray, seed: int = 0) -> PlanResult:
        ob, og, _ = ompl_modules()
        cfg = self.cfg
        t0 = time.perf_counter()
        st = body_state.copy()
        lo, hi = self.limits[:, 0], self.limits[:, 1]
        q_start = np.clip(np.asarray(q_start, float), lo, hi)
        q_goal = np.clip(np.asarray(q_goal, float), lo, hi)

        def valid_q(q: npt.ArrayLike) -> bool:
            st.arm = np.asarray(q, dtype=np.float64)
            return not self.robot.in_collision(st)

        if not valid_q(q_start):
            return PlanResult("invalid_start", q_start[None], (time.perf_counter() - t0) * 1e3, cfg.arm_planner)
        if not valid_q(q_goal):
            return PlanResult("invalid_goal", q_start[None], (time.perf_counter() - t0) * 1e3, cfg.arm_planner)
        n = len(lo)
        info: dict = {}
        if np.abs(q_goal - q_start).max() < 1e-9:
            path = np.stack([q_start, q_goal])
        elif cfg.arm_direct_first and _line_free(valid_q, q_start, q_goal, cfg.arm_step_rad):
            # the straight line is what RRTConnect's shortcutting returns when it is free, without the tree, the
            # OMPL set-up and the simplifier's checks (a stow or unstow is usually a free straight move)
            path = np.stack([q_start, q_goal])
            info["direct"] = True
        else:
            seed_ompl(seed)
            space = ob.RealVectorStateSpace(n)
            b = ob.RealVectorBounds(n)
            for i in range(n):
                b.setLow(i, float(lo[i]))
                b.setHigh(i, float(hi[i]))
            space.setBounds(b)
            ss = og.SimpleSetup(space)
            ss.setStateValidityChecker(lambda s: valid_q([s[i] for i in range(n)]))
            ss.getSpaceInformation().setStateValidityCheckingResolution(min(0.5, cfg.arm_step_rad / space.getMaximumExtent()))
            s, g = space.allocState(), space.allocState()
            for i in range(n):
                s[i] = float(q_start[i])
                g[i] = float(q_goal[i])
            ss.setStartAndGoalStates(s, g)
            status, _ = _solve(ss, cfg.arm_planner, cfg.arm_time_s, cfg.simplify, iterations=cfg.arm_iterations, info=info)
            if status != "exact":
                return PlanResult(status, q_start[None], (time.perf_counter() - t0) * 1e3, cfg.arm_planner, info=info)
            p = ss.getSolutionPath()
            path = np.array([[p.getState(k)[i] for i in range(n)] for k in range(p.getStateCount())])
            path[0], path[-1] = q_start, q_goal
        ms = (time.perf_counter() - t0) * 1e3
        res = PlanResult("exact", path, ms, cfg.arm_planner, length=float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
                         info=info)
        return _apply_recheck(res, cfg.recheck,
                              lambda: checks.check_arm_path(self.robot, body_state, path, cfg.recheck_arm_step_rad))


class CameraPlanner:
    """SE(3) planning of a free camera keeping ``camera_clearance_m`` from the scene point cloud."""

    def __init__(self, scene: Scene, config: PlanningConfig | None = None, obstacles: RobotObstacles | None = None) -> None:
        self.scene = scene
        self.cfg = config or PlanningConfig()
        # multi-robot: the robots' floor rectangles (RobotObstacles); the camera keeps out of them below their tops
        self.obstacles = obstacles if obstacles is not None and len(obstacles) else None

    def _robots_free(self, p: np.ndarray) -> bool:
        from lime_sim.planning.obstacles import ROBOT_TOP_M

        return bool(self.obstacles is None or p[2] >= ROBOT_TOP_M or self.obstacles.point_free(float(p[0]), float(p[1])))

    def valid(self, p: np.ndarray) -> bool:
        sc = self.scene
        if sc.room_of(p[:2]) is None or not 0.0 < p[2] < sc.wall_height:
            return False
        return bool(sc.clearance(np.asarray(p, float)[None])[0] >= self.cfg.camera_clearance_m) and self._robots_free(p)

    def plan(self, T_start: np.ndarray, T_goal: np.ndarray, seed: int = 0) -> PlanResult:
        from scipy.spatial.transform import Rotation

        ob, og, _ = ompl_modules()
        cfg = self.cfg
        t0 = time.perf_counter()
        if not self.valid(T_start[:3, 3]):
            return PlanResult("invalid_start", T_start[None], (time.perf_counter() - t0) * 1e3, cfg.camera_planner)
        if not self.valid(T_goal[:3, 3]):
            return PlanResult("invalid_goal", T_start[None], (time.perf_counter() - t0) * 1e3, cfg.camera_planner)
        seed_ompl(seed)
        space = ob.SE3StateSpace()
        lo, hi = self.scene.bounds
        b = ob.RealVectorBounds(3)
        for i in range(3):
            b.setLow(i, float(lo[i]))
            b.setHigh(i, float(hi[i]))
        space.setBounds(b)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(lambda s: self.valid(np.array([s.getX(), s.getY(), s.getZ()])))
        ss.getSpaceInformation().setStateValidityCheckingResolution(min(0.5, cfg.camera_step_m / space.getMaximumExtent()))
        s, g = space.allocState(), space.allocState()
        for st, T in ((s, T_start), (g, T_goal)):
            st.setXYZ(*(float(v) for v in T[:3, 3]))
            qx, qy, qz, qw = Rotation.from_matrix(T[:3, :3]).as_quat()
            r = st.rotation()
            r.x, r.y, r.z, r.w = float(qx), float(qy), float(qz), float(qw)
        ss.setStartAndGoalStates(s, g)
        info: dict = {}
        status, _ = _solve(ss, cfg.camera_planner, cfg.camera_time_s, cfg.simplify, iterations=cfg.camera_iterations, info=info)
        if status != "exact":
            return PlanResult(status, T_start[None], (time.perf_counter() - t0) * 1e3, cfg.camera_planner, info=info)
        p = ss.getSolutionPath()
        Ts = []
        for k in range(p.getStateCount()):
            st = p.getState(k)
            r = st.rotation()
            Ts.append(make_T(Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix(), [st.getX(), st.getY(), st.getZ()]))
        Ts[0], Ts[-1] = np.asarray(T_start, float).copy(), np.asarray(T_goal, float).copy()
        path = np.stack(Ts)
        ms = (time.perf_counter() - t0) * 1e3
        res = PlanResult("exact", path, ms, cfg.camera_planner,
                         length=float(np.linalg.norm(np.diff(path[:, :3, 3], axis=0), axis=1).sum()), info=info)
        def recheck() -> tuple[bool, int]:
            ok, bad = checks.check_camera_path(self.scene, _subdivide(path[:, :3, 3], 0.25), cfg.camera_clearance_m)
            if ok and self.obstacles is not None:  # other robots: every 2 cm along the path
                dense = _subdivide(path[:, :3, 3], 0.02)
                hits = [i for i, q in enumerate(dense) if not self._robots_free(q)]
                ok, bad = (False, hits[0]) if hits else (True, -1)
            return ok, bad

        return _apply_recheck(res, cfg.recheck, recheck)


def _line_free(valid: Callable[[np.ndarray], bool], a: np.ndarray, b: np.ndarray, step: float) -> bool:
    """Whether every configuration on the straight line a → b, at most ``step`` apart (L2), is ``valid``."""
    n = max(1, int(np.ceil(float(np.linalg.norm(b - a)) / step)))
    return all(valid(a + s * (b - a)) for s in np.linspace(0.0, 1.0, n + 1)[1:-1])


def _apply_recheck(res: PlanResult, enabled: bool, check: Callable[[], tuple[bool, int]]) -> PlanResult:
    """Run the independent dense re-check ``check() -> (ok, bad_index)`` on a found path and record it."""
    if not enabled:
        res.checked = True
        return res
    t1 = time.perf_counter()
    ok, bad = check()
    res.info["recheck_ms"] = (time.perf_counter() - t1) * 1e3
    res.checked = ok
    if not ok:
        res.status = "recheck_failed"
        res.info["recheck_bad_index"] = bad
    return res


def _xy_length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(path)[:, :2], axis=0), axis=1).sum())


def _subdivide(P: np.ndarray, step: float) -> np.ndarray:
    out = [P[0]]
    for a, b in itertools.pairwise(P):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.extend(a + s * (b - a) for s in np.linspace(0, 1, n + 1)[1:])
    return np.array(out)
