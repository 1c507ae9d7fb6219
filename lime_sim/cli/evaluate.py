"""``lime-sim evaluate ...``: the budgeted multi-step benchmark."""

from __future__ import annotations

import typer

from lime_sim.cli.options import BACKEND_HELP, backend_option, fail

app = typer.Typer(help="The paper's budgeted multi-step benchmark on held-out scenes (`lime-sim evaluate --policies ...`, "
                       "or the subcommands below).", invoke_without_command=True)


@app.callback()
def evaluate(
    ctx: typer.Context,
    policies: str = typer.Option("lime,random,explorer,oracle", help="Comma-separated policies (lime, random, explorer, "
                                 "visible_oracle, oracle; the two oracles are privileged ceilings); lime@CKPT_DIR picks a checkpoint."),
    runs: int = typer.Option(3, min=1, help="Runs per method (mean ± std)."),
    subset: str = typer.Option("quick", help="quick (30 examples) or full (425)."),
    benchmark: str = typer.Option(None, help="Benchmark JSON (default the shipped lime-bench-v2)."),
    samples: int = typer.Option(5, min=1, max=1024, help="Flow samples per step (at most 1024)."),
    strategy: str = typer.Option(None, help="Selection strategy of every policy (default: sweep_then_frontier for lime, which "
                                 "looks around, then walks out of what it has seen, chosen on val; mean, the paper's, "
                                 "for the others)."),
    max_steps: int = typer.Option(24, min=1, max=1000, help="Step cap per episode; 24 lets fixed-step methods (explorer: cost 2.5–3 per move) spend the budget of 60."),
    ablations: bool = typer.Option(False, "--ablations", help="Ablation table for the first lime entry: flow samples 1 / 5 / 10, "
                                   "every other selection strategy, and the w/o-gain checkpoint (--nogain-ckpt, or "
                                   "lime_sim/checkpoints/lime-small-nogain when that folder exists)."),
    nogain_ckpt: str = typer.Option(None, "--nogain-ckpt", help="Checkpoint trained without the gain loss "
                                    "(`lime-sim train --no-gain --pose-grad --data ... --out lime_sim/checkpoints/lime-small-nogain`); "
                                    "adds the 'lime w/o gain' row to the ablation table (also without --ablations)."),
    judge: str = typer.Option("gt", help="gt (ground-truth judges, default) or vlm: also ask a VLM judge on an OpenAI-compatible "
                              "endpoint (API key from OPENAI_API_KEY) and report its agreement with the ground truth."),
    judge_url: str = typer.Option(None, "--judge-url", help="--judge vlm: base URL of the endpoint (e.g. http://localhost:8000/v1)."),
    judge_model: str = typer.Option("qwen3-vl", "--judge-model", help="--judge vlm: model name."),
    judge_retries: int = typer.Option(2, "--judge-retries", min=0, help="--judge vlm: extra attempts after an invalid reply (then: undecided)."),
    judge_timeout: float = typer.Option(60.0, "--judge-timeout", help="--judge vlm: seconds per request."),
    workers: int = typer.Option(1, min=1, help="Process-pool workers."),
    backend: str = typer.Option("pybullet", help=BACKEND_HELP, callback=backend_option),
    device: str = typer.Option("cpu", "--device", help="Where the LIME models run: cpu, cuda, cuda:N or auto."),
    out: str = typer.Option(None, help="Run folder (default runs/evaluate-<time>-<id>)."),
    resume: str = typer.Option(None, help="Finish an interrupted evaluation."),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Evaluate policies: SR and CA-SR per family, ablations, threshold sweep, efficiency, qualitative figure.

    Writes a run folder whose report.md holds the benchmark report (episodes.md: the per-episode listing).
    """
    if ctx.invoked_subcommand is not None:
        return
    import os
    import time

    from lime_sim.policy.lime import _torch_device
    from lime_sim.tasks.benchmark import evaluate as E
    from lime_sim.tasks.runs import run

    try:
        _torch_device(device)
    except (ValueError, RuntimeError) as e:
        fail(f"--device {device}: {e}")
    t0 = time.time()
    rc = None
    if resume:
        _check_resume(resume)
        d = resume
    else:
        rc, body = _evaluate_config(policies, runs, subset, benchmark, samples, strategy, max_steps, ablations, nogain_ckpt,
                                    judge, judge_url, judge_model, judge_retries, judge_timeout, backend, device)
        d = _new_run_folder(out, rc, body, subset)
    d = run(rc, out=d if rc is not None else None, resume=resume, workers=workers, quiet=quiet)
    rep = E.evaluate_report(d)
    typer.echo(rep["markdown"])
    for w in rep["warnings"]:
        typer.echo(f"warning: {w}", err=True)
    typer.echo(f"evaluation: {os.path.join(d, 'report.md')} ({time.time() - t0:.0f} s)")
    from lime_sim.cli.run import report_failures

    report_failures(d)  # exit 1 when every episode failed (the report above still lists them)


def _check_resume(resume: str) -> None:
    """``--resume``: an evaluation run folder (config.yaml and benchmark.json, task evaluate)."""
    import os

    if not os.path.isfile(os.path.join(resume, "config.yaml")) or not os.path.isfile(os.path.join(resume, "benchmark.json")):
        fail(f"--resume {resume}: not an evaluation run folder (needs config.yaml and benchmark.json)")
    from lime_sim.tasks.runs import RunConfigError, load_run_config

    try:
        prior = load_run_config(resume)
    except RunConfigError as e:
        fail(f"--resume {resume}: {e}")
    if prior.task != "evaluate":
        from lime_sim.tasks.runs import TASK_COMMANDS

        fail(f"--resume {resume}: a {prior.task!r} run folder (its config.yaml says task: {prior.task}), not an "
             f"evaluation; finish it with `lime-sim {TASK_COMMANDS.get(prior.task, 'run')} --resume {resume}`")


def _evaluate_config(policies: str, runs: int, subset: str, benchmark: str | None, samples: int, strategy: str | None,
                     max_steps: int, ablations: bool, nogain_ckpt: str | None, judge: str, judge_url: str | None,
                     judge_model: str, judge_retries: int, judge_timeout: float, backend: str, device: str):
    """The evaluation's RunConfig and benchmark body from the options; bad ones exit 2 before any folder exists."""
    import math

    from lime_sim.tasks.benchmark import evaluate as E

    pols = [p.strip() for p in policies.split(",") if p.strip()]
    if not (math.isfinite(judge_timeout) and 0 < judge_timeout <= 3600):
        fail(f"--judge-timeout {judge_timeout:g}: give the seconds per VLM request, more than 0 and at most 3600")
    try:
        E.check_subset(subset)
        if strategy is not None:
            E.check_strategy(strategy)
        if judge not in ("gt", "vlm"):
            raise E.EvaluateError(f"unknown --judge {judge!r} (gt, vlm)")
        if judge == "vlm" and not judge_url:
            raise E.EvaluateError("--judge vlm needs --judge-url (an OpenAI-compatible base URL)")
        E.validate_policies(pols)
        nogain = _nogain_checkpoint(nogain_ckpt, ablations)
        has_lime = any(p.partition("@")[0] == "lime" for p in pols)
        if ablations and not has_lime:
            typer.echo("warning: --ablations needs a lime entry in --policies; only the w/o-gain row (if any) is added", err=True)
        variants = E.ablation_variants(pols, samples, strategy, nogain, nogain_only=not (ablations and has_lime))
        jcfg = ({"base_url": judge_url, "model": judge_model, "retries": judge_retries, "timeout_s": judge_timeout}
                if judge == "vlm" else None)
        return E.evaluate_run_config(pols, runs, subset, benchmark, samples, strategy, max_steps, variants=variants,
                                     backend=backend, judge=jcfg, device=device)
    except E.EvaluateError as e:
        fail(str(e))
    except (FileNotFoundError, ValueError) as e:  # the benchmark file: missing, corrupted, hash mismatch
        fail(f"--benchmark {benchmark or '(default)'}: {e}")
    except KeyError as e:
        fail(f"--benchmark {benchmark or '(default)'}: malformed benchmark file (missing {e})")


def _nogain_checkpoint(nogain_ckpt: str | None, ablations: bool) -> str | None:
    """--nogain-ckpt, or the shipped w/o-gain folder for --ablations when it exists; it must say use_gain false."""
    import os

    from lime_sim.tasks.benchmark import evaluate as E

    nogain = nogain_ckpt
    if nogain is None and ablations and os.path.isdir(E.default_nogain_checkpoint()):
        nogain = E.default_nogain_checkpoint()
    if nogain is not None:
        meta = E.check_checkpoint(nogain, "--nogain-ckpt")
        if (meta.get("architecture") or {}).get("model", {}).get("use_gain", True):
            raise E.EvaluateError(f"--nogain-ckpt {nogain}: its config.json says use_gain true "
                                  "(train it with `lime-sim train --no-gain`)")
    return nogain


def _new_run_folder(out: str | None, rc, body, subset: str) -> str:
    """A fresh run folder holding benchmark.json (written before the run, so --resume finds it)."""
    import json
    import os

    from lime_sim.tasks.benchmark import evaluate as E
    from lime_sim.tasks.runs import new_run_dir, read_episodes

    d = out or new_run_dir("evaluate")
    if read_episodes(os.path.join(d, "episodes.jsonl")):
        fail(f"{d} already holds finished episodes; use --resume {d} to finish it")
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "benchmark.json"), "w") as f:  # before the run, so --resume finds it
        json.dump(E.benchmark_meta(body, subset, rc), f, indent=1)
    return d


