"""A mission: walk to a named object with the robot's own stop, scan it with the robot's own region, export the cloud.

Task Description
    Two episodes of the one loop, in one run folder: episode 0 is a navigation episode
    (:func:`~lime_sim.tasks.navigation.nav_episode_config`: "go to the <target>" repeated until the robot's own stop
    rule ``nav_own`` says it has arrived, or the step limit), episode 1 a scan
    (:func:`~lime_sim.tasks.scan.scan_episode_config` with the robot's own region) that starts where the navigation
    ended. The hand-over is what the robot itself perceived at its last view (the ``arrival`` recorder of
    :mod:`.navigation`): its base pose, and the world point its policy's target pointer and its own depth gave for
    the named object. The scan's robot stands at that base pose with its camera aimed at that point, and the scan
    region is seeded from that start view (:mod:`lime_sim.recon.region`). When the pointer did not see the target at
    the end, the scan starts from the navigation's last camera pose as it was (the report says so). Finally the
    scan's point cloud is exported next to the report.
What it reads
    The policy, the robot's own renders (RGB, depth) and poses. The target's box, pose, surface and segmentation
    are read by the judges and metrics only (navigation's target-approaching judge and SPL, the scan's coverage),
    which score and never steer; the scan task's own stance search near the target's box is replaced by the
    navigation's end pose.
Run folder (``runs/mission-<time>-<id>/``)
    ``mission.yaml`` (the :class:`MissionConfig`, what ``--resume`` reads back), ``config.yaml`` (the run's
    :class:`~lime_sim.tasks.runs.RunConfig`: the navigation first, the scan added once the navigation has ended),
    ``episodes.jsonl`` (one line per finished phase), ``episodes/ep_00000/`` (navigation: steps, frames, GIF,
    top-down map, ``arrival.json``), ``episodes/ep_00001/`` (scan: steps, frames, ``recon/``), ``cloud.ply`` (the
    export), ``mission.json`` and ``report.md`` (the summary) and ``recording.rrd`` (both phases in one Rerun
    recording, the scan's steps after the navigation's). A phase is written only once it has finished, so an
    interrupted mission keeps its finished phase and ``resume`` runs what is missing.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field

from lime_sim.tasks.config import CameraConfig, Component, EpisodeConfig
from lime_sim.tasks.navigation import ARRIVAL_FILE, NAV_STRATEGY
from lime_sim.tasks.scan import SCAN_STRATEGY

#: the mission's own options, read back by ``resume``
MISSION_FILE = "mission.yaml"
#: the episodes of a mission's run folder
NAV_EPISODE, SCAN_EPISODE = 0, 1
#: the scan's selection strategy: scanning's default (:data:`~lime_sim.tasks.scan.SCAN_STRATEGY`)
MISSION_SCAN_STRATEGY = SCAN_STRATEGY
#: the scan's intent (``{target}`` is the mission's target name)
MISSION_SCAN_INTENT = "look at the {target} from a different angle"
EXPORT_FORMATS = ("ply", "pcd")


class MissionConfig(BaseModel):
    """Everything a mission depends on (saved as ``mission.yaml`` with its type name)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    scene: str = "two_rooms"
    scene_seed: int = 0
    target: str = Field(..., description="The object to go to and scan (an object of the scene).")
    start: tuple[float, float, float] | None = Field(None, description="(x, y, yaw°) of the robot; None: the scene's spawn.")
    policy: str = "lime"
    checkpoint: str | None = Field(None, description="LIME checkpoint directory (None: the shipped one).")
    seed: int = Field(0, ge=0, le=2**63 - 1)
    embodiment: str = "legged_arm"
    nav_strategy: str = NAV_STRATEGY
    nav_steps: int = Field(10, ge=1, le=1000)
    nav_samples: int = Field(5, ge=1, le=1024)
    nav_intent: str | None = Field(None, description="The walk's words, said at every step ('{target}': the target's "
                                   "name); None: navigation's three phrasings in turn.")
    scan_strategy: str = MISSION_SCAN_STRATEGY
    scan_views: int = Field(12, ge=2, le=1000, description="Views of the scan, its start view included.")
    scan_samples: int = Field(8, ge=1, le=1024)
    scan_intent: str = MISSION_SCAN_INTENT
    camera: CameraConfig = Field(default_factory=CameraConfig, description="The hand camera of both phases.")
    renderer: str = "auto"
    backend: str = "pybullet"
    export: str = Field("ply", description="Format of the exported cloud: ply or pcd.")
    gif: bool = True
    robots: int = Field(1, ge=1, le=6, description="Robots of the mission; more than one: a team mission "
                        "(lime_sim.tasks.mission_team).")
    team_starts: list[tuple[float, float, float]] = Field(
        default_factory=list, description="(x, y, yaw°) of robots 1, 2, …; those not given are drawn in the scene's rooms.")

    def policy_params(self) -> dict:
        return {"checkpoint": self.checkpoint} if (self.checkpoint and self.policy == "lime") else {}


