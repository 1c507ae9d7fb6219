"""``lime-sim train``: train LIME-small on a mined dataset (and ``lime-sim train-report``)."""

from __future__ import annotations

import json

import typer


def train_cmd(
    data: str = typer.Option(..., "--data", help="Training dataset folder (lime-sim mine --split train)."),
    out: str = typer.Option(..., "--out", help="Checkpoint folder (written periodically; loadable at any save)."),
    val_data: str = typer.Option(None, "--val-data", help="Validation dataset from held-out scenes (--split val)."),
    steps: int = typer.Option(None, help="Total optimizer steps."),
    epochs: float = typer.Option(None, help="Or: passes over the balanced examples."),
    max_minutes: float = typer.Option(None, "--max-minutes", help="Wall-clock budget: without --steps/--epochs the cosine schedule follows the clock; with them it only caps the run."),
    batch_size: int = typer.Option(32, help="Batch size."),
    lr: float = typer.Option(1e-3, help="Peak learning rate (AdamW, cosine, 3 % warm-up)."),
    eval_every: int = typer.Option(400, help="Teacher-forced validation every N steps."),
    save_every_minutes: float = typer.Option(5.0, help="Checkpoint period (minutes)."),
    threads: int = typer.Option(None, help="torch threads (default: torch's)."),
    device: str = typer.Option("auto", help="auto (CUDA with bf16 when present), cpu or cuda."),
    resume: bool = typer.Option(False, "--resume", help="Continue from OUT/train_state."),
    seed: int = typer.Option(0, help="Seed."),
    width: int = typer.Option(None, help="Backbone width override (default: the small backbone's)."),
    depth: int = typer.Option(None, help="Backbone depth override."),
    no_eval: bool = typer.Option(False, "--no-eval", help="Skip the sampling metrics before and after training."),
    noise_draws: int = typer.Option(None, help="(t, ε) draws per example and step for the pose loss (the head is cheap)."),
    pose_grad: bool = typer.Option(False, "--pose-grad", help="Let the pose loss train the backbone too (the paper detaches it)."),
    gain_noise: float = typer.Option(None, "--gain-noise", help="Probability that a teacher-forced gain input word is replaced by a "
                                     "random one (training only; the pose head then cannot lean on words the model may not generate)."),
    lambda_aux: float = typer.Option(None, "--lambda-aux", help="Weight of the training-time grounding losses (target pointer + "
                                     "direction; default 0.5; 0 = off). Needs a dataset with per-intent metadata."),
    legacy: bool = typer.Option(False, "--legacy-backbone", help="The pre-v3 backbone: 160×96 input, conv stem, no FiLM, no pointer."),
    init_from: str = typer.Option(None, "--init-from", help="Warm start from this checkpoint folder (new optimizer and schedule)."),
    no_gain: bool = typer.Option(False, "--no-gain", help="The paper's 'w/o gain' ablation: no gain tokens and no gain loss "
                                 "(model use_gain=false). Evaluate it with `lime-sim evaluate --ablations --nogain-ckpt OUT` "
                                 "(or write it to lime_sim/checkpoints/lime-small-nogain, where --ablations finds it). "
                                 "With the small from-scratch backbone add --pose-grad, else only the head trains."),
) -> None:
    """Train the small LIME model (gain CE + flow matching) and write a checkpoint with curves and metrics."""
    from pathlib import Path

    from lime_sim.train.loop import TrainConfig, train

    if not resume and (Path(out) / "train_state" / "state.json").is_file():
        typer.echo(f"error: {out} already holds a training run; pass --resume to continue it or choose another --out", err=True)
        raise typer.Exit(2)
    if init_from is not None:
        from lime_sim.policy.checkpoint import CheckpointError, read_config

        try:
            read_config(Path(init_from))
        except (CheckpointError, OSError) as e:
            typer.echo(f"error: --init-from {init_from}: {e}", err=True)
            raise typer.Exit(2) from None
        if width is not None or depth is not None:
            typer.echo("error: --init-from keeps the checkpoint's architecture; drop --width/--depth", err=True)
            raise typer.Exit(2)
    bb = {k: v for k, v in (("width", width), ("depth", depth)) if v is not None}
    if legacy:
        bb.update(image_width=160, image_height=96, stem="conv", stem_channels=[32, 64, 128], film=False, pointer=False)
    if width is not None:
        bb["heads"] = max(1, width // 32)
    cfg = TrainConfig(data=data, out=out, val_data=val_data, steps=steps, epochs=epochs, max_minutes=max_minutes,
                      batch_size=batch_size, lr=lr, eval_every=eval_every, save_every_minutes=save_every_minutes,
                      threads=threads, device=device, seed=seed, backbone=bb, final_eval=not no_eval,
                      init_from=init_from,
                      model={**({"noise_draws": noise_draws} if noise_draws else {}), **({"pose_grad": True} if pose_grad else {}),
                             **({"use_gain": False} if no_gain else {}),
                             **({"gain_input_noise": gain_noise} if gain_noise is not None else {}),
                             **({"lambda_aux": lambda_aux} if lambda_aux is not None else {})})
    s = train(cfg)
    typer.echo(json.dumps({k: s[k] for k in ("steps", "epochs", "examples_per_s", "train_seconds", "stopped_by_time")}))


def report_cmd(
    ckpt: str = typer.Argument(..., help="Checkpoint folder written by lime-sim train."),
    data: str = typer.Option(..., "--data", help="Training dataset folder."),
    val_data: str = typer.Option(None, "--val-data", help="Validation dataset folder."),
    timings: str = typer.Option(None, help="JSON file of stage timings (scripts/train_default.sh writes it)."),
    out: str = typer.Option(None, help="Report path (default CKPT/TRAINING_REPORT.md)."),
    previous: list[str] = typer.Option(None, "--previous", help="Folder of an earlier stage this checkpoint was warm-started from (repeatable, oldest first)."),
    probe: str = typer.Option(None, "--probe", help="probe.json written by `lime-sim policy probe CKPT --out DIR` (default: "
                              "CKPT/probe.json when present): its table becomes a section of the report."),
    compare: list[str] = typer.Option(None, "--compare", help="Another training folder, DIR or DIR=label, validated on the same "
                                      "examples: its final numbers get a row of the validation table (repeatable)."),
) -> None:
    """Write TRAINING_REPORT.md (commands, data statistics, curves, validation numbers, stage times)."""
    from lime_sim.train.report import write_report

    try:
        typer.echo(write_report(ckpt, data, val_data, timings, out, previous=previous or None, compare=compare or None,
                                probe=probe))
    except (ValueError, FileNotFoundError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(2) from None


def register(app: typer.Typer) -> None:
    app.command("train")(train_cmd)
    app.command("train-report")(report_cmd)
