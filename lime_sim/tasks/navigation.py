"""Mid-distance navigation: a target 3–10 m away, often in another room, reached by repeating one intent.

Task Description
    The robot (``legged_arm`` by default; ``fetch`` or ``free_camera``) starts at a scene spawn; the intent "go to the <target>" (held-out phrasings,
    used in turn) is repeated every step. Each step is the one loop: policy samples → strategy →
    whole-body goal → OMPL base path with the robot's footprint → walk with the gait → new view.
Randomizations
    Scene seeds from the held-out ``test`` split (:mod:`lime_sim.world.splits`); the target is drawn
    among the scene's objects whose shortest walk from the spawn is ``min_m``–``max_m`` (other rooms
    preferred); the phrasing order; the camera focal length.
Success Conditions
    The robot stops itself (stop rule ``nav_own``, :mod:`.nav_stop`: from its own view and its policy's
    outputs, never from ground truth) and the frame it stopped in passes the benchmark's target-approaching
    criterion (judge ``benchmark``, :mod:`.benchmark.judges`): stage 1, camera centre to target AABB below
    the size-adaptive threshold; stage 2, the target is recognisable. The judge only scores; an episode
    ends at the robot's own stop, the budget or the step limit (an episode that never stops fails).
    ``stop="judge"`` (``--stop judge``) keeps the old rule for comparison: the judge ends the episode at
    its first success.
Metrics
    SR (own stop, :func:`nav_success`), "SR ever within" (the judge succeeded at some step before the
    episode ended: the old SR, the record's ``success``), SPL on the own-stop SR (Anderson et al. 2018:
    S · l / max(p, l), with l the shortest walk on the occupancy grid from the start to the nearest base
    position from which the camera can be within the threshold, for the robot's clearance, and p the
    base path walked until the stop), path length, steps, planning time, collisions (must be 0) and
    minimum clearance (camera to the scene; base footprint to the grid).

Planning (:func:`nav_planning`): the base plans on the conservative occupancy grid (every cell a
part between the floor and 1.2 m touches), its paths are re-checked against the scene's exact floor
shapes and, whole-body, in the backend; every planner stops after a fixed number of iterations, so
a seed gives the same records on any machine, twice or in a worker pool. The oracle's goal is a
stand-off the robot's solver reaches and from which the judge's own test finds the target
(:func:`oracle_standoff`), checked when the episode is drawn.

The shortest path: Dijkstra over the 8-connected free cells (of the planning grid) whose distance-transform value exceeds
the robot's inscribed radius (half its footprint width), from the start cell; the goal set is every
such cell within ``threshold + reach`` of the target's footprint in the plane, ``reach`` being the
horizontal offset of the camera ahead of the base at the robot's ready pose (so l is a lower bound of
any successful walk and SPL ≤ 1).

The footprint, reach and the oracle's stance clearance are what the embodiment declares (its ``BODY``, a
:class:`~lime_sim.embodiment.base.BodySpec`): the legged robot's 1.2 × 0.62 m body with the camera 0.75 m
ahead on the arm; Fetch's round base (the 0.62 m square the base planner uses,
:class:`~lime_sim.embodiment.fetch.FetchSolverConfig`) with the head camera 0.16 m ahead; the free camera
is a 0.15 m-clearance point whose path (for SPL) is the camera's own, and it may fly over low furniture,
so for it ``l`` is not a strict lower bound (SPL stays capped at 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lime_sim.embodiment.base import BodySpec, body_of
from lime_sim.tasks import nav_stop  # noqa: F401  (registers the "nav_own" stop rule wherever navigation is known)
from lime_sim.tasks.components import METRICS, EpisodeContext
from lime_sim.tasks.nav_stop import OWN_STOP_REASONS
from lime_sim.tasks.recorders import RECORDERS
from lime_sim.tasks.records import StepRecord

if TYPE_CHECKING:
    from lime_sim.observation import Observation
    from lime_sim.planning.result import PlanningConfig
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.records import EpisodeResult
    from lime_sim.tasks.runs import RunConfig
    from lime_sim.world.occupancy import OccupancyGrid
    from lime_sim.world.scene import Instance, Scene

NAV_BUDGET = 150.0  # 15 m or 1500°: mid-distance walks exceed the benchmark's local budget of 60
NAV_STEPS = 12
NAV_SPLITS = ("test", "val", "train")  # test: the reported tables; val: choosing strategies and checkpoints;
# train: the policy's own rollouts that `mine --rollouts` turns into training pairs (DAgger); never reported
P10_P90 = (0.2, 2.0)  # target-size percentiles of the adaptive threshold (the benchmark generator's defaults)
#: navigation's default selection strategy (measured best for navigation on val: LIME's samples leading away from
#: visited places until its pointer sees the target, then their mean; :mod:`lime_sim.selection.explore`)
NAV_STRATEGY = "explore_then_mean"
#: navigation's overshoot guard (``keep_m`` of ``explore_then_mean`` and its kin): with the target in view, a chosen
#: pose is held this far (m) from the point LIME's pointer shows (the robot's own depth there), so the last step does not
#: walk into a large object until the frame cuts it off. Chosen on 2 × 90 val episodes (v12, seeds 7 and 8, never the
#: test): docs/results/navigation-v12-overshoot-guard.md. None: no guard
NAV_KEEP_M: float | None = 1.0
#: navigation's LIME looks without the pointer's close-ups (``LimePolicyConfig.zoom``; :mod:`lime_sim.policy.zoom`): on
#: 180 val episodes they found no target the whole image missed and added false sightings of look-alikes that the
#: own stop ended on (seed 7: 0.467 SR both ways, 3 won and 3 lost; seed 8: 0.389 against 0.444, 0 won and 5 lost;
#: docs/results/close-ups-v12.md). A ``zoom`` in the policy's parameters overrides it.
NAV_CLOSE_UPS = 0.0
#: navigation's LIME asks the category verifier about its pointer (``LimePolicyConfig.verify``;
#: :mod:`lime_sim.policy.verifier`); the own stop holds back a look the verifier doubts (``OWN_STOP.min_verified``) and
#: the search walks on past one (``NAV_EXPLORE_VERIFIED``). A ``verify`` in the policy's parameters overrides it.
NAV_VERIFY = False
#: ``explore_then_mean``'s ``min_verified`` and ``doubt_within_m`` in navigation (None: the pointer alone decides what
#: is in view)
NAV_EXPLORE_VERIFIED: float | None = None
NAV_DOUBT_WITHIN_M: float | None = None
#: ``explore_then_mean``'s search walks stretched to the budget left per step (``stretch_max``; None: LIME's walks as
#: sampled)
NAV_STRETCH: float | None = None
#: how an episode ends: "own" (the robot's own stop, :mod:`.nav_stop`, with arrival framing,
#: :mod:`lime_sim.selection.framing`: one more step to see the object whole and near; the reported rule), "unframed"
#: (the own stop where its rule first holds, without framing), "judge" (the judge's
#: first success ends it: the old rule, for comparison) or "look" (the own stop's look recorded in every step, never
#: stopping on it: one val run to the step limit scores every threshold of the rule)
NAV_STOPS = ("own", "unframed", "judge", "look")
#: stop reasons that count as a stop for the SR: the robot's own, and the judge's under ``stop="judge"``
STOP_REASONS = (*OWN_STOP_REASONS, "success")
#: the oracle's privileged stop (``extras["target"]["stop_at_goal"]``): within this of its verified stand-off
ORACLE_STOP = {"m": 0.15, "deg": 10.0}


def nav_planning() -> PlanningConfig:
    """The planning configuration of navigation episodes (also the grid their shortest walks are measured on).

    * the conservative grid (every cell a part between the floor and 1.2 m touches: thin poles, lamp
      bases) and, as the re-check's second opinion, the scene's exact floor shapes;
    * termination by iterations, never by wall-clock time, so a seed gives the same records on any
      machine and in any pool: RRT-Connect (at most 20 000 iterations) whose path OMPL's
      ``simplifyMax`` then shortens (on 6 cross-room problems within 2–6 % of BIT*'s 1.5 s paths,
      and it also solved doorways where BIT* ran out of time), three seeded searches per walk keeping
      the shortest (a detour around the wrong side of a table is not something shortcutting can
      undo; on the 8 lowest-SPL oracle episodes of 30 it raised their SPL from 0.69 to 0.75); arm
      plans 1 000 iterations (direct connections usually take 1), free-camera plans 5 000.
    """
    from lime_sim.planning.result import PlanningConfig

    return PlanningConfig(base_planner="RRTConnect", base_iterations=20_000, base_simplify_max=True, base_restarts=3,
                          arm_iterations=1_000, camera_iterations=5_000, grid="conservative", recheck_exact=True)


def nav_occupancy(scene: Scene) -> OccupancyGrid:
    """The grid navigation plans on and measures shortest walks on (:func:`nav_planning`'s)."""
    from lime_sim.planning.grid import planning_occupancy

    return planning_occupancy(scene, nav_planning())


def nav_body(embodiment: str) -> BodySpec:
    """The :class:`~lime_sim.embodiment.base.BodySpec` ``embodiment`` declares; ValueError (with "did you mean")
    when no robot of that name is registered."""
    from lime_sim.embodiment.base import body_of
    from lime_sim.registry import RegistryError

    try:
        return body_of(embodiment)
    except RegistryError as e:
        raise ValueError(f"navigation: {e}") from None


def _legged() -> BodySpec:
    return nav_body("legged_arm")


# ------------------------------------------------------------------------------------ shortest paths
def _free_graph(occ: OccupancyGrid, radius: float) -> tuple[Any, np.ndarray, np.ndarray]:
    from scipy.sparse import coo_matrix

    free = occ.distance > radius
    ny, nx = free.shape
    idx = -np.ones(free.shape, dtype=np.int64)
    iy, ix = np.nonzero(free)
    idx[iy, ix] = np.arange(len(iy))
    rows, cols, w = [], [], []
    res = occ.resolution
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):  # each undirected neighbour pair once: (y, x) – (y+dy, x+dx)
        a = idx[0: ny - dy, max(0, -dx): nx - max(0, dx)]
        b = idx[dy: ny, max(0, dx): nx + min(0, dx)]
        m = (a >= 0) & (b >= 0)
        rows.append(a[m])
        cols.append(b[m])
        w.append(np.full(int(m.sum()), res * (np.sqrt(2.0) if dx and dy else 1.0)))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    n = len(iy)
    g = coo_matrix((np.r_[ww, ww], (np.r_[r, c], np.r_[c, r])), shape=(n, n)).tocsr()
    return g, idx, free


