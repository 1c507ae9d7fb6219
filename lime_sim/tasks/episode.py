"""The one loop: :func:`run_episode` (an :class:`EpisodeConfig` in, an :class:`EpisodeResult` out).

observe → policy proposes n relative targets → the strategy ranks them → for up to
``max_attempts`` candidates: whole-body solve, OMPL plan, independent re-check → follow the path
(rendering preview frames at a stride) → observe → charge the budget → judge, metrics, recorders →
stop rule. A planning failure is recorded and the next candidate tried; when none works the robot
stays put for that step. An unexpected exception ends the episode with ``status='error'`` and the
traceback, never the run.

Determinism: one ``numpy.random.Generator`` per episode from ``(run_seed, episode_id)``; OMPL is
re-seeded from it before every plan. One backend per process is reused across episodes (its scene
reloaded when it changes), so serial runs and worker processes render with the same renderer.
"""

from __future__ import annotations

import itertools
import os
import time
import traceback
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from lime_sim.embodiment.base import body_of
from lime_sim.tasks import components as C
from lime_sim.tasks.budget import BudgetMeter
from lime_sim.tasks.config import EpisodeConfig
from lime_sim.tasks.recorders import RECORDERS
from lime_sim.tasks.records import EpisodeResult, StepRecord
from lime_sim.tasks.task import task_for
from lime_sim.tasks.worker import Worker

if TYPE_CHECKING:
    from lime_sim.embodiment.base import Embodiment
    from lime_sim.geometry.camera import Intrinsics


def episode_rng(run_seed: int, episode_id: int) -> np.random.Generator:
    """The episode's generator: a function of the run seed and the episode id only."""
    return np.random.default_rng(np.random.SeedSequence([int(run_seed), int(episode_id), 0x11AE]))


def setup_episode(cfg: EpisodeConfig, worker: Worker | None = None) -> C.EpisodeContext:
    """Scene, backend (the worker's, reused between episodes), robot at its start, generator: the episode's context."""
    from lime_sim.embodiment import make_robot
    from lime_sim.geometry.camera import Intrinsics

    scene, be = (worker or Worker.default()).load(cfg)
    if cfg.start is not None:
        x, y, yaw_deg = cfg.start
    else:
        x, y, yaw_deg = scene.spawn(cfg.robot_index).pose  # out of range: a SceneError, never the last spawn
    intr = Intrinsics.from_focal(cfg.camera.width, cfg.camera.height, cfg.camera.f)
    kw: dict[str, object] = {"intrinsics": intr}
    if body_of(cfg.embodiment).has("base"):  # a body on the floor: its instance index, the grid its stances are on
        kw["index"] = cfg.robot_index
        if cfg.planning.grid != "centre":  # the solver checks stances on the base planner's grid
            from lime_sim.planning.grid import planning_occupancy

            kw["occupancy"] = planning_occupancy(scene, cfg.planning)
    elif cfg.start_height is not None:
        kw["height"] = cfg.start_height
    robot = make_robot(cfg.embodiment, be, scene, float(x), float(y), float(np.deg2rad(yaw_deg)), **kw)
    _aim_start(robot, cfg)
    robot.clear_start()  # a spawn whose arm reaches into the scene would never move: the legged robot draws it back
    target = scene.by_name(cfg.target) if cfg.target else None
    task = task_for(cfg)  # the episode's task: its judge, its state, its verdict on every step
    return C.EpisodeContext(cfg, scene, be, cast(C.LoopRobot, robot), episode_rng(cfg.run_seed, cfg.episode_id),
                            target=target, out_dir=cfg.out_dir, start_base=(float(x), float(y), float(np.deg2rad(yaw_deg))),
                            task=task, task_state=task.new_state(cfg))


