"""Several robots in one scene, each running its own loop, planners treating the others as obstacles.

A team episode (:class:`TeamConfig`: one :class:`~lime_sim.tasks.config.EpisodeConfig` per robot,
same scene) sets every robot up in the one backend of the process (robot k gets instance id
10000 + k), then runs **rounds**: in each round every robot that has not stopped takes one step of
:class:`~lime_sim.tasks.episode.RobotLoop` — the same step body as a single-robot episode. Before a
robot plans, it releases its previous reservation; its base planner then sees the other robots'
current footprints (grown to cover an arm reaching out) and their reserved swept paths as obstacles
(:mod:`lime_sim.planning.obstacles`: time-agnostic reservation, so the robots would not meet even
if they executed concurrently). After the step it reserves the path it walked. The whole-body goal
solver and the arm planner see the other robots directly through the backend's contacts.

Cooperative scanning: the robots share one ``visited`` list (so ``novelty`` scores every robot's
samples against every view the team has taken) and one TSDF (judge ``team_scan_coverage``), so the
coverage curve is the team's.

Embodiments may differ: a ``free_camera`` member has no footprint; it keeps out of the robots'
rectangles below their tops (:data:`~lime_sim.planning.obstacles.ROBOT_TOP_M`) and is a 0.3 m box
obstacle for them while it is that low. It reserves no path (it moves only on its own turn), so
the concurrent-execution argument of the reservations covers the footprinted robots only.

Safety is monitored, not assumed: at every executed waypoint the moving robot's footprint is tested
against the others' (separating axes) and, every few waypoints and after each step, the backend is
asked for robot–robot contacts. ``team.overlaps`` and ``team.robot_contacts`` must be 0.
"""

from __future__ import annotations

import os
import time
import traceback
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from lime_sim.embodiment.base import BodySpec, body_of
from lime_sim.planning.obstacles import RobotObstacles, oriented_rect, rects_overlap, swept_rects
from lime_sim.tasks.components import JUDGES
from lime_sim.tasks.config import Component, EpisodeConfig
from lime_sim.tasks.scan import ScanCoverage

if TYPE_CHECKING:
    from lime_sim.observation import Observation
    from lime_sim.tasks.components import EpisodeContext, LoopRobot
    from lime_sim.tasks.episode import RobotLoop
    from lime_sim.tasks.records import EpisodeResult, StepRecord
    from lime_sim.tasks.worker import Worker
    from lime_sim.world.scene import Scene

ROBOT_COLOURS = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


class TeamConfig(BaseModel):
    """A multi-robot episode: one EpisodeConfig per robot (same scene, run seed and episode id)."""

    model_config = ConfigDict(extra="forbid")

    task: str = "team"
    robots: list[EpisodeConfig] = Field(min_length=1)
    #: a robot that stops itself (navigation's own stop) tells the others where its pointer and depth put the target
    #: (``obs_extras["team_sighting"]``, read by ``explore_then_mean`` and its kin); a team mission's walks set it
    share_sightings: bool = False
    rounds: int | None = Field(None, ge=1, description="Rounds (each robot one step); default: the largest max_steps.")
    shared_visited: bool = Field(True, description="One visited-view memory for the team (novelty spreads the team).")
    reserve_paths: bool = Field(True, description="Other robots' last committed swept paths are obstacles too.")
    robot_gap_m: float = Field(0.05, ge=0, description="Gap kept between robots' footprints by the planners.")
    monitor_every: int = Field(4, ge=1, description="Backend robot–robot contact check every k executed waypoints.")
    out_dir: str | None = None

    @model_validator(mode="after")
    def _same_scene(self) -> TeamConfig:
        r0 = self.robots[0]
        for c in self.robots[1:]:
            if (c.scene, c.scene_seed) != (r0.scene, r0.scene_seed):
                raise ValueError("all robots of a team must share one scene (scene, scene_seed)")
            if (c.backend, c.renderer) != (r0.backend, r0.renderer):
                raise ValueError("all robots of a team must share one backend and renderer (they live in one world)")
        return self


def team_rng(run_seed: int, episode_id: int, k: int) -> np.random.Generator:
    """Robot k's generator (robot 0 uses the single-episode generator, so a one-robot team equals run_episode)."""
    from lime_sim.tasks.episode import episode_rng

    if k == 0:
        return episode_rng(run_seed, episode_id)
    return np.random.default_rng(np.random.SeedSequence([int(run_seed), int(episode_id), 0x11AE, int(k)]))