@dataclass
class GeodesicField:
    """Walking distances (metres) from a start cell to every reachable free cell of an occupancy grid."""

    occ: OccupancyGrid
    dist: np.ndarray  # (ny, nx), inf where unreachable or not free

    def to_region(self, mask: np.ndarray) -> tuple[float, tuple[int, int] | None]:
        """Shortest distance to any cell of ``mask`` and that cell (ix, iy)."""
        d = np.where(mask, self.dist, np.inf)
        k = int(np.argmin(d))
        if not np.isfinite(d.flat[k]):
            return float("inf"), None
        iy, ix = np.unravel_index(k, d.shape)
        return float(d.flat[k]), (int(ix), int(iy))


def geodesic_from(occ: OccupancyGrid, xy: tuple[float, float], radius: float) -> GeodesicField:
    """Dijkstra on the 8-connected grid of cells with clearance > ``radius`` from the cell nearest ``xy``."""
    from scipy.sparse.csgraph import dijkstra

    g, idx, free = _free_graph(occ, radius)
    c = occ.world_to_cell(np.array([xy]))[0]
    # the start may sit closer to furniture than the radius (a spawn): start from the nearest free cell
    iy, ix = np.nonzero(free)
    if not len(iy):
        return GeodesicField(occ, np.full(free.shape, np.inf))
    j = int(np.argmin((ix - c[0]) ** 2 + (iy - c[1]) ** 2))
    d0 = float(np.hypot(ix[j] - c[0], iy[j] - c[1]) * occ.resolution)
    d = dijkstra(g, indices=int(idx[iy[j], ix[j]]))
    out = np.full(free.shape, np.inf)
    out[iy, ix] = d + d0
    return GeodesicField(occ, out)


