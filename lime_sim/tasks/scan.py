"""Object scanning: repeated LIME queries with novelty-biased selection, fused into a TSDF.

The scan is the one loop configured with: a fixed intent ("look at the object from a different
angle"), ``K`` samples per step (default 8), the ``novelty`` strategy, the legged robot, and a scan
budget of its own (stop rule ``scan``): ``N`` views (default 12, the start view included) and,
optionally, a path length (camera or base, metres). The benchmark's motion budget (cost ≤ 60) does not
bound a scan: the cost is still recorded per view, never used to stop or to judge. Plug-ins defined here:

* judge ``scan_coverage`` fuses every hand-camera RGB-D frame (cropped to the scan region) into
  an Open3D TSDF and reports coverage / accuracy / F-score at τ and Chamfer-L1 against the target's
  ground-truth surface after each view; success = coverage at 2 cm ≥ ``success_coverage``. The scan region
  (what is fused, what the extracted reconstruction is cropped to, and the bounds of the visibility volume that
  ``infogain`` / ``infogain_near`` / ``nbv_own`` read) is ``region="own"``: the robot's own
  (:mod:`lime_sim.recon.region`: seeded from the start view's depth around the image centre, where the start view
  is aimed, and grown after every view from the surface fused next to it), or ``region="given"``: the target's
  ground-truth box grown by a margin (the privileged anchors ``orbit`` / ``nbv``, and earlier scans). Either
  way the ground-truth mesh is read by the metric alone. :func:`scan_episode_config` picks ``own`` for
  non-privileged policies. A view at which the robot did not move records why (``stay_reason``, see
  :func:`stay_reason`). It keeps,
  per view, the camera and base path of that view's move and what moved (``arm``/``body`` with the
  base's stance held, ``walk``, or ``stay``), and with ``short_moves`` asks the robot to reach a target
  without walking when it can (the legged robot's ``SolverConfig.short_moves``);
* stop rule ``scan``: the view limit, the judge's path limit (``max_path_m``), the policy's stop signal;
* recorder ``recon`` writes the reconstructed point cloud (``recon/cloud.ply``), mesh
  (``recon/mesh.ply``), a picture of the cloud, the coverage-per-view curve and ``recon/metrics.json``
  (with ``views``, also the growing cloud after every step, ``recon/views/cloud_XXX.ply``).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lime_sim.embodiment.base import body_of
from lime_sim.observation import Observation
from lime_sim.tasks.components import JUDGES, STOP_RULES, EpisodeContext, common_stop
from lime_sim.tasks.recorders import RECORDERS, out_dir_of

if TYPE_CHECKING:
    from lime_sim.planning.result import PlanningConfig
    from lime_sim.recon.fusion import TSDFFusion
    from lime_sim.recon.region import OwnRegion
    from lime_sim.recon.volume import VisibilityVolume
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.episode import RobotLoop
    from lime_sim.tasks.records import EpisodeResult, StepRecord
    from lime_sim.tasks.runs import RunConfig
    from lime_sim.world.scene import Instance, Scene

DEFAULT_SCAN_INTENT = "look at the object from a different angle"
COVERAGE_TAUS = (0.01, 0.02)
STANCE_DISTANCES = (1.05, 1.25, 1.5, 1.8)
#: views of a scan by default (the start view included)
SCAN_VIEWS = 12
#: scanning's default selection strategy (``lime-sim scan``, ``demo``, ``compare --task scan``'s first choice, the
#: mission's scan): ``infogain_sphere``, the robot's own volume ranking LIME's samples and 64 poses of a view sphere
#: round the surface it has seen, discounted by the distance to go. Chosen on val only (own region, 12 views): on the
#: val rooms (``scanval_office`` / ``scanval_corridor`` / ``scanval_opening``, 3 seeds each) mean coverage@2cm 0.798
#: against ``infogain_near``'s 0.604 (where LIME's 8 samples are all out of reach in a crowded office, the sphere gives
#: the feasibility filter poses it can reach); on the studio val scans (4 objects × 5 seeds) 0.948 against 0.862.
#: ``novelty`` is the paper's rule.
SCAN_STRATEGY = "infogain_sphere"
#: the scan's StopConfig.budget: motion cost is recorded per view but never bounds a scan (views and path do)
SCAN_COST_UNBOUNDED = 1e6
PATH_KINDS = ("camera", "base")
#: where the scan region comes from: the robot's own perception, or the target's ground-truth box (privileged)
REGIONS = ("own", "given")
#: a step whose camera moved less than this (metres, degrees) did not move
STILL_M, STILL_DEG = 0.01, 1.0
#: the volume's margin around the scan region (metres)
VOLUME_MARGIN = 0.05


def policy_privileged(policy: str) -> bool:
    """Whether the registered policy ``policy`` reads privileged ground truth (unknown names: False)."""
    from lime_sim.policy.base import POLICIES, policy_names
    from lime_sim.registry import RegistryError

    policy_names()
    try:
        return bool(getattr(POLICIES.get(policy), "privileged", False))
    except RegistryError:
        return False


def default_region(policy: str) -> str:
    """``given`` for a privileged policy (it reads the target anyway), ``own`` for every other."""
    return "given" if policy_privileged(policy) else "own"


def scan_planning() -> PlanningConfig:
    """The planning configuration of scans: every planner stops after a fixed number of iterations, never after
    wall-clock time, so a seed gives the same scan on an idle or a loaded machine (issue 15: on a shared machine
    the 2 s base time limit let load change which views a scan took, and each unreachable candidate cost 2 s).

    A scan's base moves are local (around one object): on the studio teddy-bear scan the successful RRT-Connect
    base plans used 1–1 801 iterations. Arm plans: 1 000 iterations (direct connections usually take 1),
    free-camera plans 5 000 (the navigation settings).

    The base plans on navigation's grid: the conservative one (every cell a part between the floor and 1.2 m
    touches), its paths re-checked against the scene's exact floor shapes too. On the centre-sampled grid a floor
    lamp's 3 cm pole and its 3 cm-high base (below that grid's 0.05 m band) were not there: in a bedroom with three
    floor lamps the planner walked the body through them and the whole-body contact check rejected the walk
    (``walk:recheck_failed``, 14–19 of 24 ring views around a chair), so the scan kept its start view. The exact
    shapes also let the base planner free the cells under a start footprint that only the grid calls occupied.

    On that grid a crowded room leaves stances that are free but walled in (10–15 of 24 ring views around the
    bedroom's chair: every search ended ``approximate``); ``base_goal_walkable`` has the feasibility filter pass over
    a stance the walking lattice joins nowhere to where the robot stands, so the step's attempts go to samples it can
    walk to (:func:`lime_sim.tasks.planning_bridge.clear_of_others`). With the walled-in stances filtered out, the
    base gets navigation's 20 000 iterations: in the crowded bedroom a walk threading between the lamps took up to
    2 990, and walks to stances the lattice joins still ran out at 5 000. ``goal_must_move``: a candidate that would
    leave the camera where it is is no candidate (the same function). ``base_margin_fallback``: a stance only the true
    footprint can walk to is planned without the planner's 6 cm margin (the exact and whole-body re-checks take
    none): in the bedroom the margin shut the body in a third of the floor the true footprint walks.
    ``goal_stance_tries``: a sample the solver reaches exactly from a walled-in stance is solved once more for an
    exact stance a walk reaches (up to 8 base poses offered; the solver's first choice is the most comfortable
    stance, not a reachable one).
    """
    from lime_sim.planning.result import PlanningConfig

    return PlanningConfig(base_iterations=20_000, arm_iterations=1_000, camera_iterations=5_000, grid="conservative",
                          recheck_exact=True, base_goal_walkable=True, base_margin_fallback=True, goal_must_move=True,
                          goal_stance_tries=8)


class UnknownTargetError(ValueError):
    """The scan target is not an object of the scene (the message lists names and a "did you mean")."""


class NoStanceError(ValueError):
    """No collision-free base pose near the target: the scan cannot start."""


def _region_mask(obs: Observation, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Pixels whose back-projected depth lies in the crop box (what is fused).

    Only the pixels inside the image rectangle the box projects into are back-projected (a point of the box
    projects inside the hull of its corners' projections when every corner lies in front of the camera); the
    whole image otherwise. The crop box of one object covers a small part of a 640×360 view."""
    from lime_sim.geometry.camera import backproject, project

    H, W = obs.depth.shape
    m = np.zeros((H, W), dtype=bool)
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    uv, zc = project(corners, obs.K, obs.T_world_cam)
    u0 = v0 = 0
    u1, v1 = W, H
    if np.all(zc > 1e-6) and np.all(np.isfinite(uv)):
        u0, v0 = max(0, int(np.floor(uv[:, 0].min())) - 1), max(0, int(np.floor(uv[:, 1].min())) - 1)
        u1, v1 = min(W, int(np.ceil(uv[:, 0].max())) + 2), min(H, int(np.ceil(uv[:, 1].max())) + 2)
        if u0 >= u1 or v0 >= v1:
            return m  # the box lies outside the view
    d = np.asarray(obs.depth, dtype=np.float64)[v0:v1, u0:u1]
    K = np.asarray(obs.K, dtype=np.float64).copy()
    K[0, 2] -= u0  # the window's own principal point
    K[1, 2] -= v0
    pts = backproject(d, K, obs.T_world_cam)  # only depth > 0, row-major order
    valid = np.isfinite(d) & (d > 0)
    inside = np.all((pts >= lo) & (pts <= hi), axis=1)
    sub = np.zeros(d.size, dtype=bool)
    sub[np.flatnonzero(valid.ravel())] = inside
    m[v0:v1, u0:u1] = sub.reshape(d.shape)
    return m


