"""``lime-sim run``: episodes of the loop with any policy / strategy / intent into a run folder.

Also the input checks the run-folder commands share (``run``, ``scan``, ``compare``): bad names and
values are usage errors (exit 2) with the option and a "did you mean" before anything runs, and a
run whose every episode failed exits 1 with the first error.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, NoReturn

import typer

from lime_sim.cli.options import BACKEND_HELP, backend_option, check_judge, check_policy, check_strategy, fail

if TYPE_CHECKING:
    from lime_sim.tasks.runs import RunConfig
    from lime_sim.tasks.task import Task

#: ``--renderer`` values per backend (SAPIEN: its camera shaders; the PyBullet names mean its default, minimal)
PYBULLET_RENDERERS = ("auto", "tiny", "egl")
SAPIEN_SHADERS = ("minimal", "default")
RENDERER_HELP = ("PyBullet renderer: auto (EGL if it works, else tiny), tiny or egl. With --backend sapien it names the "
                 "SAPIEN camera shader instead: minimal or default (auto/tiny/egl mean minimal).")

#: EpisodeConfig / RunConfig field paths → the ``run`` option that sets them (for validation errors)
RUN_FIELDS = {
    "embodiment": "--robot", "n_samples": "--samples", "max_steps": "--steps", "stop.max_steps": "--steps",
    "episodes": "--episodes", "scene": "--scene", "scene_seed": "--scene-seed", "renderer": "--renderer",
    "backend": "--backend", "target": "--target", "seed": "--seed",
}


def check_renderer(renderer: str, backend: str) -> str:
    known = PYBULLET_RENDERERS + SAPIEN_SHADERS if backend == "sapien" else PYBULLET_RENDERERS
    if renderer not in known:
        extra = " (minimal and default are SAPIEN shaders: add --backend sapien)" if renderer in SAPIEN_SHADERS else ""
        raise typer.BadParameter(f"unknown renderer {renderer!r} for backend {backend!r}; known: {', '.join(known)}{extra}",
                                 param_hint="--renderer")
    return renderer


def check_resume(resume: str | None, command: str | None = None) -> None:
    """A run folder whose config.yaml reads back as a valid RunConfig (else a usage error naming the file and why);
    with ``command``, one that command wrote (a folder of another command is finished by that command's --resume,
    which writes its own report)."""
    if resume and not os.path.exists(os.path.join(resume, "config.yaml")):
        raise typer.BadParameter(f"{resume!r} is not a run folder (it has no config.yaml)", param_hint="--resume")
    if resume:
        from lime_sim.tasks.runs import TASK_COMMANDS, RunConfigError, check_run_config, load_run_config

        try:
            rc = load_run_config(resume)
            check_run_config(rc)
        except RunConfigError as e:
            raise typer.BadParameter(str(e), param_hint="--resume") from None
        owner = TASK_COMMANDS.get(rc.task, "run")
        if command is not None and owner != command:
            raise typer.BadParameter(f"{resume!r} is a {rc.task!r} run folder (its config.yaml says task: {rc.task}); "
                                     f"finish it with `lime-sim {owner} --resume {resume}`", param_hint="--resume")


def check_intent(text: object, hint: str = "--intent", target: str | None = None) -> None:
    """A usable intent, also once ``{target}`` is filled in (a format spec such as ``{target:>1500000000}`` would
    expand 29 characters to gigabytes: its width is bounded before anything is expanded)."""
    from lime_sim.policy.base import MAX_INTENT_CHARS
    from lime_sim.tasks.components import check_intent_template

    try:
        check_intent_template(text)
        assert isinstance(text, str)
        name = (target or "object").replace("_", " ")
        filled = text.replace("{target}", name)
        if len(filled) > MAX_INTENT_CHARS:
            raise ValueError(f"the intent has {len(filled)} characters once {{target}} is {name!r}; "
                             f"at most {MAX_INTENT_CHARS}")
    except ValueError as e:
        raise typer.BadParameter(str(e), param_hint=hint) from None


def check_episode_inputs(rc, source: str | None = None) -> None:
    """The scene (read and built), start pose, target and intent of a run's episodes: usage errors before any run
    folder exists. ``source``: the --config file the run came from (hints then name its fields)."""
    import math

    from lime_sim.cli.navigate import _check_target
    from lime_sim.world.catalog import load_scene

    ep = rc.episode
    hint = (lambda opt, field: f"--config {field}" if source else opt)  # noqa: E731
    if ep.intent.name in ("fixed", "cycle"):
        texts = [ep.intent.params.get("text", "look around the room")] if ep.intent.name == "fixed" \
            else list(ep.intent.params.get("texts") or [])
        for t in texts:
            check_intent(t, hint("--intent", "episode.intent.params"), ep.target)
    if rc.overrides:  # heterogeneous runs (benchmark, comparisons): each episode's scene is checked when it runs
        return
    try:
        sc = load_scene(ep.scene, ep.scene_seed)
    except (ValueError, OSError) as e:  # SceneError is a ValueError (file, key path, expectation)
        raise typer.BadParameter(str(e), param_hint=hint("--scene", "episode.scene")) from None
    if ep.start is not None:
        if not all(math.isfinite(v) for v in ep.start):
            raise typer.BadParameter(f"start {list(ep.start)}: x, y, yaw must be finite numbers",
                                     param_hint=hint("--start", "episode.start"))
        if sc.room_of(ep.start[:2]) is None:
            raise typer.BadParameter(f"start ({ep.start[0]:g}, {ep.start[1]:g}) lies outside every room of scene "
                                     f"{sc.name!r} (rooms: {', '.join(f'{r.name} {list(r.footprint)}' for r in sc.rooms)})",
                                     param_hint=hint("--start", "episode.start"))
        _check_start_clear(sc, ep, hint("--start", "episode.start"))
    elif not sc.spec.robots and ep.start_T_world_cam is None:
        raise typer.BadParameter(f"scene {sc.name!r} has no robot spawn (a `robots:` entry) to start from",
                                 param_hint=hint("--scene", "episode.scene"))
    if ep.start is None and sc.spec.robots:
        from lime_sim.world.spec import SceneError

        try:
            sc.spawn(ep.robot_index)
        except SceneError as e:
            raise typer.BadParameter(str(e), param_hint=hint("episode.robot_index", "episode.robot_index")) from None
    if ep.target is not None:
        try:
            _check_target(sc, ep.target)
        except typer.BadParameter as e:
            raise typer.BadParameter(e.message, param_hint=hint("--target", "episode.target")) from None


def _check_start_clear(sc, ep, hint: str) -> None:
    """A robot's footprint at ``--start`` must not stand in furniture (the exact floor shapes, thin poles included)."""
    import numpy as np

    from lime_sim.embodiment.base import body_of
    from lime_sim.tasks.navigation import nav_planning

    body = body_of(ep.embodiment)
    if not body.has("base"):  # the free camera has no footprint on the floor
        return
    x, y, yaw = ep.start
    hits = sc.floor_shapes(nav_planning().grid_band_m).rect_hits(x, y, np.deg2rad(yaw), *body.footprint)
    if hits:
        raise typer.BadParameter(f"start ({x:g}, {y:g}, {yaw:g}°): the {ep.embodiment} robot's footprint "
                                 f"{body.footprint[0]:g} × {body.footprint[1]:g} m overlaps {hits[0]!r}", param_hint=hint)


