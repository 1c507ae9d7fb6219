"""``lime-sim perf ...``: benchmarks that print, last, one JSON line."""

from __future__ import annotations

import json

import typer

app = typer.Typer(help="Benchmarks; each prints one JSON line last.", no_args_is_help=True)


def emit(result: dict) -> None:
    typer.echo(json.dumps(result, sort_keys=True))


@app.command("render")
def render(
    repeats: int = typer.Option(30, min=1, help="Frames timed per resolution."),
    seed: int = typer.Option(0, help="Apartment seed."),
    solves: int = typer.Option(30, help="Whole-body solves timed."),
    backend: str = typer.Option("pybullet", help="Backend, or several comma-separated (e.g. pybullet,sapien): "
                                "the same frames on each, with their ratio; NAME:RENDERER picks a renderer "
                                "(pybullet:tiny, sapien:default)."),
) -> None:
    """Median ms per RGB+depth+seg frame (640×360 and 224×128) and per whole-body solve."""
    from lime_sim.perf.world import perf_render

    names = tuple(b.strip() for b in backend.split(",") if b.strip())
    emit(perf_render(repeats=repeats, seed=seed, solves=solves, backends=names))


@app.command("policy")
def policy(
    ckpt: str = typer.Option(None, help="Checkpoint directory (default: the shipped one)."),
    repeats: int = typer.Option(30, min=1, help="Timed propose calls."),
    threads: int = typer.Option(2, min=1, help="torch threads."),
) -> None:
    """Median / p90 ms per LIME propose and the head's sampling alone."""
    from lime_sim.perf.policy import perf_policy

    emit(perf_policy(ckpt=ckpt, repeats=repeats, threads=threads))


@app.command("plan")
def plan(
    seed: int = typer.Option(0, help="Apartment seed."),
    base_pairs: int = typer.Option(20, min=1, help="Base plans timed (start and goal in different rooms)."),
    arm_pairs: int = typer.Option(15, min=1, help="Arm plans timed."),
    steps: int = typer.Option(6, min=1, max=1000, help="Runner steps timed for the overhead (1 to 1000)."),
) -> None:
    """Median base- and arm-planning ms and the runner's own overhead per step."""
    from lime_sim.perf.planning import perf_plan

    emit(perf_plan(seed=seed, base_pairs=base_pairs, arm_pairs=arm_pairs, steps=steps))


@app.command("serve")
def serve(
    policy: str = typer.Option("lime", help="Policy served and called locally (lime = the shipped checkpoint; lime@CKPT_DIR, "
                               "random, ...)."),
    repeats: int = typer.Option(30, min=1, help="Timed propose pairs (local, remote)."),
    threads: int = typer.Option(1, min=1, help="torch threads on both sides."),
) -> None:
    """Overhead of a remote propose (`lime-sim serve` in a child process, loopback websocket) over a local one at 640×360."""
    from lime_sim.perf.serve import perf_serve

    emit(perf_serve(policy=policy, repeats=repeats, threads=threads))