@dataclass
class ScanState:
    """What the scanning judge keeps per episode (shared with the recorder and the nbv baseline)."""

    fusion: TSDFFusion
    volume: VisibilityVolume
    gt: np.ndarray
    crop: tuple[np.ndarray, np.ndarray]
    curve: list[dict] = field(default_factory=list)
    #: the robot's own region (``region="own"``; None: the given box) and the frames its volume was built from
    #: (depth, K, T_world_cam: integrated again when the region grows)
    region: OwnRegion | None = None
    frames: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    integrate_ms: list[float] = field(default_factory=list)
    #: each robot's body height and pitch at its last view (``body_posture()``, what ``move_kind`` compares; None
    #: for a robot whose body does not change them; a team shares the state)
    bodies: dict[int, tuple[float, float] | None] = field(default_factory=dict)


def base_path_length(base_path: Any) -> float:
    """Length (metres) of a step's SE(2) base path, translation only (as the ``path`` metric counts it)."""
    bp = np.asarray(base_path)
    return float(np.linalg.norm(np.diff(bp[:, :2], axis=0), axis=1).sum()) if len(bp) > 1 else 0.0


def same_view(A: np.ndarray, B: np.ndarray) -> bool:
    """Two camera poses the scan calls one view: within :data:`STILL_M` and :data:`STILL_DEG` of each other."""
    from lime_sim.geometry.se3 import geodesic_angle

    A, B = np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64)
    dt = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    return dt < STILL_M and np.rad2deg(geodesic_angle(A[:3, :3], B[:3, :3])) < STILL_DEG