def robot_rect(robot: LoopRobot, state: Any = None, reach: bool = True) -> np.ndarray | None:
    """The robot's floor rectangle (cx, cy, yaw, hl, hw); with ``reach`` grown to cover the hand camera."""
    if not body_of(robot).has("base"):
        # a free camera: a 0.3 m "drone" box around it while it is low enough to meet the robots
        from lime_sim.planning.obstacles import ROBOT_TOP_M

        T = np.asarray(robot.state if state is None else state)
        if T[2, 3] >= ROBOT_TOP_M:
            return None
        return oriented_rect(float(T[0, 3]), float(T[1, 3]), 0.0, -0.15, 0.15, -0.15, 0.15)
    s = robot.state if state is None else state
    L, W = robot.footprint
    x_lo, x_hi, y_lo, y_hi = -L / 2, L / 2, -W / 2, W / 2
    if reach:
        p = robot.camera_pose(s)[:3, 3]
        c, sn = np.cos(s.yaw), np.sin(s.yaw)
        dx, dy = p[0] - s.x, p[1] - s.y
        u, v = c * dx + sn * dy, -sn * dx + c * dy
        x_lo, x_hi = min(x_lo, u - 0.12), max(x_hi, u + 0.12)
        y_lo, y_hi = min(y_lo, v - 0.12), max(y_hi, v + 0.12)
    return oriented_rect(s.x, s.y, s.yaw, x_lo, x_hi, y_lo, y_hi)


def escapable(rects: np.ndarray, here: np.ndarray, gap: float) -> np.ndarray:
    """The rectangles (N, 5) of ``rects`` that do not overlap ``here`` (5,) once grown by ``gap``.

    A robot whose footprint already lies in another robot's reserved path (or arm's reach) could not plan at all
    (``invalid_start``) until that robot moved; those rectangles are dropped from its obstacles so that it can walk
    out of them. Rectangles it does not touch stay."""
    R = np.asarray(rects, dtype=np.float64).reshape(-1, 5)
    if not len(R):
        return R
    grown = R.copy()
    grown[:, 3:] += gap
    return R[~rects_overlap(np.asarray(here, dtype=np.float64), grown)]


class Team:
    """Current rectangles, reservations and the safety monitor of a team episode."""

    def __init__(self, cfg: TeamConfig) -> None:
        self.cfg = cfg
        self.ctxs: list[EpisodeContext] = []
        self.reserved: list[np.ndarray] = []
        self.overlaps = 0
        self.contacts = 0
        self.waypoints = 0
        self.shared: dict[str, Any] = {}
        self.waits = [0] * len(cfg.robots)

    def add(self, ctx: EpisodeContext) -> None:
        self.ctxs.append(ctx)
        self.reserved.append(np.zeros((0, 5)))

    def obstacles_for(self, k: int) -> RobotObstacles:
        """The other robots as robot k's base planner sees them: each one's rectangle grown to its hand camera and
        its reserved path, less what robot k already stands in (:func:`escapable`): a planner cannot start inside
        an obstacle. The whole-body checks still see the other robots' bodies through the backend."""
        here = robot_rect(self.ctxs[k].robot, reach=False)
        gap = self.cfg.robot_gap_m
        rects = []
        for j, c in enumerate(self.ctxs):
            if j == k:
                continue
            r = robot_rect(c.robot)
            if r is not None and here is not None and not len(escapable(r[None], here, gap)):
                r = robot_rect(c.robot, reach=False)  # k stands where j's arm could reach: j's body alone is the obstacle
            if r is not None:
                rects.append(r[None])
            if self.cfg.reserve_paths and len(self.reserved[j]):
                rects.append(self.reserved[j] if here is None else escapable(self.reserved[j], here, gap))
        return RobotObstacles(np.concatenate(rects) if rects else np.zeros((0, 5)), margin=gap)

    def release(self, k: int) -> None:
        self.reserved[k] = np.zeros((0, 5))

    def reserve(self, k: int, step: StepRecord) -> None:
        """Robot k commits to the path it just walked (swept footprint plus its goal stance with the arm out)."""
        robot = self.ctxs[k].robot
        if not body_of(robot).has("base"):
            return  # a free camera reserves nothing: its current box is an obstacle, and it moves only on its turn
        parts = []
        bp = np.asarray(step.base_path)
        if len(bp) > 1:
            parts.append(swept_rects(bp, *robot.footprint))
        here = robot_rect(robot)
        assert here is not None
        parts.append(here[None])
        self.reserved[k] = np.concatenate(parts)

    def _ids(self, k: int) -> set[int]:
        ctx = self.ctxs[k]
        return {i.id for i in ctx.scene.instances}

    def monitor(self, ctx: EpisodeContext, state: Any) -> None:
        """Called at every executed waypoint of the moving robot: footprint overlaps and robot–robot contacts."""
        k = next(i for i, c in enumerate(self.ctxs) if c is ctx)
        self.waypoints += 1
        mine = robot_rect(ctx.robot, state, reach=False)
        if mine is None:
            return
        others = [r for j, c in enumerate(self.ctxs) if j != k and (r := robot_rect(c.robot, reach=False)) is not None]
        if others and rects_overlap(mine, np.stack(others)).any():
            self.overlaps += 1
        if self.waypoints % self.cfg.monitor_every == 0:
            self.contacts += self.robot_contacts(k)

    def robot_contacts(self, k: int) -> int:
        ctx = self.ctxs[k]
        h = ctx.robot.handle
        if h is None or len(self.ctxs) < 2:
            return 0
        hits = ctx.backend.robot_contacts(h, 0.0, None, exclude_ids=self._ids(k))
        return int(len(hits) > 0)