def validation_error(e, fields: dict[str, str], source: str | None = None) -> NoReturn:
    """Turn a pydantic ValidationError into a usage error naming the option (or config field) and why."""
    problems = []
    for err in e.errors():
        loc = ".".join(str(p) for p in err.get("loc", ()))
        msg = str(err.get("msg", "invalid value")).removeprefix("Value error, ")
        opt = None if source else fields.get(loc, fields.get(loc.rsplit(".", 1)[-1]))
        if opt and len(e.errors()) == 1:
            raise typer.BadParameter(msg, param_hint=opt) from None
        problems.append(f"{opt or loc or 'value'}: {msg}")
    where = f" in {source}" if source else ""
    fail(f"invalid configuration{where}: " + "; ".join(problems))


def check_config(rc, source: str | None = None) -> None:
    """The whole RunConfig before any run folder exists (``check_run_config``: every episode's plug-ins by registry
    and parameters, recorder files inside the episode folder, every checkpoint loaded): else exit 2 naming the key path."""
    from lime_sim.tasks.runs import RunConfigError, check_run_config

    try:
        check_run_config(rc, checkpoints=True)
    except RunConfigError as e:
        fail(f"invalid configuration{f' in {source}' if source else ''}: {e}")


def run_or_fail(fn, *args, **kwargs) -> str:
    """``lime_sim.tasks.runs.run`` with its refusals (a folder that already holds episodes, an invalid config) as
    usage errors."""
    from lime_sim.tasks.runs import RunConfigError

    try:
        return fn(*args, **kwargs)
    except (FileExistsError, RunConfigError) as e:
        fail(str(e))