def camera_still(step: StepRecord) -> bool:
    """Whether the step's camera ended where it started (:func:`same_view`)."""
    return same_view(step.T_world_cam_before, step.T_world_cam)


def stay_reason(step: StepRecord) -> str | None:
    """Why a step left the camera where it was (None when it moved):

    * ``no_feasible_sample``: the feasibility filter kept no candidate (every sample's stance collides);
    * ``all_unreachable: …``: every candidate tried had its goal stance in collision;
    * ``all_rejected: …``: every plan tried failed or was rejected by the re-check (the statuses counted, e.g.
      ``walk:recheck_failed×3``);
    * ``reached_current_view``: a plan ran but ended where the camera was (the solver's nearest reachable pose of a
      target out of reach is the current one: a clipped target, or a zero-length motion), with the failed attempts
      before it (``… after walk:recheck_failed×3``: the privileged ``orbit`` in a crowded bedroom, whose ring views lie
      out of reach, had every walk rejected and then "reached" its current view, a step that recorded no failure);
    * ``teleport_to_same_view`` / ``no_attempt``: the remaining cases.
    """
    if step.moved and not camera_still(step):
        return None
    statuses = [str((a.get("plan") or {}).get("status", "not_planned")) for a in step.attempts]
    counts: dict[str, int] = {}
    for st in statuses:
        counts[st] = counts.get(st, 0) + 1
    if step.moved:
        if step.planner_status == "teleport":
            return "teleport_to_same_view"
        failed = ", ".join(f"{k}×{v}" for k, v in counts.items() if k != "ok")
        return "reached_current_view" + (" (clipped target)" if step.clipped else "") + (f" after {failed}" if failed else "")
    if not step.attempts:
        return "no_feasible_sample" if step.planner_status == "no_candidate" else "no_attempt"
    what = ", ".join(f"{k}×{v}" for k, v in counts.items())
    if set(statuses) == {"goal_in_collision"}:
        return f"all_unreachable: {what}"
    return f"all_rejected: {what}"


def move_kind(step: StepRecord, body_changed: bool = False) -> str:
    """What a step moved: ``walk`` (the base travelled), ``arm`` / ``body`` (the stance held: the arm alone, or
    the body's height / pitch too), ``stay`` (nothing could be planned, or the camera ended where it was)."""
    if not step.moved or camera_still(step):
        return "stay"
    if len(np.asarray(step.base_path)) > 1:
        return "walk"
    return "body" if body_changed else "arm"


def _scan_state(ctx: EpisodeContext) -> ScanState:
    """The episode's scan state (the scan judge builds it at reset)."""
    if ctx.scan is None:
        raise RuntimeError("no scan state in this episode: the scan_coverage judge builds it at reset")
    return ctx.scan