def region_near(occ: OccupancyGrid, aabb: tuple[np.ndarray, np.ndarray], within: float) -> np.ndarray:
    """Cells whose centre is within ``within`` of the box's footprint in the plane."""
    ny, nx = occ.occ.shape
    xs = occ.x0 + (np.arange(nx) + 0.5) * occ.resolution
    ys = occ.y0 + (np.arange(ny) + 0.5) * occ.resolution
    lo, hi = aabb
    dx = np.maximum(np.maximum(lo[0] - xs, 0.0), xs - hi[0])
    dy = np.maximum(np.maximum(lo[1] - ys, 0.0), ys - hi[1])
    return np.hypot(dx[None, :], dy[:, None]) <= within


def target_threshold(inst: Instance) -> float:
    from lime_sim.tasks.benchmark.judges import adaptive_threshold

    lo, hi = inst.aabb
    return adaptive_threshold(float((hi - lo).max()), *P10_P90)


def shortest_path_to_target(scene: Scene, start_xy: tuple[float, float], inst: Instance, radius: float | None = None,
                            reach: float | None = None, field: GeodesicField | None = None) -> tuple[float, tuple | None]:
    """(l, goal cell) of the SPL denominator; ``l`` is inf when the target cannot be approached. ``radius`` and
    ``reach`` default to the legged robot's."""
    occ = nav_occupancy(scene)
    radius = _legged().radius if radius is None else radius
    reach = _legged().reach_m if reach is None else reach
    field = field or geodesic_from(occ, start_xy, radius)
    return field.to_region(region_near(occ, inst.aabb, target_threshold(inst) + reach))


def footprint_clearance(occ: OccupancyGrid, x: float, y: float, yaw: float, length: float, width: float) -> float:
    """Distance from the footprint's outline to the nearest occupied cell (0 when touching)."""
    pts = occ.footprint_points(x, y, yaw, length, width, step=occ.resolution)
    c, s = np.cos(yaw), np.sin(yaw)
    loc = (pts - [x, y]) @ np.array([[c, -s], [s, c]])
    edge = (np.abs(np.abs(loc[:, 0]) - length / 2) < 1e-6) | (np.abs(np.abs(loc[:, 1]) - width / 2) < 1e-6)
    return float(np.clip(occ.clearance(pts[edge]) - occ.resolution / 2, 0.0, None).min())


# ------------------------------------------------------------------------------------ metric
def _grid_of(ctx: EpisodeContext) -> OccupancyGrid:
    """The grid the episode's base planner plans on (the base clearance is measured on it)."""
    from lime_sim.planning.grid import planning_occupancy

    return planning_occupancy(ctx.scene, ctx.config.planning)


@METRICS.register("navigation")
@dataclass
class NavigationMetric:
    """SPL, path walked until the episode ended, the judge's verdict on its last frame, planning time, minimum
    base-footprint clearance.

    ``final_success``: the judge's verdict (budget-eligible) on the last frame, the one the robot stopped in;
    ``spl`` is S · l / max(p, l) with S that verdict and p the whole base path walked. The SR and SPL of a table
    count them only for episodes that ended by a stop (:func:`nav_success`, :func:`nav_spl`): an episode that ran
    out of steps on a good frame never said it had arrived. ``shortest_path_m`` comes from the episode's config
    (computed once, when the episode is drawn).
    """

    shortest_path_m: float = 0.0
    footprint: tuple[float, float] = (1.2, 0.62)  # the legged robot's (navigation passes the episode robot's)
    camera_path: bool = False  # p is the camera's path (a free camera has no base)
    path_m: float = 0.0
    final_success: bool = False
    plan_time: float = 0.0
    min_base: float = float("inf")

    def reset(self, ctx: EpisodeContext) -> None:
        self.path_m = 0.0
        self.final_success = False
        self.plan_time = 0.0
        self.min_base = float("inf")
        if ctx.start_base is not None and body_of(ctx.robot).has("base"):
            self.min_base = footprint_clearance(_grid_of(ctx), *ctx.start_base, *ctx.robot.footprint)

    def update(self, ctx: EpisodeContext, step: StepRecord) -> None:
        from lime_sim.planning.checks import densify_se2

        for a in step.attempts:
            self.plan_time += float(a.get("plan", {}).get("plan_ms", 0.0))
        self.final_success = bool(step.success)  # the verdict on the newest frame (the last one: where it stopped)
        if self.camera_path or not body_of(ctx.robot).has("base"):  # a free camera: its own path, no base clearance
            self.path_m += float(step.camera_path_m)
            return
        bp = np.asarray(step.base_path)
        if len(bp) > 1:
            self.path_m += float(np.linalg.norm(np.diff(bp[:, :2], axis=0), axis=1).sum())
            occ = _grid_of(ctx)
            L, W = ctx.robot.footprint
            for x, y, yaw in densify_se2(bp, 0.1, 0.2):
                self.min_base = min(self.min_base, footprint_clearance(occ, x, y, yaw, L, W))

    def value(self) -> dict:
        p, ell, ok = self.path_m, self.shortest_path_m, self.final_success
        spl = float(ell / max(p, ell)) if ok and ell > 0 else (1.0 if ok else 0.0)
        return {"spl": spl, "final_success": ok, "shortest_path_m": ell, "nav_path_m": p, "planning_total_ms": self.plan_time,
                "min_base_clearance_m": self.min_base if np.isfinite(self.min_base) else None}


