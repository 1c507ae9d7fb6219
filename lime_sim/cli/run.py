"""``lime-sim run``: episodes of the loop with any policy / strategy / intent into a run folder."""

from __future__ import annotations

import typer

from lime_sim.cli.options import BACKEND_HELP, backend_option


def register(app: typer.Typer) -> None:
    @app.command("run")
    def run_cmd(
        policy: str = typer.Option("random", help="Policy name (random, explorer, oracle, lime)."),
        scene: str = typer.Option("apartment", help="Scene preset or scene file."),
        scene_seed: int = typer.Option(0, help="Scene seed (procedural presets)."),
        seed: int = typer.Option(0, help="Run seed: every episode's generator derives from it and the episode id."),
        intent: str = typer.Option("look around the room", help="Intent text ({target} is replaced by the target)."),
        target: str = typer.Option(None, help="Target object name (privileged: oracle and judge)."),
        judge: str = typer.Option("none", help="Judge name (none, near_target)."),
        strategy: str = typer.Option("mean", help="Selection strategy (mean, first, random, novelty, medoid)."),
        no_feasibility: bool = typer.Option(False, "--no-feasibility", help="Do not filter samples by reachability."),
        robot: str = typer.Option("legged_arm", help="Embodiment (legged_arm, free_camera, fetch)."),
        backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
        samples: int = typer.Option(5, help="Samples per step."),
        steps: int = typer.Option(6, help="Maximum steps per episode."),
        episodes: int = typer.Option(1, help="Episodes."),
        vary_scene: bool = typer.Option(False, help="Episode i uses scene seed + i."),
        workers: int = typer.Option(1, help="Process-pool workers."),
        renderer: str = typer.Option("auto", help="auto | tiny | egl."),
        config: str = typer.Option(None, help="RunConfig YAML (CLI options given explicitly are not applied on top)."),
        out: str = typer.Option(None, help="Run folder (default runs/<task>-<UTC>-<id>)."),
        resume: str = typer.Option(None, help="Finish an interrupted run folder."),
        quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
    ) -> None:
        """Run episodes and write config.yaml, episodes.jsonl, pictures, summary.json and report.md."""
        import json

        import yaml

        from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig, StrategyConfig
        from lime_sim.tasks.runs import RunConfig, run

        if resume:
            run_dir = run(resume=resume, workers=workers, quiet=quiet)
        else:
            if config:
                with open(config) as f:
                    data = yaml.safe_load(f)
                data.pop("type", None)
                rc = RunConfig.model_validate(data)
            else:
                ep = EpisodeConfig(
                    scene=scene, scene_seed=scene_seed, embodiment=robot, renderer=renderer, backend=backend,
                    policy=Component(name=policy), n_samples=samples, target=target,
                    intent=Component(name="fixed", params={"text": intent}), judge=Component(name=judge),
                    stop=StopConfig(max_steps=steps), strategy=StrategyConfig(name=strategy, feasibility=not no_feasibility),
                )
                rc = RunConfig(task="run", seed=seed, episodes=episodes, vary_scene_seed=vary_scene, episode=ep)
            run_dir = run(rc, out=out, workers=workers, quiet=quiet)
        with open(f"{run_dir}/summary.json") as f:
            s = json.load(f)
        typer.echo(f"run folder: {run_dir}  (report: {run_dir}/report.md)")
        typer.echo(json.dumps({k: s[k] for k in ("episodes", "errors", "SR", "CA_SR", "mean_steps", "plan_failures")}))
