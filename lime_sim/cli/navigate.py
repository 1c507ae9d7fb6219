"""``lime-sim navigate``, ``lime-sim team`` (multi-robot scenes) and ``lime-sim demo navigate``."""

from __future__ import annotations

import json
import os

import typer

from lime_sim.cli.options import BACKEND_HELP, backend_option
from lime_sim.cli.scan import demo_app

SMALL_CAMERA = {"width": 320, "height": 180, "f": 150.0, "preview_width": 160}


def _policy_params(policy: str, ckpt: str | None) -> dict | None:
    return {"checkpoint": ckpt} if (ckpt and policy == "lime") else None


def _episode_errors(run_dir: str) -> list[str]:
    from lime_sim.tasks.runs import read_episodes

    return [r["error"] for r in read_episodes(os.path.join(run_dir, "episodes.jsonl")) if r["status"] != "ok"]


def _echo_paths(run_dir: str) -> None:
    for label, rel in (("report", "report.md"), ("table", "navigation.md"), ("gif", "episodes/ep_00000/camera.gif"),
                       ("topdown", "episodes/ep_00000/topdown.png"), ("frames", "episodes/ep_00000/frames")):
        p = os.path.join(run_dir, rel)
        if os.path.exists(p):
            typer.echo(f"{label:>8}: {p}")


def navigate_one(scene: str, target: str, seed: int = 0, scene_seed: int = 0, policy: str = "oracle", ckpt: str | None = None,
                 strategy: str = "mean", steps: int = 12, samples: int = 5, start: str | None = None, out: str | None = None,
                 quiet: bool = False, renderer: str = "auto", camera: dict | None = None, backend: str = "pybullet") -> str:
    """One navigation episode with pictures (GIF, top-down map, frames); returns the run folder."""
    import numpy as np

    from lime_sim.tasks.config import Component
    from lime_sim.tasks.navigation import draw_episode, nav_episode_config
    from lime_sim.tasks.runs import RunConfig, run
    from lime_sim.world.catalog import load_scene

    sc = load_scene(scene, scene_seed)
    st = tuple(float(v) for v in start.split(",")) if start else None
    d = draw_episode(sc, np.random.default_rng([seed, 17]), start=st, target=target)  # type: ignore[arg-type]
    if d is None:
        raise typer.BadParameter(f"scene {scene!r} has no robot spawn; give --start x,y,yaw", param_hint="--start")
    cfg = nav_episode_config(scene, scene_seed, d, policy, _policy_params(policy, ckpt), strategy, samples, steps, seed=seed,
                             renderer=renderer, camera=camera, backend=backend)
    cfg = cfg.model_copy(update={"recorders": [*cfg.recorders, Component(name="frames")]})
    if not quiet:
        typer.echo(f"navigate to {d['target']!r}: shortest walk {d['shortest_path_m']:.2f} m"
                   f"{' (another room)' if d['other_room'] else ''}, approach threshold {d['threshold']:.2f} m")
    return run(RunConfig(task="navigate", seed=seed, episodes=1, episode=cfg), out=out, quiet=quiet)