def nav_success(record: dict) -> bool:
    """The navigation SR of one episode record: it ended by a stop (:data:`STOP_REASONS`: the robot's own; the
    judge's only under ``stop="judge"``) and the judge accepts the frame it stopped in. Records written before the
    own stop (no ``final_success``) count their judge stop."""
    if record.get("status") != "ok" or record.get("stopped_by") not in STOP_REASONS:
        return False
    m = record.get("metrics") or {}
    return bool(m["final_success"]) if "final_success" in m else bool(record.get("success"))


def nav_spl(record: dict) -> float:
    """SPL on the own-stop success (0 for an episode that did not stop where the judge accepts)."""
    return float((record.get("metrics") or {}).get("spl") or 0.0) if nav_success(record) else 0.0



# ------------------------------------------------------------------------------------ arrival
#: what the ``arrival`` recorder writes into the episode folder
ARRIVAL_FILE = "arrival.json"


@RECORDERS.register("arrival")
@dataclass
class ArrivalRecorder:
    """``arrival.json``: where the robot ended and what it perceived of its target there, from its own view.

    At the end of the episode the robot takes the look its own stop rule takes after every step
    (:meth:`~lime_sim.tasks.nav_stop.OwnStop.look`: the policy asked about the final view with the next phrasing,
    from the rule's own generator, so after an own stop these are the numbers that stopped it) and writes its base
    pose, camera pose and intrinsics, the look's signals (pointer, pointed depth) and ``target_point``: the world
    point at the pointed pixel and depth, when the pointer says the target is in view (else None). Nothing here
    reads the target's box or pose: a task that starts from where navigation ended (a mission's scan) reads it.
    """

    def reset(self, ctx: EpisodeContext) -> None:
        pass

    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None:
        pass

    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]:
        import json
        import os

        from lime_sim.geometry.camera import pointer_point
        from lime_sim.tasks.nav_stop import OwnStop, look_value

        if ctx.out_dir is None:
            return {}
        k = ctx.steps[-1].step if ctx.steps else 0
        look = OwnStop()
        look.reset(ctx)
        arrived, sig = look.look(ctx, k)
        intr = ctx.robot.intrinsics  # what the look rendered with, at the pose it rendered from
        K, T = np.asarray(intr.K, dtype=np.float64), np.asarray(ctx.robot.camera_pose(), dtype=np.float64)
        in_view = "not_in_view" in sig and sig["not_in_view"] < look.rule.max_not_in_view
        point = pointer_point(sig.get("depth_m", float("inf")), sig.get("u", np.nan), sig.get("v", np.nan), K, T,
                              (intr.height, intr.width)) if in_view else None
        base = ctx.steps[-1].base_xy_yaw if ctx.steps else ctx.start_base
        out = {"step": k, "stopped_by": result.stopped_by, "arrived": bool(arrived), "in_view": bool(in_view),
               "base_xy_yaw": None if base is None else [float(v) for v in base], "T_world_cam": T.round(9).tolist(),
               "K": K.tolist(),
               "look": {key: look_value(v) for key, v in sig.items()},  # JSON: no inf (a depth without return: None)
               "target_point": None if point is None else [float(v) for v in point]}
        with open(os.path.join(ctx.out_dir, ARRIVAL_FILE), "w") as f:
            json.dump(out, f, indent=1)
        return {"arrival": ARRIVAL_FILE}

# ------------------------------------------------------------------------------------ episodes
def nav_phrasings(target_name: str, rng: np.random.Generator, heldout: bool = True) -> list[str]:
    """The episode's navigation phrasings (held-out templates by default), in a drawn order."""
    from lime_sim.language.intents import HELDOUT_TEMPLATES, TEMPLATES, fill

    src = HELDOUT_TEMPLATES if heldout else TEMPLATES
    ts = list(src["navigate"]["object"])
    return [fill(ts[i], obj=f"the {target_name}") for i in rng.permutation(len(ts))]


def oracle_goal(scene: Scene, inst: Instance, cell: tuple[int, int], body: BodySpec | None = None) -> np.ndarray:
    """A camera pose from the end of the shortest walk, reaching toward the target and looking at it (unverified).

    :func:`oracle_standoff` is the oracle's goal; this geometric guess is its fallback.
    """
    from lime_sim.geometry.se3 import look_at
    from lime_sim.tasks.benchmark.judges import aabb_distance

    body = body or _legged()
    occ = nav_occupancy(scene)
    base = occ.cell_centers(np.array([cell]))[0]
    ctr = np.asarray(inst.center, float)
    u = ctr[:2] - base
    u = u / max(np.linalg.norm(u), 1e-9)
    z = float(np.clip(ctr[2] + 0.45, *body.camera_z))
    thr = target_threshold(inst)
    eye = np.array([base[0], base[1], z])
    for s in np.arange(0.0, 1.6, 0.05):  # reach toward the target until well inside the threshold
        e = np.array([base[0] + s * u[0], base[1] + s * u[1], z])
        if aabb_distance(e, inst.aabb) < 0.3:
            break
        eye = e
        if aabb_distance(e, inst.aabb) < 0.75 * thr and s >= body.reach_m * 0.6:
            break
    return look_at(eye, ctr)