class MissionError(ValueError):
    """A mission that cannot start: an unknown target, a start the robot cannot walk from, a bad resume folder."""


# ------------------------------------------------------------------------------------------- the phases
def nav_config(m: MissionConfig) -> EpisodeConfig:
    """The navigation phase: navigation's episode for ``m`` (own stop), with depth frames and the ``arrival``
    recorder. Raises :class:`MissionError` for a target or start navigation cannot use."""
    from lime_sim.tasks.navigation import draw_episode, nav_episode_config
    from lime_sim.world.catalog import load_scene

    sc = load_scene(m.scene, m.scene_seed)
    if m.start is None and not sc.spec.robots:
        raise MissionError(f"scene {m.scene!r} has no robot spawn; give a start x,y,yaw")
    x, y, yaw = m.start if m.start is not None else sc.spec.robots[0].pose
    start = (float(x), float(y), float(yaw))
    try:  # the shortest walk, approach threshold and oracle goal: what the judge and SPL score with
        d = draw_episode(sc, np.random.default_rng([m.seed, 17]), start=start, target=m.target, embodiment=m.embodiment)
    except (KeyError, ValueError) as e:
        raise MissionError(str(e).strip("'\"")) from None
    if d is None:
        raise MissionError(f"no navigation episode to {m.target!r} from {start}")
    cfg = nav_episode_config(m.scene, m.scene_seed, d, m.policy, m.policy_params(), m.nav_strategy, m.nav_samples,
                             m.nav_steps, seed=m.seed, renderer=m.renderer, camera=m.camera.model_dump(), gif=m.gif,
                             backend=m.backend, embodiment=m.embodiment, stop="own",
                             phrasings=[m.nav_intent] if m.nav_intent else None)  # {target}: fill_target
    return cfg.model_copy(update={
        "recorders": [*cfg.recorders, Component(name="frames", params={"depth": True}), Component(name="arrival")],
        "labels": {"phase": "navigate", "shortest_path_m": d["shortest_path_m"], "other_room": d["other_room"]}})


def read_arrival(run_dir: str) -> dict | None:
    """The navigation phase's ``arrival.json`` (None when it has none: the navigation failed or has not finished)."""
    path = os.path.join(run_dir, "episodes", f"ep_{NAV_EPISODE:05d}", ARRIVAL_FILE)
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        return json.load(f)


def scan_config(m: MissionConfig, arrival: dict) -> EpisodeConfig:
    """The scan phase: the scan task's episode for ``m`` (own region), started where the navigation ended.

    The robot stands at the navigation's last base pose; its camera is aimed at ``arrival["target_point"]`` (the
    robot's own estimate of where the target is) or, without one, keeps the navigation's last camera pose.

    The demo's pointed point is on the counter top at the red bowl's foot, so the scan's image centre, where its
    region is seeded, is too: the region takes the counter top for the support and the bowl beside the seed for
    the object (:func:`lime_sim.recon.region.seed_on_support`)."""
    from lime_sim.tasks.scan import scan_episode_config

    base = arrival.get("base_xy_yaw")
    if base is None:
        raise MissionError("the navigation recorded no base pose to start the scan from")
    cfg = scan_episode_config(m.scene, m.scene_seed, m.target, m.policy, m.policy_params() or None, m.scan_strategy,
                              m.scan_views, m.scan_samples, m.scan_intent, seed=m.seed, embodiment=m.embodiment,
                              renderer=m.renderer, gif=m.gif, backend=m.backend, no_stance="record", replay=True,
                              region="own")
    # the scan task's stance search looks at the target's true box; the mission starts from its own end pose
    # instead, so that search's outcome (a stance, or "none": a recorded setup error) must decide nothing
    judge = cfg.judge.model_copy(update={"params": {k: v for k, v in cfg.judge.params.items() if k != "setup_error"}})
    point = arrival.get("target_point")
    return cfg.model_copy(update={
        "start": (float(base[0]), float(base[1]), float(np.rad2deg(base[2]))),
        "start_look_at": None if point is None else tuple(float(v) for v in point),
        "start_T_world_cam": None if point is not None else arrival["T_world_cam"],
        "judge": judge, "camera": m.camera, "episode_id": SCAN_EPISODE,
        "labels": {"phase": "scan", "aim": "target_point" if point is not None else "last_view"}})


