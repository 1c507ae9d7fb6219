"""``lime-sim mission`` and ``lime-sim demo mission``: walk to a named object, scan it, export its cloud."""

from __future__ import annotations

import os

import typer

from lime_sim.cli.navigate import (
    SMALL_CAMERA,
    _check_policies,
    _check_robots,
    _check_start,
    _ckpt_note,
    _load_scene,
    _parse_start,
    _resolve_target,
)
from lime_sim.cli.options import BACKEND_HELP, backend_option, check_strategy, fail
from lime_sim.cli.scan import demo_app
from lime_sim.tasks.navigation import NAV_STRATEGY
from lime_sim.tasks.scan import SCAN_STRATEGY

#: the demo's mission: from the living room of two_rooms (the spawn, 6.8 m walk through the door) to the red bowl on
#: the kitchen's counter, with every default (navigation's strategy and own stop, the scan's strategy and own region).
#: The walk used ``mean`` while v11 shipped (it stopped itself 1.1 m from the bowl); with v12 ``mean`` ran its 10 steps
#: and ended 2.17 m away with the scan seeded on something else (coverage 0.00), so the demo now takes navigation's
#: default like every other walk.
DEMO = {"scene": "two_rooms", "target": "red bowl", "nav_strategy": NAV_STRATEGY}


def _mission(m, out: str | None, quiet: bool) -> str:
    """Run the mission ``m`` (a :class:`~lime_sim.tasks.mission.MissionConfig`) and print where its results are."""
    import time

    from lime_sim.tasks.mission import MissionError, run_mission

    t0 = time.time()
    try:
        d = run_mission(m, out=out, quiet=quiet, echo=typer.echo)
    except FileExistsError as e:
        fail(str(e))
    except MissionError as e:
        fail(str(e))
    _echo_results(d, time.time() - t0)
    return d


def _echo_results(d: str, seconds: float) -> None:
    import json

    with open(os.path.join(d, "mission.json")) as f:
        s = json.load(f)
    if s.get("team"):
        _echo_team_results(d, s, seconds)
        return
    nav, scan = s.get("navigation") or {}, s.get("scan") or {}
    if nav.get("status") == "ok":
        typer.echo(f"navigation: {_walk_line(nav, s['target'])}")
    else:
        typer.echo(f"navigation failed: {nav.get('error')}", err=True)
    if scan.get("status") == "ok":
        typer.echo(f"scan: coverage@2cm {scan['coverage@2cm']:.2f} after {scan['views']} views")
    else:
        typer.echo(f"scan {scan.get('status', 'not run')}: {scan.get('error')}", err=True)
    _echo_files(d, s, seconds)


def _walk_line(w: dict, target: str) -> str:
    """How one walk ended: its stop, steps, path, distance to the target and the judge's verdict."""
    dist = w.get("distance_to_target_m")
    return (f"{'stopped itself' if w['own_stop'] else 'ended by ' + str(w['stopped_by'])} after {w['steps']} steps and "
            f"{w['path_m']:.1f} m" + (f", {dist:.2f} m from the {target}" if dist is not None else "")
            + f" (judge: {'accepted' if w['judge_success'] else 'not accepted'})")


def _echo_files(d: str, s: dict, seconds: float) -> None:
    """Where the report, cloud and recording are; exit 1 when a phase did not finish ok."""
    exp = s.get("export")
    for label, p in (("report", os.path.join(d, "report.md")), ("cloud", exp["path"] if exp else None),
                     ("recording", s.get("recording"))):
        if p and os.path.exists(p):
            typer.echo(f"{label:>9}: {p}" + (f" ({exp['points']} points)" if label == "cloud" and exp else ""))
    typer.echo(f"mission finished in {seconds:.0f} s")
    if (s.get("navigation") or {}).get("status") != "ok" or (s.get("scan") or {}).get("status") != "ok":
        raise typer.Exit(1)


def _echo_team_results(d: str, s: dict, seconds: float) -> None:
    nav, scan = s.get("navigation") or {}, s.get("scan") or {}
    if nav.get("status") == "ok":
        for r in nav["robots"]:
            typer.echo(f"robot {r['robot']}: {_walk_line(r, s['target'])}")
    else:
        typer.echo(f"the walks failed: {nav.get('error')}", err=True)
    if scan.get("status") == "ok":
        typer.echo(f"team scan (robots {', '.join(map(str, scan['robots']))}): coverage@2cm {scan['coverage@2cm']:.2f} "
                   f"after {scan['views']} views in {scan['rounds']} rounds")
    else:
        typer.echo(f"scan {scan.get('status', 'not run')}: {scan.get('error')}", err=True)
    _echo_files(d, s, seconds)