@JUDGES.register("scan_coverage")
@dataclass
class ScanCoverage:
    """Fuse each view and measure the reconstruction against the target's ground-truth surface."""

    voxel_size: float | None = None  # default: FusionConfig.for_object(target size)
    success_coverage: float = 0.8  # at τ = 2 cm
    gt_points: int = 20000
    eval_every: int = 1
    #: the scan's optional path budget (metres of ``path_of`` path): the scan stops after the move that reaches it
    #: (that move's view still counts: a path is known only once planned); None: views alone bound the scan
    max_path_m: float | None = None
    path_of: str = "camera"
    #: ask the robot for arm-only / body-only moves when they reach the target (robots that offer it)
    short_moves: bool = True
    #: where the scan region comes from (:data:`REGIONS`; module docstring). The judge's own default is ``given``
    #: (configs written before the robot had its own region); :func:`scan_episode_config` picks by the policy
    region: str = "given"
    #: set by :func:`scan_episode_config` (``no_stance="record"``) when the scan cannot start: the episode
    #: then fails at once with this message (a recorded failure of a multi-episode run, not a crash)
    setup_error: str | None = None

    def __post_init__(self) -> None:
        if self.setup_error:
            raise NoStanceError(self.setup_error)
        if self.region not in REGIONS:
            raise ValueError(f"scan_coverage: region must be one of {', '.join(REGIONS)}, got {self.region!r}")
        if self.path_of not in PATH_KINDS:
            raise ValueError(f"scan_coverage: path_of must be one of {', '.join(PATH_KINDS)}, got {self.path_of!r}")
        if self.max_path_m is not None and not self.max_path_m > 0:
            raise ValueError(f"scan_coverage: max_path_m must be > 0 (or None), got {self.max_path_m}")

    def _integrate(self, ctx: EpisodeContext, obs: Observation, view: int = 1) -> None:
        st = _scan_state(ctx)
        t0 = time.perf_counter()
        reg = st.region
        mask = _region_mask(obs, *(reg.fusion_box() if reg is not None else st.crop))
        st.fusion.integrate(obs.rgb, obs.depth, obs.K, obs.T_world_cam, mask=mask)
        st.integrate_ms.append((time.perf_counter() - t0) * 1e3)
        if reg is None:
            st.volume.integrate(obs.depth, obs.K, obs.T_world_cam)
            return
        st.frames.append((np.asarray(obs.depth, dtype=np.float32).copy(), np.asarray(obs.K, dtype=np.float64).copy(),
                          np.asarray(obs.T_world_cam, dtype=np.float64).copy()))
        pts, _ = st.fusion.point_cloud(reg.fusion_box())
        if reg.grow(pts, view=view):
            st.crop = reg.box()
            st.volume.rebound(st.crop[0] - VOLUME_MARGIN, st.crop[1] + VOLUME_MARGIN)
            for d, K, T in st.frames:
                st.volume.integrate(d, K, T)
        else:
            st.volume.integrate(obs.depth, obs.K, obs.T_world_cam)

    def _eval(self, ctx: EpisodeContext, view: int, step: StepRecord | None = None, move: str = "start") -> dict:
        from lime_sim.recon.metrics import recon_metrics

        st = _scan_state(ctx)
        pts, _ = st.fusion.point_cloud(st.crop)
        m = recon_metrics(pts, st.gt, COVERAGE_TAUS)
        # the runner appends the current step to ctx.steps after the judge: count it here
        done = [*ctx.steps, step] if step is not None else list(ctx.steps)
        cum = done[-1].cum_cost if done else 0.0
        path = float(sum(s.camera_path_m for s in done))
        base = float(sum(base_path_length(s.base_path) for s in done))
        last = done[-1] if done else None
        per_view = {"move": move,
                    "step_camera_path_m": float(last.camera_path_m) if last is not None else 0.0,
                    "step_base_path_m": base_path_length(last.base_path) if last is not None else 0.0}
        spent = self.max_path_m is not None and (path if self.path_of == "camera" else base) >= self.max_path_m - 1e-9
        d = {"view": view, "coverage@1cm": m.coverage[0], "coverage@2cm": m.coverage[1], "accuracy@1cm": m.accuracy[0],
             "accuracy@2cm": m.accuracy[1], "fscore@1cm": m.fscore[0], "fscore@2cm": m.fscore[1],
             "chamfer_l1_m": m.chamfer_l1 if np.isfinite(m.chamfer_l1) else None, "points": m.n_points,
             "cum_cost": cum, "camera_path_m": path, "base_path_m": base, **per_view, "path_spent": bool(spent)}
        st.curve.append(d)
        return d

    def reset(self, ctx: EpisodeContext, obs: Observation) -> dict:
        from lime_sim.recon.fusion import FusionConfig, TSDFFusion, crop_box
        from lime_sim.recon.metrics import instance_gt_points
        from lime_sim.recon.volume import VisibilityVolume

        if ctx.target is None:
            raise ValueError("the scan_coverage judge needs a target object (config.target)")
        inst = ctx.target  # the metric's ground truth; with region="own" nothing else reads it
        region = None
        if self.region == "own":
            from lime_sim.recon.region import seed_region
            from lime_sim.world.assets import ASSETS, category_named

            named = category_named(ctx.config.target or "")  # the words the robot was asked to scan, not the scene
            region = seed_region(obs.depth, obs.K, obs.T_world_cam,
                                 on_floor=named is not None and not ASSETS[named].small)
            side = region.seed_side
            cfg = FusionConfig.for_object(side) if self.voxel_size is None else FusionConfig(voxel_size=self.voxel_size)
            crop = region.box()
        else:
            side = float((inst.aabb[1] - inst.aabb[0]).max())
            cfg = FusionConfig.for_object(side) if self.voxel_size is None else FusionConfig(voxel_size=self.voxel_size)
            crop = crop_box(inst.aabb, margin=max(0.02, 2 * cfg.voxel_size))
        vol = VisibilityVolume(crop[0] - VOLUME_MARGIN, crop[1] + VOLUME_MARGIN, voxel=max(0.01, side / 25))
        ctx.scan = ScanState(TSDFFusion(cfg), vol, instance_gt_points(inst, self.gt_points), crop, region=region)
        ctx.obs_extras["scan_volume"] = vol
        if self.short_moves:  # a robot whose solver has no short moves ignores it
            ctx.robot.prefer_short_moves()
        ctx.scan.bodies[id(ctx.robot)] = ctx.robot.body_posture()
        self._integrate(ctx, obs)
        d = self._eval(ctx, 1)
        return {**d, "success": d["coverage@2cm"] >= self.success_coverage}

    def update(self, ctx: EpisodeContext, obs: Observation, step: StepRecord) -> dict:
        st = _scan_state(ctx)
        body, prev = ctx.robot.body_posture(), st.bodies.get(id(ctx.robot))
        changed = prev is not None and body is not None and not np.allclose(prev, body)
        st.bodies[id(ctx.robot)] = body
        move = move_kind(step, changed)
        self._integrate(ctx, obs, len(ctx.steps) + 2)
        d = self._eval(ctx, len(ctx.steps) + 2, step, move)
        why = stay_reason(step)
        if why is not None:  # a view without motion says why (the curve keeps it too)
            d["stay_reason"] = why
        return {**d, "success": d["coverage@2cm"] >= self.success_coverage}