def navigate_table(episodes: int, policies: list[str], seed: int = 0, ckpt: str | None = None, strategy: str = "mean",
                   steps: int = 12, samples: int = 5, preset: str = "apartment", out: str | None = None, workers: int = 1,
                   ray: str | None = None, quiet: bool = False, renderer: str = "auto", camera: dict | None = None,
                   backend: str = "pybullet") -> str:
    """``episodes`` held-out episodes per policy; writes ``navigation.md`` / ``navigation.json``; returns the folder."""
    from lime_sim.tasks.navigation import nav_run_config, nav_table, nav_table_markdown
    from lime_sim.tasks.runs import new_run_dir, read_episodes, run

    root = out or new_run_dir("navigate")
    os.makedirs(root, exist_ok=True)
    rows = {}
    for p in policies:
        rc = nav_run_config(episodes, seed, p, _policy_params(p, ckpt), strategy, samples, steps, preset, renderer, camera,
                            backend=backend)
        d = run(rc, out=os.path.join(root, p), quiet=quiet, workers=workers, ray=ray)
        rows[p] = nav_table(read_episodes(os.path.join(d, "episodes.jsonl")))
    md = (f"# Navigation on {episodes} held-out {preset!r} scenes (test split), seed {seed}\n\n"
          f"Judge: target-approaching (adaptive threshold, recognisable); SPL with the grid's shortest walk.\n\n"
          + nav_table_markdown(rows))
    with open(os.path.join(root, "navigation.md"), "w") as f:
        f.write(md)
    with open(os.path.join(root, "navigation.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return root


def register(app: typer.Typer) -> None:
    @app.command("navigate")
    def navigate(
        scene: str = typer.Option(None, help="Scene file or preset for one episode (with --target)."),
        target: str = typer.Option(None, help="Object to go to (one episode)."),
        episodes: int = typer.Option(0, min=0, help="N episodes on generated held-out scenes (a table) instead of one."),
        policy: str = typer.Option("oracle", help="Policy, or comma-separated policies for a table: lime,random,explorer,oracle."),
        ckpt: str = typer.Option(None, help="LIME checkpoint directory (default: the shipped one)."),
        strategy: str = typer.Option("mean", help="Sample selection strategy."),
        steps: int = typer.Option(12, min=1, help="Step limit."),
        samples: int = typer.Option(5, min=1, help="Policy samples per step."),
        seed: int = typer.Option(0, help="Run seed."),
        scene_seed: int = typer.Option(0, help="Preset seed for --scene."),
        start: str = typer.Option(None, help="Start base pose x,y,yaw° (default: the scene's spawn)."),
        preset: str = typer.Option("apartment", help="Generator preset of the held-out scenes (--episodes)."),
        small: bool = typer.Option(False, "--small", help="320×180 camera (faster)."),
        renderer: str = typer.Option("auto", help="PyBullet renderer: auto, egl, tiny (SAPIEN: minimal, default)."),
        backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
        workers: int = typer.Option(1, min=1, help="Local process-pool workers."),
        ray: str = typer.Option(None, help="Run the episodes on Ray: 'auto' (start or join a local instance) or a cluster address."),
        out: str = typer.Option(None, help="Run folder."),
        quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
    ) -> None:
        """Mid-distance navigation: repeat "go to the <target>" until the target-approaching judge succeeds."""
        cam = SMALL_CAMERA if small else None
        if episodes > 0:
            d = navigate_table(episodes, [p for p in policy.split(",") if p], seed, ckpt, strategy, steps, samples, preset, out,
                               workers, ray, quiet, renderer, cam, backend)
            typer.echo(open(os.path.join(d, "navigation.md")).read())  # noqa: SIM115
            typer.echo(f"table: {os.path.join(d, 'navigation.md')}")
            return
        if not scene or not target:
            raise typer.BadParameter("give --scene and --target for one episode, or --episodes N for a table")
        d = navigate_one(scene, target, seed, scene_seed, policy, ckpt, strategy, steps, samples, start, out, quiet, renderer, cam,
                         backend)
        _echo_paths(d)
        for err in _episode_errors(d):
            typer.echo(f"episode error: {err.splitlines()[0]}", err=True)
            raise typer.Exit(1)

    @app.command("team")
    def team(
        task: str = typer.Option("scan", help="scan (cooperative scanning with a shared visited-view memory) or navigate."),
        robots: str = typer.Option("2", help="Robots in the scene; for scan a list (1,2,3) runs the coverage study."),
        scene: str = typer.Option(None, help="Scene file or preset (default: studio for scan, two_rooms for navigate)."),
        scene_seed: int = typer.Option(0, help="Preset seed."),
        target: str = typer.Option(None, help="Object to scan / go to (default: teddy bear / silver fridge)."),
        policy: str = typer.Option("nbv", help="Policy of every robot (lime, nbv, orbit, oracle, random, explorer)."),
        ckpt: str = typer.Option(None, help="LIME checkpoint directory."),
        rounds: int = typer.Option(8, min=1, help="Rounds: each robot takes one step per round."),
        seed: int = typer.Option(0, help="Run seed."),
        small: bool = typer.Option(False, "--small", help="320×180 camera (faster)."),
        backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
        out: str = typer.Option(None, help="Output folder."),
    ) -> None:
        """Several robots in one scene, each with its own loop; planners avoid the others and their reserved paths."""
        from lime_sim.tasks.multi import coverage_study, run_team, team_nav_config, team_scan_config

        ns = [int(n) for n in robots.split(",") if n]
        if not ns or min(ns) < 1 or max(ns) > 6:
            raise typer.BadParameter("1 to 6 robots", param_hint="--robots")
        cam = SMALL_CAMERA if small else None
        if task == "scan":
            scene, target = scene or "studio", target or "teddy bear"
            if len(ns) > 1:
                d = out or os.path.join("runs", f"team-coverage-{policy}-seed{seed}")
                rows = coverage_study(tuple(ns), d, scene, scene_seed, target, policy, _policy_params(policy, ckpt), rounds,
                                      (seed,), camera=cam, backend=backend)
                for n, runs in rows.items():
                    c = runs[0]["curve"]
                    typer.echo(f"{n} robot(s): " + ", ".join(f"r{p['round']}/{p['views']}v {p.get('coverage@2cm', 0):.3f}" for p in c))
                typer.echo(f"   folder: {d} (coverage.json, coverage_vs_rounds.png, coverage_vs_views.png)")
                return
            tc = team_scan_config(scene, scene_seed, target, ns[0], policy, _policy_params(policy, ckpt), rounds, seed, camera=cam,
                                  backend=backend)
        elif task == "navigate":
            tc = team_nav_config(scene or "two_rooms", scene_seed, target or "silver fridge", ns[0], policy,
                                 _policy_params(policy, ckpt), rounds, seed, camera=cam, backend=backend)
        else:
            raise typer.BadParameter("scan or navigate", param_hint="--task")
        d = out or os.path.join("runs", f"team-{task}-{ns[0]}r-seed{seed}")
        res = run_team(tc.model_copy(update={"out_dir": d}))
        typer.echo(json.dumps(res["team"], indent=1))
        typer.echo(f"   folder: {d}")

    @demo_app.command("navigate")
    def demo_navigate(
        policy: str = typer.Option("lime", help="Policy (the shipped LIME checkpoint by default)."),
        backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
        out: str = typer.Option(None, help="Run folder."),
        quiet: bool = typer.Option(False, "--quiet"),
    ) -> None:
        """Navigation demo: from the living room of two_rooms to the silver fridge in the kitchen."""
        import time

        from lime_sim.policy import MissingCheckpointError

        t0 = time.time()
        if policy == "lime":  # fail fast, before any episode, when the shipped checkpoint is not there yet
            try:
                from lime_sim.policy import make_policy

                make_policy("lime")
            except MissingCheckpointError as e:
                typer.echo(f"error: {e}\n(run with --policy oracle for the privileged ceiling)", err=True)
                raise typer.Exit(2) from None
        d = navigate_one("two_rooms", "silver fridge", policy=policy, steps=10, out=out, quiet=quiet, camera=SMALL_CAMERA,
                         backend=backend)
        _echo_paths(d)
        for err in _episode_errors(d):
            typer.echo(f"episode error: {err.splitlines()[0]}", err=True)
            raise typer.Exit(1)
        typer.echo(f"demo finished in {time.time() - t0:.0f} s")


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
