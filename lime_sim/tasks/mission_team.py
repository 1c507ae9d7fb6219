"""A team mission: several robots walk to a named object, each with its own stop, then scan it together.

Task Description
    A :class:`~lime_sim.tasks.mission.MissionConfig` with ``robots`` > 1. Two team episodes
    (:func:`~lime_sim.tasks.multi.run_team`: rounds in which every robot takes one step of the one loop, its planners
    treating the others as obstacles), in one run folder:

    1. ``navigate/``: every robot walks to the target from its own start ("go to the <target>", navigation's strategy)
       until its own stop rule says it has arrived, or the step limit; each records what it perceived at its last
       view (``arrival.json``, as a single mission's walk does). The first robot that stops itself on a sighting
       tells the others where its pointer and depth put the target (``share_sightings``): while their own pointer
       does not see it, they walk there first.
    2. ``scan/``: the team scans the target from where the walks ended, each robot at its end pose with its camera
       aimed at its own estimate of the target; a robot whose pointer did not see it at the end is aimed at the
       estimate of the first robot that did (what that robot perceived, shared), or, when none did, keeps its last
       view as it was. Candidates of the scan's strategy near the seen surface draw a robot that stopped far off
       there. The work is split through
       what the team shares: one visited-view list and one fused volume and TSDF (the ``team_scan_coverage`` judge),
       so every robot's strategy scores its candidates against the views the whole team has taken, and the scan's
       ``scan_views`` views (the start views included) are taken in ``ceil((scan_views − robots) / robots)`` rounds
       (rounded up to whole rounds: ``robots`` × (rounds + 1) views in all).
       The scan region is seeded from the start view of the first robot whose pointer saw the target (robots that saw
       it scan first), and grows with the surface the team fuses.

    The cloud is exported next to the report.
What it reads
    What a single mission reads, per robot: the policy, its own renders and poses, and the other robots' footprints
    and reserved paths (their planners' obstacles). The judges and metrics alone read the target's box and surface.
Run folder (``runs/mission-<time>-<id>/``)
    ``mission.yaml`` (the mission, what ``--resume`` reads back), ``navigate/`` and ``scan/`` (team run folders:
    ``config.yaml``, ``team.json``, ``team_topdown.png``, ``report.md``, ``robot<k>/``), ``cloud.ply``,
    ``mission.json`` and ``report.md`` (:func:`~lime_sim.tasks.mission.finish_mission`). A phase counts as done once its ``team.json`` exists; ``resume`` runs the
    phase that has none again from its start. ``lime-sim view`` replays single-robot folders only, so a team
    mission has no Rerun recording; its pictures are the two phases' top-down maps.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import yaml

from lime_sim.tasks.config import Component, EpisodeConfig
from lime_sim.tasks.mission import (
    MissionConfig,
    MissionError,
    _f,
    _first_line,
    _unfinished,
    finish_mission,
    nav_config,
    scan_config,
)

if TYPE_CHECKING:
    from lime_sim.tasks.multi import TeamConfig

#: the team mission's two phases (team run folders inside the mission's folder)
NAV_DIR, SCAN_DIR = "navigate", "scan"
TEAM_FILE = "team.json"
#: the team's one fused cloud (the first scanning robot records it), relative to the mission's folder
TEAM_CLOUD = os.path.join(SCAN_DIR, "robot0", "recon", "cloud.ply")


def mission_starts(m: MissionConfig) -> list[tuple[float, float, float]]:
    """Every robot's start (x, y, yaw°): ``m.start`` (or the scene's first spawn), then ``m.team_starts``, then the
    scene's other spawns and free poses drawn in its rooms (:func:`~lime_sim.tasks.multi.team_starts`, seed ``m.seed``)."""
    from lime_sim.tasks.multi import team_starts
    from lime_sim.world.catalog import load_scene

    sc = load_scene(m.scene, m.scene_seed)
    first = m.start if m.start is not None else (tuple(sc.spec.robots[0].pose) if sc.spec.robots else None)
    if first is None:
        raise MissionError(f"scene {m.scene!r} has no robot spawn; give a start x,y,yaw")
    given = [tuple(float(v) for v in first), *[tuple(float(v) for v in s) for s in m.team_starts]]
    if len(given) > m.robots:
        raise MissionError(f"{len(given)} starts for {m.robots} robots")
    try:
        return team_starts(sc, m.robots, m.seed, given)  # type: ignore[arg-type]
    except ValueError as e:
        raise MissionError(str(e)) from None


