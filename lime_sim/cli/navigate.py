"""``lime-sim navigate``, ``lime-sim team`` (multi-robot scenes) and ``lime-sim demo navigate``."""

from __future__ import annotations

import math
import os

import typer

from lime_sim.cli.options import (
    BACKEND_HELP,
    backend_option,
    check_lime_checkpoint,
    check_policy,
    check_strategy,
    fail,
)
from lime_sim.cli.scan import demo_app
from lime_sim.registry import did_you_mean
from lime_sim.tasks.nav_task import TABLE_FILE, navigate_table
from lime_sim.tasks.nav_task import policy_params as _policy_params
from lime_sim.tasks.navigation import NAV_STRATEGY

SMALL_CAMERA = {"width": 320, "height": 180, "f": 150.0, "preview_width": 160}


ROBOT_HELP = "Embodiment: legged_arm (default), fetch (mani-skill's wheeled Fetch) or free_camera."
STRATEGY_HELP = (f"Sample selection strategy (navigation's default: {NAV_STRATEGY} with its 1 m overshoot guard, measured "
                 "best for navigation on val; "
                 "also frontier_then_mean, frontier_steer_then_mean, explore_then_approach, look_then_mean, mean, ...).")
STOP_HELP = ("How an episode ends: own (the robot's own stop: LIME's pointer and its own depth say it has arrived, "
             "then one framing step to where its own depth says the object is seen whole and near, when it is not; "
             "the oracle's privileged stop at its goal), unframed (the own stop without the framing step), judge (the judge's first success ends it: the old rule, for "
             "comparison) or look (the own stop's look recorded in every step's stop_look, never stopping on it: for "
             "choosing the rule's thresholds on val).")


def _check_stop(stop: str) -> str:
    from lime_sim.tasks.navigation import NAV_STOPS

    if stop not in NAV_STOPS:
        raise typer.BadParameter(f"{stop!r}: " + " or ".join(NAV_STOPS) + did_you_mean(stop, list(NAV_STOPS)),
                                 param_hint="--stop")
    return stop


def _check_policies(names: list[str], hint: str = "--policy") -> list[str]:
    """Every name must be a registered policy (the registry's message has "did you mean")."""
    if not names:
        raise typer.BadParameter("give at least one policy", param_hint=hint)
    return [check_policy(n, hint) for n in names]


def _check_robots(names: list[str], hint: str = "--robot") -> list[str]:
    """Registered embodiments that navigation knows; Fetch also needs mani-skill's assets."""
    from lime_sim.embodiment import ROBOTS
    from lime_sim.embodiment.base import load_builtin_robots
    from lime_sim.registry import RegistryError
    from lime_sim.tasks.navigation import nav_body

    load_builtin_robots()
    if not names:
        raise typer.BadParameter("give at least one embodiment", param_hint=hint)
    for n in names:
        try:
            ROBOTS.get(n)
            nav_body(n)
        except (RegistryError, ValueError) as e:
            raise typer.BadParameter(str(e), param_hint=hint) from None
        if n == "fetch":
            from lime_sim.embodiment.fetch import FetchAssetsMissing, fetch_urdf_path

            try:
                fetch_urdf_path()
            except FetchAssetsMissing as e:
                raise typer.BadParameter(str(e), param_hint=hint) from None
    return names