@STOP_RULES.register("scan")
@dataclass
class ScanStop:
    """The scan's own budget: ``max_steps`` moves (views − 1), the judge's path limit (``path_spent``) or the
    policy's stop signal; ``budget`` (the motion cost) is recorded by the runner but never stops a scan."""

    max_steps: int = SCAN_VIEWS - 1
    budget: float = SCAN_COST_UNBOUNDED
    stop_on_success: bool = False
    honour_policy_stop: bool = True

    def reset(self, ctx: EpisodeContext) -> None:
        pass

    def should_stop(self, ctx: EpisodeContext, step: StepRecord, success_so_far: bool) -> str | None:
        if step.judge.get("path_spent"):
            return "path_budget"
        return common_stop(self, step, success_so_far)


def views_to(curve: list[dict], level: float, key: str = "coverage@2cm") -> dict | None:
    """First point of the coverage curve reaching ``level`` (views, path length, motion cost)."""
    for p in curve:
        if p[key] >= level:
            return {"views": p["view"], "camera_path_m": p["camera_path_m"], "cum_cost": p["cum_cost"]}
    return None


@RECORDERS.register("recon")
@dataclass
class ReconRecorder:
    """Writes the reconstruction and its metrics into ``<episode>/recon/``.

    ``views``: also the cloud fused so far after every step, ``recon/views/cloud_XXX.ply`` (what
    ``lime-sim view`` shows growing).
    """

    picture: bool = True
    views: bool = False

    def reset(self, ctx: EpisodeContext) -> None:
        self.dir = os.path.join(out_dir_of(ctx), "recon")
        os.makedirs(self.dir, exist_ok=True)

    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None:
        from lime_sim.recon.export import write_point_cloud

        st: ScanState | None = ctx.scan
        if not self.views or st is None:
            return
        pts, cols = st.fusion.point_cloud(st.crop)
        write_point_cloud(os.path.join(self.dir, "views", f"cloud_{step.step:03d}.ply"), pts, cols)

    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]:
        from lime_sim.recon.export import write_mesh, write_point_cloud
        from lime_sim.recon.render import point_cloud_png

        st: ScanState | None = ctx.scan
        if st is None:
            return {}
        if ctx.target is None:
            raise ValueError("the scan recorder needs the scanned object (config.target)")
        target = ctx.target
        pts, cols = st.fusion.point_cloud(st.crop)
        out = {"cloud": write_point_cloud(os.path.join(self.dir, "cloud.ply"), pts, cols)}
        v, f, c = st.fusion.mesh(st.crop)
        if len(f):
            out["mesh"] = write_mesh(os.path.join(self.dir, "mesh.ply"), v, f, c)
        write_point_cloud(os.path.join(self.dir, "gt.ply"), st.gt)
        final = st.curve[-1] if st.curve else {}
        summary: dict[str, Any] = {
            "target": target.name, "final": final, "curve": st.curve,
            "to_80": views_to(st.curve, 0.8), "to_90": views_to(st.curve, 0.9),
            "integrate_ms_median": float(np.median(st.integrate_ms)) if st.integrate_ms else None,
            "voxel_size": st.fusion.config.voxel_size,
            # whole scanning steps (policy + selection + planning + motion + capture + fusion); the step
            # records on disk omit timings (determinism), so the distribution is kept here
            "step_ms": _stats([s.timing.get("step_ms") for s in ctx.steps]),
            # what each view's move took: arm / body (stance held), walk, stay
            "moves": {k: sum(1 for p in st.curve[1:] if p.get("move") == k) for k in ("arm", "body", "walk", "stay")},
        }
        stays = [p["stay_reason"] for p in st.curve if p.get("stay_reason")]
        if stays:
            summary["stay_reasons"] = {r: stays.count(r) for r in dict.fromkeys(stays)}
        if st.region is not None:  # the robot's own region: its seed, growth and final box
            summary["region"] = {"kind": "own", **st.region.to_dict()}
        with open(os.path.join(self.dir, "metrics.json"), "w") as fh:
            json.dump(summary, fh, indent=1)
        out["metrics"] = os.path.join(self.dir, "metrics.json")
        if self.picture:
            title = f"{target.name}: {len(pts)} points, coverage@2cm {final.get('coverage@2cm', 0):.0%}"
            out["cloud_png"] = point_cloud_png(os.path.join(self.dir, "cloud.png"), pts, cols, title, gt_points=st.gt)
            out["coverage_png"] = coverage_png(os.path.join(self.dir, "coverage.png"), {"scan": [st.curve]})
        result.metrics.update({
            "coverage@1cm": final.get("coverage@1cm"), "coverage@2cm": final.get("coverage@2cm"),
            "fscore@1cm": final.get("fscore@1cm"), "fscore@2cm": final.get("fscore@2cm"),
            "chamfer_l1_m": final.get("chamfer_l1_m"), "views_to_80": (summary["to_80"] or {}).get("views"),
            "views_to_90": (summary["to_90"] or {}).get("views"), "path_to_80_m": (summary["to_80"] or {}).get("camera_path_m"),
            "path_to_90_m": (summary["to_90"] or {}).get("camera_path_m"),
            "cost_to_80": (summary["to_80"] or {}).get("cum_cost"), "cost_to_90": (summary["to_90"] or {}).get("cum_cost"),
            "views": final.get("view"), "moves": summary["moves"],
        })
        return out