def team_nav_phase(m: MissionConfig, starts: list[tuple[float, float, float]]) -> TeamConfig:
    """The walks: one navigation episode per robot (a single mission's :func:`~lime_sim.tasks.mission.nav_config`
    from its start), in rounds of one step each."""
    from lime_sim.tasks.multi import TeamConfig

    robots = []
    for k, s in enumerate(starts):
        try:
            c = nav_config(m.model_copy(update={"start": s}))
        except MissionError as e:
            raise MissionError(f"robot {k}: {e}") from None
        robots.append(c.model_copy(update={"task": "team-navigate", "recorders": [r for r in c.recorders if r.name != "gif"],
                                           "labels": {**c.labels, "robot": k}}))
    return TeamConfig(task="team-navigate", robots=robots, rounds=m.nav_steps, shared_visited=False, share_sightings=True)


def read_arrivals(run_dir: str, n: int) -> list[dict | None]:
    """Each robot's ``arrival.json`` from the walks (None where it has none)."""
    out: list[dict | None] = []
    for k in range(n):
        p = os.path.join(run_dir, NAV_DIR, f"robot{k}", "arrival.json")
        if os.path.isfile(p):
            with open(p) as f:
                out.append(json.load(f))
        else:
            out.append(None)
    return out


def scan_order(arrivals: list[dict | None]) -> list[int]:
    """The robots that scan: those whose pointer saw the target at the end of their walk first, the one that saw it
    nearest (its own pointed depth) first, since the first one's start view seeds the scan region; then the others
    in robot order. A robot with no arrival does not scan."""
    def key(k: int) -> tuple[bool, float, int]:
        a = arrivals[k] or {}
        d = (a.get("look") or {}).get("depth_m")
        return (a.get("target_point") is None, float(d) if isinstance(d, int | float) else float("inf"), k)

    have = [k for k, a in enumerate(arrivals) if a is not None and a.get("base_xy_yaw") is not None]
    return sorted(have, key=key)


def scan_rounds(views: int, n: int) -> int:
    """Rounds in which ``n`` robots take ``views`` views in all, their ``n`` start views included (at least 1)."""
    return max(1, math.ceil((views - n) / n))


def team_scan_phase(m: MissionConfig, arrivals: list[dict | None]) -> tuple[TeamConfig, list[int]]:
    """The team scan: each scanning robot's scan config of a single mission (:func:`~lime_sim.tasks.mission.scan_config`
    from its arrival), judged by ``team_scan_coverage`` (one volume, one TSDF), one visited-view list."""
    from lime_sim.tasks.multi import TeamConfig

    order = scan_order(arrivals)
    if not order:
        raise MissionError("no robot recorded where its walk ended: nothing to start the scan from")
    rounds = scan_rounds(m.scan_views, len(order))
    shared = arrivals[order[0]].get("target_point")  # type: ignore[union-attr]
    robots: list[EpisodeConfig] = []
    for i, k in enumerate(order):
        a = dict(arrivals[k])  # type: ignore[arg-type]
        aim = "its own target point" if a.get("target_point") is not None else "its last view"
        if a.get("target_point") is None and shared is not None:  # told where the team saw it
            a["target_point"], aim = shared, f"robot {order[0]}'s target point"
        c = scan_config(m, a)
        rec = [Component(name="steps")] + ([Component(name="recon")] if i == 0 else [])  # the team's one cloud
        robots.append(c.model_copy(update={
            "task": "team-scan", "judge": c.judge.model_copy(update={"name": "team_scan_coverage"}), "recorders": rec,
            "stop": c.stop.model_copy(update={"max_steps": rounds}),
            "labels": {**c.labels, "robot": k, "aim": aim}}))
    return TeamConfig(task="team-scan", robots=robots, rounds=rounds, shared_visited=True), order


def _phase_done(run_dir: str, phase: str) -> bool:
    return os.path.isfile(os.path.join(run_dir, phase, TEAM_FILE))


def _read_team(run_dir: str, phase: str) -> dict | None:
    p = os.path.join(run_dir, phase, TEAM_FILE)
    if not os.path.isfile(p):
        return None
    with open(p) as f:
        return json.load(f)


def _fresh(path: str) -> None:
    """An interrupted phase's folder (no team.json) starts again empty."""
    import shutil

    if os.path.isdir(path) and not os.path.isfile(os.path.join(path, TEAM_FILE)):
        shutil.rmtree(path)