@JUDGES.register("team_scan_coverage")
class TeamScanCoverage(ScanCoverage):
    """``scan_coverage`` with one TSDF for the whole team (ctx.team['scan']); alone it is ``scan_coverage``."""

    def reset(self, ctx: EpisodeContext, obs: Observation) -> dict:
        team = ctx.team
        if team is None or "scan" not in team:
            out = super().reset(ctx, obs)
            if team is not None:
                team["scan"] = ctx.scan
            return out
        ctx.scan = team["scan"]
        ctx.obs_extras["scan_volume"] = team["scan"].volume
        self._integrate(ctx, obs)
        d = self._eval(ctx, 1)
        return {**d, "success": d["coverage@2cm"] >= self.success_coverage}


def run_team(cfg: TeamConfig | dict, worker: Worker | None = None) -> dict:
    """Run a team episode; returns ``{"robots": [EpisodeResult dicts], "team": {...}, "curve": [...]}``.

    ``worker``: the :class:`~lime_sim.tasks.worker.Worker` whose backend, scenes and policies the robots share
    (default: the process's)."""
    from lime_sim.tasks.episode import new_result, teardown
    from lime_sim.tasks.runs import format_what_runs, what_episodes_run
    from lime_sim.tasks.worker import Worker

    if isinstance(cfg, dict):
        cfg = TeamConfig.model_validate(cfg)
    for line in format_what_runs(what_episodes_run(list(cfg.robots))):
        print(f"[team] {line}", flush=True)
    worker = worker or Worker.default()
    cfg = TeamConfig.model_validate(cfg)
    if cfg.out_dir:
        check_team_out(cfg.out_dir)
        write_team_config(cfg.out_dir, cfg)
    t0 = time.perf_counter()
    cfgs = _robot_configs(cfg)
    team = Team(cfg)
    results = [new_result(c) for c in cfgs]
    shared_visited: list[np.ndarray] = []
    curve: list[dict] = []
    status, error = "ok", None
    try:
        loops = _start_team(cfg, cfgs, team, results, shared_visited, worker)
        _team_rounds(cfg, cfgs, team, loops, curve)
        for lp in loops:
            lp.finish()
    except Exception as e:  # like an episode: a team run records its error (in every robot's result too)
        status, error = "error", f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=8)}"
        for res_k in results:
            res_k.status, res_k.error = "error", error
    finally:
        art = None
        if cfg.out_dir and team.ctxs and status == "ok":
            os.makedirs(cfg.out_dir, exist_ok=True)
            art = team_topdown(os.path.join(cfg.out_dir, "team_topdown.png"), team.ctxs, cfgs, curve)
        for ctx in team.ctxs:
            teardown(ctx)
    summary = {
        "robots": len(cfgs), "status": status, "error": error, "overlaps": team.overlaps, "robot_contacts": team.contacts,
        "waypoints_checked": team.waypoints, "steps_without_motion": team.waits,
        "success_any": any(r.success for r in results), "success_all": all(r.success for r in results),
        "views": len(shared_visited) if cfg.shared_visited else sum(len(c.visited) for c in team.ctxs),
        "final": curve[-1] if curve else {}, "episode_ms": (time.perf_counter() - t0) * 1e3,
    }
    if cfg.share_sightings:
        summary["sighting"] = team.shared.get("sighting")  # the sighting the team shared (None: nobody stopped on one)
    if art:
        summary["topdown"] = art
    out = {"robots": [r.to_dict() for r in results], "team": summary, "curve": curve}
    if cfg.out_dir:
        _write_team_run(cfg, out)
    return out


def _robot_configs(cfg: TeamConfig) -> list[EpisodeConfig]:
    """Each robot's episode config: its instance index and, with a run folder, its own ``robotK`` folder."""
    cfgs = []
    for k, c in enumerate(cfg.robots):
        upd: dict[str, Any] = {"robot_index": k}
        if cfg.out_dir:
            upd["out_dir"] = os.path.join(cfg.out_dir, f"robot{k}")
        cfgs.append(c.model_copy(update=upd))
    return cfgs


