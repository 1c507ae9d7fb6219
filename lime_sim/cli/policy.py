"""``lime-sim policy ...``: list the registered policies and describe LIME checkpoints."""

from __future__ import annotations

import json
import math
from typing import Any

import typer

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
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(1) from e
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