def episode_failures(run_dir: str) -> tuple[int, list[dict]]:
    """(finished episodes, the failed ones) of a run folder."""
    from lime_sim.tasks.runs import read_episodes

    recs = read_episodes(os.path.join(run_dir, "episodes.jsonl"))
    return len(recs), [r for r in recs if r.get("status") != "ok"]


def first_error_line(rec: dict) -> str:
    lines = (rec.get("error") or "").strip().splitlines()
    return lines[0] if lines else "unknown error"


def report_failures(run_dir: str, what: str = "episode") -> None:
    """Warn when some episodes failed; exit 1 (with the first error) when every one did."""
    n, bad = episode_failures(run_dir)
    if not bad:
        return
    first = f"the first ({what} {bad[0]['episode_id']}): {first_error_line(bad[0])}"
    where = f"(details in {os.path.join(run_dir, 'episodes.jsonl')})"
    if len(bad) == n:
        fail(f"{'the' if n == 1 else f'all {n}'} {what}{'' if n == 1 else 's'} failed; {first} {where}", code=1)
    typer.echo(f"warning: {len(bad)} of {n} {what}s failed; {first} {where}", err=True)


def task_run_config(name: str, config: str | None) -> tuple[Task[Any], RunConfig]:
    """The registered task ``name`` and the run of its episodes for the options in ``config`` (a YAML mapping of the
    task's config fields; the task's defaults without one): usage errors naming the task or the file."""
    from lime_sim.registry import RegistryError
    from lime_sim.tasks.runs import MAX_CONFIG_BYTES, RunConfigError
    from lime_sim.tasks.task import task_of
    from lime_sim.world.spec import read_yaml_file

    try:
        t = task_of(name)
    except RegistryError as e:
        raise typer.BadParameter(str(e), param_hint="TASK") from None
    options: dict[str, Any] = {}
    if config:
        if not os.path.lexists(config):
            raise typer.BadParameter(f"{config!r} does not exist", param_hint="--config")
        try:
            raw = read_yaml_file(config, f"{name} task config", MAX_CONFIG_BYTES, RunConfigError) or {}
        except RunConfigError as e:
            raise typer.BadParameter(str(e), param_hint="--config") from None
        if not isinstance(raw, dict):
            raise typer.BadParameter(f"{config!r} does not hold a mapping of the {name!r} task's options",
                                     param_hint="--config")
        options = raw
    try:
        rc = t.run_config(**options)
    except NotImplementedError:
        raise typer.BadParameter(f"task {name!r} makes no episodes to run (a Gym task: lime_sim.gym)",
                                 param_hint="TASK") from None
    except (TypeError, ValueError) as e:  # an unknown option, a bad value (pydantic's ValidationError included)
        raise typer.BadParameter(f"the {name!r} task's options{f' in {config}' if config else ''}: {e}",
                                 param_hint="--config") from None
    return t, rc[0] if isinstance(rc, tuple) else rc


def write_task_table(task: Task[Any], run_dir: str) -> dict:
    """The task's table (:meth:`~lime_sim.tasks.task.Task.aggregate`) of a run folder's finished episodes, written to
    ``table.json``."""
    import json

    from lime_sim.tasks.runs import read_episodes

    row = task.aggregate(read_episodes(os.path.join(run_dir, "episodes.jsonl")))
    with open(os.path.join(run_dir, "table.json"), "w") as f:
        json.dump(row, f, indent=2, sort_keys=True, default=str)
    return row