# ------------------------------------------------------------------------------------------- the run
def write_mission_file(run_dir: str, m: MissionConfig) -> None:
    _write_yaml(os.path.join(run_dir, MISSION_FILE), {"type": f"{__name__}.MissionConfig", **m.model_dump(mode="json")})


def read_mission_file(run_dir: str) -> MissionConfig:
    """The mission of a run folder; :class:`MissionError` when it is not a mission folder or the file is invalid."""
    from pydantic import ValidationError

    from lime_sim.world.spec import read_yaml_file

    path = os.path.join(run_dir, MISSION_FILE)
    if not os.path.isfile(path):
        raise MissionError(f"{run_dir} is not a mission run folder (it has no {MISSION_FILE})")
    data = read_yaml_file(path, "mission file", 1024 * 1024, MissionError)
    if not isinstance(data, dict):
        raise MissionError(f"{path}: expected a mapping of mission options")
    data.pop("type", None)
    try:
        return MissionConfig.model_validate(data)
    except ValidationError as e:
        raise MissionError(f"{path}: not a valid mission ({e.error_count()} problem(s): "
                           f"{'; '.join(str(x.get('msg')) for x in e.errors()[:3])})") from None


def _write_yaml(path: str, data: dict) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        yaml.safe_dump(data, f, sort_keys=False)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)  # a kill leaves the old file or the new one, never half of one


def run_mission(m: MissionConfig | None = None, out: str | None = None, resume: str | None = None, quiet: bool = False,
                echo: Callable[[str], object] = print) -> str:
    """Run (or, with ``resume``, finish) a mission into one run folder; returns the folder.

    Bad input raises :class:`MissionError` before any folder exists. ``echo`` prints the progress lines."""
    from lime_sim.tasks.runs import (
        RunConfig,
        format_what_runs,
        new_run_dir,
        read_episodes,
        run,
        what_episodes_run,
        what_runs,
    )

    if resume:
        run_dir = resume
        m = read_mission_file(run_dir)
    else:
        if m is None:
            raise MissionError("give a mission (or a folder to resume)")
        run_dir = out or new_run_dir("mission")
        if read_episodes(os.path.join(run_dir, "episodes.jsonl")) or os.path.isfile(os.path.join(run_dir, "navigate", "team.json")):
            raise FileExistsError(f"{run_dir} already holds finished episodes; use --resume {run_dir} to finish it")
    if m.robots > 1:
        from lime_sim.tasks.mission_team import mission_starts, run_team_mission, team_nav_phase

        team_nav_phase(m, mission_starts(m))  # checked (every start, every walk) before the folder exists
        if not resume:
            os.makedirs(run_dir, exist_ok=True)
            write_mission_file(run_dir, m)
        return run_team_mission(m, run_dir, bool(resume), quiet=quiet, echo=echo)
    nav = nav_config(m)  # checked (the target, the start) before the folder exists
    if not resume:
        os.makedirs(run_dir, exist_ok=True)
        write_mission_file(run_dir, m)
    done = {r["episode_id"]: r for r in read_episodes(os.path.join(run_dir, "episodes.jsonl"))}
    if NAV_EPISODE not in done:
        echo(f"mission 1/2: navigate to the {m.target!r} in {m.scene} (own stop, at most {m.nav_steps} steps)")
        if resume and os.path.isfile(os.path.join(run_dir, "config.yaml")):
            run(resume=run_dir, quiet=quiet)
        else:
            run(RunConfig(task="mission", seed=m.seed, episodes=1, episode=nav), out=run_dir, quiet=quiet)
        done = {r["episode_id"]: r for r in read_episodes(os.path.join(run_dir, "episodes.jsonl"))}
    arrival = read_arrival(run_dir)
    if done.get(NAV_EPISODE, {}).get("status") == "ok" and arrival is not None:
        scan = scan_config(m, arrival)
        both = RunConfig(task="mission", seed=m.seed, episode=nav,
                         overrides=[nav.model_dump(mode="json"), scan.model_dump(mode="json")])
        both = both.model_copy(update={"provenance": what_runs(both)})
        _write_yaml(os.path.join(run_dir, "config.yaml"), {"type": "lime_sim.tasks.runs.RunConfig", **both.model_dump(mode="json")})
        if SCAN_EPISODE not in done:
            aim = "the target point it perceived" if arrival.get("target_point") is not None else "its last view, as it was"
            echo(f"mission 2/2: scan the {m.target!r} from where the robot stopped ({m.scan_views} views, own region; "
                 f"camera aimed at {aim})")
            # the run's own header would name both phases of config.yaml; the walk's line was printed when it ran
            for line in format_what_runs(what_episodes_run([scan])):
                print(f"[{both.task}] {line}", flush=True)
            run(resume=run_dir, quiet=quiet, header=False)
    finish_mission(run_dir, m)
    return run_dir


