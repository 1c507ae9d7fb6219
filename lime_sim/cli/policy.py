"""``lime-sim policy ...``: list the registered policies and describe LIME checkpoints."""

from __future__ import annotations

import json
import math
from typing import Any

import typer

from lime_sim.cli.options import fail

app = typer.Typer(help="Camera-motion policies and LIME checkpoints.", no_args_is_help=True)


@app.command("list")
def list_policies() -> None:
    """Registered policy names with their config fields and defaults."""
    import dataclasses

    from lime_sim.policy import POLICIES, policy_names

    for name in policy_names():
        cls: Any = POLICIES.get(name)
        fields = []
        for f in dataclasses.fields(cls):
            factory: Any = f.default_factory
            default = f.default if f.default is not dataclasses.MISSING else factory()
            fields.append(f"{f.name}={default!r}")
        typer.echo(f"{name}: {', '.join(fields)}")


@app.command("info")
def info(
    ckpt: str = typer.Argument(..., help="Checkpoint directory (config.json + model.safetensors)."),
    load: bool = typer.Option(False, help="Also load the weights (checks names, shapes and hash)."),
) -> None:
    """Architecture, tokenizer, normalisation, provenance and parameter count of a checkpoint (JSON)."""
    from lime_sim.policy.checkpoint import CheckpointError, load_checkpoint, read_config

    try:
        meta = read_config(ckpt)
        if load:
            load_checkpoint(ckpt)
    except CheckpointError as e:
        fail(str(e), code=1)
    arch = meta["architecture"]
    bb = dict(arch.get("backbone", {}))
    tok = bb.pop("tokenizer", None)
    tensors = meta["tensors"]
    out = {
        "checkpoint": ckpt,
        "format": meta["format"],
        "model": arch.get("type"),
        "backbone": bb,
        "head": arch.get("head"),
        "model_config": arch.get("model"),
        "tokenizer": {"type": tok.get("type"), "vocab_size": len(tok.get("vocab", []))} if tok else None,
        "normalization": meta["normalization"],
        "provenance": meta.get("provenance", {}),
        "tensors": len(tensors),
        "params": sum(math.prod(s) for s in tensors.values()),
        "params_head": sum(math.prod(s) for k, s in tensors.items() if k.startswith("head.")),
        "weights_verified": bool(load),
    }
    typer.echo(json.dumps(out, indent=1))