def _stats(xs: list) -> dict:
    """Median, 90th percentile and mean of the non-missing values (all None when there are none)."""
    v = np.asarray([x for x in xs if x is not None], dtype=np.float64)
    if not len(v):
        return {"median": None, "p90": None, "mean": None, "n": 0}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "mean": float(v.mean()), "n": len(v)}


def coverage_png(path: str, curves: dict[str, list[list[dict]]], x: str = "view", key: str = "coverage@2cm") -> str:
    """Coverage against views (or path length), one line per strategy, mean ± std over seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    for name, runs in curves.items():
        if x == "view":
            n = max(len(r) for r in runs)
            xs = np.arange(1, n + 1)
            ys = np.array([[r[min(i, len(r) - 1)][key] for i in range(n)] for r in runs])
            m, s = ys.mean(axis=0), ys.std(axis=0)
            ax.plot(xs, m, marker="o", ms=3, label=name)
            ax.fill_between(xs, m - s, m + s, alpha=0.2)
        else:
            grid = np.linspace(0, max(r[-1].get(x, 0.0) for r in runs) + 1e-6, 50)
            ys = np.array([np.interp(grid, [p.get(x, 0.0) for p in r], [p[key] for p in r]) for r in runs])
            m, s = ys.mean(axis=0), ys.std(axis=0)
            ax.plot(grid, m, label=name)
            ax.fill_between(grid, m - s, m + s, alpha=0.2)
    ax.set_xlabel({"view": "views", "base_path_m": "base path length [m]"}.get(x, "camera path length [m]"))
    ax.set_ylabel(key)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def scan_target(scene: Scene, target_name: str) -> Instance:
    """The scene instance that ``target_name`` names (:meth:`Scene.resolve_name`: the exact name, or words that name
    one object only, "fridge" for "steel fridge"); unknown or ambiguous names raise :class:`UnknownTargetError`."""

    try:
        name = scene.resolve_name(target_name)
    except KeyError as e:
        names = [i.name for i in scene.objects]
        shown = ", ".join(names[:12]) + (f", … ({len(names)} in all)" if len(names) > 12 else "")
        raise UnknownTargetError(f"{e.args[0]} (objects: {shown or 'none'})") from None
    return scene.by_name(name)


def scan_start(scene: Scene, target_name: str, seed: int = 0, distances: tuple[float, ...] = STANCE_DISTANCES,
               embodiment: str = "legged_arm") -> tuple[float, float, float]:
    """A free base pose (x, y, yaw°) facing the target from a comfortable arm's distance.

    The stance keeps ``embodiment``'s footprint (its ``BODY``; the legged robot's by default, the largest, so the
    same stance serves Fetch) clear with a 0.06 m margin on the grid the scan's base planner plans on
    (:func:`scan_planning`'s conservative grid), so the planner starts from a pose it accepts with its margin.

    Raises :class:`NoStanceError` when none of the 16 directions at any of ``distances`` is free.
    """
    inst = scan_target(scene, target_name)
    from lime_sim.planning.grid import planning_occupancy

    c = inst.center
    occ = planning_occupancy(scene, scan_planning())
    rng = np.random.default_rng(seed)
    fp = body_of(embodiment).footprint
    L, W = fp[0] + 0.06, fp[1] + 0.06
    a0 = float(rng.uniform(-np.pi, np.pi))
    for d in distances:
        for k in range(16):
            a = a0 + k * (2 * np.pi / 16)
            x, y = c[0] + d * np.cos(a), c[1] + d * np.sin(a)
            yaw = float(np.arctan2(c[1] - y, c[0] - x))
            # the body centre sits behind the shoulder: keep the footprint clear around it
            bx, by = x - 0.3 * np.cos(yaw), y - 0.3 * np.sin(yaw)
            if occ.footprint_free(bx, by, yaw, L, W):
                return float(bx), float(by), float(np.rad2deg(yaw))
    raise NoStanceError(
        f"no free stance for the robot near {target_name!r} in scene {scene.name!r}: at every one of 16 directions "
        f"{min(distances):.2f}–{max(distances):.2f} m from the object the robot's {L:.2f} × {W:.2f} m footprint "
        "overlaps a wall, furniture or the outside of the scene (choose another target or give the object room)")


#: scanning's LIME keeps its close-ups but never lets one overrule a whole image that sees the target
#: (``LimePolicyConfig.zoom_overrule``; :mod:`lime_sim.policy.zoom`): on the val scans (the three val rooms × 3 seeds,
#: the studio's 4 objects × 5 seeds; own region, 12 views) the overrule changed 12 of 29 scans, 3 for the better and
#: 9 for the worse (val rooms 0.770 against 0.798, studio 0.972 against 0.948, 2026-12-24). A ``zoom_overrule`` in
#: the policy's parameters overrides it.
SCAN_CLOSE_UP_OVERRULE = 0.0


def scan_episode_config(scene: str = "studio", scene_seed: int = 0, target: str = "teddy bear", policy: str = "lime",
                        policy_params: dict | None = None, strategy: str = "novelty", views: int = SCAN_VIEWS, samples: int = 8,
                        intent: str = DEFAULT_SCAN_INTENT, seed: int = 0, embodiment: str = "legged_arm",
                        renderer: str = "auto", gif: bool = True, backend: str = "pybullet", no_stance: str = "raise",
                        replay: bool = False, max_path_m: float | None = None, path_of: str = "camera",
                        short_moves: bool = True, region: str | None = None) -> EpisodeConfig:
    """The EpisodeConfig of one scan (the scanning task is this configuration of the loop).

    ``region``: where the scan region comes from, ``own`` (the robot's own perception) or ``given`` (the target's
    ground-truth box); None: ``given`` for privileged policies (``orbit``, ``nbv``, the oracles), ``own`` for every
    other (:func:`default_region`).

    The scan's budget: ``views`` (the start view included) and, when given, ``max_path_m`` metres of
    ``path_of`` (``camera`` or ``base``) path; the benchmark's motion cost is recorded, never a limit.
    ``short_moves``: the robot reaches a target without walking when its arm (or its body's height and
    pitch) can.

    ``replay``: also record what ``lime-sim view`` replays: every frame with its depth
    (``frames/``) and the growing cloud after every step (``recon/views/``).

    An unknown ``target`` raises :class:`UnknownTargetError`. When no free stance exists near it,
    ``no_stance="raise"`` raises :class:`NoStanceError`; ``"record"`` (multi-episode runs such as a
    comparison) returns a config whose episode fails at once with that message, so the run records
    the failure and goes on with its other episodes.
    """
    from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig, StrategyConfig
    from lime_sim.world.catalog import load_scene

    if no_stance not in ("raise", "record"):
        raise ValueError(f"no_stance must be 'raise' or 'record', got {no_stance!r}")
    region = default_region(policy) if region is None else region
    if region not in REGIONS:
        raise ValueError(f"region must be one of {', '.join(REGIONS)}, got {region!r}")
    sc = load_scene(scene, scene_seed)
    inst = scan_target(sc, target)
    target = inst.name  # the scene's name for it: the config, the intent and the judge read that
    jp: dict = {} if short_moves else {"short_moves": False}
    if region != "given":  # the judge's own default is the given box
        jp["region"] = region
    if max_path_m is not None:
        jp.update(max_path_m=float(max_path_m), path_of=path_of)
    judge = Component(name="scan_coverage", params=jp)
    start_look_at: tuple[float, ...] | None = tuple(float(v) for v in inst.center)
    try:
        x, y, yaw = scan_start(sc, target, seed)
    except NoStanceError as e:
        if no_stance == "raise":
            raise
        # the episode fails while its judge is built, right after the robot is placed: any pose will do
        judge = Component(name="scan_coverage", params={**jp, "setup_error": str(e)})
        x, y, yaw = (*sc.spec.robots[0].pose,) if sc.spec.robots else (float(inst.center[0]), float(inst.center[1]), 0.0)
        start_look_at = None
    recorders = [Component(name="steps"), Component(name="topdown"),
                 Component(name="recon", params={"views": True} if replay else {})]
    if gif:
        recorders.insert(1, Component(name="gif"))
    if replay:
        recorders.append(Component(name="frames", params={"depth": True}))
    params = dict(policy_params or {})
    if policy == "lime":
        params.setdefault("zoom_overrule", SCAN_CLOSE_UP_OVERRULE)
    return EpisodeConfig(
        task="scan", run_seed=seed, scene=scene, scene_seed=scene_seed, embodiment=embodiment,
        start=(x, y, yaw), start_look_at=start_look_at, renderer=renderer, backend=backend,
        policy=Component(name=policy, params=params), n_samples=samples,
        intent=Component(name="fixed", params={"text": intent}), target=target,
        target_standoff_m=max(0.6, 2.2 * float((inst.aabb[1] - inst.aabb[0]).max())),
        judge=judge,
        metrics=[Component(name="path"), Component(name="planning"), Component(name="clearance")],
        stop=StopConfig(name="scan", max_steps=max(1, views - 1), budget=SCAN_COST_UNBOUNDED, stop_on_success=False),
        strategy=StrategyConfig(name=strategy, feasibility=True, max_attempts=4, fallback="then_nearest"),
        recorders=recorders, planning=scan_planning(),
    )


# ------------------------------------------------------------------------------------------------ the task
from lime_sim.tasks.task import TASKS, Outcome, Task  # noqa: E402


@TASKS.register("scan")
@dataclass
class ScanTask(Task):
    """Scanning: the repeated intent, a selection strategy and TSDF fusion; success is the judge's coverage level.

    Gym (``LimeSim-Scan-v0``): the studio's teddy bear, the random policy's samples; the reward of a step is its gain
    in coverage@2cm. ``gt_points``: the ground-truth surface sample the coverage is measured on (the scan command keeps
    the judge's 20000; Gym uses a lighter one)."""

    gt_points: int = 20000

    name = "scan"

    def run_config(self, **options: Any) -> RunConfig:
        from lime_sim.tasks.runs import RunConfig

        cfg = scan_episode_config(**options)
        return RunConfig(task="scan", seed=cfg.run_seed, episodes=1, episode=cfg)

    def gym_episode(self, seed: int, rng: np.random.Generator) -> EpisodeConfig:
        from lime_sim.tasks.config import Component

        cfg = scan_episode_config("studio", 0, "teddy bear", "random", None, "first", SCAN_VIEWS, seed=seed, gif=False)
        return cfg.model_copy(update={"judge": Component(name="scan_coverage", params={"gt_points": self.gt_points})})

    @staticmethod
    def _coverage(ctx: EpisodeContext) -> float:
        st = ctx.scan
        return float(st.curve[-1]["coverage@2cm"]) if st is not None and st.curve else 0.0

    def start_outcome(self, ctx: EpisodeContext, loop: RobotLoop) -> Outcome:
        return Outcome(False, 0.0, {"coverage@2cm": self._coverage(ctx)})

    def step_outcome(self, ctx: EpisodeContext, loop: RobotLoop, k: int, previous: Outcome) -> Outcome:
        cov = self._coverage(ctx)
        return Outcome(bool(loop.first_success is not None), cov - previous.metrics.get("coverage@2cm", 0.0),
                       {"coverage@2cm": cov})

    def outcome(self, record: dict) -> Outcome:
        ok = record.get("status") == "ok"
        m = record.get("metrics") or {}
        keys = ("coverage@2cm", "coverage@1cm", "fscore@2cm", "chamfer_l1_m", "camera_path_m", "base_path_m")
        return Outcome(bool(ok and record.get("success")), float(m.get("coverage@2cm") or 0.0) if ok else 0.0,
                       {k: float(m[k]) for k in keys if isinstance(m.get(k), int | float)})

    def table(self, records: list[dict]) -> dict:
        base = super().table(records)
        outs = [self.outcome(r) for r in records if r.get("status") == "ok"]
        for k in ("coverage@2cm", "camera_path_m", "base_path_m"):
            vals = [o.metrics[k] for o in outs if k in o.metrics]
            if vals:
                base[f"mean_{k}"] = float(np.mean(vals))
        return base