# ------------------------------------------------------------------------------------------- the results
def export_cloud(run_dir: str, fmt: str = "ply", src: str | None = None) -> tuple[str, int] | None:
    """Export the scan's point cloud (``src``; default the scan episode's ``recon/cloud.ply``) to
    ``run_dir/cloud.<fmt>``: (path, points), None without a scan cloud."""
    from lime_sim.recon.export import read_point_cloud, write_point_cloud

    src = src or os.path.join(run_dir, "episodes", f"ep_{SCAN_EPISODE:05d}", "recon", "cloud.ply")
    if not os.path.isfile(src):
        return None
    if fmt not in EXPORT_FORMATS:
        raise MissionError(f"the cloud is exported as {' or '.join(EXPORT_FORMATS)}, not {fmt!r}")
    pts, cols = read_point_cloud(src)
    path = write_point_cloud(os.path.join(run_dir, f"cloud.{fmt}"), pts, cols if len(cols) else None)
    return path, len(pts)


def mission_summary(run_dir: str, m: MissionConfig) -> dict[str, Any]:
    """The mission's numbers from its run folder (what ``mission.json`` and ``report.md`` hold)."""
    from lime_sim.tasks.nav_stop import OWN_STOP_REASONS
    from lime_sim.tasks.navigation import nav_spl, nav_success
    from lime_sim.tasks.runs import read_episodes

    recs = {r["episode_id"]: r for r in read_episodes(os.path.join(run_dir, "episodes.jsonl"))}
    out: dict[str, Any] = {"scene": m.scene, "target": m.target, "policy": m.policy, "seed": m.seed}
    nav = recs.get(NAV_EPISODE)
    if nav is not None:
        met, final = nav.get("metrics") or {}, (nav.get("judge") or {}).get("final") or {}
        arrival = read_arrival(run_dir) or {}
        out["navigation"] = {
            "status": nav["status"], "error": _first_line(nav.get("error")), "steps": nav["steps"],
            "stopped_by": nav["stopped_by"], "own_stop": nav["stopped_by"] in OWN_STOP_REASONS,
            "distance_to_target_m": final.get("distance_m"), "judge_success": met.get("final_success"),
            "success": nav_success(nav), "spl": nav_spl(nav), "path_m": met.get("nav_path_m", met.get("base_path_m")),
            "shortest_path_m": met.get("shortest_path_m"), "collisions": met.get("collisions"),
            "end_base_xy_yaw": arrival.get("base_xy_yaw"), "pointer_in_view": arrival.get("in_view"),
            "pointed_depth_m": (arrival.get("look") or {}).get("depth_m"), "target_point": arrival.get("target_point"),
            "episode_s": (nav.get("timing") or {}).get("episode_ms", 0.0) / 1e3}
    scan = recs.get(SCAN_EPISODE)
    if scan is not None:
        met = scan.get("metrics") or {}
        out["scan"] = {"status": scan["status"], "error": _first_line(scan.get("error")), "views": met.get("views"),
                       "coverage@2cm": met.get("coverage@2cm"), "coverage@1cm": met.get("coverage@1cm"),
                       "fscore@2cm": met.get("fscore@2cm"), "chamfer_l1_m": met.get("chamfer_l1_m"),
                       "camera_path_m": met.get("camera_path_m"), "base_path_m": met.get("base_path_m"),
                       "stopped_by": scan["stopped_by"], "episode_s": (scan.get("timing") or {}).get("episode_ms", 0.0) / 1e3}
    elif nav is not None:
        out["scan"] = {"status": "not run", "error": "the navigation phase failed: nothing to start the scan from"
                       if nav["status"] != "ok" else "the navigation recorded no arrival (arrival.json)"}
    return out


