"""``lime-sim scan``, ``lime-sim compare``, ``lime-sim export`` and ``lime-sim demo``."""

from __future__ import annotations

import glob
import os

import typer

from lime_sim.cli.options import BACKEND_HELP, backend_option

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
          backend: str = "pybullet", embodiment: str = "legged_arm") -> str:
    from lime_sim.tasks.runs import RunConfig, run
    from lime_sim.tasks.scan import scan_episode_config

    params = {"checkpoint": ckpt} if (ckpt and policy == "lime") else None
    cfg = scan_episode_config(scene, seed, target, policy, params, strategy, views, samples, intent,
                              renderer=backend_renderer, backend=backend, embodiment=embodiment)
    return run(RunConfig(task="scan", seed=seed, episodes=1, episode=cfg), out=out, resume=resume, quiet=quiet)


def register(app: typer.Typer) -> None:
    @app.command("scan")
    def scan(
        scene: str = typer.Option("studio", help="Scene file or preset."),
        seed: int = typer.Option(0, help="Run seed (and preset seed)."),
        target: str = typer.Option("teddy bear", help="Name of the object to scan."),
        policy: str = typer.Option("lime", help="Policy: lime, orbit, nbv, random, oracle, ..."),
        ckpt: str = typer.Option(None, help="LIME checkpoint directory (default: the shipped one)."),
        strategy: str = typer.Option("novelty", help="Sample selection: novelty, mean, random, first, medoid."),
        views: int = typer.Option(12, min=2, help="Views to capture, the start view included."),
        samples: int = typer.Option(8, min=1, help="Samples drawn from the policy per step."),
        intent: str = typer.Option("look at the object from a different angle", help="The repeated intent."),
        renderer: str = typer.Option("auto", help="PyBullet renderer: auto, egl, tiny (SAPIEN: minimal, default)."),
        backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
        robot: str = typer.Option("legged_arm", help="Embodiment: legged_arm or fetch."),
        out: str = typer.Option(None, help="Run folder (default runs/scan-<time>-<id>)."),
        resume: str = typer.Option(None, help="Finish an interrupted run folder."),
        quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
    ) -> None:
        """Scan an object: repeated intent, novelty selection, whole-body OMPL motion, TSDF reconstruction."""
        d = _scan(scene, seed, target, policy, ckpt, strategy, views, samples, intent, out, resume, quiet, renderer, backend, robot)
        _print_paths(d)

    @app.command("compare")
    def compare(
        task: str = typer.Option("scan", help="Task to compare strategies on (scan)."),
        strategies: str = typer.Option("novelty,mean,random,first,medoid", help="Comma-separated strategies."),
        objects: str = typer.Option("teddy bear", help="Comma-separated object names in the scene."),
        seeds: str = typer.Option("0,1,2", help="Comma-separated seeds."),
        scene: str = typer.Option("studio", help="Scene file or preset."),
        policy: str = typer.Option("lime", help="Policy whose samples the strategies choose from."),
        views: int = typer.Option(12, min=2),
        samples: int = typer.Option(8, min=1),
        anchors: str = typer.Option("orbit,nbv", help="Classical anchors to include (orbit, nbv; empty for none)."),
        workers: int = typer.Option(1, min=1, help="Process-pool workers."),
        backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
        robot: str = typer.Option("legged_arm", help="Embodiment (legged_arm or fetch): compare per embodiment."),
        out: str = typer.Option(None, help="Run folder."),
        resume: str = typer.Option(None, help="Finish an interrupted comparison."),
        quiet: bool = typer.Option(False, "--quiet"),
    ) -> None:
        """Run the same starts with each strategy and write a table and coverage plots."""
        from lime_sim.tasks.compare import compare_report, compare_run_config
        from lime_sim.tasks.runs import run

        if task != "scan":
            raise typer.BadParameter("only --task scan is supported", param_hint="--task")
        rc = None
        if not resume:
            rc = compare_run_config([s for s in strategies.split(",") if s], [o.strip() for o in objects.split(",") if o.strip()],
                                    [int(s) for s in seeds.split(",") if s], scene, 0, policy, views, samples,
                                    tuple(a for a in anchors.split(",") if a), backend=backend, embodiment=robot)
        d = run(rc, out=out, resume=resume, workers=workers, quiet=quiet)
        rep = compare_report(d)
        typer.echo(rep["markdown"])
        typer.echo(f"comparison: {os.path.join(d, 'compare.md')}")

    @app.command("export")
    def export(
        run_dir: str = typer.Argument(..., help="A finished scan run folder."),
        format: str = typer.Option("ply", "--format", help="ply, pcd (point clouds) or mesh (.ply; use --out x.obj for OBJ)."),
        out: str = typer.Option(None, help="Output path (default next to the reconstruction)."),
        episode: int = typer.Option(0, help="Episode index in the run folder."),
    ) -> None:
        """Re-export a finished scan's reconstruction."""
        from lime_sim.recon.export import read_mesh, read_point_cloud, write_mesh, write_point_cloud

        rdir = os.path.join(run_dir, "episodes", f"ep_{episode:05d}", "recon")
        if not os.path.isdir(rdir):
            found = sorted(glob.glob(os.path.join(run_dir, "episodes", "*", "recon")))
            raise typer.BadParameter(f"{rdir} not found" + (f"; scans in this run: {', '.join(found)}" if found else
                                                            " (is this a scan run folder?)"), param_hint="RUN_DIR")
        if format in ("ply", "pcd"):
            pts, cols = read_point_cloud(os.path.join(rdir, "cloud.ply"))
            path = out or os.path.join(rdir, f"export.{format}")
            write_point_cloud(path, pts, cols if len(cols) else None)
            typer.echo(f"{path}: {len(pts)} points")
        elif format == "mesh":
            src = os.path.join(rdir, "mesh.ply")
            if not os.path.exists(src):
                raise typer.BadParameter(f"{src} not found: this scan has no mesh")
            v, f = read_mesh(src)
            path = out or os.path.join(rdir, "export_mesh.ply")
            write_mesh(path, v, f)
            typer.echo(f"{path}: {len(v)} vertices, {len(f)} triangles")
        else:
            raise typer.BadParameter(f"unknown format {format!r} (ply, pcd, mesh)", param_hint="--format")

    @demo_app.callback()
    def demo(ctx: typer.Context, out: str = typer.Option(None, help="Run folder (default runs/demo-scan-<time>)."),
             quiet: bool = typer.Option(False, "--quiet")) -> None:
        """The scanning demo: the shipped LIME checkpoint scans the teddy bear in the studio."""
        if ctx.invoked_subcommand is not None:
            return
        import time

        from lime_sim.policy import MissingCheckpointError

        t0 = time.time()
        try:
            d = _scan("studio", 0, "teddy bear", "lime", None, "novelty", 12, 8, "look at the teddy bear from a different angle",
                      out, None, quiet, "auto")
        except MissingCheckpointError as e:
            typer.echo(f"error: {e}", err=True)
            raise typer.Exit(2) from None
        _print_paths(d)
        typer.echo(f"demo finished in {time.time() - t0:.0f} s")

    app.add_typer(demo_app, name="demo")