#: The oracle's view check renders at the navigation camera's field of view (640×360 at f = 300 px,
#: the default and ``--small`` cameras alike) at a quarter of the pixels; the judge's criteria are fractions.
ORACLE_VIEW = (320, 180, 150.0)
#: Margins over the judge's thresholds that a verified stand-off must keep (the oracle's samples are
#: jittered, the solver meets a pose within 1 cm / 1°): distance ≤ 0.9 · threshold, and
#: recognisability with 2× the pixel fraction and +0.1 on the in-image and unoccluded fractions.
ORACLE_MARGIN = (0.9, 2.0, 0.1)


class ViewCheck:
    """The navigation judge's success test at the pose the robot would actually reach for a candidate goal.

    A private PyBullet world (TinyRenderer: no GL context in the parent process of a worker pool)
    holds the scene and the embodiment at the episode's start; a candidate camera pose is solved
    for with the robot's own whole-body solver (on the navigation grid) and must be reachable and
    collision-free; the view rendered from the reached camera pose, robot included, must then pass
    the episode judge's criteria (approach distance, :func:`~lime_sim.tasks.benchmark.judges.visibility`).
    Without the robot's assets (Fetch without mani-skill) the candidate pose itself is judged.
    """

    def __init__(self, scene: Scene, embodiment: str = "legged_arm", start: tuple[float, float, float] | None = None) -> None:
        from lime_sim.geometry.camera import Intrinsics
        from lime_sim.world.backend import make_backend

        self.scene = scene
        self.intr = Intrinsics.from_focal(*ORACLE_VIEW)
        self.backend = make_backend("pybullet", renderer="tiny")
        self.backend.load_scene(scene)
        self.robot = None
        self.renders = 0
        if start is not None:
            from lime_sim.embodiment import make_robot

            try:
                self.robot = make_robot(embodiment, self.backend, scene, float(start[0]), float(start[1]),
                                        float(np.deg2rad(start[2])), intrinsics=self.intr, occupancy=nav_occupancy(scene))
            except (ImportError, OSError, RuntimeError, FileNotFoundError):  # e.g. Fetch's assets missing
                self.robot = None
            self.start_state = self.robot.state if self.robot is not None else None

    def __call__(self, inst: Instance, T_world_cam: np.ndarray, threshold: float, margin: bool = True) -> bool:
        from lime_sim.tasks.benchmark.judges import (
            MIN_IN_IMAGE,
            MIN_UNOCCLUDED,
            MIN_VISIBLE_FRAC,
            aabb_distance,
            visibility,
        )

        fd, fpx, ff = ORACLE_MARGIN if margin else (1.0, 1.0, 0.0)
        if aabb_distance(T_world_cam[:3, 3], inst.aabb) >= fd * threshold:
            return False
        T = T_world_cam
        if self.robot is not None:
            sol = self.robot.solve(T_world_cam, hint=self.start_state)
            if not (sol.reachable and sol.collision_free):
                return False
            self.robot.set_state(sol.state)
            T = sol.T_world_cam
            if aabb_distance(T[:3, 3], inst.aabb) >= fd * threshold:
                return False
        self.renders += 1
        f = self.backend.render(self.intr, T)
        v = visibility(inst, f.seg, f.depth, self.intr, T)
        return bool(v.visible_frac >= fpx * MIN_VISIBLE_FRAC and v.in_image >= MIN_IN_IMAGE + ff and v.unoccluded >= MIN_UNOCCLUDED + ff)

    def close(self) -> None:
        self.backend.close()


def oracle_standoff(scene: Scene, inst: Instance, fields: list[GeodesicField], body: BodySpec, check: ViewCheck,
                    max_renders: int = 120) -> np.ndarray | None:
    """The oracle's goal: the camera pose nearest by walk from which the judge would call the target found.

    Candidate eyes ring the target (every 15° of azimuth, at 0.3, 0.45, 0.6 and 0.75 of the approach
    threshold from its box, at four heights the body can hold), keep 0.2 m from the scene, and need
    a stance: a cell of a stance field (cells reachable from the start) within the body's reach
    (+ 0.1 m) of the eye. For each of ``fields`` in turn (room to turn first, then any clearance),
    candidates are tried nearest walk first (ties: the nearer ring) with :class:`ViewCheck`, the
    judge's own test, with its margins; then all again without them; None when none passes.
    """
    per_field = [_standoff_candidates(scene, inst, f, body) for f in fields]
    thr = target_threshold(inst)
    for margin in (True, False):
        for cands in per_field:
            for T in cands[:max_renders]:
                if check(inst, T, thr, margin=margin):
                    return T
    return None


def _standoff_candidates(scene: Scene, inst: Instance, stances: GeodesicField, body: BodySpec) -> list[np.ndarray]:
    from lime_sim.geometry.se3 import look_at
    from lime_sim.tasks.benchmark.judges import aabb_distance

    thr = target_threshold(inst)
    occ = stances.occ
    lo, hi = inst.aabb
    ctr = np.asarray(inst.center, float)
    zlo, zhi = body.camera_z
    heights = list(dict.fromkeys(float(np.clip(ctr[2] + dz, zlo, zhi)) for dz in (0.45, 0.8, 0.15, 2.0)))
    half = (hi[:2] - lo[:2]) / 2
    R = body.reach_m + 0.1
    nr = int(np.ceil(R / occ.resolution))
    ny, nx = occ.shape
    cands = []
    for ring, frac in enumerate((0.3, 0.45, 0.6, 0.75)):
        for a in np.deg2rad(np.arange(0.0, 360.0, 15.0)):
            u = np.array([np.cos(a), np.sin(a)])
            # from the box centre out along u to the box's outline, then frac · threshold further
            t_box = float(np.min(np.where(np.abs(u) > 1e-9, half / np.maximum(np.abs(u), 1e-9), np.inf)))
            xy = ctr[:2] + (t_box + frac * thr) * u
            c = occ.world_to_cell(xy[None])[0]
            win = stances.dist[max(c[1] - nr, 0): min(c[1] + nr + 1, ny), max(c[0] - nr, 0): min(c[0] + nr + 1, nx)]
            if not win.size:
                continue
            gy, gx = np.mgrid[max(c[1] - nr, 0): min(c[1] + nr + 1, ny), max(c[0] - nr, 0): min(c[0] + nr + 1, nx)]
            cc = occ.cell_centers(np.stack([gx.ravel(), gy.ravel()], axis=1))
            near = np.linalg.norm(cc - xy, axis=1) <= R
            walk = float(np.min(np.where(near, win.ravel(), np.inf)))
            if not np.isfinite(walk):
                continue
            for k, z in enumerate(heights):
                eye = np.array([xy[0], xy[1], z])
                d = aabb_distance(eye, (lo, hi))
                if not 0.3 <= d < thr or scene.room_of(eye[:2]) is None or scene.clearance(eye[None])[0] < 0.2:
                    continue
                cands.append((round(walk, 6), ring, k, float(a), look_at(eye, ctr)))
    cands.sort(key=lambda c: c[:4])
    return [c[4] for c in cands]