@app.command("probe")
def probe(
    ckpt: str = typer.Argument(..., help="LIME checkpoint directory (config.json + model.safetensors)."),
    starts: int = typer.Option(40, "--starts", min=1, help="Number of target-visible approach starts."),
    seed: int = typer.Option(0, "--seed", help="Seed of the start sampling and of the policies' rng."),
    samples: int = typer.Option(5, "--samples", min=1, help="Samples per proposal (metrics use their mean)."),
    benchmark: str | None = typer.Option(
        None, "--benchmark", help="Take the target-approaching starts of this benchmark JSON file instead of val scenes."
    ),
    out: str | None = typer.Option(None, "--out", help="Write probe.json and probe.md into this folder."),
    width: int = typer.Option(640, "--width", min=16, help="Render width (the benchmark camera is 640×360)."),
    height: int = typer.Option(360, "--height", min=16, help="Render height."),
    threads: int | None = typer.Option(None, "--threads", min=1, help="Torch threads for the LIME model."),
    device: str = typer.Option("cpu", "--device", help="Where the LIME model runs: cpu, cuda, cuda:N or auto."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar while sampling starts."),
) -> None:
    """Does the policy look where it is told? Grounding probes of CKPT against the oracle and the mean motion.

    Starts come from val-split scenes (never the benchmark's), the named target in view; see
    ``lime_sim.tasks.benchmark.probe`` for every metric.
    """
    from lime_sim.policy.checkpoint import CheckpointError
    from lime_sim.tasks.benchmark.probe import ProbeError, check_checkpoint, run_probe

    try:
        check_checkpoint(ckpt)
    except CheckpointError as e:
        raise typer.BadParameter(str(e), param_hint="CKPT") from None
    try:
        result = run_probe(ckpt, starts=starts, seed=seed, benchmark=benchmark, n_samples=samples, width=width,
                           height=height, out=out, progress=progress, threads=threads, device=device)
    except CheckpointError as e:
        raise typer.BadParameter(str(e), param_hint="CKPT") from None
    except ProbeError as e:
        raise typer.BadParameter(str(e), param_hint="--benchmark" if benchmark else "--starts") from None
    except ValueError as e:
        if "device" not in str(e):
            raise
        raise typer.BadParameter(str(e), param_hint="--device") from None
    typer.echo(f"{result['n_starts']} starts from {result['starts_source']}, {samples} samples, seed {seed} "
               f"({result['seconds']['total']:.0f} s)")
    typer.echo(result["table"])
    t = result["targets"]
    typer.echo(f"grounded: r ≥ {t['bearing_yaw_r']}, mirror x r ≤ {t['mirror_x_r']}, closer ≥ {t['closer_frac']:.0%}, "
               f"swap/noise ≥ {t['swap_over_noise']}")
    if out:
        typer.echo(f"wrote {out}/probe.json and {out}/probe.md")


@app.command("interpolate")
def interpolate(
    a: str = typer.Argument(..., help="The base checkpoint (alpha 0)."),
    b: str = typer.Argument(..., help="A checkpoint fine-tuned from A (alpha 1)."),
    alpha: float = typer.Option(..., "--alpha", help="Weight of B in [0, 1]: (1 − alpha)·A + alpha·B."),
    out: str = typer.Option(..., "--out", help="Write the interpolated checkpoint here (a new folder)."),
) -> None:
    """Interpolate two checkpoints in weight space (WiSE-FT): a fine-tuned checkpoint B pulled back toward the
    one it was fine-tuned from, A. Both must share architecture, sampler and normalisation; the provenance records
    both parents and alpha. Choose alpha on val tasks."""
    from pathlib import Path

    from lime_sim.policy.checkpoint import CONFIG_NAME, CheckpointError, interpolate_checkpoints

    if Path(out).exists() and any(Path(out).iterdir()):
        fail(f"--out {out} exists and is not empty: choose a new folder")
    try:
        d = interpolate_checkpoints(a, b, alpha, out)
    except CheckpointError as e:
        fail(str(e))
    sha = json.loads((d / CONFIG_NAME).read_text())["weights_sha256"]
    typer.echo(f"{d}: (1 − {alpha:g})·{a} + {alpha:g}·{b}, weights sha256 {sha[:12]}")


@app.command("sampling")
def sampling(
    ckpt: str = typer.Argument(..., help="LIME checkpoint directory (config.json + model.safetensors)."),
    noise_scale: float = typer.Option(..., "--noise-scale", help="Std of the flow sampler's starting noise, in (0, 4]: "
                                      "1 = the paper's sampler, < 1 samples nearer the conditional mode."),
    why: str = typer.Option(..., "--why", help="How the value was chosen (recorded in the provenance), e.g. "
                            "'val set lime-bench-v2-val, 1 run: SR 30.8 vs 25.9 at 1.0'."),
    out: str | None = typer.Option(None, "--out", help="Write the changed checkpoint here (default: change CKPT in place)."),
) -> None:
    """Set the sampling temperature a checkpoint uses by default (weights unchanged; a `noise_scale` policy
    parameter still overrides it). The change and its reason are recorded in the checkpoint's provenance."""
    import shutil
    from pathlib import Path

    from lime_sim.policy.checkpoint import CONFIG_NAME, WEIGHTS_NAME, CheckpointError, read_config
    from lime_sim.policy.flow import FlowHeadConfig

    try:
        cfg = read_config(ckpt)
    except CheckpointError as e:
        raise typer.BadParameter(str(e), param_hint="CKPT") from None
    head = dict(cfg["architecture"]["head"])
    try:
        FlowHeadConfig(**{**head, "noise_scale": noise_scale})
    except ValueError as e:
        raise typer.BadParameter(str(e), param_hint="--noise-scale") from None
    if not why.strip():
        raise typer.BadParameter("say how the value was chosen", param_hint="--why")
    old = head.get("noise_scale", 1.0)
    cfg["architecture"]["head"] = {**head, "noise_scale": float(noise_scale)}
    cfg.setdefault("provenance", {}).setdefault("sampling_changes", []).append(
        {"noise_scale": [old, float(noise_scale)], "why": why.strip()})
    dst = Path(out) if out else Path(ckpt)
    if dst.resolve() != Path(ckpt).resolve():
        dst.mkdir(parents=True, exist_ok=True)
        shutil.copy2(Path(ckpt) / WEIGHTS_NAME, dst / WEIGHTS_NAME)
    (dst / CONFIG_NAME).write_text(json.dumps(cfg, indent=1))
    typer.echo(f"{dst}: noise_scale {old} → {noise_scale}")