def _register_perf() -> None:
    from lime_sim.cli.perf import app as perf_app
    from lime_sim.cli.perf import emit

    @perf_app.command("scan")
    def perf_scan(
        policy: str = typer.Option("lime", help="Policy driving the scan (the demo uses lime)."),
        views: int = typer.Option(12, help="Views (the demo's setting)."),
        out: str = typer.Option(None, help="Run folder (default a temporary one)."),
    ) -> None:
        """Median TSDF integration per 640×360 frame, median scanning step, total demo time."""
        import json
        import tempfile
        import time

        import numpy as np

        d = out or tempfile.mkdtemp(prefix="lime-perf-scan-")
        t0 = time.time()
        _scan("studio", 0, "teddy bear", policy, None, "novelty", views, 8, "look at the object from a different angle",
              d, None, True, "auto")
        total = time.time() - t0
        ep = os.path.join(d, "episodes", "ep_00000")
        with open(os.path.join(ep, "recon", "metrics.json")) as f:
            m = json.load(f)
        with open(os.path.join(d, "episodes.jsonl")) as f:
            rec = json.loads(f.readline())  # step records omit timings (determinism); the episode keeps them
        tm = rec.get("timing", {})
        emit({"policy": policy, "views": views, "views_taken": len(m["curve"]), "stopped_by": rec.get("stopped_by"),
              "tsdf_integrate_ms_median": m["integrate_ms_median"], "scan_step_ms_mean": tm.get("mean_step_ms"),
              "policy_ms_mean": tm.get("mean_policy_ms"), "demo_total_s": total,
              "final_coverage@2cm": m["final"].get("coverage@2cm"), "run_dir": d})
        _ = np


_register_perf()