@app.command("generate")
def generate(
    out: str = typer.Option(None, help="Where to write the benchmark JSON (default scenes/benchmarks/lime-bench-v2.json)."),
    scenes: int = typer.Option(105, help="Target number of scenes (from the bench seed split)."),
    seed: int = typer.Option(0, help="Generator seed."),
    split: str = typer.Option("bench", help="Scene split of the seeds: bench (lime-bench-v2) or val / train / test (a "
                              "set of the same recipe on other scenes, for choosing settings without touching the benchmark)."),
    offset: int = typer.Option(0, min=0, help="Skip this many seeds of the split (val: 500 stays clear of the mined val scenes)."),
) -> None:
    """Regenerate the benchmark set deterministically (152 / 142 / 131 examples)."""
    from lime_sim.tasks.benchmark.generate import generate_benchmark, save_benchmark

    if out is None and split != "bench":
        fail("--split other than bench needs --out (the default path is the shipped lime-bench-v2)")
    try:
        body = generate_benchmark(n_scenes=scenes, seed=seed, split=split, offset=offset)
    except ValueError as e:
        fail(str(e))
    path = save_benchmark(body, out)
    typer.echo(f"{path}: {body['n_examples']} examples, {body['n_pairs']} pairs, {body['n_scenes']} scenes, sha256 {body['sha256'][:16]}")


