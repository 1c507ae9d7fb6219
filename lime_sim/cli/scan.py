"""``lime-sim scan``, ``lime-sim compare``, ``lime-sim export`` and ``lime-sim demo``."""

from __future__ import annotations

import glob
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
from lime_sim.cli.run import RENDERER_HELP
from lime_sim.registry import did_you_mean
from lime_sim.tasks.scan import SCAN_STRATEGY

#: scan_episode_config's fields → ``scan`` options (for validation errors)
SCAN_FIELDS = {"embodiment": "--robot", "n_samples": "--samples", "renderer": "--renderer", "backend": "--backend",
               "scene_seed": "--scene-seed"}

#: the scanning demo's selection strategy: scanning's default (``lime_sim.tasks.scan.SCAN_STRATEGY``)
DEMO_STRATEGY = SCAN_STRATEGY

demo_app = typer.Typer(help="Demos: the scanning demo (default) and, where available, navigation.", invoke_without_command=True)


def _print_paths(run_dir: str) -> None:
    ep = os.path.join(run_dir, "episodes", "ep_00000")
    for label, rel in (("report", "report.md"), ("gif", "episodes/ep_00000/camera.gif"), ("topdown", "episodes/ep_00000/topdown.png"),
                       ("cloud", "episodes/ep_00000/recon/cloud.ply"), ("picture", "episodes/ep_00000/recon/cloud.png"),
                       ("coverage", "episodes/ep_00000/recon/coverage.png"), ("metrics", "episodes/ep_00000/recon/metrics.json")):
        p = os.path.join(run_dir, rel)
        if os.path.exists(p):
            typer.echo(f"{label:>9}: {p}")
    _ = ep


def _scan(scene, seed, target, policy, ckpt, strategy, views, samples, intent, out, resume, quiet, backend_renderer,
          backend: str = "pybullet", embodiment: str = "legged_arm", scene_seed: int = 0, max_path_m: float | None = None,
          path_of: str = "camera", region: str | None = None) -> str:
    """One scan into a run folder. Bad input (unknown names, an unknown target, no free stance near it)
    is a usage error (exit 2) raised before anything runs."""
    from pydantic import ValidationError

    from lime_sim.cli.run import (
        check_renderer,
        check_resume,
        fail,
        run_or_fail,
        validation_error,
    )
    from lime_sim.tasks.runs import RunConfig, run
    from lime_sim.tasks.scan import NoStanceError, UnknownTargetError, scan_episode_config
    from lime_sim.world.spec import SceneError

    if resume:
        check_resume(resume, command="scan")
        return run_or_fail(run, resume=resume, quiet=quiet)
    check_policy(policy)
    check_strategy(strategy)
    check_renderer(backend_renderer, backend)
    if policy == "lime":
        check_lime_checkpoint(ckpt)  # before any folder exists
    params = {"checkpoint": ckpt} if (ckpt and policy == "lime") else None
    try:
        cfg = scan_episode_config(scene, scene_seed, target, policy, params, strategy, views, samples, intent, seed=seed,
                                  renderer=backend_renderer, backend=backend, embodiment=embodiment, replay=True,
                                  max_path_m=max_path_m, path_of=path_of, region=region)
    except SceneError as e:
        raise typer.BadParameter(str(e), param_hint="--scene") from None
    except UnknownTargetError as e:
        raise typer.BadParameter(str(e), param_hint="--target") from None
    except NoStanceError as e:
        fail(f"cannot scan {target!r}: {e}")
    except ValidationError as e:
        validation_error(e, SCAN_FIELDS)
    if cfg.target != target and not quiet:  # the user's words named it (Scene.resolve_name)
        typer.echo(f"--target {target!r}: the {cfg.target} of scene {scene!r}")
    return run_or_fail(run, RunConfig(task="scan", seed=seed, episodes=1, episode=cfg), out=out, quiet=quiet)