def _split(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def _parse_start(start: str | None) -> tuple[float, float, float] | None:
    if not start:
        return None
    try:
        vals = tuple(float(v) for v in start.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 3 or not all(map(math.isfinite, vals)):
        raise typer.BadParameter(f"{start!r}: give x,y,yaw (metres, metres, degrees), e.g. --start 1.2,2.2,0",
                                 param_hint="--start")
    return vals  # type: ignore[return-value]


def _load_scene(scene: str, scene_seed: int):
    from lime_sim.world.catalog import load_scene

    try:
        return load_scene(scene, scene_seed)
    except (ValueError, OSError) as e:  # SceneError is a ValueError; a missing file an OSError
        raise typer.BadParameter(str(e), param_hint="--scene") from None


def _check_start(sc, start: tuple[float, float, float] | None) -> None:
    """A ``--start`` inside one of the scene's rooms (else the robot would plan in the void)."""
    if start is not None and sc.room_of(start[:2]) is None:
        rooms = ", ".join(f"{r.name} {[round(v, 2) for v in r.footprint]}" for r in sc.rooms)
        raise typer.BadParameter(f"({start[0]:g}, {start[1]:g}) lies outside every room of scene {sc.name!r} (rooms: {rooms})",
                                 param_hint="--start")


def _resolve_target(sc, target: str) -> str:
    """The scene's name for the object a user's ``--target`` names (:meth:`Scene.resolve_name`: "fridge", "the Steel
    Fridge" → "steel fridge"), said on the terminal when it differs; otherwise a BadParameter with the candidates."""
    try:
        name = sc.resolve_name(target)
    except KeyError as e:
        raise typer.BadParameter(f"{e.args[0]} (objects: {_some_objects(sc)})", param_hint="--target") from None
    if name != target:
        typer.echo(f"--target {target!r}: the {name} of scene {sc.name!r}")
    return name


def _check_target(sc, target: str) -> None:
    """An object of the scene; otherwise "did you mean" and a few of the scene's object names."""

    names = sorted({i.name for i in sc.objects})
    if target in names:
        return
    hint = did_you_mean(target, names)
    raise typer.BadParameter(f"no object named {target!r} in scene {sc.name!r}{hint} (objects: {_some_objects(sc)})",
                             param_hint="--target")


def _some_objects(sc) -> str:
    """The scene's object names for an error message, the first 20."""
    names = sorted({i.name for i in sc.objects})
    return ", ".join(names[:20]) + (f", … ({len(names)} in all)" if len(names) > 20 else "")


def _episode_errors(run_dir: str) -> list[str]:
    from lime_sim.tasks.runs import read_episodes

    return [r["error"] for r in read_episodes(os.path.join(run_dir, "episodes.jsonl")) if r["status"] != "ok"]


def _echo_paths(run_dir: str) -> None:
    for label, rel in (("report", "report.md"), ("table", "navigation.md"), ("gif", "episodes/ep_00000/camera.gif"),
                       ("topdown", "episodes/ep_00000/topdown.png"), ("frames", "episodes/ep_00000/frames")):
        p = os.path.join(run_dir, rel)
        if os.path.exists(p):
            typer.echo(f"{label:>8}: {p}")


def navigate_one(scene: str, target: str, seed: int = 0, scene_seed: int = 0, policy: str = "lime", ckpt: str | None = None,
                 strategy: str | None = None, steps: int = 12, samples: int = 5, start: str | None = None, out: str | None = None,
                 quiet: bool = False, renderer: str = "auto", camera: dict | None = None, backend: str = "pybullet",
                 robot: str = "legged_arm", stop: str = "own", intent: str | None = None) -> str:
    """One navigation episode with pictures (GIF, top-down map, frames); returns the run folder.

    ``intent``: the words of every step (``{target}`` is the target's scene name), instead of the three phrasings
    the episode cycles through ("head over to the …", "bring the camera to the …", "take me to the …").

    Bad input (unknown scene or target, a malformed ``start`` or ``intent``) raises :class:`typer.BadParameter`.
    """
    import numpy as np

    from lime_sim.tasks.config import Component
    from lime_sim.tasks.navigation import NAV_STRATEGY, draw_episode, nav_episode_config, twins_of
    from lime_sim.tasks.runs import RunConfig, run

    strategy = strategy or NAV_STRATEGY
    st = _parse_start(start)
    sc = _load_scene(scene, scene_seed)
    _check_start(sc, st)
    target = _resolve_target(sc, target)
    phrasings = None
    if intent is not None:
        from lime_sim.cli.run import check_intent

        check_intent(intent, "--intent", target)
        phrasings = [intent]  # the intent source fills {target} (fill_target)
    twins = twins_of(sc, target)
    if twins:  # the intent's words name them too, the judge scores the named one only
        typer.echo(f"note: the intent's words for {target!r} also name {', '.join(map(repr, twins))} in this scene; "
                   f"the judge scores {target!r} only (give its twin another colour or name to tell them apart)",
                   err=True)
    if st is None and sc.spec.robots:
        st = tuple(sc.spec.robots[0].pose)  # the spawn, checked like a given start
    try:
        d = draw_episode(sc, np.random.default_rng([seed, 17]), start=st, target=target, embodiment=robot)
    except ValueError as e:  # the start overlaps furniture, or the robot cannot walk to within reach of the target
        raise typer.BadParameter(str(e), param_hint="--start" if "overlaps" in str(e) else "--target") from None
    if d is None:
        raise typer.BadParameter(f"scene {scene!r} has no robot spawn; give --start x,y,yaw", param_hint="--start")
    cfg = nav_episode_config(scene, scene_seed, d, policy, _policy_params(policy, ckpt), strategy, samples, steps, seed=seed,
                             renderer=renderer, camera=camera, backend=backend, embodiment=robot, stop=stop,
                             phrasings=phrasings)
    cfg = cfg.model_copy(update={"recorders": [*cfg.recorders, Component(name="frames", params={"depth": True})]})
    if not quiet:
        typer.echo(f"navigate ({robot}) to {d['target']!r}: shortest walk {d['shortest_path_m']:.2f} m"
                   f"{' (another room)' if d['other_room'] else ''}, approach threshold {d['threshold']:.2f} m; "
                   f"{policy}{_ckpt_note(policy, ckpt)}, strategy {strategy}, stop {stop}")
    return run(RunConfig(task="navigate", seed=seed, episodes=1, episode=cfg), out=out, quiet=quiet)


def _ckpt_note(policy: str, ckpt: str | None) -> str:
    """" (checkpoint …)" for LIME: the given one or the shipped default."""
    if policy != "lime":
        return ""
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    return f" (checkpoint {ckpt or DEFAULT_CHECKPOINT})"


def _echo_run(d: str) -> None:
    """The run's pictures and report; exit 1 on the first failed episode."""
    _echo_paths(d)
    for err in _episode_errors(d):
        typer.echo(f"episode error: {err.splitlines()[0]}", err=True)
        raise typer.Exit(1)


def _echo_table(d: str) -> None:
    typer.echo(open(os.path.join(d, "navigation.md")).read())  # noqa: SIM115
    typer.echo(f"table: {os.path.join(d, 'navigation.md')}")


def _resume_navigate(resume: str, workers: int, ray: str | None, quiet: bool) -> None:
    """Finish an interrupted navigation table or one-episode run folder."""
    from lime_sim.tasks.runs import run

    if os.path.exists(os.path.join(resume, TABLE_FILE)):
        if not quiet:
            typer.echo(f"resuming the navigation table in {resume} (its options: {TABLE_FILE})")
        from lime_sim.tasks.runs import RunConfigError

        try:
            d = navigate_table(workers=workers, ray=ray, quiet=quiet, resume=resume)
        except RunConfigError as e:  # the table's parameters file: unreadable, a bomb, not a table's
            raise typer.BadParameter(str(e), param_hint="--resume") from None
        _echo_table(d)
        return
    if not os.path.exists(os.path.join(resume, "config.yaml")):
        raise typer.BadParameter(f"{resume} is neither a navigation table ({TABLE_FILE}) nor a run folder (config.yaml)",
                                 param_hint="--resume")
    from lime_sim.cli.run import check_resume

    check_resume(resume, command="navigate")  # a corrupt config.yaml, another command's folder: usage errors
    _echo_run(run(resume=resume, quiet=quiet, workers=workers, ray=ray))


def _check_navigate_options(policy: str, strategy: str, stop: str, robot: str, ckpt: str | None, split: str) -> list[str]:
    """Everything checked up front: a usage error, not a traceback or an episode error minutes later."""
    policies = _check_policies(_split(policy))
    check_strategy(strategy)
    _check_stop(stop)
    _check_robots([robot])
    if "lime" in policies:
        check_lime_checkpoint(ckpt)  # before any folder exists
    from lime_sim.tasks.navigation import NAV_SPLITS

    if split not in NAV_SPLITS:
        raise typer.BadParameter(f"{split!r}: navigation tables run on the test, val or train split", param_hint="--split")
    return policies


def navigate(
    scene: str = typer.Option(None, help="Scene file or preset for one episode (with --target)."),
    target: str = typer.Option(None, help="Object to go to (one episode): its name, or words that name it alone."),
    intent: str = typer.Option(None, help="One episode's words, said at every step ('{target}' is the target's "
                               "name), e.g. 'find the {target} please'; default: three phrasings in turn."),
    episodes: int = typer.Option(0, min=0, help="N episodes on generated held-out scenes (a table) instead of one."),
    policy: str = typer.Option("lime", help="Policy, or comma-separated policies for a table: lime (the shipped "
                                            "checkpoint), random, explorer, oracle (privileged: walks to a verified goal)."),
    ckpt: str = typer.Option(None, help="LIME checkpoint directory (default: the shipped one, lime_sim/checkpoints/lime-small)."),
    strategy: str = typer.Option(NAV_STRATEGY, help=STRATEGY_HELP),
    stop: str = typer.Option("own", help=STOP_HELP),
    steps: int = typer.Option(12, min=1, help="Step limit."),
    samples: int = typer.Option(5, min=1, help="Policy samples per step."),
    seed: int = typer.Option(0, help="Run seed."),
    scene_seed: int = typer.Option(0, help="Preset seed for --scene."),
    start: str = typer.Option(None, help="Start base pose x,y,yaw° (default: the scene's spawn)."),
    preset: str = typer.Option("apartment", help="Generator preset of the held-out scenes (--episodes)."),
    split: str = typer.Option("test", help="Scene split of a table (--episodes): test (reported tables), val "
                                           "(choosing strategies and checkpoints) or train (rollouts for "
                                           "`lime-sim mine --rollouts`; train seeds 0-2399 hold the mined datasets)."),
    split_offset: int = typer.Option(0, min=0, help="Skip this many seeds of --split (e.g. 500 for val: val scenes "
                                                    "0-399 are mined for training validation)."),
    robot: str = typer.Option("legged_arm", help=ROBOT_HELP),
    small: bool = typer.Option(False, "--small", help="320×180 camera (faster)."),
    renderer: str = typer.Option("auto", help="PyBullet renderer: auto, egl, tiny (SAPIEN: minimal, default)."),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    workers: int = typer.Option(1, min=1, help="Local process-pool workers."),
    ray: str = typer.Option(None, help="Run the episodes on Ray: 'auto' (start or join a local instance) or a cluster address."),
    out: str = typer.Option(None, help="Run folder (default runs/navigate-<time>-<id>)."),
    resume: str = typer.Option(None, help="Finish an interrupted navigate run or --episodes table (its folder); the "
                                          "table's own options are used, only --workers, --ray and --quiet apply."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
) -> None:
    """Mid-distance navigation: repeat "go to the <target>" until the robot stops itself (a success when the
    target-approaching judge accepts the frame it stopped in)."""
    cam = SMALL_CAMERA if small else None
    if resume:
        _resume_navigate(resume, workers, ray, quiet)
        return
    policies = _check_navigate_options(policy, strategy, stop, robot, ckpt, split)
    if episodes > 0:
        if intent is not None:
            raise typer.BadParameter("a table's episodes cycle the navigation phrasings; --intent is for one episode "
                                     "(--scene and --target)", param_hint="--intent")
        if not quiet:
            typer.echo(f"navigation table: {', '.join(p + _ckpt_note(p, ckpt) for p in policies)}; strategy {strategy}, "
                       f"stop {stop}")
        try:
            d = navigate_table(episodes, policies, seed, ckpt, strategy, steps, samples, preset, out, workers, ray, quiet,
                               renderer, cam, backend, robot, split=split, split_offset=split_offset, stop=stop)
        except FileExistsError as e:
            fail(str(e))
        _echo_table(d)
        return
    if not scene or not target:
        raise typer.BadParameter("give --scene and --target for one episode, or --episodes N for a table")
    if len(policies) > 1:
        raise typer.BadParameter("one policy for one episode (a comma-separated list needs --episodes N)",
                                 param_hint="--policy")
    try:
        d = navigate_one(scene, target, seed, scene_seed, policies[0], ckpt, strategy, steps, samples, start, out, quiet,
                         renderer, cam, backend, robot, stop, intent=intent)
    except FileExistsError as e:
        fail(str(e))
    _echo_run(d)


def _team_sizes(robots: str) -> list[int]:
    try:
        ns = [int(n) for n in robots.split(",") if n.strip()]
    except ValueError:
        ns = []
    if not ns or min(ns) < 1 or max(ns) > 6:
        raise typer.BadParameter(f"{robots!r}: 1 to 6 robots (for scan a comma list such as 1,2,3)", param_hint="--robots")
    return ns


def _team_coverage(ns: list[int], out: str | None, scene: str, scene_seed: int, target: str, policy: str, pp: dict | None,
                   rounds: int, seed: int, renderer: str, cam: dict | None, backend: str, embodiments: list[str],
                   quiet: bool) -> None:
    """The coverage study of ``lime-sim team --robots 1,2,3``: one cooperative scan per team size."""
    from lime_sim.tasks.multi import coverage_study
    from lime_sim.tasks.runs import new_run_dir

    d = out or new_run_dir(f"team-coverage-{policy}")
    rows = coverage_study(tuple(ns), d, scene, scene_seed, target, policy, pp, rounds, (seed,), renderer=renderer,
                          camera=cam, backend=backend, embodiments=embodiments)
    for n, runs in rows.items():
        if quiet:
            break
        c = runs[0]["curve"]
        typer.echo(f"{n} robot(s): " + ", ".join(f"r{p['round']}/{p['views']}v {p.get('coverage@2cm', 0):.3f}"
                                                 for p in c))
    typer.echo(f"   folder: {d} (coverage.json, coverage_vs_rounds.png, coverage_vs_views.png)")


def _team_summary(t: dict) -> str:
    """A team run's result in a few lines (``team.json`` holds all of it): status, the final round's figures per
    robot, overlaps and contacts."""
    fin = t.get("final") or {}
    lines = [f"status {t.get('status', '?')}" + (f": {t['error']}" if t.get("error") else "")
             + f" · {t.get('robots', '?')} robots · {fin.get('round', '?')} rounds, {t.get('views', '?')} views"
             + f" · footprint overlaps {t.get('overlaps', '?')}, robot contacts {t.get('robot_contacts', '?')}"]
    for k, v in fin.items():
        if k in ("round", "views"):
            continue
        if isinstance(v, list):
            vals = ", ".join(f"robot {i} {('yes' if x else 'no') if isinstance(x, bool) else x}" for i, x in enumerate(v))
            lines.append(f"  {k}: {vals}")
        elif isinstance(v, float):
            lines.append(f"  {k}: {v:.3f}")
        else:
            lines.append(f"  {k}: {v}")
    if "success_any" in t:
        lines.append(f"  the team: a success {'yes' if t['success_any'] else 'no'}, every robot {'yes' if t.get('success_all') else 'no'}")
    return "\n".join(lines)


def _team_config(task: str, n: int, out: str | None, scene: str, scene_seed: int, target: str, policy: str,
                 pp: dict | None, rounds: int, seed: int, renderer: str, cam: dict | None, backend: str,
                 embodiments: list[str]):
    """The team's folder (checked before the scene is built) and its TeamConfig."""
    from lime_sim.tasks.multi import check_team_out, cycle_embodiments, team_nav_config, team_scan_config
    from lime_sim.tasks.runs import new_run_dir

    d = out or new_run_dir(f"team-{task}")
    check_team_out(d)  # before the scene is built
    sc = _load_scene(scene, scene_seed)
    target = _resolve_target(sc, target)
    if task == "scan":
        tc = team_scan_config(scene, scene_seed, target, n, policy, pp, rounds, seed, renderer=renderer, camera=cam,
                              backend=backend, embodiments=cycle_embodiments(embodiments, n))
    else:
        tc = team_nav_config(scene, scene_seed, target, n, policy, pp, rounds, seed, renderer=renderer, camera=cam,
                             backend=backend, embodiments=embodiments)
    return d, tc


def team(
    task: str = typer.Option("scan", help="scan (cooperative scanning with a shared visited-view memory) or navigate."),
    robots: str = typer.Option("2", help="Robots in the scene; for scan a list (1,2,3) runs the coverage study."),
    robot: str = typer.Option("legged_arm", help="Embodiment of each robot: one name, or a comma list cycled over the "
                                                 "robots (legged_arm,fetch → robot 0 legged, robot 1 Fetch, robot 2 legged, …)."),
    scene: str = typer.Option(None, help="Scene file or preset (default: studio for scan, two_rooms for navigate)."),
    scene_seed: int = typer.Option(0, help="Preset seed."),
    target: str = typer.Option(None, help="Object to scan / go to (default: teddy bear / silver fridge)."),
    policy: str = typer.Option("lime", help="Policy of every robot: lime (the shipped checkpoint), or nbv, orbit, oracle "
                                            "(privileged), random, explorer."),
    ckpt: str = typer.Option(None, help="LIME checkpoint directory."),
    rounds: int = typer.Option(8, min=1, help="Rounds: each robot takes one step per round."),
    seed: int = typer.Option(0, help="Run seed."),
    small: bool = typer.Option(False, "--small", help="320×180 camera (faster)."),
    renderer: str = typer.Option("auto", help="PyBullet renderer: auto, egl, tiny (SAPIEN: minimal, default)."),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    out: str = typer.Option(None, help="Output folder (default a fresh runs/team-<task>-<time>-<id>); a finished one is "
                                       "not overwritten."),
    quiet: bool = typer.Option(False, "--quiet", help="Print only where the results are (no summary, no coverage lines)."),
) -> None:
    """Several robots in one scene, each with its own loop; planners avoid the others and their reserved paths.

    Writes config.yaml (the TeamConfig), team.json, team_topdown.png and report.md.
    """
    from lime_sim.tasks.multi import run_team

    ns = _team_sizes(robots)
    if task not in ("scan", "navigate"):
        raise typer.BadParameter(f"unknown task {task!r}: scan or navigate", param_hint="--task")
    _check_policies([policy])
    embodiments = _check_robots(_split(robot))
    if policy == "lime":
        check_lime_checkpoint(ckpt)
    cam = SMALL_CAMERA if small else None
    pp = _policy_params(policy, ckpt)
    if task == "scan":
        scene, target = scene or "studio", target or "teddy bear"
    else:
        scene, target = scene or "two_rooms", target or "silver fridge"
    try:
        if task == "scan" and len(ns) > 1:
            _team_coverage(ns, out, scene, scene_seed, target, policy, pp, rounds, seed, renderer, cam, backend, embodiments,
                           quiet)
            return
        d, tc = _team_config(task, ns[0], out, scene, scene_seed, target, policy, pp, rounds, seed, renderer, cam, backend,
                             embodiments)
    except FileExistsError as e:
        fail(str(e))
    except ValueError as e:  # no free stance for a robot, a target the robots cannot approach, ...
        fail(str(e))
    if not quiet:
        typer.echo(f"team {task}: {ns[0]} × {policy}{_ckpt_note(policy, ckpt)}"
                   + (", strategy explore_then_mean, stop own" if task == "navigate" else ""))
    res = run_team(tc.model_copy(update={"out_dir": d}))
    if not quiet:
        typer.echo(_team_summary(res["team"]))
    typer.echo(f"   folder: {d} (report.md, config.yaml, team.json, team_topdown.png)")
    if res["team"]["status"] != "ok":
        raise typer.Exit(1)


def _check_demo_lime(ckpt: str | None) -> None:
    """Fail fast, before any episode, when the shipped checkpoint is not there yet (or --ckpt is not LIME's)."""
    from lime_sim.policy import MissingCheckpointError

    try:
        from lime_sim.policy import make_policy

        make_policy("lime", **({"checkpoint": ckpt} if ckpt else {}))
    except MissingCheckpointError as e:
        fail(f"{e}\n(run with --policy oracle for the privileged ceiling)")
    except Exception as e:  # a --ckpt that is not a LIME checkpoint
        fail(f"--ckpt {ckpt}: {e}")
    check_lime_checkpoint(ckpt)  # and its weights finite


def _echo_demo_outcome(d: str, policy: str, stop: str) -> None:
    from lime_sim.tasks.navigation import nav_success
    from lime_sim.tasks.runs import read_episodes

    rec = read_episodes(os.path.join(d, "episodes.jsonl"))[0]
    walked = (rec.get("metrics") or {}).get("base_path_m")
    how = "stopped itself" if stop == "own" else "the judge stopped it"
    if nav_success(rec):
        typer.echo(f"{policy} reached the silver fridge in {rec['steps']} steps and {how} there"
                   + (f", walking {walked:.1f} m" if walked is not None else ""))
    else:
        near = f"; it was within reach at step {rec['success_step']}" if rec.get("success") else ""
        typer.echo(f"{policy} did not reach the silver fridge in {rec['steps']} steps (ended by {rec.get('stopped_by')}"
                   f"{near})")


def demo_navigate(
    policy: str = typer.Option("lime", help="Policy (the shipped LIME checkpoint by default)."),
    ckpt: str = typer.Option(None, "--ckpt", help="LIME checkpoint directory (default: the shipped one, "
                             "lime_sim/checkpoints/lime-small)."),
    stop: str = typer.Option("own", help=STOP_HELP),
    robot: str = typer.Option("legged_arm", help=ROBOT_HELP),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    out: str = typer.Option(None, help="Run folder."),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Navigation demo: from the living room of two_rooms to the silver fridge in the kitchen."""
    import time

    _check_policies([policy])
    _check_robots([robot])
    _check_stop(stop)
    t0 = time.time()
    if policy == "lime":
        _check_demo_lime(ckpt)
    try:
        d = navigate_one("two_rooms", "silver fridge", policy=policy, ckpt=ckpt, steps=10, out=out, quiet=quiet,
                         camera=SMALL_CAMERA, backend=backend, robot=robot, stop=stop)
    except FileExistsError as e:
        fail(str(e))
    _echo_run(d)
    _echo_demo_outcome(d, policy, stop)
    typer.echo(f"demo finished in {time.time() - t0:.0f} s")


def stop_sweep(
    folder: str = typer.Argument(..., help="A navigation table run with --stop look (or its policy folder)."),
    policy: str = typer.Option("lime", help="The policy whose episodes are replayed."),
    top: int = typer.Option(10, min=1, help="Rows printed."),
) -> None:
    """Score the own stop's thresholds on a look-only run: every rule of the grid replayed over the recorded looks
    (SR, SR ever within, SPL, episodes it stopped itself); writes stop_sweep.md and stop_sweep.json into FOLDER.
    Choose on val runs only."""
    import json

    from lime_sim.tasks.nav_stop import OWN_STOP, StopVariant, default_variants, looks_verified, sweep_stops

    d = folder if os.path.isfile(os.path.join(folder, "episodes.jsonl")) else os.path.join(folder, policy)
    if not os.path.isfile(os.path.join(d, "episodes.jsonl")):
        fail(f"{folder}: no episodes.jsonl here or under {policy}/ (a navigation run folder?)")
    try:
        rows = sweep_stops(d, default_variants(looks_verified(d)))
    except ValueError as e:
        fail(str(e))
    shipped = StopVariant(OWN_STOP)
    rows.sort(key=lambda r: (-r["sr"], -r["spl"], r["rule"]))
    lines = ["| rule | SR | SR ever within | SPL | stopped itself |", "|---|---|---|---|---|"]
    for r in rows:
        mark = " (shipped)" if r["variant"] == shipped else ""
        lines.append(f"| {r['rule']}{mark} | {r['sr']:.3f} | {r['ever']:.3f} | {r['spl']:.3f} | {r['stopped']:.2f} |")
    with open(os.path.join(d, "stop_sweep.md"), "w") as f:
        n_err = rows[0]["errored"] if rows else 0
        f.write(f"# Own-stop rules replayed over {rows[0]['episodes'] if rows else 0} look-only episodes ({d})\n\n"
                + (f"{n_err} episode(s) ended in an error: failures under every rule.\n\n" if n_err else ""))
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(d, "stop_sweep.json"), "w") as f:
        json.dump([{k: v for k, v in r.items() if k != "variant"} for r in rows], f, indent=1)
    for line in lines[: top + 2]:
        typer.echo(line)
    cur = next((r for r in rows if r["variant"] == shipped), None)
    if cur is not None:
        typer.echo(f"shipped rule: SR {cur['sr']:.3f}, ever within {cur['ever']:.3f}, SPL {cur['spl']:.3f}")
    typer.echo(f"   table: {os.path.join(d, 'stop_sweep.md')}")


def register(app: typer.Typer) -> None:
    app.command("navigate")(navigate)
    app.command("stop-sweep")(stop_sweep)
    app.command("team")(team)
    demo_app.command("navigate")(demo_navigate)


def _register_perf() -> None:
    from lime_sim.cli.perf import app as perf_app
    from lime_sim.cli.perf import emit

    @perf_app.command("throughput")
    def perf_throughput(
        episodes: int = typer.Option(6, min=1, help="Episodes per measurement."),
        workers: str = typer.Option("1,2", help="Comma-separated worker counts."),
        ray: bool = typer.Option(True, "--ray/--no-ray", help="Also measure a local Ray instance with as many CPUs."),
        steps: int = typer.Option(3, min=1, help="Steps per episode."),
    ) -> None:
        """Episodes per minute: local (serial / process pool) and Ray, for each worker count (JSON lines)."""
        from lime_sim.tasks.ray_runner import throughput

        for row in throughput(episodes, tuple(int(w) for w in workers.split(",") if w), ray, steps):
            emit(row)


_register_perf()