def run_team_mission(m: MissionConfig, run_dir: str, resume: bool, quiet: bool = False,
                     echo: Callable[[str], object] = print) -> str:
    """Run (or finish) the team mission ``m`` in ``run_dir`` (the mission file is already written); returns it."""
    from lime_sim.tasks.multi import run_team

    n = m.robots
    starts = mission_starts(m)
    nav = team_nav_phase(m, starts)  # checked (every target walk, every start) before anything runs
    if not _phase_done(run_dir, NAV_DIR):
        echo(f"mission 1/2: {n} robots walk to the {m.target!r} in {m.scene} (each with its own stop, at most "
             f"{m.nav_steps} steps), from " + "; ".join(f"({x:.2f}, {y:.2f}, {yw:.0f}°)" for x, y, yw in starts))
        _fresh(os.path.join(run_dir, NAV_DIR))
        run_team(nav.model_copy(update={"out_dir": os.path.join(run_dir, NAV_DIR)}))
    arrivals = read_arrivals(run_dir, n)
    nav_out = _read_team(run_dir, NAV_DIR) or {}
    if nav_out.get("team", {}).get("status") == "ok" and scan_order(arrivals):
        scan, order = team_scan_phase(m, arrivals)
        if not _phase_done(run_dir, SCAN_DIR):
            saw = [k for k in order if arrivals[k].get("target_point") is not None]  # type: ignore[union-attr]
            echo(f"mission 2/2: robots {', '.join(map(str, order))} scan the {m.target!r} from where they stopped "
                 f"({m.scan_views} views in {scan.rounds} rounds, one shared volume; "
                 + (f"robot {order[0]}'s pointer saw it: its start view seeds the region)" if saw else
                    "no pointer saw it at the end: each starts from its last view)"))
            _fresh(os.path.join(run_dir, SCAN_DIR))
            run_team(scan.model_copy(update={"out_dir": os.path.join(run_dir, SCAN_DIR)}))
    finish_mission(run_dir, m)
    return run_dir


def team_mission_summary(run_dir: str, m: MissionConfig) -> dict[str, Any]:
    """The team mission's numbers from its run folder (what ``mission.json`` and ``report.md`` hold)."""
    from lime_sim.tasks.nav_stop import OWN_STOP_REASONS
    from lime_sim.tasks.navigation import nav_spl, nav_success

    out: dict[str, Any] = {"scene": m.scene, "target": m.target, "policy": m.policy, "seed": m.seed, "robots": m.robots,
                           "team": True}
    nav = _read_team(run_dir, NAV_DIR)
    arrivals = read_arrivals(run_dir, m.robots)
    if nav is not None:
        starts = mission_starts(m)
        rows = []
        for k, r in enumerate(nav["robots"]):
            met, final = r.get("metrics") or {}, (r.get("judge") or {}).get("final") or {}
            a = arrivals[k] or {}
            rows.append({"robot": k, "status": r["status"], "steps": r["steps"], "stopped_by": r["stopped_by"],
                         "own_stop": r["stopped_by"] in OWN_STOP_REASONS, "distance_to_target_m": final.get("distance_m"),
                         "judge_success": met.get("final_success"), "success": nav_success(r), "spl": nav_spl(r),
                         "path_m": met.get("nav_path_m", met.get("base_path_m")), "shortest_path_m": met.get("shortest_path_m"),
                         "collisions": met.get("collisions"), "start": list(starts[k]),
                         "end_base_xy_yaw": a.get("base_xy_yaw"), "pointer_in_view": a.get("in_view"),
                         "target_point": a.get("target_point")})
        t = nav["team"]
        out["navigation"] = {"status": t["status"], "error": _first_line(t.get("error")),
                             "robots": rows, "overlaps": t["overlaps"], "robot_contacts": t["robot_contacts"],
                             "episode_s": t["episode_ms"] / 1e3, "any_success": any(x["success"] for x in rows),
                             "any_saw_target": any(x["target_point"] is not None for x in rows),
                             "shared_sighting": t.get("sighting")}
    scan = _read_team(run_dir, SCAN_DIR)
    if scan is not None:
        t = scan["team"]
        final = t.get("final") or {}
        order = scan_order(arrivals)
        try:
            with open(os.path.join(run_dir, SCAN_DIR, "config.yaml")) as f:
                aims = [(r.get("labels") or {}).get("aim") for r in (yaml.safe_load(f) or {}).get("robots", [])]
        except OSError:
            aims = []
        out["scan"] = {"status": t["status"], "error": _first_line(t.get("error")),
                       "robots": order, "aims": aims, "views": t["views"], "rounds": final.get("round"),
                       "coverage@2cm": final.get("coverage@2cm"),
                       "coverage@1cm": (scan["robots"][0].get("metrics") or {}).get("coverage@1cm"),
                       "fscore@2cm": (scan["robots"][0].get("metrics") or {}).get("fscore@2cm"),
                       "camera_path_m": [(r.get("metrics") or {}).get("camera_path_m") for r in scan["robots"]],
                       "overlaps": t["overlaps"], "robot_contacts": t["robot_contacts"], "episode_s": t["episode_ms"] / 1e3,
                       "curve": [p.get("coverage@2cm") for p in scan.get("curve", [])]}
    elif nav is not None:
        out["scan"] = {"status": "not run", "error": "the walks failed: nothing to start the scan from"
                       if nav["team"]["status"] != "ok" else "no robot recorded where its walk ended"}
    return out


