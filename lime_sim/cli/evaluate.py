"""``lime-sim evaluate ...``: the budgeted multi-step benchmark."""

from __future__ import annotations

import typer

app = typer.Typer(help="The paper's budgeted multi-step benchmark on held-out scenes.", no_args_is_help=True)


@app.command("generate")
def generate(
    out: str = typer.Option(None, help="Where to write the benchmark JSON (default scenes/benchmarks/lime-bench-v1.json)."),
    scenes: int = typer.Option(105, help="Target number of scenes (from the bench seed split)."),
    seed: int = typer.Option(0, help="Generator seed."),
) -> None:
    """Regenerate the benchmark set deterministically (152 / 142 / 131 examples)."""
    from lime_sim.tasks.benchmark.generate import generate_benchmark, save_benchmark

    body = generate_benchmark(n_scenes=scenes, seed=seed)
    path = save_benchmark(body, out)
    typer.echo(f"{path}: {body['n_examples']} examples, {body['n_pairs']} pairs, {body['n_scenes']} scenes, sha256 {body['sha256'][:16]}")


@app.command("stats")
def stats(
    path: str = typer.Option(None, help="Benchmark JSON (default: the shipped lime-bench-v1)."),
    subset: str = typer.Option("full", help="full or quick."),
) -> None:
    """The statistics table: pairs, examples, median/p90 translation and rotation per family."""
    from lime_sim.tasks.benchmark.generate import load_benchmark
    from lime_sim.tasks.benchmark.stats import stats_markdown

    try:
        body = load_benchmark(path, subset)
    except (FileNotFoundError, ValueError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(2) from None
    typer.echo(stats_markdown(body))