def _start_team(cfg: TeamConfig, cfgs: list[EpisodeConfig], team: Team, results: list[EpisodeResult],
                shared_visited: list[np.ndarray], worker: Worker) -> list[RobotLoop]:
    """Set every robot's episode up in the one scene (its own generator, the team's obstacles, overlap monitor and
    shared state, the shared views when asked), then start each robot's loop; returns the loops."""
    from lime_sim.tasks.episode import RobotLoop, setup_episode

    for k, c in enumerate(cfgs):
        ctx = setup_episode(c, worker)
        ctx.rng = team_rng(c.run_seed, c.episode_id, k)
        if cfg.shared_visited:
            ctx.visited = shared_visited
        ctx.team = team.shared
        ctx.obstacles = lambda k=k: team.obstacles_for(k)
        ctx.on_waypoint = team.monitor
        team.add(ctx)
    loops: list[RobotLoop] = []
    for k, c in enumerate(cfgs):
        loop = RobotLoop(c, team.ctxs[k], results[k], worker=worker)
        loop.start()
        loops.append(loop)
    return loops


def _team_rounds(cfg: TeamConfig, cfgs: list[EpisodeConfig], team: Team, loops: list[RobotLoop], curve: list[dict]) -> None:
    """The rounds: each still-active robot takes one step in turn, walking around the others' reserved paths;
    ``curve`` grows by a point per round (the start's first)."""
    curve.append(_curve_point(0, loops))
    rounds = cfg.rounds or max(c.stop.max_steps for c in cfgs)
    for r in range(1, rounds + 1):
        active = [k for k, lp in enumerate(loops) if not lp.done and r <= cfgs[k].stop.max_steps]
        if not active:
            break
        for k in active:
            team.release(k)
            loops[k].step(r)
            if cfg.share_sightings and loops[k].done:
                _share_sighting(team, loops, k)
            step = team.ctxs[k].steps[-1]
            team.waits[k] += int(not step.moved)
            if loops[k].done:
                team.release(k)  # stopped for good: only its current footprint remains an obstacle
            else:
                team.reserve(k, step)
            team.contacts += team.robot_contacts(k)
        curve.append(_curve_point(r, loops))


def _share_sighting(team: Team, loops: list[RobotLoop], k: int) -> None:
    """Robot k has stopped: when its own stop fired on a sighting of the target, the first such sighting becomes the
    team's (``team.shared["sighting"]``), published to every other robot's observation extras."""
    from lime_sim.selection.explore import TEAM_SIGHTING_KEY

    if "sighting" in team.shared or loops[k].res.stopped_by != "own_stop":
        return
    point = getattr(loops[k].stop, "sighting", lambda: None)()
    if point is None:
        return
    team.shared["sighting"] = {"point": point, "robot": k, "step": len(team.ctxs[k].steps)}
    for j, ctx in enumerate(team.ctxs):
        if j != k:
            ctx.obs_extras[TEAM_SIGHTING_KEY] = {"point": point, "robot": k}


def _write_team_run(cfg: TeamConfig, out: dict) -> None:
    """``report.md``, then ``team.json`` (written last: its presence marks a finished team run)."""
    from lime_sim.tasks.recorders import dumps

    assert cfg.out_dir
    os.makedirs(cfg.out_dir, exist_ok=True)
    with open(os.path.join(cfg.out_dir, "report.md"), "w") as f:
        f.write(team_report_markdown(cfg, out))
    tmp = os.path.join(cfg.out_dir, "team.json.tmp")  # written last: its presence marks a finished team run
    with open(tmp, "w") as f:
        f.write(dumps(out))
    os.replace(tmp, os.path.join(cfg.out_dir, "team.json"))


# ------------------------------------------------------------------------------------ run folder
def check_team_out(out_dir: str) -> None:
    """FileExistsError when ``out_dir`` already holds a finished team run (a team episode is not resumable)."""
    if os.path.exists(os.path.join(out_dir, "team.json")):
        raise FileExistsError(f"{out_dir} already holds a finished team run (team.json); give another --out, "
                              f"or leave --out out for a fresh folder")


def write_team_config(out_dir: str, cfg: TeamConfig) -> str:
    """``config.yaml``: the resolved TeamConfig (as a run folder's config.yaml holds its RunConfig)."""
    import yaml

    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "config.yaml")
    with open(path, "w") as f:
        yaml.safe_dump({"type": "lime_sim.tasks.multi.TeamConfig", **cfg.model_dump(mode="json")}, f, sort_keys=False)
    return path


def _f(v: object, fmt: str = ".2f") -> str:
    return "–" if v is None else format(v, fmt) if isinstance(v, float) else str(v)


