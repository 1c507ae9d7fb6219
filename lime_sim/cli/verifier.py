"""``lime-sim verifier``: mine crops for the category verifier, train it, check it (:mod:`lime_sim.policy.verifier`)."""

from __future__ import annotations

import json

import numpy as np
import typer

from lime_sim.cli.options import fail

app = typer.Typer(help="The category verifier: is the pointed thing an object of the named category? "
                       "(`verifier mine`, `verifier train`, `verifier check`).", no_args_is_help=True)


@app.command("mine")
def mine_cmd(
    out: str = typer.Option(..., "--out", help="Folder for the crops (written in parts; a rerun resumes)."),
    split: str = typer.Option("train", help="Scene split: train or val (never the benchmark's)."),
    scenes: int = typer.Option(300, min=1, help="Generated scenes."),
    offset: int = typer.Option(0, min=0, help="First scene of the split."),
    views: int = typer.Option(12, min=1, help="Views rendered per scene."),
    pixels: int = typer.Option(16, min=1, help="Pixels (crops) per view: half on objects, half anywhere."),
    seed: int = typer.Option(0, help="Seed of the views and pixels."),
) -> None:
    """Render views in generated apartments and cut labelled crops round pixels of them (labels from the renderer's
    segmentation: the training side reads ground truth, as LIME's labeller does)."""
    from lime_sim.data.verifier_crops import mine_parts
    from lime_sim.world.splits import SPLITS

    if split not in ("train", "val"):
        fail(f"--split must be train or val, got {split!r}")
    if offset + scenes > len(SPLITS[split]):
        fail(f"--offset {offset} + --scenes {scenes} runs past the {split} split's {len(SPLITS[split])} scenes")
    try:
        path = mine_parts(out, split, scenes, offset, views=views, pixels=pixels, seed=seed)
    except ValueError as e:
        fail(str(e))
    typer.echo(f"crops: {path}")


@app.command("train")
def train_cmd(
    data: str = typer.Option(..., "--data", help="Training crops (verifier mine --split train); several folders, comma-separated."),
    val_data: str = typer.Option(None, "--val-data", help="Validation crops (verifier mine --split val)."),
    out: str = typer.Option(..., "--out", help="Checkpoint folder (model.safetensors, config.json)."),
    epochs: int = typer.Option(12, min=1, help="Passes over the crops."),
    batch: int = typer.Option(128, min=8, help="Batch size."),
    lr: float = typer.Option(2e-3, min=1e-8, help="Peak learning rate (AdamW, one-cycle)."),
    seed: int = typer.Option(0, help="Seed."),
    threads: int = typer.Option(None, help="torch threads (default: torch's)."),
) -> None:
    """Train the verifier on mined crops; prints the validation metrics."""
    from lime_sim.data.verifier_crops import category_words, load_crops
    from lime_sim.policy.verifier import train_verifier

    try:
        parts = [load_crops(d) for d in data.split(",") if d.strip()]
        tr = {k: np.concatenate([p[k] for p in parts]) for k in ("x", "y")}
        va = load_crops(val_data) if val_data else None
    except (FileNotFoundError, ValueError) as e:
        fail(str(e))
    info = train_verifier(tr, va, out, epochs=epochs, batch=batch, lr=lr, seed=seed, threads=threads,
                          words=category_words())
    typer.echo(json.dumps({"out": out, "seconds": info["seconds"], "val": info["val"]}))


@app.command("check")
def check_cmd(
    data: str = typer.Argument(..., help="Crops to score (verifier mine)."),
    ckpt: str = typer.Option(None, "--ckpt", help="Verifier checkpoint (default: the shipped one)."),
) -> None:
    """Score a verifier on crops: top-1 accuracy, hit and false-alarm rates at 0.5 (one JSON line)."""
    from lime_sim.data.verifier_crops import load_crops
    from lime_sim.policy.verifier import SHIPPED, CategoryVerifier, evaluate

    try:
        v = CategoryVerifier(ckpt or SHIPPED)
        d = load_crops(data)
    except (FileNotFoundError, ValueError) as e:
        fail(str(e))
    typer.echo(json.dumps(evaluate(v.net, d["x"], d["y"])))