def _unfinished(phase: dict | None, missing: str) -> list[str]:
    """A report's lines for a phase that did not finish ok (``missing`` when it has no record); [] when it did."""
    if phase is None:
        return [missing, ""]
    if phase["status"] != "ok":
        return [f"{'Failed' if phase['status'] == 'error' else 'Not run'}: `{phase['error']}`", ""]
    return []


def _first_line(text: str | None) -> str | None:
    return (text.strip().splitlines() or [""])[0] if text else None


def finish_mission(run_dir: str, m: MissionConfig) -> dict[str, Any]:
    """Export the cloud, write ``mission.json``, ``report.md`` and (one robot) ``recording.rrd``; returns the summary.
    A team mission (``m.robots`` > 1) has its own summary, report and cloud (:mod:`lime_sim.tasks.mission_team`)."""
    if m.robots > 1:
        from lime_sim.tasks.mission_team import TEAM_CLOUD, team_mission_summary, write_team_mission_report

        s, src, report = team_mission_summary(run_dir, m), os.path.join(run_dir, TEAM_CLOUD), write_team_mission_report
    else:
        s, src, report = mission_summary(run_dir, m), None, write_mission_report
    exp = export_cloud(run_dir, m.export, src)
    s["export"] = None if exp is None else {"path": exp[0], "points": exp[1]}
    s["recording"] = write_mission_recording(run_dir) if m.robots == 1 else None  # view replays one robot's folders
    with open(os.path.join(run_dir, "mission.json"), "w") as f:
        json.dump(s, f, indent=1, default=str)
    report(run_dir, m, s)
    return s


def _f(v: object, fmt: str = "{:.2f}") -> str:
    return "–" if v is None else fmt.format(v) if isinstance(v, int | float) and not isinstance(v, bool) else str(v)