def _check_lime(policy: str, ckpt: str | None) -> None:
    """Fail fast, before any folder exists, when LIME's checkpoint is missing or not usable (truncated, corrupted,
    wrong shapes, a bad config.json, NaN weights)."""
    if policy != "lime":
        return
    from lime_sim.cli.options import check_lime_checkpoint

    check_lime_checkpoint(ckpt)


def _resume_mission(resume: str, quiet: bool) -> None:
    import time

    from lime_sim.tasks.mission import MissionError, run_mission

    t0 = time.time()
    try:
        d = run_mission(resume=resume, quiet=quiet, echo=typer.echo)
    except MissionError as e:
        raise typer.BadParameter(str(e), param_hint="--resume") from None
    _echo_results(d, time.time() - t0)


def _parse_starts(start: str | None, robots: int) -> list[tuple[float, float, float]]:
    """``--start``: one pose x,y,yaw°, or one per robot separated by ``;`` (robot 0's first)."""
    poses = [p for p in (start or "").split(";") if p.strip()]
    if len(poses) > robots:
        raise typer.BadParameter(f"{len(poses)} start poses for {robots} robot{'s' if robots != 1 else ''} (give at most "
                                 "one per robot, separated by ';')", param_hint="--start")
    return [p for p in (_parse_start(x.strip()) for x in poses) if p is not None]


def _mission_config(scene: str | None, target: str | None, start: str | None, policy: str, ckpt: str | None,
                    nav_strategy: str, nav_steps: int, scan_strategy: str, views: int, samples: int, seed: int,
                    scene_seed: int, robot: str, small: bool, export: str, renderer: str, backend: str, robots: int = 1,
                    intent: str | None = None):
    """``mission``'s options checked against the registries and the scene (exit 2) and turned into a MissionConfig."""
    from lime_sim.tasks.mission import EXPORT_FORMATS, MissionConfig

    if not scene or not target:
        raise typer.BadParameter("give --scene and --target (or --resume a mission folder)")
    _check_policies([policy])
    check_strategy(nav_strategy, "--nav-strategy")
    check_strategy(scan_strategy, "--scan-strategy")
    _check_robots([robot])
    if export not in EXPORT_FORMATS:
        raise typer.BadParameter(f"{export!r}: the cloud is exported as {' or '.join(EXPORT_FORMATS)}", param_hint="--export")
    starts = _parse_starts(start, robots)
    sc = _load_scene(scene, scene_seed)
    for st in starts:
        _check_start(sc, st)
    target = _resolve_target(sc, target)
    if intent is not None:
        from lime_sim.cli.run import check_intent

        check_intent(intent, "--intent", target)
    _check_lime(policy, ckpt)
    if robots > 1 and views < robots + 1:
        raise typer.BadParameter(f"{views} views for {robots} robots: the team needs its {robots} start views and at "
                                 "least one more", param_hint="--views")
    return MissionConfig(scene=scene, scene_seed=scene_seed, target=target, start=starts[0] if starts else None,
                         team_starts=starts[1:], robots=robots, policy=policy, checkpoint=ckpt,
                         seed=seed, embodiment=robot, nav_strategy=nav_strategy, nav_steps=nav_steps,
                         scan_strategy=scan_strategy, scan_views=views, scan_samples=samples, renderer=renderer,
                         backend=backend, export=export, nav_intent=intent, **({"camera": SMALL_CAMERA} if small else {}))