def run_cmd(
    ctx: typer.Context,
    task: str = typer.Argument(None, help="A registered task (evaluate, navigate, scan, a plug-in's): its episodes "
                                          "from --config, a YAML file of that task's options (its defaults "
                                          "without one); then --out, --workers and --quiet apply."),
    policy: str = typer.Option("random", help="Policy name (random, explorer, oracle, lime, orbit, nbv)."),
    scene: str = typer.Option("apartment", help="Scene preset or scene file."),
    scene_seed: int = typer.Option(0, help="Scene seed (procedural presets)."),
    seed: int = typer.Option(0, help="Run seed: every episode's generator derives from it and the episode id."),
    intent: str = typer.Option("look around the room", help="Intent text ({target} is replaced by the target)."),
    target: str = typer.Option(None, help="Target object name (privileged: oracle and judge)."),
    judge: str = typer.Option("none", help="Judge name (none, near_target, ...)."),
    strategy: str = typer.Option("mean", help="Selection strategy (mean, first, random, novelty, medoid)."),
    no_feasibility: bool = typer.Option(False, "--no-feasibility", help="Do not filter samples by reachability."),
    robot: str = typer.Option("legged_arm", help="Embodiment (legged_arm, free_camera, fetch)."),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    samples: int = typer.Option(5, min=1, help="Samples per step (at most 1024)."),
    steps: int = typer.Option(6, min=1, help="Maximum steps per episode (at most 1000)."),
    episodes: int = typer.Option(1, min=1, help="Episodes."),
    vary_scene: bool = typer.Option(False, help="Episode i uses scene seed + i."),
    workers: int = typer.Option(1, min=1, help="Process-pool workers."),
    renderer: str = typer.Option("auto", help=RENDERER_HELP),
    config: str = typer.Option(None, help="RunConfig YAML (e.g. a run folder's config.yaml), used as it is: every "
                                          "option that describes the episodes (--policy, --scene, --steps, --seed, "
                                          "...) is ignored, given or not (a warning names those given); only --out, "
                                          "--workers and --quiet apply."),
    out: str = typer.Option(None, help="Run folder (default runs/<task>-<UTC>-<id>)."),
    resume: str = typer.Option(None, help="Finish an interrupted run folder with its own config.yaml (all options "
                                          "but --workers and --quiet are ignored)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
    rerun: bool = typer.Option(False, "--rerun", help="Record each episode live into EPISODE/live.rrd (Rerun; the "
                               "[viewer] extra), step by step as it runs. `lime-sim view RUN_DIR` writes the fuller "
                               "recording afterwards."),
) -> None:
    """Run episodes and write config.yaml, episodes.jsonl, pictures, summary.json and report.md.

    Exits 2 on bad input (before anything runs) and 1 when every episode failed.
    """
    from lime_sim.tasks.runs import run

    if resume or config or task:
        _warn_ignored(ctx, task, config, resume)
    the_task = None
    if task and resume:
        raise typer.BadParameter("a task's run folder is finished with `lime-sim run --resume DIR` alone",
                                 param_hint="TASK")
    if task:
        the_task, rc = task_run_config(task, config)
        check_config(rc, source=config or f"task {task!r}")
        check_episode_inputs(rc, source=config or f"task {task!r}")
        run_dir = run_or_fail(run, rc, out=out, workers=workers, quiet=quiet)
    elif resume:
        check_resume(resume, command="run")
        run_dir = run_or_fail(run, resume=resume, workers=workers, quiet=quiet)
    else:
        if config:
            rc = _config_file_run(config)
        else:
            rc = _options_run(policy=policy, scene=scene, scene_seed=scene_seed, seed=seed, intent=intent,
                              target=target, judge=judge, strategy=strategy, no_feasibility=no_feasibility,
                              robot=robot, backend=backend, samples=samples, steps=steps, episodes=episodes,
                              vary_scene=vary_scene, renderer=renderer, rerun=rerun)
        run_dir = run_or_fail(run, rc, out=out, workers=workers, quiet=quiet)
    _print_run(run_dir, the_task)


def _warn_ignored(ctx: typer.Context, task: str | None, config: str | None, resume: str | None) -> None:
    """Warn about the options given on the command line that a task, --config or --resume makes ``run`` ignore."""
    keep = {"workers", "quiet", "resume", "config", "task"} | (set() if resume else {"out"})
    # (by the source's name: typer vendors its own click, whose ParameterSource is private)
    given = [p.opts[0] for p in ctx.command.params if p.name and p.name not in keep
             and getattr(ctx.get_parameter_source(p.name), "name", "") in ("COMMANDLINE", "ENVIRONMENT")]
    if given:
        why = "--resume" if resume else (f"task {task!r}" if task else "--config")
        typer.echo(f"warning: {why} given: ignoring {', '.join(given)}", err=True)


def _config_file_run(config: str) -> RunConfig:
    """The RunConfig of a ``--config`` file, checked whole (plug-ins, checkpoints, the episodes' inputs)."""
    from pydantic import ValidationError

    from lime_sim.tasks.runs import MAX_CONFIG_BYTES, RunConfig, RunConfigError
    from lime_sim.world.spec import read_yaml_file

    if not os.path.lexists(config):
        raise typer.BadParameter(f"{config!r} does not exist", param_hint="--config")
    try:  # the one safe loader: a regular file, UTF-8, alias expansion and nesting bounded
        data = read_yaml_file(config, "run config", MAX_CONFIG_BYTES, RunConfigError)
    except RunConfigError as e:
        raise typer.BadParameter(str(e), param_hint="--config") from None
    if not isinstance(data, dict):
        raise typer.BadParameter(f"{config!r} does not hold a RunConfig mapping", param_hint="--config")
    data.pop("type", None)
    try:
        rc = RunConfig.model_validate(data)
    except ValidationError as e:
        validation_error(e, RUN_FIELDS, source=config)
    check_config(rc, source=config)  # every plug-in by registry and parameters, every checkpoint
    check_episode_inputs(rc, source=config)
    return rc


def _options_run(*, policy: str, scene: str, scene_seed: int, seed: int, intent: str, target: str | None, judge: str,
                 strategy: str, no_feasibility: bool, robot: str, backend: str, samples: int, steps: int,
                 episodes: int, vary_scene: bool, renderer: str, rerun: bool) -> RunConfig:
    """The RunConfig that ``run``'s options describe, checked (names first, then the whole config and its inputs)."""
    from pydantic import ValidationError

    from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig, StrategyConfig
    from lime_sim.tasks.runs import RunConfig

    check_policy(policy)
    check_strategy(strategy)
    check_judge(judge)
    check_renderer(renderer, backend)
    check_intent(intent, "--intent", target)
    try:
        ep = EpisodeConfig(
            scene=scene, scene_seed=scene_seed, embodiment=robot, renderer=renderer, backend=backend,
            policy=Component(name=policy), n_samples=samples, target=target,
            intent=Component(name="fixed", params={"text": intent}), judge=Component(name=judge),
            stop=StopConfig(max_steps=steps), strategy=StrategyConfig(name=strategy, feasibility=not no_feasibility),
        )
        if rerun:
            ep.recorders = [*ep.recorders, Component(name="rerun")]
        rc = RunConfig(task="run", seed=seed, episodes=episodes, vary_scene_seed=vary_scene, episode=ep)
    except ValidationError as e:
        validation_error(e, RUN_FIELDS)
    check_config(rc)
    check_episode_inputs(rc)
    return rc


def _print_run(run_dir: str, the_task: Task[Any] | None) -> None:
    """The run folder, its summary's headline numbers, the task's table; exit 1 when every episode failed."""
    import json

    with open(f"{run_dir}/summary.json") as f:
        s = json.load(f)
    report = the_task.report(run_dir) if the_task is not None else f"{run_dir}/report.md"
    typer.echo(f"run folder: {run_dir}  (report: {report})")
    typer.echo(json.dumps({k: s[k] for k in ("episodes", "errors", "SR", "CA_SR", "mean_steps", "plan_failures")}))
    if the_task is not None:
        typer.echo(f"{the_task.name}: " + json.dumps(write_task_table(the_task, run_dir), default=str))
    report_failures(run_dir)


def register(app: typer.Typer) -> None:
    app.command("run")(run_cmd)