def _said(name: str) -> str:
    """An object's name as an intent can say it: the generator's twin counter dropped ("orange plant 2" → "orange
    plant"), so an object whose said name is shared has a twin that the same words name."""
    base, _, k = name.rpartition(" ")
    return base if base and k.isdigit() else name


def twins_of(scene: Scene, name: str) -> list[str]:
    """The other objects of ``scene`` that an intent naming ``name`` names too (:func:`_said`), sorted."""
    said = _said(name)
    return sorted(o.name for o in scene.objects if o.name != name and _said(o.name) == said)


def draw_episode(scene: Scene, rng: np.random.Generator, min_m: float = 3.0, max_m: float = 10.0,
                 start: tuple[float, float, float] | None = None, target: str | None = None,
                 embodiment: str = "legged_arm", verify_view: bool = True) -> dict | None:
    """A (start, target, shortest path, oracle goal) for ``scene``, or None when no object fits the range.

    Drawn targets are furniture standing on the floor whose words name nothing else (:func:`_said`: "the orange
    plant" names "orange plant 2" too, so neither is drawn). With ``target`` given, that object (any distance;
    KeyError for an unknown name, ValueError when the robot cannot approach it). Footprint, reach and the oracle's stance follow ``embodiment``. The
    oracle's goal is the :func:`oracle_standoff` the judge would accept (``goal_verified``), rendered
    in a private world; ``verify_view=False`` (or no such pose) keeps the unverified :func:`oracle_goal`.
    """
    body = nav_body(embodiment)
    occ = nav_occupancy(scene)
    given = start is not None
    if start is None:
        start = scene.spec.robots[0].pose if scene.spec.robots else None
    if start is None:
        return None
    # a spawn the generator placed on its centre-sampled grid can stand in a thin part (a lamp's pole)
    hits = scene.floor_shapes(nav_planning().grid_band_m).rect_hits(start[0], start[1], np.deg2rad(start[2]), *body.footprint)
    if hits:
        if given:
            raise ValueError(f"the robot's footprint at the start {tuple(start)} overlaps {hits[0]!r}")
        return None  # a held-out scene whose spawn overlaps furniture: not a fair episode
    field = geodesic_from(occ, start[:2], body.radius)
    # the oracle's stance: reachable with room to turn the body (the SPL bound keeps the inscribed radius)
    roomy = geodesic_from(occ, start[:2], body.stance_clearance_m)
    room0 = scene.room_of(np.asarray(start[:2]))
    names = [i.name for i in scene.objects if not i.is_structure]
    cands = []
    if target is not None:
        inst = scene.by_name(target)  # raises with "did you mean"
        ell, cell = shortest_path_to_target(scene, start[:2], inst, body.radius, body.reach_m, field=field)
        _, cell_roomy = shortest_path_to_target(scene, start[:2], inst, body.radius, body.reach_m, field=roomy)
        if cell is None:
            raise ValueError(f"the robot cannot walk to within reach of {target!r} from {start}")
        cands.append((inst.name, ell, cell_roomy or cell, scene.room_of(np.asarray(inst.center[:2])) is not room0))
        names = []
    said = [_said(n) for n in names]  # how the intent says each name: "the orange plant" for "orange plant 2" too
    for name in sorted(set(names)):
        inst = scene.by_name(name)
        if said.count(_said(name)) != 1 or inst.parent is not None:
            continue  # furniture standing on the floor, named unambiguously ("orange plant" and "orange plant 2" are twins)
        ell, cell = shortest_path_to_target(scene, start[:2], inst, body.radius, body.reach_m, field=field)
        if cell is None or not (min_m <= ell <= max_m):
            continue
        other = scene.room_of(np.asarray(inst.center[:2])) is not room0
        _, cell_roomy = shortest_path_to_target(scene, start[:2], inst, body.radius, body.reach_m, field=roomy)
        if cell_roomy is None:
            continue  # only reachable through gaps the body cannot turn in: not a fair target
        cands.append((name, ell, cell_roomy, other))
    if not cands:
        return None
    pool = [c for c in cands if c[3]] or cands
    name, ell, cell, other = pool[int(rng.integers(len(pool)))]
    inst = scene.by_name(name)
    goal, verified = oracle_goal(scene, inst, cell, body), False
    if verify_view:
        check = ViewCheck(scene, embodiment, start)
        try:  # stances with room to turn first, then any the body reaches (a target behind a narrow gap)
            found = oracle_standoff(scene, inst, [roomy, field], body, check)
        finally:
            check.close()
        if found is not None:
            goal, verified = found, True
    return {"start": (float(start[0]), float(start[1]), float(start[2])), "target": name, "shortest_path_m": ell,
            "other_room": bool(other), "T_world_goal": goal.tolist(), "goal_verified": verified,
            "threshold": target_threshold(inst), "max_side": float((inst.aabb[1] - inst.aabb[0]).max()),
            "embodiment": embodiment}