def _aim_start(robot: Embodiment, cfg: EpisodeConfig) -> None:
    """Apply ``start_T_world_cam`` / ``start_look_at``: set directly (free camera) or solved for (robots)."""
    from lime_sim.geometry.se3 import look_at

    T = None
    if cfg.start_T_world_cam is not None:
        T = np.asarray(cfg.start_T_world_cam, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError("start_T_world_cam must be a finite 4×4 matrix")
    elif cfg.start_look_at is not None:
        T = look_at(robot.camera_pose()[:3, 3], np.asarray(cfg.start_look_at, dtype=np.float64))
    if T is None:
        return
    robot.place_camera(T)


def teardown(ctx: C.EpisodeContext) -> None:
    """Remove the episode's robot from the backend (nothing when it loaded no body)."""
    h = ctx.robot.handle
    if h is not None:
        ctx.backend.remove_robot(h)


def _base_pose(robot: Embodiment) -> tuple[float, float, float] | None:
    """(x, y, yaw) of a robot's base; None for an embodiment without one."""
    if body_of(robot).has("base"):
        state = robot.state
        return (float(state.x), float(state.y), float(state.yaw))
    return None


def _preview_intr(cfg: EpisodeConfig) -> Intrinsics:
    from lime_sim.geometry.camera import Intrinsics

    w = cfg.camera.preview_width
    h = max(1, round(cfg.camera.height * w / cfg.camera.width))
    return Intrinsics.from_focal(w, h, cfg.camera.f * w / cfg.camera.width)


def _camera_path(robot: Embodiment, states: Sequence[Any], T0: np.ndarray) -> tuple[np.ndarray, float]:
    """Camera centres along the path, the start first, ((k + 1, 3)), and the path's length."""
    prev, total = T0[:3, 3], 0.0
    pts = [prev]
    for s in states:
        p = robot.camera_pose(s)[:3, 3]
        total += float(np.linalg.norm(p - prev))
        prev = p
        pts.append(p)
    return np.asarray(pts, dtype=np.float64), total


class RobotLoop:
    """One robot's loop, split into ``start`` / ``step`` / ``finish`` so that several robots can share a scene.

    :func:`run_episode` drives one loop to its stop; the multi-robot episode
    (:mod:`lime_sim.tasks.multi`) drives several in turn inside one backend. Both go through this one
    step body: there is no second copy of the loop. (Refactored out of ``run_episode`` unchanged:
    same order of plug-in construction, generator draws and records.)
    """

    def __init__(self, cfg: EpisodeConfig, ctx: C.EpisodeContext, res: EpisodeResult, progress: bool = False,
                 worker: Worker | None = None) -> None:
        from lime_sim.selection import make_strategy

        self.cfg, self.ctx, self.res = cfg, ctx, res
        robot = ctx.robot
        self.policy = (worker or Worker.default()).policy(cfg.policy)  # built once per process
        self.intents = C.build(C.INTENTS, cfg.intent.name, cfg.intent.params)
        self.judge = ctx.task.judge(cfg)  # the task owns its judge
        self.metrics = {m.name: C.build(C.METRICS, m.name, m.params) for m in cfg.metrics}
        st = cfg.stop
        self.stop = C.build(C.STOP_RULES, st.name, {"max_steps": st.max_steps, "budget": st.budget,
                                                    "stop_on_success": st.stop_on_success, "honour_policy_stop": st.honour_policy_stop})
        sc = cfg.strategy
        from lime_sim.tasks.planning_bridge import clear_of_others

        # in a multi-robot scene a goal stance inside another robot is no more feasible than one inside a wall
        self.strategy = make_strategy(sc.name, feasibility=sc.feasibility,
                                      solve=lambda T: clear_of_others(ctx, robot.solve(T, hint=robot.state), cfg.planning),
                                      fallback=sc.fallback, limit=sc.max_attempts, **sc.params)
        self.progress = progress
        self.done = False

    def start(self) -> None:
        """Observe the start view; reset the intent source, recorders, judge, metrics and stop rule."""
        cfg, ctx, res = self.cfg, self.ctx, self.res
        st = cfg.stop
        self.intents.reset(ctx)
        obs = ctx.robot.observe(ctx.extras())
        ctx.visited.append(obs.T_world_cam.copy())
        ctx.start_rgb = obs.rgb
        ctx.start_depth = obs.depth
        self.recorders = []
        if cfg.out_dir:
            os.makedirs(cfg.out_dir, exist_ok=True)
            self.recorders = [C.build(RECORDERS, r.name, r.params) for r in cfg.recorders]
            for r in self.recorders:
                r.reset(ctx)
        res.judge["start"] = self.judge.reset(ctx, obs)
        obs.extras = ctx.extras()  # what the judge published at reset (e.g. the scan volume)
        for m in self.metrics.values():
            m.reset(ctx)
        self.stop.reset(ctx)
        self.meter = BudgetMeter(st.budget)
        self.prev_intr = _preview_intr(cfg)
        self.first_success: int | None = None
        self.ca_ok_prefix = bool(ctx.scene.clearance(obs.T_world_cam[:3, 3][None])[0] >= cfg.ca_clearance_m)
        self.ca_success = False
        self.obs = obs
        self.bar = None
        if self.progress:
            from tqdm import tqdm

            self.bar = tqdm(total=st.max_steps, desc=f"episode {cfg.episode_id}", leave=False, unit="step")
        res.stopped_by = "max_steps"

    def step(self, k: int) -> str | None:
        """Step ``k`` (1-based) of the loop; returns why the loop stops after it, or None.

        The stages in order: propose (intent, policy), choose (the strategy ranks), plan (solve and
        plan the candidates in turn), move (teleport, stay, or follow the path), judge (observe,
        budget, task verdict, metrics), record (recorders, timings, stop rule)."""
        t_step = time.perf_counter()
        tm: dict[str, float] = {}
        rec, T_ws, prop_info = self._propose(k, tm)
        choices, choices_iter, first_solve_ms = self._choose(rec, T_ws, prop_info, tm)
        done = self._plan(rec, choices_iter, first_solve_ms, tm)
        path_frames, render_ms = self._move(rec, choices, done, tm)
        obs = self._judge(k, rec, render_ms, tm)
        return self._record(rec, obs, path_frames, t_step, tm)

    def _feasible(self) -> Any:
        """The strategy when it filters candidates by solving them (never under teleport), else None."""
        from lime_sim.selection import Feasible

        return self.strategy if self.cfg.motion != "teleport" and isinstance(self.strategy, Feasible) else None

    def _propose(self, k: int, tm: dict[str, float]) -> tuple[StepRecord, np.ndarray, dict]:
        """The step's intent and the policy's proposal: the step record so far, the world targets, the proposal's info."""
        ctx, res, obs = self.ctx, self.res, self.obs
        text = self.intents.intent(ctx, k)
        if not res.intent:
            res.intent = text
        t0 = time.perf_counter()
        prop = self.policy.propose(obs, text, self.cfg.n_samples, ctx.rng)
        tm["policy_ms"] = (time.perf_counter() - t0) * 1e3
        T_wc = obs.T_world_cam.copy()
        T_ws = T_wc[None] @ prop.T_cam_target
        rec = StepRecord(k, text, prop.gain_text, T_wc, T_wc, prop.T_cam_target, T_ws, policy_stop=bool(prop.stop))
        return rec, T_ws, prop.info

    def _choose(self, rec: StepRecord, T_ws: np.ndarray, prop_info: dict,
                tm: dict[str, float]) -> tuple[list, Iterable, float]:
        """Rank the targets: the ranking's head, the candidates the planner may try (in order; a feasibility
        filter solves each when asked for it) and the ms the filter spent solving so far."""
        from lime_sim.selection import SelectionContext

        ctx, strategy = self.ctx, self.strategy
        t0 = time.perf_counter()
        sel_ctx = SelectionContext(rec.T_world_cam_before, list(ctx.visited), ctx.rng, dict(ctx.obs_extras), dict(prop_info),
                                   depth=self.obs.depth, intrinsics=self.obs.intrinsics)
        feas = self._feasible()
        if feas is not None:  # the feasibility filter solves each candidate when the loop below asks for it (same order)
            choices_lazy = feas.iter_rank(T_ws, sel_ctx)
            choices = list(itertools.islice(choices_lazy, 1))  # the inner ranking and the first feasible one
        else:
            choices = strategy.rank(T_ws, sel_ctx)
        first_solve_ms = float(getattr(strategy, "last_solve_ms", 0.0))  # the feasibility filter's solves
        tm["select_ms"] = (time.perf_counter() - t0) * 1e3 - first_solve_ms
        choices_iter: Iterable
        if self.cfg.motion == "teleport":  # the renderer applies the chosen motion as is: nothing to plan
            choices_iter = []
        elif feas is not None:
            choices_iter = itertools.chain(choices, itertools.islice(choices_lazy, self.cfg.strategy.max_attempts - 1))
        else:
            choices_iter = choices[: self.cfg.strategy.max_attempts]
        return choices, choices_iter, first_solve_ms

    def _plan(self, rec: StepRecord, choices_iter: Iterable, first_solve_ms: float,
              tm: dict[str, float]) -> tuple[Any, Any, Any] | None:
        """Solve and plan the candidates in turn; the first that plans: (choice, solution, motion plan), else None."""
        from lime_sim.tasks.planning_bridge import plan_to

        ctx = self.ctx
        solve_ms = first_solve_ms
        plan_ms = recheck_ms = 0.0
        done = None
        for choice in choices_iter:
            attempt, mp, sol, dt_solve = plan_to(ctx, choice, self.cfg, int(ctx.rng.integers(2**31 - 1)))
            solve_ms += dt_solve
            rec.attempts.append(attempt)
            if mp is not None:
                plan_ms += mp.plan_ms
                recheck_ms += mp.recheck_ms
            if mp is not None and mp.ok:
                done = (choice, sol, mp)
                break
        feas = self._feasible()
        if feas is not None:  # the filter's solves made while the loop asked for candidates
            solve_ms += float(feas.last_solve_ms) - first_solve_ms
        tm["solve_ms"] = solve_ms
        tm["plan_ms"] = plan_ms
        tm["recheck_ms"] = recheck_ms
        return done

    def _move(self, rec: StepRecord, choices: list, done: tuple[Any, Any, Any] | None,
              tm: dict[str, float]) -> tuple[list[np.ndarray], float]:
        """Teleport to the first choice, stay put, or follow the planned path; the preview frames and their render ms."""
        if self.cfg.motion == "teleport":
            # the paper's renderer-only protocol: the renderer applies the chosen motion as is
            if choices:
                ch = choices[0]
                self.ctx.robot.set_state(ch.T_world_target)
                rec.chosen_index, rec.chosen_reason = ch.index, ch.reason
                rec.T_world_target = ch.T_world_target
                rec.T_world_reached = ch.T_world_target
                rec.planner_status = "teleport"
                rec.moved = True
            return [], 0.0
        if done is None:
            rec.planner_status = "no_candidate" if not choices else rec.attempts[-1]["plan"].get("status", "failed")
            rec.chosen_reason = "no candidate could be planned: stayed" if choices else "no feasible candidate: stayed"
            return [], 0.0
        return self._follow(rec, *done, tm)

    def _follow(self, rec: StepRecord, choice: Any, sol: Any, mp: Any,
                tm: dict[str, float]) -> tuple[list[np.ndarray], float]:
        """Follow the planned path (preview frames at the render stride) and come to rest at the solution."""
        cfg, ctx = self.cfg, self.ctx
        robot = ctx.robot
        render_ms = 0.0
        path_frames: list[np.ndarray] = []
        rec.chosen_index, rec.chosen_reason = choice.index, choice.reason
        rec.T_world_target = choice.T_world_target
        rec.T_world_reached = sol.T_world_cam
        rec.clipped = not sol.reachable
        rec.planner_status = "ok"
        rec.base_path = mp.base_path
        t0 = time.perf_counter()
        rec.camera_path, rec.camera_path_m = _camera_path(robot, mp.states, rec.T_world_cam_before)
        on_waypoint = ctx.on_waypoint  # multi-robot: the team's overlap monitor
        gif = "gif" in {r.name for r in cfg.recorders} and bool(cfg.out_dir)
        stride = cfg.render_stride
        if stride and cfg.preview_frames_per_step:  # a long path gets at most that many preview frames
            stride = max(stride, -(-len(mp.states) // cfg.preview_frames_per_step))
        for i, s in enumerate(mp.states):
            robot.set_state(s)
            if on_waypoint is not None:
                on_waypoint(ctx, s)
            if stride and i % stride == stride - 1 and gif:
                t1 = time.perf_counter()
                path_frames.append(ctx.backend.render(self.prev_intr, robot.camera_pose()).rgb)
                render_ms += (time.perf_counter() - t1) * 1e3
        final = sol.state
        if body_of(robot).has("gait"):  # the gait comes to rest at the goal
            final = final.copy()
            final.phase = mp.states[-1].phase if mp.states else final.phase
            final.stride = 0.0
        robot.set_state(final)
        rec.moved = True
        tm["execute_ms"] = (time.perf_counter() - t0) * 1e3 - render_ms
        return path_frames, render_ms

    def _judge(self, k: int, rec: StepRecord, render_ms: float, tm: dict[str, float]) -> Any:
        """Observe after the move, charge the budget, let the judge and the task decide, update the metrics."""
        cfg, ctx = self.cfg, self.ctx
        robot = ctx.robot
        T_wc = rec.T_world_cam_before  # the pose the step started from
        t0 = time.perf_counter()
        obs = robot.observe(ctx.extras())
        self.obs = obs
        render_ms += (time.perf_counter() - t0) * 1e3
        tm["render_ms"] = render_ms
        rec.T_world_cam = obs.T_world_cam.copy()
        rec.base_xy_yaw = _base_pose(robot)
        rec.cost, rec.cum_cost, rec.eligible = self.meter.charge(T_wc, rec.T_world_cam)
        rec.clearance_m = float(ctx.scene.clearance(rec.T_world_cam[:3, 3][None])[0])
        ctx.visited.append(rec.T_world_cam.copy())
        rec.judge = self.judge.update(ctx, obs, rec)
        rec.success = ctx.task.step_success(ctx, rec)  # the task decides, from its judge's verdict
        if self.first_success is None:
            self.ca_ok_prefix = self.ca_ok_prefix and rec.clearance_m >= cfg.ca_clearance_m
            if rec.success:
                self.first_success = k
                self.ca_success = self.ca_ok_prefix
        for m in self.metrics.values():
            m.update(ctx, rec)
        ctx.steps.append(rec)
        return obs

    def _record(self, rec: StepRecord, obs: Any, path_frames: list[np.ndarray], t_step: float,
                tm: dict[str, float]) -> str | None:
        """The recorders, the step's timings, the progress bar and the stop rule."""
        ctx, res = self.ctx, self.res
        t0 = time.perf_counter()
        # the stop rule first, so that what it looked at (``rec.stop_look``) is in the step's record
        why = self.stop.should_stop(ctx, rec, self.first_success is not None)
        tm["stop_ms"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        for r in self.recorders:
            r.on_step(ctx, rec, obs, path_frames)
        tm["record_ms"] = (time.perf_counter() - t0) * 1e3
        tm["step_ms"] = (time.perf_counter() - t_step) * 1e3
        # the runner's own cost: selection, bookkeeping, budget, clearance, judge, metrics (execution
        # in the backend, rendering, policy, solving, planning, the stop rule and recorders are timed separately)
        tm["overhead_ms"] = tm["step_ms"] - tm["policy_ms"] - tm["render_ms"] - tm["solve_ms"] - tm["plan_ms"] \
            - tm["recheck_ms"] - tm["stop_ms"] - tm["record_ms"] - tm.get("execute_ms", 0.0)
        rec.timing = tm
        if self.bar is not None:
            self.bar.update(1)
        if why is not None:
            res.stopped_by = why
            self.done = True
        return why

    def finish(self) -> EpisodeResult:
        """Fill the result: counts, success, metrics, final verdict, timings, artefacts."""
        ctx, res = self.ctx, self.res
        if self.bar is not None:
            self.bar.close()
        res.steps = len(ctx.steps)
        res.cost = self.meter.spent
        res.success = self.first_success is not None
        res.success_step = self.first_success
        res.ca_success = bool(self.ca_success)
        for m in self.metrics.values():
            res.metrics.update(m.value())
        res.judge["final"] = ctx.steps[-1].judge if ctx.steps else {}
        res.timing = _episode_timing(ctx.steps)
        for r in self.recorders:
            res.artefacts.update(r.finish(ctx, res))
        return res


def new_result(cfg: EpisodeConfig) -> EpisodeResult:
    return EpisodeResult(cfg.episode_id, cfg.task, cfg.scene, cfg.scene_seed, cfg.policy.name, cfg.strategy.name,
                         "", status="ok")


def run_episode(cfg: EpisodeConfig | dict, progress: bool = False, worker: Worker | None = None) -> EpisodeResult:
    """Run one episode of the loop; a pure function of ``cfg`` (timings aside).

    ``worker`` keeps the backend, scenes and policies between episodes (default: the process's
    :meth:`Worker.default`)."""
    cfg = EpisodeConfig.model_validate(cfg)
    t_ep = time.perf_counter()
    res = new_result(cfg)
    ctx = None
    worker = worker or Worker.default()
    try:
        ctx = setup_episode(cfg, worker)
        loop = RobotLoop(cfg, ctx, res, progress, worker)
        loop.start()
        for k in range(1, cfg.stop.max_steps + 1):
            if loop.step(k) is not None:
                break
        loop.finish()
    except Exception as e:  # an episode never takes the run down with it
        res.status = "error"
        res.error = f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=8)}"
    finally:
        if ctx is not None:
            teardown(ctx)
    res.timing["episode_ms"] = (time.perf_counter() - t_ep) * 1e3
    return res


def _episode_timing(steps: list[StepRecord]) -> dict[str, float]:
    out: dict[str, float] = {}
    if not steps:
        return out
    for key in steps[0].timing:
        out[f"mean_{key}"] = float(np.mean([s.timing.get(key, 0.0) for s in steps]))
    return out


__all__ = ["RobotLoop", "Worker", "episode_rng", "new_result", "run_episode", "setup_episode"]