def scan(
    scene: str = typer.Option("studio", help="Scene file or preset."),
    seed: int = typer.Option(0, help="Run seed: the policy's sampling and which free stance near the target the "
                                     "robot starts from (the same seed as in compare)."),
    scene_seed: int = typer.Option(0, help="Scene seed of procedural presets (scene files ignore it)."),
    target: str = typer.Option("teddy bear", help="Name of the object to scan (an object of the scene)."),
    policy: str = typer.Option("lime", help="Policy: lime, orbit, nbv (privileged), nbv_own, random, oracle, ..."),
    ckpt: str = typer.Option(None, help="LIME checkpoint directory (default: the shipped one)."),
    strategy: str = typer.Option(SCAN_STRATEGY, help="Sample selection: infogain_sphere (the default: the robot's own "
                                                 "volume chooses among LIME's samples and a view sphere round what it has "
                                                 "seen, discounted by the distance to go), infogain_near (LIME's samples "
                                                 "only), infogain (undiscounted), novelty (the paper's), mean, random, "
                                                 "first, medoid."),
    views: int = typer.Option(12, min=2, help="Views to capture, the start view included (the scan's budget)."),
    max_path: float = typer.Option(None, "--max-path", min=0.01, help="Also stop after the move whose path reaches this many metres."),
    path_of: str = typer.Option("camera", "--path-of", help="Which path --max-path bounds: camera or base."),
    region: str = typer.Option(None, "--region", help="Scan region: own (the robot's own, seeded from its start "
                               "view and grown from what it fused) or given (the target's true box); default own, "
                               "given for the privileged orbit / nbv."),
    samples: int = typer.Option(8, min=1, help="Samples drawn from the policy per step."),
    intent: str = typer.Option("look at the object from a different angle", help="The repeated intent."),
    renderer: str = typer.Option("auto", help=RENDERER_HELP),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    robot: str = typer.Option("legged_arm", help="Embodiment: legged_arm or fetch."),
    out: str = typer.Option(None, help="Run folder (default runs/scan-<time>-<id>)."),
    resume: str = typer.Option(None, help="Finish an interrupted run folder."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
) -> None:
    """Scan an object: repeated intent, novelty selection, whole-body OMPL motion, TSDF reconstruction.

    The scan's budget is its views (and, with --max-path, a path length); the benchmark's motion cost is
    recorded per view but never stops a scan. The robot reaches a view without walking when it can.

    Exits 2 on bad input (unknown names, a target that is not in the scene or has no free stance
    near it) and 1 when the scan itself failed.
    """
    from lime_sim.cli.run import report_failures

    if path_of not in ("camera", "base"):
        raise typer.BadParameter(f"--path-of must be camera or base, not {path_of!r}", param_hint="--path-of")
    if region is not None and region not in ("own", "given"):
        raise typer.BadParameter(f"--region must be own or given, not {region!r}", param_hint="--region")
    d = _scan(scene, seed, target, policy, ckpt, strategy, views, samples, intent, out, resume, quiet, renderer, backend, robot,
              scene_seed=scene_seed, max_path_m=max_path, path_of=path_of, region=region)
    _print_paths(d)
    report_failures(d, "scan")


def _compare_config(strategies: str, objects: str, seeds: str, scene: str, policy: str, views: int, samples: int,
                    anchors: str, max_path: float | None, path_of: str, region: str, backend: str, robot: str):
    """The comparison's RunConfig from ``compare``'s options; bad input is a usage error (exit 2)."""
    from pydantic import ValidationError

    from lime_sim.cli.run import validation_error
    from lime_sim.tasks.compare import ANCHORS, compare_run_config
    from lime_sim.tasks.scan import UnknownTargetError
    from lime_sim.world.spec import SceneError

    strats = [x.strip() for x in strategies.split(",") if x.strip()]
    anchor_list = tuple(a.strip() for a in anchors.split(",") if a.strip())
    objs = [o.strip() for o in objects.split(",") if o.strip()]
    for st in strats:
        check_strategy(st, "--strategies")
    if strats:
        check_policy(policy)
    for a in anchor_list:
        if a not in ANCHORS:
            raise typer.BadParameter(f"unknown anchor {a!r}" + did_you_mean(a, ANCHORS, n=1, cutoff=0.6)
                                     + f" (known: {', '.join(ANCHORS)})", param_hint="--anchors")
    try:
        seed_list = [int(x) for x in seeds.split(",") if x.strip()]
    except ValueError:
        raise typer.BadParameter(f"seeds must be comma-separated integers, got {seeds!r}", param_hint="--seeds") from None
    if path_of not in ("camera", "base"):
        raise typer.BadParameter(f"--path-of must be camera or base, not {path_of!r}", param_hint="--path-of")
    if region not in ("own", "given", "both"):
        raise typer.BadParameter(f"--region must be own, given or both, not {region!r}", param_hint="--region")
    if not (strats or anchor_list) or not objs or not seed_list:
        fail("compare needs at least one method (--strategies or --anchors), one object (--objects) and one seed (--seeds)")
    try:
        scene_list = [x.strip() for x in scene.split(",") if x.strip()] or ["studio"]
        return compare_run_config(strats, objs, seed_list, scene_list if len(scene_list) > 1 else scene_list[0], 0,
                                  policy, views, samples, anchor_list,
                                  backend=backend, embodiment=robot, max_path_m=max_path, path_of=path_of,
                                  region=region)
    except SceneError as e:
        raise typer.BadParameter(str(e), param_hint="--scene") from None
    except UnknownTargetError as e:
        raise typer.BadParameter(str(e), param_hint="--objects") from None
    except ValidationError as e:
        validation_error(e, SCAN_FIELDS)


def compare(
    task: str = typer.Option("scan", help="Task to compare strategies on (scan)."),
    strategies: str = typer.Option(f"{SCAN_STRATEGY},infogain_near,novelty,infogain,random,mean,first,medoid", help="Comma-separated strategies (scanning's default first)."),
    objects: str = typer.Option("teddy bear", help="Comma-separated object names in the scene."),
    seeds: str = typer.Option("0,1,2", help="Comma-separated seeds."),
    scene: str = typer.Option("studio", help="Scene file or preset, or a comma-separated list (each holding every "
                                             "object): e.g. scan_table,scan_cabinet,scan_floor, the scanning study's "
                                             "six meshes on three supports."),
    policy: str = typer.Option("lime", help="Policy whose samples the strategies choose from."),
    views: int = typer.Option(12, min=2, help="Views per scan, the start view included (as scan --views)."),
    samples: int = typer.Option(8, min=1, help="Samples drawn from the policy per step (as scan --samples)."),
    anchors: str = typer.Option("orbit,nbv,nbv_own", help="Classical anchors to include (orbit, nbv: privileged; nbv_own: "
                                                  "the robot's own volume only; empty for none)."),
    max_path: float = typer.Option(None, "--max-path", min=0.01, help="Also bound every scan's path (metres)."),
    path_of: str = typer.Option("camera", "--path-of", help="Which path --max-path bounds: camera or base."),
    region: str = typer.Option("own", "--region", help="Scan region of the non-privileged methods: own, given, or "
                               "both (a row for each; '<method> (given)' beside '<method>'). The privileged orbit "
                               "and nbv keep the given one."),
    workers: int = typer.Option(1, min=1, help="Process-pool workers."),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    robot: str = typer.Option("legged_arm", help="Embodiment (legged_arm or fetch): compare per embodiment."),
    out: str = typer.Option(None, help="Run folder."),
    resume: str = typer.Option(None, help="Finish an interrupted comparison."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
) -> None:
    """Run the same starts with each strategy and write a table and coverage plots.

    An object with no free stance near it is a failed episode of each method (counted in the
    table's ``errors`` column); exits 2 on bad input and 1 when every episode failed.
    """
    from lime_sim.cli.run import check_resume, run_or_fail
    from lime_sim.tasks.compare import compare_report
    from lime_sim.tasks.runs import run

    if task != "scan":
        raise typer.BadParameter(f"only --task scan is supported, not {task!r}", param_hint="--task")
    rc = None
    if resume:
        check_resume(resume, command="compare")
    else:
        rc = _compare_config(strategies, objects, seeds, scene, policy, views, samples, anchors, max_path, path_of, region,
                             backend, robot)
    d = run_or_fail(run, rc, out=out, resume=resume, workers=workers, quiet=quiet)
    rep = compare_report(d)
    typer.echo(rep["markdown"])
    typer.echo(f"comparison: {os.path.join(d, 'compare.md')}")
    if rep["errors"] and not rep["finished"]:
        fail(f"every episode of the comparison failed ({rep['errors']}); see the errors above", code=1)


def export(
    run_dir: str = typer.Argument(..., help="A finished scan run folder."),
    format: str = typer.Option("ply", "--format", help="ply, pcd (point clouds) or mesh (.ply; use --out x.obj for OBJ)."),
    out: str = typer.Option(None, help="Output path (default next to the reconstruction); its extension must match "
                                       "--format (.ply, .pcd; mesh: .ply or .obj) and is added when missing."),
    episode: int = typer.Option(0, min=0, help="Episode index in the run folder."),
) -> None:
    """Re-export a finished scan's reconstruction."""
    from lime_sim.recon.export import (
        EXPORT_FORMATS,
        ExportPathError,
        ReconFileError,
        export_path,
        read_mesh,
        read_point_cloud,
        write_mesh,
        write_point_cloud,
    )

    if format not in EXPORT_FORMATS:
        raise typer.BadParameter(f"unknown format {format!r} (known: {', '.join(EXPORT_FORMATS)})", param_hint="--format")
    rdir = os.path.join(run_dir, "episodes", f"ep_{episode:05d}", "recon")
    try:
        path = export_path(format, out, rdir)
    except ExportPathError as e:
        raise typer.BadParameter(str(e), param_hint="--out") from None
    if not os.path.isdir(rdir):
        found = sorted(glob.glob(os.path.join(run_dir, "episodes", "*", "recon")))
        raise typer.BadParameter(f"{rdir} not found" + (f"; scans in this run: {', '.join(found)}" if found else
                                                        " (is this a scan run folder?)"), param_hint="RUN_DIR")
    if format in ("ply", "pcd"):
        src = os.path.join(rdir, "cloud.ply")
        if not os.path.exists(src):
            raise typer.BadParameter(f"{src} not found: this scan has no point cloud", param_hint="RUN_DIR")
        try:
            pts, cols = read_point_cloud(src)
        except ReconFileError as e:
            raise typer.BadParameter(str(e), param_hint="RUN_DIR") from None
        if not len(pts):
            fail(f"{src}: the scan's cloud has no points; nothing to export", code=1)
        write_point_cloud(path, pts, cols if len(cols) else None)
        typer.echo(f"{path}: {len(pts)} points")
    else:
        src = os.path.join(rdir, "mesh.ply")
        if not os.path.exists(src):
            raise typer.BadParameter(f"{src} not found: this scan has no mesh", param_hint="RUN_DIR")
        try:
            v, f = read_mesh(src)
        except ReconFileError as e:
            raise typer.BadParameter(str(e), param_hint="RUN_DIR") from None
        if not len(v) or not len(f):
            fail(f"{src}: the scan's mesh has no {'vertices' if not len(v) else 'triangles'}; nothing to export", code=1)
        write_mesh(path, v, f)
        typer.echo(f"{path}: {len(v)} vertices, {len(f)} triangles")


def demo(ctx: typer.Context, out: str = typer.Option(None, help="Run folder (default runs/demo-scan-<time>)."),
         quiet: bool = typer.Option(False, "--quiet")) -> None:
    """The scanning demo: the shipped LIME checkpoint proposes, the robot's own volume chooses (``infogain_sphere``),
    12 views of the teddy bear in the studio."""
    if ctx.invoked_subcommand is not None:
        return
    import time

    from lime_sim.policy import MissingCheckpointError

    t0 = time.time()
    try:
        d = _scan("studio", 0, "teddy bear", "lime", None, DEMO_STRATEGY, 12, 8, "look at the teddy bear from a different angle",
                  out, None, quiet, "auto")
    except MissingCheckpointError as e:
        fail(str(e))
    _print_paths(d)
    typer.echo(f"demo finished in {time.time() - t0:.0f} s")
    from lime_sim.cli.run import report_failures

    report_failures(d, "scan")


def register(app: typer.Typer) -> None:
    app.command("scan")(scan)
    app.command("compare")(compare)
    app.command("export")(export)
    demo_app.callback()(demo)
    app.add_typer(demo_app, name="demo")


def _register_perf() -> None:
    from lime_sim.cli.perf import app as perf_app
    from lime_sim.cli.perf import emit

    @perf_app.command("scan")
    def perf_scan(
        policy: str = typer.Option("lime", help="Policy driving the scan (the demo uses lime)."),
        views: int = typer.Option(12, help="Views (the demo's setting)."),
        strategy: str = typer.Option(DEMO_STRATEGY, help="Selection strategy (default: the demo's)."),
        out: str = typer.Option(None, help="Run folder (default a temporary one)."),
    ) -> None:
        """Median TSDF integration per 640×360 frame, median (and p90, mean) scanning step, total demo time."""
        import json
        import tempfile
        import time

        d = out or tempfile.mkdtemp(prefix="lime-perf-scan-")
        t0 = time.time()
        check_strategy(strategy)
        _scan("studio", 0, "teddy bear", policy, None, strategy, views, 8, "look at the object from a different angle",
              d, None, True, "auto")
        total = time.time() - t0
        from lime_sim.cli.run import report_failures

        report_failures(d, "scan")  # a failed scan has no metrics to report: exit 1 with its error
        ep = os.path.join(d, "episodes", "ep_00000")
        with open(os.path.join(ep, "recon", "metrics.json")) as f:
            m = json.load(f)
        with open(os.path.join(d, "episodes.jsonl")) as f:
            rec = json.loads(f.readline())  # step records omit timings (determinism); the episode keeps them
        tm = rec.get("timing", {})
        st = m.get("step_ms") or {}  # per-step distribution (the recon recorder keeps it)
        emit({"policy": policy, "strategy": strategy, "views": views, "views_taken": len(m["curve"]), "stopped_by": rec.get("stopped_by"),
              "tsdf_integrate_ms_median": m["integrate_ms_median"], "scan_step_ms_median": st.get("median"),
              "scan_step_ms_p90": st.get("p90"), "scan_step_ms_mean": st.get("mean", tm.get("mean_step_ms")),
              "policy_ms_mean": tm.get("mean_policy_ms"), "select_ms_mean": tm.get("mean_select_ms"), "demo_total_s": total,
              "final_coverage@2cm": m["final"].get("coverage@2cm"), "run_dir": d})


_register_perf()
