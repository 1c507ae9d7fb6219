"""``lime-sim evaluate ...``: the budgeted multi-step benchmark."""

from __future__ import annotations

import typer

from lime_sim.cli.options import BACKEND_HELP, backend_option

app = typer.Typer(help="The paper's budgeted multi-step benchmark on held-out scenes (`lime-sim evaluate --policies ...`, "
                       "or the subcommands below).", invoke_without_command=True)


@app.callback()
def evaluate(
    ctx: typer.Context,
    policies: str = typer.Option("lime,random,explorer,oracle", help="Comma-separated policies; lime@CKPT_DIR picks a checkpoint."),
    runs: int = typer.Option(3, min=1, help="Runs per method (mean ± std)."),
    subset: str = typer.Option("quick", help="quick (30 examples) or full (425)."),
    benchmark: str = typer.Option(None, help="Benchmark JSON (default the shipped lime-bench-v1)."),
    samples: int = typer.Option(5, min=1, help="Flow samples per step."),
    strategy: str = typer.Option("mean", help="Selection strategy (the paper uses mean)."),
    max_steps: int = typer.Option(24, min=1, help="Step cap per episode; 24 lets fixed-step methods (explorer: cost 2.5–3 per move) spend the budget of 60."),
    ablations: bool = typer.Option(False, "--ablations", help="Add LIME with 1 / 10 samples, other strategies, and the w/o-gain checkpoint if present."),
    workers: int = typer.Option(1, min=1, help="Process-pool workers."),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    out: str = typer.Option(None, help="Run folder (default runs/evaluate-<time>-<id>)."),
    resume: str = typer.Option(None, help="Finish an interrupted evaluation."),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Evaluate policies: SR and CA-SR per family, threshold sweep, efficiency, qualitative figure."""
    if ctx.invoked_subcommand is not None:
        return
    import json
    import os
    import time

    from lime_sim.tasks.benchmark.evaluate import evaluate_report, evaluate_run_config
    from lime_sim.tasks.runs import run

    t0 = time.time()
    rc = None
    meta = None
    if not resume:
        variants = []
        pols = [p for p in policies.split(",") if p]
        if ablations and any(p.split("@")[0] == "lime" for p in pols):
            from lime_sim.tasks.benchmark.evaluate import policy_component

            lime = next(p for p in pols if p.split("@")[0] == "lime")
            for n in (1, 10):
                variants.append({"method": f"lime (n={n})", "policy": policy_component(lime), "n_samples": n, "strategy": strategy})
            for s in ("first", "medoid", "random"):
                if s != strategy:
                    variants.append({"method": f"lime ({s})", "policy": policy_component(lime), "n_samples": samples, "strategy": s})
            from lime_sim.policy.lime import DEFAULT_CHECKPOINT

            nogain = os.path.join(os.path.dirname(DEFAULT_CHECKPOINT), "lime-small-nogain")
            if os.path.isdir(nogain):
                variants.append({"method": "lime w/o gain", "policy": policy_component("lime", nogain), "n_samples": samples, "strategy": strategy})
        rc, body = evaluate_run_config(pols, runs, subset, benchmark, samples, strategy, max_steps, variants=variants,
                                       backend=backend)
        meta = {"version": body["version"], "sha256": body["sha256"], "subset": subset, "n_examples": len(body["examples"])}
    d = run(rc, out=out, resume=resume, workers=workers, quiet=quiet)
    if meta is not None:
        with open(os.path.join(d, "benchmark.json"), "w") as f:
            json.dump(meta, f)
    note = ""
    try:
        from lime_sim.policy.lime import DEFAULT_CHECKPOINT

        with open(os.path.join(DEFAULT_CHECKPOINT, "config.json")) as f:
            prov = json.load(f).get("provenance", {})
        note = f"LIME checkpoint: `{DEFAULT_CHECKPOINT}` (provenance: {json.dumps(prov)[:300]})."
    except (OSError, ValueError):
        note = "LIME checkpoint: none shipped."
    rep = evaluate_report(d, note)
    typer.echo(rep["markdown"])
    typer.echo(f"evaluation: {os.path.join(d, 'evaluate.md')} ({time.time() - t0:.0f} s)")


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