def team_report_markdown(cfg: TeamConfig, out: dict) -> str:
    """``report.md`` of a team run: what was run, the team's safety numbers, one row per robot, the picture."""
    t = out["team"]
    r0 = cfg.robots[0]
    rounds = cfg.rounds or max(c.stop.max_steps for c in cfg.robots)
    L = [f"# {cfg.task}: {len(cfg.robots)} robot{'s' if len(cfg.robots) != 1 else ''} on {r0.scene} "
         f"(scene seed {r0.scene_seed}, run seed {r0.run_seed})", "",
         f"Target `{r0.target}`, {rounds} round{'s' if rounds != 1 else ''} (one step per robot each), "
         f"backend `{r0.backend}`, shared visited-view memory: {'yes' if cfg.shared_visited else 'no'}, "
         f"reserved paths as obstacles: {'yes' if cfg.reserve_paths else 'no'} (gap {cfg.robot_gap_m:g} m).", "",
         f"Status **{t['status']}**; footprint overlaps {t['overlaps']}, robot–robot contacts {t['robot_contacts']} "
         f"({t['waypoints_checked']} waypoints checked); success: any {t['success_any']}, all {t['success_all']}; "
         f"views taken {t['views']}" + (f"; final team coverage@2cm {t['final']['coverage@2cm']:.3f}"
                                         if "coverage@2cm" in t.get("final", {}) else "") + ".", ""]
    if t.get("error"):
        L += ["```", str(t["error"]).strip(), "```", ""]
    nav = any("spl" in r.get("metrics", {}) for r in out["robots"])
    L += ["| robot | embodiment | policy / strategy | start (x, y, yaw°) | steps | success (step) | camera path (m) | "
          "base path (m) |" + (" SPL |" if nav else "") + " collisions | steps without motion |",
          "|---|---|---|---|---|---|---|---|" + ("---|" if nav else "") + "---|---|"]
    for k, (c, r) in enumerate(zip(cfg.robots, out["robots"], strict=True)):
        m = r.get("metrics", {})
        st = ", ".join(f"{v:.2f}" for v in c.start) if c.start is not None else "spawn"
        succ = f"yes ({r['success_step']})" if r["success"] else "no"
        waits = t["steps_without_motion"][k] if k < len(t.get("steps_without_motion", [])) else "–"
        L.append(f"| {k} | {c.embodiment} | {c.policy.name} / {c.strategy.name} | {st} | {r['steps']} | {succ} | "
                 f"{_f(m.get('camera_path_m'))} | {_f(m.get('base_path_m'))} |" + (f" {_f(m.get('spl'))} |" if nav else "")
                 + f" {_f(m.get('collisions'))} | {waits} |")
    L.append("")
    if t.get("topdown"):
        L += [f"![every robot's path in its own colour]({os.path.basename(t['topdown'])})", ""]
    L += ["Files: `config.yaml` (the TeamConfig), `team.json` (every robot's result, the team summary and the curve), "
          "`robot<k>/` (each robot's step records).", ""]
    return "\n".join(L)


def _curve_point(r: int, loops: list[RobotLoop]) -> dict:
    """Team state after round r: views taken, and the shared scan's coverage when there is one."""
    views = sum(1 + len(lp.ctx.steps) for lp in loops)
    p: dict[str, Any] = {"round": r, "views": views, "success": [lp.first_success is not None for lp in loops]}
    st = getattr(loops[0].ctx, "scan", None)
    if st is not None and st.curve:
        p["coverage@2cm"] = float(st.curve[-1]["coverage@2cm"])
        p["coverage@1cm"] = float(st.curve[-1]["coverage@1cm"])
    return p