@app.command("stats")
def stats(
    path: str = typer.Option(None, help="Benchmark JSON (default: the shipped lime-bench-v2)."),
    subset: str = typer.Option("full", help="full or quick."),
) -> None:
    """The statistics table: pairs, examples, median/p90 translation and rotation per family."""
    from lime_sim.tasks.benchmark.generate import load_benchmark
    from lime_sim.tasks.benchmark.stats import stats_markdown

    try:
        body = load_benchmark(path, subset)
    except (FileNotFoundError, ValueError) as e:
        fail(str(e))
    typer.echo(stats_markdown(body))


@app.command("errors")
def errors(
    run_dirs: list[str] = typer.Argument(..., metavar="RUN_DIR [RUN_DIR2]", help="An evaluate run folder; a second one "
                                         "is put side by side (as --against)."),
    against: str = typer.Option(None, "--against", help="A second evaluate run folder to put side by side."),
    benchmark: str = typer.Option(None, help="The benchmark JSON the runs were made on (default the shipped lime-bench-v2)."),
    method: str = typer.Option(None, help="Method of the run to classify (default its first main LIME method)."),
    out: str = typer.Option(None, help="Also write the markdown here (FILE.md)."),
    json_out: str = typer.Option(None, "--json", help="Also write every episode's stage and the counts as JSON here."),
    checkpoint: list[str] = typer.Option(None, "--checkpoint", help="Where a LIME run's checkpoint is now, once per run "
                                         "folder in order (default: found by the weights hash the run recorded)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Error budget: which stage failed (pointer, direction, extent, recognition, budget) per family, from ground truth."""
    import json
    import os
    import shlex

    from lime_sim.tasks.benchmark.errors import ErrorBudgetError, budgets_markdown

    dirs = list(run_dirs) + ([against] if against else [])
    if len(dirs) > 2:
        fail(f"give one or two run folders (got {len(dirs)}: {', '.join(dirs)})")
    if len(dirs) == 2 and os.path.realpath(dirs[0]) == os.path.realpath(dirs[1]):
        fail(f"{dirs[0]} is given twice; put two different run folders side by side")
    for path, what in ((out, "--out"), (json_out, "--json")):
        if path and os.path.isdir(path):
            fail(f"{what} {path}: is a folder; give a file name")
    args = [*run_dirs] + [x for k, v in (("--against", against), ("--benchmark", benchmark), ("--method", method),
                                         ("--out", out), ("--json", json_out)) if v for x in (k, v)]
    args += [x for c in checkpoint or [] for x in ("--checkpoint", c)]
    command = "lime-sim evaluate errors " + " ".join(shlex.quote(a) for a in args)
    try:
        text, budgets = budgets_markdown(dirs, benchmark, method, command=command, progress_bar=not quiet,
                                         checkpoints=list(checkpoint or []))
    except ErrorBudgetError as e:
        fail(str(e))
    typer.echo(text)
    if out:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        with open(out, "w") as f:
            f.write(text)
        typer.echo(f"error budget: {out}")
    if json_out:
        os.makedirs(os.path.dirname(os.path.abspath(json_out)), exist_ok=True)
        with open(json_out, "w") as f:
            json.dump([b.to_dict() for b in budgets], f, indent=1)
        typer.echo(f"error budget (per episode): {json_out}")
    for b in budgets:
        for w in b.warnings:
            typer.echo(f"warning: {b.label}: {w}", err=True)