def write_mission_report(run_dir: str, m: MissionConfig, s: dict[str, Any]) -> str:
    """``report.md``: the navigation's outcome, the scan's coverage and views, the export, how to replay."""
    from lime_sim.tasks.runs import format_what_runs, load_run_config, what_runs

    L = [f"# mission: the {m.target} in {m.scene} (run seed {m.seed})", ""]
    try:
        L += [f"- {line}" for line in format_what_runs(what_runs(load_run_config(run_dir)))]
    except (OSError, ValueError):
        pass
    L += ["", "The robot walks to the target until its own stop rule says it has arrived, then scans it from there "
          "with its own scan region; the judges only score (the judge's verdict and the distance below read the "
          "target's true box).", ""]
    nav = s.get("navigation")
    L += ["## 1. Navigation (episode 0)", ""]
    gap = _unfinished(nav, "Not finished.")
    L += gap
    if not gap and nav is not None:
        stop = "its own stop" if nav["own_stop"] else f"{nav['stopped_by']} (it did not stop itself)"
        L += ["| ended by | steps | distance to target at the stop (m) | judge's verdict (score) | SPL | path (m) | "
              "shortest walk (m) | collisions |", "|---|---|---|---|---|---|---|---|",
              f"| {stop} | {nav['steps']} | {_f(nav['distance_to_target_m'])} | "
              f"{'accepted' if nav['judge_success'] else 'not accepted'} | {_f(nav['spl'])} | {_f(nav['path_m'])} | "
              f"{_f(nav['shortest_path_m'])} | {_f(nav['collisions'], '{}')} |", ""]
        end = nav.get("end_base_xy_yaw")
        if end is not None:
            L.append(f"It ended at ({end[0]:.2f}, {end[1]:.2f}) m, facing {np.rad2deg(end[2]):.0f}°. "
                     + (f"Its own pointer saw the {m.target} {_f(nav['pointed_depth_m'])} m ahead, at "
                        f"({', '.join(f'{v:.2f}' for v in nav['target_point'])}): the scan's camera is aimed there."
                        if nav.get("target_point") is not None else
                        f"Its own pointer did not see the {m.target} in its last view: the scan starts from that view as "
                        "it was (its region is seeded at the image centre)."))
            L.append("")
        L += ["![navigation, top-down](episodes/ep_00000/topdown.png)", ""]
    sc = s.get("scan")
    L += ["## 2. Scan (episode 1)", ""]
    gap = _unfinished(sc, "Not run.")
    L += gap
    if not gap and sc is not None:
        L += ["| coverage@2cm | coverage@1cm | F-score@2cm | Chamfer-L1 (m) | views | camera path (m) | base path (m) |",
              "|---|---|---|---|---|---|---|",
              f"| {_f(sc['coverage@2cm'])} | {_f(sc['coverage@1cm'])} | {_f(sc['fscore@2cm'])} | "
              f"{_f(sc['chamfer_l1_m'], '{:.4f}')} | {_f(sc['views'], '{}')} | {_f(sc['camera_path_m'])} | "
              f"{_f(sc['base_path_m'])} |", "",
              "![the scan's cloud](episodes/ep_00001/recon/cloud.png) ![coverage per view](episodes/ep_00001/recon/coverage.png)",
              ""]
    exp = s.get("export")
    L += ["## 3. Export", "", f"`{exp['path']}`: {exp['points']} points" if exp else "No cloud (the scan did not finish).", ""]
    L += ["## Replay", "", f"- the whole mission: `rerun {os.path.join(run_dir, 'recording.rrd')}`"
          if s.get("recording") else "- no whole-mission recording (rerun-sdk is not installed)",
          f"- one phase: `lime-sim view {run_dir} --episode 0` (navigation), `--episode 1` (scan)", ""]
    path = os.path.join(run_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(L) + "\n")
    return path


class _After:
    """A recording stream whose ``step`` times are shifted by ``offset`` (the scan's views follow the navigation's)."""

    def __init__(self, rec: Any, offset: int) -> None:
        self._rec, self._offset = rec, offset

    def set_time(self, timeline: str, *, sequence: int | None = None, **kw: Any) -> Any:
        return self._rec.set_time(timeline, sequence=None if sequence is None else sequence + self._offset, **kw)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rec, name)


def write_mission_recording(run_dir: str, out: str | None = None) -> str | None:
    """``run_dir/recording.rrd``: the navigation's steps and then the scan's on one ``step`` timeline, from the run
    folder's own records (as ``lime-sim view`` replays one episode). None without rerun-sdk or finished phases."""
    try:
        import rerun as rr
    except ImportError:
        return None
    from lime_sim.tasks.replay import load_episode
    from lime_sim.viz.rerun_view import APP_ID, ViewError, log_episode

    eps = []
    for i in (NAV_EPISODE, SCAN_EPISODE):
        try:
            eps.append(load_episode(run_dir, i))
        except ViewError:
            break
    if not eps:
        return None
    out = out or os.path.join(run_dir, "recording.rrd")
    rec = rr.RecordingStream(APP_ID, recording_id=f"{os.path.basename(os.path.normpath(run_dir))}-mission")
    rec.save(out)
    try:
        offset = 0
        for ep in eps:
            log_episode(_After(rec, offset) if offset else rec, ep)
            offset += len(ep.steps) + 1
    finally:
        rec.flush()
        rec.disconnect()
    return out


__all__ = ["MISSION_FILE", "MISSION_SCAN_STRATEGY", "MissionConfig", "MissionError", "export_cloud", "finish_mission",
           "mission_summary", "nav_config", "read_arrival", "read_mission_file", "run_mission", "scan_config",
           "write_mission_recording", "write_mission_report"]