def nav_strategy_params(strategy: str, steps: int = NAV_STEPS, budget: float = NAV_BUDGET) -> dict:
    """The parameters navigation gives ``strategy``: the overshoot guard where the strategy has one (and the search's
    stretch to the episode's ``budget`` and ``steps`` when :data:`NAV_STRETCH` is set)."""
    import dataclasses

    from lime_sim.selection.strategies import STRATEGIES

    cls = STRATEGIES.get(strategy)
    names: set[str] = {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else set()
    out: dict = {"keep_m": NAV_KEEP_M} if "keep_m" in names and NAV_KEEP_M is not None else {}
    if "min_verified" in names and NAV_EXPLORE_VERIFIED is not None:
        out["min_verified"] = NAV_EXPLORE_VERIFIED
        out["doubt_within_m"] = NAV_DOUBT_WITHIN_M
    if "stretch" in names and NAV_STRETCH is not None:
        out["stretch"] = (float(budget), int(steps))
        out["stretch_max"] = NAV_STRETCH
    return out


def nav_episode_config(scene: str, scene_seed: int, drawn: dict, policy: str = "oracle", policy_params: dict | None = None,
                       strategy: str = NAV_STRATEGY, samples: int = 5, steps: int = NAV_STEPS, budget: float = NAV_BUDGET,
                       seed: int = 0, episode_id: int = 0, phrasings: list[str] | None = None, renderer: str = "auto",
                       camera: dict | None = None, pictures: bool = True, gif: bool = True, backend: str = "pybullet",
                       embodiment: str | None = None, stop: str = "own") -> EpisodeConfig:
    """The EpisodeConfig of one navigation episode (the loop configured for navigation).

    ``embodiment``: default the one ``drawn`` was drawn for (its shortest walk and oracle goal are that body's).
    ``stop``: ``own`` (the robot's own stop, ``nav_own``; the oracle's privileged stop at its verified stand-off,
    ``extras["target"]["stop_at_goal"]``) or ``judge`` (the judge's first success ends the episode: the old rule).
    """
    from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig, StrategyConfig

    drawn_for = drawn.get("embodiment", "legged_arm")
    embodiment = embodiment or drawn_for
    if embodiment != drawn_for:
        raise ValueError(f"the episode was drawn for {drawn_for!r} (its shortest walk and oracle goal), not {embodiment!r}: "
                         f"draw it with draw_episode(..., embodiment={embodiment!r})")
    body = nav_body(embodiment)
    if stop not in NAV_STOPS:
        raise ValueError(f"navigation stops by {' or '.join(map(repr, NAV_STOPS))}, not {stop!r}")
    own = stop in ("own", "unframed", "look")

    rng = np.random.default_rng([seed, episode_id, scene_seed, 404])
    texts = phrasings or nav_phrasings(drawn["target"], rng)
    recorders = [Component(name="steps")]
    if pictures:
        recorders.append(Component(name="topdown"))
        if gif:
            recorders.append(Component(name="gif"))
    kw = {} if camera is None else {"camera": camera}
    params = dict(policy_params or {})
    if policy == "lime":
        params.setdefault("zoom", NAV_CLOSE_UPS)
        if NAV_VERIFY:
            params.setdefault("verify", True)
    return EpisodeConfig(
        task="navigate", run_seed=seed, episode_id=episode_id, scene=scene, scene_seed=scene_seed, embodiment=embodiment,
        start=drawn["start"], renderer=renderer, backend=backend, policy=Component(name=policy, params=params), n_samples=samples,
        intent=Component(name="cycle", params={"texts": texts}), target=drawn["target"], target_standoff_m=0.8,
        extras={"target": {"T_world_goal": drawn["T_world_goal"], **({"stop_at_goal": dict(ORACLE_STOP)} if own else {})}},
        judge=Component(name="benchmark", params={"family": "target_approaching", "threshold": drawn["threshold"],
                                                  "max_side": drawn["max_side"], "p10": P10_P90[0], "p90": P10_P90[1]}),
        metrics=[Component(name="path"), Component(name="planning"), Component(name="clearance"),
                 Component(name="navigation", params={"shortest_path_m": drawn["shortest_path_m"], "footprint": list(body.footprint),
                                                      "camera_path": body.camera_path})],
        stop=(StopConfig(name={"own": "nav_own", "unframed": "nav_own_unframed", "look": "nav_look"}[stop], max_steps=steps, budget=budget, stop_on_success=False, honour_policy_stop=True) if own
              else StopConfig(max_steps=steps, budget=budget, stop_on_success=True, honour_policy_stop=True)),
        strategy=StrategyConfig(name=strategy, params=nav_strategy_params(strategy, steps, budget), feasibility=True, max_attempts=3),
        # iteration-limited planning on the conservative grid, exact re-check (nav_planning's docstring)
        planning=nav_planning(),
        recorders=recorders, render_stride=6 if gif else 0, **kw,
    )


def heldout_episodes(n: int, seed: int = 0, preset: str = "apartment", min_m: float = 3.0, max_m: float = 10.0,
                     split: str = "test", offset: int = 0, max_tries: int = 4,
                     embodiment: str = "legged_arm") -> list[tuple[int, dict]]:
    """``n`` (scene seed, drawn episode) pairs on held-out scenes of ``split`` (seeds without a fitting target are skipped).

    Drawn once per process for the same arguments (a table draws the same episodes for every policy).
    """
    import copy

    from lime_sim.world.catalog import load_scene
    from lime_sim.world.splits import split_seeds

    key = (n, seed, preset, min_m, max_m, split, offset, max_tries, embodiment)
    if key in _DRAWN:
        return copy.deepcopy(_DRAWN[key])
    out = []
    for s in split_seeds(split, n * max_tries, offset):
        sc = load_scene(preset, s)
        d = draw_episode(sc, np.random.default_rng([seed, s, 17]), min_m, max_m, embodiment=embodiment)
        if d is not None:
            out.append((s, d))
        if len(out) == n:
            if len(_DRAWN) > 8:
                _DRAWN.clear()
            _DRAWN[key] = copy.deepcopy(out)
            return out
    raise ValueError(f"only {len(out)} of {n} held-out {preset!r} scenes had a target {min_m}–{max_m} m away")


_DRAWN: dict[tuple, list[tuple[int, dict]]] = {}


def nav_run_config(n: int = 10, seed: int = 0, policy: str = "oracle", policy_params: dict | None = None,
                   strategy: str = NAV_STRATEGY, samples: int = 5, steps: int = NAV_STEPS, preset: str = "apartment",
                   renderer: str = "auto", camera: dict | None = None, pictures: bool = True, gif: bool = False,
                   backend: str = "pybullet", embodiment: str = "legged_arm", split: str = "test", split_offset: int = 0,
                   stop: str = "own") -> RunConfig:
    """A RunConfig of ``n`` navigation episodes on held-out generated apartments (one per scene).

    ``split``: ``test`` (the reported tables), ``val`` (where strategies and checkpoints are chosen) or ``train``
    (rollouts mined into training pairs, :mod:`lime_sim.data.rollouts`); ``split_offset``
    skips that many seeds of the split (val scenes 0–399 are mined for training validation)."""
    from lime_sim.tasks.runs import RunConfig

    if split not in NAV_SPLITS:
        raise ValueError(f"navigation episodes come from the {', '.join(NAV_SPLITS)} split, not {split!r}")
    eps = heldout_episodes(n, seed, preset, embodiment=embodiment, split=split, offset=split_offset)
    cfgs = [nav_episode_config(preset, s, d, policy, policy_params, strategy, samples, steps, seed=seed, episode_id=i,
                               renderer=renderer, camera=camera, pictures=pictures, gif=gif, backend=backend, stop=stop)
            for i, (s, d) in enumerate(eps)]
    base = cfgs[0]
    overrides = [c.model_dump(mode="json", include={"scene_seed", "start", "intent", "target", "extras", "judge", "metrics"})
                 for c in cfgs]
    return RunConfig(task="navigate", seed=seed, episode=base, overrides=overrides)


def nav_table(records: list[dict]) -> dict:
    """SR (own stop, :func:`nav_success`), SR ever within (the judge succeeded at some step: the record's
    ``success``), SPL on the own-stop SR, how often the robot stopped itself, path length, steps, planning time,
    collisions and minimum clearances over finished episodes."""
    ok = [r for r in records if r["status"] == "ok"]
    if not ok:
        return {"episodes": len(records), "errors": len(records)}
    m = lambda k: [r["metrics"].get(k) for r in ok]  # noqa: E731
    return {
        "episodes": len(records), "errors": len(records) - len(ok),
        "SR": float(np.mean([nav_success(r) for r in ok])), "SR_ever_within": float(np.mean([bool(r["success"]) for r in ok])),
        "SPL": float(np.mean([nav_spl(r) for r in ok])),
        "stopped": float(np.mean([r.get("stopped_by") in STOP_REASONS for r in ok])),
        "mean_path_m": float(np.mean(m("base_path_m"))), "mean_shortest_m": float(np.mean(m("shortest_path_m"))),
        "mean_steps": float(np.mean([r["steps"] for r in ok])),
        "mean_planning_s": float(np.mean(m("planning_total_ms")) / 1e3),
        "collisions": int(sum(m("collisions"))),
        "min_camera_clearance_m": float(np.min(m("min_clearance_m"))),
        "min_base_clearance_m": (float(np.min(b)) if (b := [v for v in m("min_base_clearance_m") if v is not None]) else None),
    }


def nav_table_markdown(rows: dict[str, dict]) -> str:
    """One row per policy: SR (own stop), SR ever within, SPL (on the own-stop SR), stopped (how often the robot
    stopped itself), path, shortest walk, steps, planning, collisions, clearances."""
    head = ("| policy | episodes | SR | SR ever within | SPL | stopped | path (m) | shortest (m) | steps | planning (s/ep) | "
            "collisions | min camera clearance (m) | min base clearance (m) |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    f = lambda v: "–" if v is None else f"{v:.2f}"  # noqa: E731
    body = "".join(f"| {p} | {t['episodes']} | {f(t.get('SR'))} | {f(t.get('SR_ever_within'))} | {f(t.get('SPL'))} | "
                   f"{f(t.get('stopped'))} | {f(t.get('mean_path_m'))} | "
                   f"{f(t.get('mean_shortest_m'))} | {f(t.get('mean_steps'))} | {f(t.get('mean_planning_s'))} | "
                   f"{t.get('collisions', '–')} | {f(t.get('min_camera_clearance_m'))} | {f(t.get('min_base_clearance_m'))} |\n"
                   for p, t in rows.items())
    return head + body


__all__ = ["ARRIVAL_FILE", "NAV_STOPS", "NAV_STRATEGY", "ORACLE_STOP", "STOP_REASONS", "ArrivalRecorder", "GeodesicField",
           "NavigationMetric", "ViewCheck", "draw_episode", "footprint_clearance", "geodesic_from", "heldout_episodes",
           "nav_body", "nav_episode_config", "nav_occupancy", "nav_planning", "nav_run_config", "nav_spl", "nav_success",
           "nav_table", "nav_table_markdown", "oracle_standoff", "shortest_path_to_target"]