def write_team_mission_report(run_dir: str, m: MissionConfig, s: dict[str, Any]) -> str:
    """``report.md``: every robot's walk, the team scan's coverage and views, the export, the pictures."""
    L = [f"# team mission: {m.robots} robots, the {m.target} in {m.scene} (run seed {m.seed})", "",
         f"Policy `{m.policy}`" + (f" (`{m.checkpoint}`)" if m.checkpoint else " (the shipped checkpoint)")
         + f"; walks `{m.nav_strategy}` with each robot's own stop (at most {m.nav_steps} steps); the scan "
         f"`{m.scan_strategy}` with the team's own region, one shared volume and visited-view list. The judges only "
         "score (the verdicts and distances below read the target's true box).", ""]
    nav = s.get("navigation")
    L += ["## 1. The walks (`navigate/`)", ""]
    gap = _unfinished(nav, "Not finished.")
    L += gap
    if not gap and nav is not None:
        L += ["| robot | start (x, y, yaw°) | ended by | steps | distance to target (m) | judge's verdict (score) | SPL | "
              "path (m) | shortest walk (m) | its pointer saw the target at the end |", "|---|---|---|---|---|---|---|---|---|---|"]
        for r in nav["robots"]:
            st = ", ".join(f"{v:.2f}" for v in r["start"]) if r.get("start") else "–"
            L.append(f"| {r['robot']} | {st} | {'its own stop' if r['own_stop'] else r['stopped_by']} | {r['steps']} | "
                     f"{_f(r['distance_to_target_m'])} | {'accepted' if r['judge_success'] else 'not accepted'} | "
                     f"{_f(r['spl'])} | {_f(r['path_m'])} | {_f(r['shortest_path_m'])} | "
                     f"{'yes' if r['target_point'] is not None else 'no'} |")
        sh = nav.get("shared_sighting")
        L += ["", (f"Shared sighting: robot {sh['robot']} stopped itself after its step {sh['step']} seeing the {m.target} at "
                   f"({', '.join(f'{v:.2f}' for v in sh['point'])}); the others were offered poses 1 m from it."
                   if sh else "No robot stopped itself on a sighting before the others ended: nothing was shared."), "",
              f"Footprint overlaps {nav['overlaps']}, robot–robot contacts {nav['robot_contacts']}.", "",
              f"![the walks, top-down]({NAV_DIR}/team_topdown.png)", ""]
    sc = s.get("scan")
    L += [f"## 2. The team scan (`{SCAN_DIR}/`)", ""]
    gap = _unfinished(sc, "Not run.")
    L += gap
    if not gap and sc is not None:
        L += ["| robots (scan order) | coverage@2cm | coverage@1cm | F-score@2cm | views | rounds | camera path per robot (m) |",
              "|---|---|---|---|---|---|---|",
              f"| {', '.join(map(str, sc['robots']))} | {_f(sc['coverage@2cm'])} | {_f(sc['coverage@1cm'])} | "
              f"{_f(sc['fscore@2cm'])} | {sc['views']} | {_f(sc['rounds'], '{}')} | "
              f"{' / '.join(_f(v) for v in sc['camera_path_m'])} |", "",
              "Start aims: " + "; ".join(f"robot {k} at {a}" for k, a in zip(sc["robots"], sc.get("aims") or [], strict=False))
              + ".", "",
              "Team coverage@2cm after each round (the start views first): "
              + ", ".join(_f(v) for v in sc["curve"]) + ".", "",
              f"Footprint overlaps {sc['overlaps']}, robot–robot contacts {sc['robot_contacts']}.", "",
              f"![the scan, top-down]({SCAN_DIR}/team_topdown.png)", ""]
    exp = s.get("export")
    L += ["## 3. Export", "", f"`{exp['path']}`: {exp['points']} points" if exp else "No cloud (the scan did not finish).", "",
          "`lime-sim view` replays single-robot run folders; each robot's step records are in `navigate/robot<k>/` and "
          "`scan/robot<k>/`.", ""]
    path = os.path.join(run_dir, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(L) + "\n")
    return path


__all__ = ["NAV_DIR", "SCAN_DIR", "TEAM_CLOUD", "mission_starts", "read_arrivals",
           "run_team_mission", "scan_order", "scan_rounds", "team_mission_summary", "team_nav_phase", "team_scan_phase",
           "write_team_mission_report"]