def mission(
    scene: str = typer.Option(None, help="Scene file or preset (e.g. two_rooms)."),
    target: str = typer.Option(None, help="The object to walk to and scan: its name, or words that name it alone."),
    intent: str = typer.Option(None, help="The walk's words, said at every step ('{target}' is the target's name), "
                               "e.g. 'find the {target}'; default: navigation's three phrasings in turn."),
    start: str = typer.Option(None, help="Start base pose x,y,yaw° (default: the scene's spawn); with --robots, one "
                              "per robot separated by ';' (those not given are drawn in the scene's rooms)."),
    robots: int = typer.Option(1, min=1, max=6, help="Robots: more than one walk to the target each with its own "
                               "stop, then scan it together (one shared volume; --views in all)."),
    policy: str = typer.Option("lime", help="Policy of both phases (the shipped LIME checkpoint by default)."),
    ckpt: str = typer.Option(None, help="LIME checkpoint directory (default: the shipped one, lime_sim/checkpoints/lime-small)."),
    nav_strategy: str = typer.Option(NAV_STRATEGY, help="Selection strategy of the walk (navigation's default)."),
    nav_steps: int = typer.Option(10, min=1, help="Step limit of the walk (it ends earlier at the robot's own stop)."),
    scan_strategy: str = typer.Option(SCAN_STRATEGY, help="Selection strategy of the scan (scanning's default)."),
    views: int = typer.Option(12, min=2, help="Views of the scan, its start view included."),
    samples: int = typer.Option(8, min=1, help="Policy samples per scan step (the walk draws 5)."),
    seed: int = typer.Option(0, help="Run seed."),
    scene_seed: int = typer.Option(0, help="Preset seed for --scene."),
    robot: str = typer.Option("legged_arm", help="Embodiment: legged_arm (default) or fetch."),
    small: bool = typer.Option(False, "--small", help="320×180 camera for both phases (faster; a coarser scan)."),
    export: str = typer.Option("ply", "--export", help="Format of the exported cloud: ply or pcd."),
    renderer: str = typer.Option("auto", help="PyBullet renderer: auto, egl, tiny."),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    out: str = typer.Option(None, help="Run folder (default runs/mission-<time>-<id>)."),
    resume: str = typer.Option(None, help="Finish an interrupted mission (its folder); its own options are used."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
) -> None:
    """Walk to the --target with the robot's own stop, scan it with the robot's own region, export its cloud.

    Both phases are the one loop with the policy in charge: the walk repeats "go to the <target>" until the robot's own stop rule says it has arrived (or the step limit); the scan starts where the walk ended, its camera aimed where the robot's own pointer and depth put the target, and fuses its views into a cloud. The judges only score.

    One run folder: report.md, cloud.ply, recording.rrd (the whole mission) and the two episodes (`lime-sim view RUN --episode 0|1`).

    With --robots N (a team mission) every robot walks with its own stop, then the team scans from where the walks ended, sharing one volume and its visited views, so each robot's strategy picks views the others have not taken; the folder holds the two team runs (navigate/, scan/, each with a top-down map), report.md and cloud.ply.

    Exits 2 on bad input (unknown scene, target, policy or strategy; a start outside the rooms) and 1 when a phase failed.
    """
    if resume:
        _resume_mission(resume, quiet)
        return
    m = _mission_config(scene, target, start, policy, ckpt, nav_strategy, nav_steps, scan_strategy, views, samples, seed,
                        scene_seed, robot, small, export, renderer, backend, robots, intent)
    if not quiet:
        team = f"{robots} × {robot}" if robots > 1 else robot
        typer.echo(f"mission ({team}): the {m.target!r} in {scene}; {policy}{_ckpt_note(policy, ckpt)}, walk "
                   f"{nav_strategy} with its own stop, scan {scan_strategy} with its own region")
    _mission(m, out, quiet)


def demo_mission(
    policy: str = typer.Option("lime", help="Policy (the shipped LIME checkpoint by default)."),
    ckpt: str = typer.Option(None, "--ckpt", help="LIME checkpoint directory (default: the shipped one)."),
    robots: int = typer.Option(1, min=1, max=6, help="Robots (2: a second robot starts in the kitchen, and the two "
                               "scan the bowl together)."),
    out: str = typer.Option(None, help="Run folder (default runs/mission-<time>-<id>)."),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Mission demo: from the living room of two_rooms, walk to the red bowl on the kitchen's counter until the robot stops itself, scan it (12 views, own region), export its cloud."""
    from lime_sim.tasks.mission import MissionConfig

    _check_policies([policy])
    _check_lime(policy, ckpt)
    m = MissionConfig(**DEMO, policy=policy, checkpoint=ckpt, robots=robots)
    if not quiet:
        typer.echo(f"mission demo: the {DEMO['target']} in {DEMO['scene']}'s kitchen from the living room; "
                   f"{policy}{_ckpt_note(policy, ckpt)}, walk {DEMO['nav_strategy']} with its own stop, scan "
                   f"{m.scan_strategy} with its own region")
    _mission(m, out, quiet)


def register(app: typer.Typer) -> None:
    app.command("mission")(mission)
    demo_app.command("mission")(demo_mission)