def team_topdown(path: str, ctxs: list[EpisodeContext], cfgs: list[EpisodeConfig], curve: list[dict]) -> str:
    """Top-down map with every robot's base path, stances and camera path in its own colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lime_sim.world.topdown import draw_frustum, draw_robot, draw_scene, pose3

    sc = ctxs[0].scene
    lo, hi = sc.bounds
    w, h = hi[0] - lo[0], hi[1] - lo[1]
    fig, ax = plt.subplots(figsize=(min(12, 2.0 + w * 1.1), min(11, 1.5 + h * 1.1)), dpi=110)
    draw_scene(ax, sc, label_small=False)
    for k, ctx in enumerate(ctxs):
        col = ROBOT_COLOURS[k % len(ROBOT_COLOURS)]
        L, W = ctx.robot.footprint if body_of(ctx.robot).has("base") else (0.0, 0.0)
        if ctx.start_base is not None and L > 0:
            draw_robot(ax, *pose3(ctx.start_base), L, W, color=col, alpha=0.25)
        for st in ctx.steps:
            bp = np.asarray(st.base_path)
            if len(bp) > 1:
                ax.plot(bp[:, 0], bp[:, 1], "-", color=col, lw=2.2, zorder=9)
        cams = np.array([s.T_world_cam[:3, 3] for s in ctx.steps]) if ctx.steps else np.zeros((0, 3))
        if len(cams):
            ax.plot(cams[:, 0], cams[:, 1], ":", color=col, lw=1.0, zorder=10)
            for s in ctx.steps:
                draw_frustum(ax, s.T_world_cam, ctx.robot.intrinsics, color=col, depth=0.35, lw=0.8, alpha=0.3)
        b = ctx.steps[-1].base_xy_yaw if ctx.steps and ctx.steps[-1].base_xy_yaw is not None else ctx.start_base
        if b is not None and L > 0:
            draw_robot(ax, *pose3(b), L, W, color=col, alpha=0.75)
        ax.plot([], [], "-", color=col, lw=2.2, label=f"robot {k} ({cfgs[k].embodiment}, {cfgs[k].policy.name})")
    last = curve[-1] if curve else {}
    cov = f", team coverage@2cm {last['coverage@2cm']:.0%}" if "coverage@2cm" in last else ""
    ax.set_title(f"{cfgs[0].task} · {len(ctxs)} robots · {last.get('round', 0)} rounds{cov}", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------------ configurations
def cycle_embodiments(embodiments: list[str] | None, n: int) -> list[str]:
    """``n`` embodiment names: the list repeated over the robots (``legged_arm,fetch`` → L, F, L, …)."""
    names = [e for e in (embodiments or []) if e] or ["legged_arm"]
    return [names[k % len(names)] for k in range(n)]


def _free_of(rect: np.ndarray, taken: list[np.ndarray], gap: float = 0.1) -> bool:
    if not taken:
        return True
    R = np.stack(taken).copy()
    R[:, 3:] += gap
    return not bool(rects_overlap(rect, R).any())


def _clear_of_points(scene: Scene, x: float, y: float, yaw: float, L: float, W: float, clearance: float = 0.03) -> bool:
    """The footprint's volume (0.1–0.9 m) is clear of the scene's surface points: thin parts (a lamp's pole)
    can fall between the occupancy grid's cell centres."""
    occ = scene.occupancy()
    xy = occ.footprint_points(x, y, yaw, L, W, step=0.08)
    pts = np.concatenate([np.c_[xy, np.full(len(xy), z)] for z in (0.1, 0.35, 0.6, 0.9)])
    return bool(scene.clearance(pts).min() >= clearance)


def largest_body() -> BodySpec:
    """A body as large as any registered robot's: each of its footprint's sides and its reach the largest that any
    robot declares (the legged robot's, of the robots lime_sim ships)."""
    from lime_sim.embodiment.base import ROBOTS, load_builtin_robots

    load_builtin_robots()
    bodies = [body_of(ROBOTS.get(name)) for name in ROBOTS.names()]
    return BodySpec((max(b.footprint[0] for b in bodies), max(b.footprint[1] for b in bodies)),
                    max(b.reach_m for b in bodies), max(b.stance_clearance_m for b in bodies),
                    (min(b.camera_z[0] for b in bodies), max(b.camera_z[1] for b in bodies)))


def team_scan_starts(scene: Scene, target: str, n: int, seed: int = 0, distances: tuple[float, ...] = (1.05, 1.25, 1.5, 1.8, 2.1, 2.4),
                     body: BodySpec | None = None) -> list[tuple[float, float, float]]:
    """``n`` free base poses (x, y, yaw°) spread around the target, footprints (arm reach included) apart.

    ``body``: the footprint and reach every stance is spaced for; None: :func:`largest_body`, so that any robot
    fits at any stance, whatever the team."""
    inst = scene.by_name(target)
    c = inst.center
    occ = scene.occupancy()
    rng = np.random.default_rng([seed, 2024])
    spaced = largest_body() if body is None else body
    L, W = spaced.footprint[0] + 0.06, spaced.footprint[1] + 0.06
    a0 = float(rng.uniform(-np.pi, np.pi))
    taken: list[np.ndarray] = []
    out: list[tuple[float, float, float]] = []
    reach = spaced.reach_m + 0.12  # the camera ahead of the body centre at the ready pose, plus the grow
    for k in range(n):
        found = None
        for d in distances:
            for j in range(48):  # outward from the robot's sector, both ways, up to the full circle
                a = a0 + 2 * np.pi * k / n + (j // 2 + 1) * (np.pi / 24) * (1 if j % 2 else -1) * (j > 0)
                x, y = c[0] + d * np.cos(a), c[1] + d * np.sin(a)
                yaw = float(np.arctan2(c[1] - y, c[0] - x))
                bx, by = x - 0.3 * np.cos(yaw), y - 0.3 * np.sin(yaw)
                rect = oriented_rect(bx, by, yaw, -L / 2, max(L / 2, reach), -W / 2, W / 2)
                if occ.footprint_free(bx, by, yaw, L, W) and _free_of(rect, taken) and _clear_of_points(scene, bx, by, yaw, L, W):
                    found = (float(bx), float(by), float(np.rad2deg(yaw)))
                    taken.append(rect)
                    break
            if found:
                break
        if found is None:
            raise ValueError(f"no free stance for robot {k} of {n} around {target!r} in {scene.name!r}")
        out.append(found)
    return out


def team_scan_config(scene: str = "studio", scene_seed: int = 0, target: str = "teddy bear", n: int = 2, policy: str = "oracle",
                     policy_params: dict | None = None, rounds: int = 8, seed: int = 0, samples: int = 8, strategy: str = "novelty",
                     renderer: str = "auto", camera: dict | None = None, recon: bool = True,
                     embodiments: list[str] | None = None, backend: str = "pybullet") -> TeamConfig:
    """Cooperative scanning: ``n`` robots around one object, shared visited views and one TSDF.

    ``embodiments``: one per robot (cycled when shorter; default all ``legged_arm``); a member with no body to set its
    camera's height (``free_camera``) starts at its stance's position, its ``BODY.start_height`` (1.4 m) up, looking
    at the target.
    """
    from lime_sim.tasks.scan import scan_episode_config
    from lime_sim.world.catalog import load_scene

    base = scan_episode_config(scene, scene_seed, target, policy, policy_params, strategy, rounds + 1, samples, seed=seed,
                               renderer=renderer, gif=False, backend=backend)
    starts = team_scan_starts(load_scene(scene, scene_seed), target, n, seed)
    robots = []
    for k, s in enumerate(starts):
        rec = [Component(name="steps")] + ([Component(name="recon")] if (k == 0 and recon) else [])
        upd: dict[str, Any] = {"start": s, "judge": Component(name="team_scan_coverage"), "recorders": rec, "task": "team-scan"}
        upd["embodiment"] = cycle_embodiments(embodiments, n)[k]
        if camera is not None:
            upd["camera"] = base.camera.model_validate(camera)
        rc = EpisodeConfig.model_validate({**base.model_dump(), **upd})  # validated: a bad embodiment raises
        # a body sets its own camera height; a camera with none starts at its declared height above the stance
        robots.append(rc.model_copy(update={"start_height": body_of(rc.embodiment).start_height}))
    return TeamConfig(task="team-scan", robots=robots, rounds=rounds)


def team_starts(sc: Scene, n: int, seed: int = 0, given: list[tuple[float, float, float]] | None = None
                ) -> list[tuple[float, float, float]]:
    """``n`` start poses (x, y, yaw°) for a team walking in ``sc``: the ``given`` ones first, then the scene's robot
    spawns, then free poses drawn (generator ``[seed, 99]``) in its rooms in turn, none overlapping another's
    footprint (grown to an arm's reach)."""
    from lime_sim.world.generator import spawn_pose

    def rect(x: float, y: float, yaw: float) -> np.ndarray:
        return oriented_rect(x, y, yaw, -0.7, 1.0, -0.4, 0.4)

    picked: list[tuple[float, float, float]] = [(float(x), float(y), float(yw)) for x, y, yw in (given or [])][:n]
    taken = [rect(x, y, np.deg2rad(yw)) for x, y, yw in picked]
    for sp in sc.spec.robots:  # the scene's spawns that no given start stands on
        x, y, yw = (float(v) for v in sp.pose)
        if len(picked) < n and (not taken or _free_of(rect(x, y, np.deg2rad(yw)), taken)):
            taken.append(rect(x, y, np.deg2rad(yw)))
            picked.append((x, y, yw))
    rng = np.random.default_rng([seed, 99])
    for _ in range(2000):
        if len(picked) >= n:
            break
        x, y, yaw = spawn_pose(sc, rng, sc.rooms[len(picked) % len(sc.rooms)].name)
        r = rect(x, y, yaw)
        if _free_of(r, taken):
            taken.append(r)
            picked.append((x, y, float(np.rad2deg(yaw))))
    if len(picked) < n:
        raise ValueError(f"no free start for {n} robots in {sc.name!r} (found {len(picked)})")
    return picked


def team_nav_config(scene: str = "two_rooms", scene_seed: int = 0, target: str = "silver fridge", n: int = 2,
                    policy: str = "oracle", policy_params: dict | None = None, rounds: int = 8, seed: int = 0,
                    starts: list[tuple[float, float, float]] | None = None, renderer: str = "auto",
                    camera: dict | None = None, backend: str = "pybullet", embodiments: list[str] | None = None) -> TeamConfig:
    """``n`` robots going to one target (each with its own shortest walk, judge and oracle goal).

    ``embodiments``: one per robot (cycled when shorter; default all ``legged_arm``).
    """
    from lime_sim.tasks.navigation import draw_episode, nav_episode_config
    from lime_sim.world.catalog import load_scene

    sc = load_scene(scene, scene_seed)
    if starts is None:
        starts = team_starts(sc, n, seed)
    robots = []
    for k, s in enumerate(starts[:n]):
        emb = cycle_embodiments(embodiments, n)[k]
        d = draw_episode(sc, np.random.default_rng([seed, k]), start=s, target=target, embodiment=emb)
        if d is None:
            raise ValueError(f"robot {k}: no navigation episode to {target!r} from start {s} in {scene}")
        c = nav_episode_config(scene, scene_seed, d, policy, policy_params, steps=rounds, seed=seed, renderer=renderer,
                               camera=camera, gif=False, backend=backend)
        robots.append(c.model_copy(update={"task": "team-navigate"}))
    # each robot judges its own start view (CA-SR, clearance): no shared memory when navigating
    return TeamConfig(task="team-navigate", robots=robots, rounds=rounds, shared_visited=False)


__all__ = ["Team", "TeamConfig", "TeamScanCoverage", "check_team_out", "cycle_embodiments", "robot_rect", "run_team",
           "team_nav_config", "team_report_markdown", "team_scan_config", "team_scan_starts", "team_starts", "team_topdown",
           "write_team_config"]


def rounds_to_coverage(curves: list[list[dict]]) -> dict:
    """Per team: the first round whose coverage@2cm reaches 0.8 / 0.9 (mean over the curves that reach it, how many
    do) and the mean final coverage."""
    def first(c: list[dict], level: float) -> int | None:
        return next((p["round"] for p in c if p.get("coverage@2cm", 0.0) >= level), None)

    out: dict = {"n": len(curves)}
    for lv, key in ((0.8, "80"), (0.9, "90")):
        hit = [r for r in (first(c, lv) for c in curves) if r is not None]
        out[f"to_{key}"] = float(np.mean(hit)) if hit else None
        out[f"n_{key}"] = len(hit)
    finals = [c[-1].get("coverage@2cm", 0.0) for c in curves if c]
    out["final"] = float(np.mean(finals)) if finals else 0.0
    return out


def _fmt(v: float | None) -> str:
    return "–" if v is None else f"{v:.1f}"


def coverage_study(ns: tuple[int, ...] = (1, 2, 3), out_dir: str = "runs/team-coverage", scene: str = "studio", scene_seed: int = 0,
                   target: str = "teddy bear", policy: str = "nbv", policy_params: dict | None = None, rounds: int = 8,
                   seeds: tuple[int, ...] = (0,), renderer: str = "auto", camera: dict | None = None,
                   backend: str = "pybullet", embodiments: list[str] | None = None) -> dict:
    """Cooperative scanning with 1, 2, 3 … robots: team coverage against rounds and against views.

    Writes ``coverage.json`` (every curve) and ``coverage_vs_rounds.png`` / ``coverage_vs_views.png``.
    """
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if os.path.exists(os.path.join(out_dir, "coverage.json")):
        raise FileExistsError(f"{out_dir} already holds a finished coverage study (coverage.json); give another --out, "
                              f"or leave --out out for a fresh folder")
    os.makedirs(out_dir, exist_ok=True)
    rows: dict[str, list] = {}
    for n in ns:
        for s in seeds:
            tc = team_scan_config(scene, scene_seed, target, n, policy, policy_params, rounds, s, renderer=renderer,
                                  camera=camera, recon=False, backend=backend, embodiments=embodiments)
            res = run_team(tc.model_copy(update={"out_dir": os.path.join(out_dir, f"{n}robots-seed{s}")}))
            rows.setdefault(str(n), []).append({"seed": s, "curve": res["curve"], "team": res["team"]})
    summary = {n: rounds_to_coverage([r["curve"] for r in runs]) for n, runs in rows.items()}
    with open(os.path.join(out_dir, "coverage.json"), "w") as f:
        json.dump({"scene": scene, "target": target, "policy": policy, "rounds": rounds,
                   "embodiments": cycle_embodiments(embodiments, max(ns)), "runs": rows, "summary": summary}, f,
                  indent=1, default=str)
    with open(os.path.join(out_dir, "coverage.md"), "w") as f:
        f.write(f"# Cooperative scan of the {target} in {scene} ({policy}), {len(seeds)} seed(s), {rounds} rounds\n\n"
                "Rounds to a team coverage@2cm level (one step per robot per round; the start views are round 0), "
                "mean over the seeds that reached it; `reached` counts them.\n\n"
                "| robots | rounds to 80 % | reached | rounds to 90 % | reached | final coverage@2cm |\n|---|---|---|---|---|---|\n")
        for team_size, sm in summary.items():
            f.write(f"| {team_size} | {_fmt(sm['to_80'])} | {sm['n_80']}/{sm['n']} | {_fmt(sm['to_90'])} | {sm['n_90']}/{sm['n']} | "
                    f"{sm['final']:.3f} |\n")
    for x, fname in (("round", "coverage_vs_rounds.png"), ("views", "coverage_vs_views.png")):
        fig, ax = plt.subplots(figsize=(5.5, 3.8), dpi=110)
        for team_size, runs in rows.items():
            for r in runs:
                c = [p for p in r["curve"] if "coverage@2cm" in p]
                ax.plot([p[x] for p in c], [p["coverage@2cm"] for p in c], marker="o", ms=3,
                        label=f"{team_size} robot{'s' if team_size != '1' else ''}" + (f" (seed {r['seed']})" if len(seeds) > 1 else ""))
        ax.set_xlabel("rounds (one step per robot)" if x == "round" else "views taken by the team")
        ax.set_ylabel("team coverage@2cm")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"cooperative scan of the {target} ({policy}, novelty, shared memory)", fontsize=9)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, fname))
        plt.close(fig)
    return rows
