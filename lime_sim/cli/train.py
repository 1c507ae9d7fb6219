"""``lime-sim train``: train LIME on a mined dataset — the small backbone, or the paper's Qwen3-VL from a local
directory (``--backbone qwen3-vl --model-path DIR``) — and ``lime-sim train-report``."""

from __future__ import annotations

import json

import typer

from lime_sim.cli.options import fail

app = typer.Typer(help="Train LIME (`lime-sim train --data DIR --out CKPT ...`), or run a whole recipe file "
                       "(`lime-sim train recipe recipes/lime-small.yaml`).", invoke_without_command=True,
                  no_args_is_help=False)


@app.callback()
def train_cmd(
    ctx: typer.Context,
    data: str = typer.Option(None, "--data", help="Training dataset folder (lime-sim mine --split train); several folders, comma-separated, train on their examples together (e.g. the standard dataset plus a supplementary one)."),
    out: str = typer.Option(None, "--out", help="Checkpoint folder (written periodically; loadable at any save)."),
    val_data: str = typer.Option(None, "--val-data", help="Validation dataset from held-out scenes (--split val); comma-separated for several."),
    steps: int = typer.Option(None, min=1, help="Total optimizer steps."),
    epochs: float = typer.Option(None, min=0.001, help="Or: passes over the balanced examples."),
    max_minutes: float = typer.Option(None, "--max-minutes", help="Wall-clock budget: without --steps/--epochs the cosine schedule follows the clock; with them it only caps the run."),
    batch_size: int = typer.Option(32, min=1, max=4096, help="Batch size."),
    lr: float = typer.Option(1e-3, min=1e-12, help="Peak learning rate (AdamW, cosine, 3 % warm-up)."),
    eval_every: int = typer.Option(400, help="Teacher-forced validation every N steps."),
    save_every_minutes: float = typer.Option(5.0, help="Checkpoint period (minutes)."),
    threads: int = typer.Option(None, help="torch threads (default: torch's)."),
    device: str = typer.Option("auto", help="auto (CUDA with bf16 when present), cpu or cuda."),
    resume: bool = typer.Option(False, "--resume", help="Continue from OUT/train_state."),
    seed: int = typer.Option(0, help="Seed."),
    width: int = typer.Option(None, min=32, max=4096, help="Backbone width override (default: the small backbone's; "
                              "a multiple of 32)."),
    depth: int = typer.Option(None, min=1, max=64, help="Backbone depth override."),
    no_eval: bool = typer.Option(False, "--no-eval", help="Skip the sampling metrics before and after training."),
    noise_draws: int = typer.Option(None, help="(t, ε) draws per example and step for the pose loss (the head is cheap)."),
    pose_grad: bool = typer.Option(False, "--pose-grad", help="Let the pose loss train the backbone too (the paper detaches it)."),
    gain_noise: float = typer.Option(None, "--gain-noise", help="Probability that a teacher-forced gain input word is replaced by a "
                                     "random one (training only; the pose head then cannot lean on words the model may not generate)."),
    lambda_aux: float = typer.Option(None, "--lambda-aux", help="Weight of the training-time grounding losses (target pointer + "
                                     "direction; default 0.5; 0 = off). Needs a dataset with per-intent metadata."),
    mirror: float = typer.Option(0.0, "--mirror", min=0.0, max=1.0, help="Probability of mirroring a training example "
                                 "left-right (image, motion, left/right words, grounding targets; not in the paper). The shipped "
                                 "recipe uses 0.5: the lateral motion then has to come from where the target is in the image."),
    paraphrase: float = typer.Option(0.0, "--paraphrase", min=0.0, max=1.0, help="Probability that a training intent "
                                     "about an object is said another way (more phrasings of 'go to <object>'; never a "
                                     "held-out phrasing), so the intent's kind is read from its structure, not a few verbs."),
    pointer_min_frac: float = typer.Option(None, "--pointer-min-frac", min=1e-6, max=0.5, help="Pointer backbones: teach "
                                           "the pointer to point at a named target covering at least this share of the "
                                           "start frame (default: the labeller's 'visible', 0.3 %%; the shipped recipe's "
                                           "last stage uses 0.0004, the labeller's 'absent' line)."),
    global_pointer: bool = typer.Option(True, "--global-pointer/--no-global-pointer", help="Pointer backbones: the pose head "
                                        "also reads the target-pointer token as a global condition (not only by cross-attention)."),
    pointer_frame: bool = typer.Option(None, "--pointer-frame/--no-pointer-frame", help="Pointer backbones: the pose head "
                                       "predicts the motion in the start camera turned toward where the model's own target "
                                       "pointer sees the named object (rotated back at inference; not in the paper). Works with "
                                       "--init-from (the normalisation is refitted)."),
    backbone: str = typer.Option("small", "--backbone", help="small (from scratch, CPU-sized) or qwen3-vl (the paper's "
                                 "backbone from --model-path; needs the [qwen] extra; CUDA with bf16 when present)."),
    model_path: str = typer.Option(None, "--model-path", help="qwen3-vl: a local Qwen3-VL directory (config.json, weights, "
                                   "tokenizer); nothing is downloaded."),
    lora: int = typer.Option(None, "--lora", min=1, help="qwen3-vl: LoRA rank on the language model (the vision encoder "
                             "stays frozen, the head trains fully). With --init-from a trained qwen3-vl LIME this is the "
                             "paper's robot-adaptation recipe (rank 64, alpha 128, dropout 0) on robot-camera data "
                             "(`lime-sim mine --camera hand`)."),
    lora_alpha: int = typer.Option(None, "--lora-alpha", min=1, help="LoRA alpha (default 2 × rank, the paper's 128 for 64)."),
    lora_dropout: float = typer.Option(0.0, "--lora-dropout", min=0.0, max=0.99, help="LoRA dropout (the paper: 0)."),
    legacy: bool = typer.Option(False, "--legacy-backbone", help="The pre-v3 backbone: 160×96 input, conv stem, no FiLM, no pointer."),
    init_from: str = typer.Option(None, "--init-from", help="Warm start from this checkpoint folder (new optimizer and schedule)."),
    no_gain: bool = typer.Option(False, "--no-gain", help="The paper's 'w/o gain' ablation: no gain tokens and no gain loss "
                                 "(model use_gain=false). Evaluate it with `lime-sim evaluate --ablations --nogain-ckpt OUT` "
                                 "(or write it to lime_sim/checkpoints/lime-small-nogain, where --ablations finds it). "
                                 "With the small from-scratch backbone add --pose-grad, else only the head trains."),
) -> None:
    """Train the small LIME model (gain CE + flow matching) and write a checkpoint with curves and metrics."""
    if ctx.invoked_subcommand is not None:
        return
    cfg = _train_config(
        data=data, out=out, val_data=val_data, steps=steps, epochs=epochs, max_minutes=max_minutes, batch_size=batch_size,
        lr=lr, eval_every=eval_every, save_every_minutes=save_every_minutes, threads=threads, device=device, resume=resume,
        seed=seed, width=width, depth=depth, no_eval=no_eval, noise_draws=noise_draws, pose_grad=pose_grad,
        gain_noise=gain_noise, lambda_aux=lambda_aux, mirror=mirror, paraphrase=paraphrase,
        pointer_min_frac=pointer_min_frac, global_pointer=global_pointer, pointer_frame=pointer_frame, backbone=backbone,
        model_path=model_path, lora=lora, lora_alpha=lora_alpha, lora_dropout=lora_dropout, legacy=legacy,
        init_from=init_from, no_gain=no_gain)
    _run_train(cfg)


def _check_train_options(out: str, resume: bool, width: int | None, depth: int | None, init_from: str | None,
                         backbone: str, model_path: str | None, lora: int | None, legacy: bool) -> None:
    """The architecture and warm-start options agree with each other (exit 2 otherwise)."""
    from pathlib import Path

    if width is not None and width % 32:
        fail(f"--width must be a multiple of 32 (its attention heads are 32 wide), got {width}")
    if not resume and (Path(out) / "train_state" / "state.json").is_file():
        fail(f"{out} already holds a training run; pass --resume to continue it or choose another --out")
    if init_from is not None:
        from lime_sim.policy.checkpoint import CheckpointError, read_config

        try:
            read_config(Path(init_from))
        except (CheckpointError, OSError) as e:
            fail(f"--init-from {init_from}: {e}")
        if width is not None or depth is not None:
            fail("--init-from keeps the checkpoint's architecture; drop --width/--depth")
    if backbone not in ("small", "qwen3-vl"):
        fail(f"--backbone must be small or qwen3-vl, got {backbone!r}")
    qwen = backbone == "qwen3-vl"
    if qwen and not model_path and not init_from:
        fail("--backbone qwen3-vl needs --model-path DIR (a local Qwen3-VL directory) or --init-from CKPT")
    if model_path is not None and not (Path(model_path) / "config.json").is_file():
        fail(f"--model-path {model_path}: no config.json there (a saved Qwen3-VL directory is needed; "
                   "nothing is downloaded)")
    if (lora is not None or model_path is not None) and not qwen and init_from is None:
        fail("--lora and --model-path belong to --backbone qwen3-vl")
    if qwen and (legacy or width is not None or depth is not None):
        fail("--legacy-backbone, --width and --depth belong to the small backbone")


def _backbone_overrides(width: int | None, depth: int | None, qwen: bool, lora_cfg: dict | None,
                        init_from: str | None, legacy: bool) -> dict:
    """TrainConfig.backbone: the size overrides, the qwen3-vl LoRA settings or the pre-v3 backbone."""
    bb: dict = {k: v for k, v in (("width", width), ("depth", depth)) if v is not None}
    if qwen and lora_cfg and not init_from:
        bb = {"lora_rank": lora_cfg["rank"], "lora_alpha": lora_cfg["alpha"], "lora_dropout": lora_cfg["dropout"]}
    if legacy:
        bb.update(image_width=160, image_height=96, stem="conv", stem_channels=[32, 64, 128], film=False, pointer=False)
    if width is not None:
        bb["heads"] = max(1, width // 32)
    return bb


def _check_datasets(data: str, val_data: str | None) -> None:
    from pathlib import Path

    from lime_sim.train.data import data_folders

    for opt, folder in [*(("--data", f) for f in data_folders(data)),
                        *(("--val-data", f) for f in (data_folders(val_data) if val_data else ()))]:
        if folder is not None and not (Path(folder) / "dataset.json").is_file():
            fail(f"{opt} {folder}: not a lime_sim dataset (no dataset.json there); mine one with "
                       "`lime-sim mine --out DIR`")


def _train_config(*, data, out, val_data, steps, epochs, max_minutes, batch_size, lr, eval_every, save_every_minutes,
                  threads, device, resume, seed, width, depth, no_eval, noise_draws, pose_grad, gain_noise, lambda_aux,
                  mirror, paraphrase, pointer_min_frac, global_pointer, pointer_frame, backbone, model_path, lora,
                  lora_alpha, lora_dropout, legacy, init_from, no_gain):
    """``lime-sim train``'s options checked (exit 2 on bad ones) and turned into a TrainConfig."""
    if data is None or out is None:
        fail("give --data DIR (a mined dataset) and --out CKPT (the checkpoint folder), or a subcommand: "
             "`lime-sim train recipe FILE` runs a whole recipe; `lime-sim train --help` lists the options")

    from lime_sim.train.loop import TrainConfig

    _check_train_options(out, resume, width, depth, init_from, backbone, model_path, lora, legacy)
    qwen = backbone == "qwen3-vl"
    lora_cfg = None if lora is None else {"rank": lora, "alpha": lora_alpha or 2 * lora, "dropout": lora_dropout}
    bb = _backbone_overrides(width, depth, qwen, lora_cfg, init_from, legacy)
    _check_datasets(data, val_data)
    if steps is None and epochs is None and max_minutes is None:
        fail("give --steps, --epochs or --max-minutes (how long to train)")
    try:
        return TrainConfig(data=data, out=out, val_data=val_data, steps=steps, epochs=epochs, max_minutes=max_minutes,
                      batch_size=batch_size, lr=lr, eval_every=eval_every, save_every_minutes=save_every_minutes,
                      threads=threads, device=device, seed=seed, backbone=bb, final_eval=not no_eval,
                      init_from=init_from, mirror=mirror, paraphrase=paraphrase,
                      pointer_min_frac=pointer_min_frac, backbone_type=backbone, model_path=model_path,
                      adapt_lora=lora_cfg if init_from else None,
                      head={} if (legacy or qwen or init_from) else {"global_last": bool(global_pointer)},
                      model={**({"noise_draws": noise_draws} if noise_draws else {}), **({"pose_grad": True} if pose_grad else {}),
                             **({"use_gain": False} if no_gain else {}),
                             **({"gain_input_noise": gain_noise} if gain_noise is not None else {}),
                             **({"lambda_aux": lambda_aux} if lambda_aux is not None else {}),
                             **({"pointer_frame": bool(pointer_frame)} if pointer_frame is not None else {})})
    except ValueError as e:
        fail(str(e))


def _run_train(cfg) -> None:
    from lime_sim.train.loop import train

    try:
        s = train(cfg)
    except ValueError as e:
        if "has no training examples" in str(e):
            fail(f"{e}: mine more scenes or check the dataset (`lime-sim data stats DIR`)")
        raise
    typer.echo(json.dumps({k: s[k] for k in ("steps", "epochs", "examples_per_s", "train_seconds", "stopped_by_time")}))


def report_cmd(
    ckpt: str = typer.Argument(..., help="Checkpoint folder written by lime-sim train."),
    data: str = typer.Option(..., "--data", help="Training dataset folder."),
    val_data: str = typer.Option(None, "--val-data", help="Validation dataset folder."),
    timings: str = typer.Option(None, help="JSON file of stage timings (`lime-sim train recipe` writes WORKDIR/timings.json)."),
    recipe: str = typer.Option(None, "--recipe", help="The recipe file that made the checkpoint (named in the report's commands)."),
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
                                probe=probe, recipe=recipe))
    except (ValueError, FileNotFoundError) as e:
        fail(str(e))


@app.command("recipe")
def recipe_cmd(
    file: str = typer.Argument(..., help="Recipe YAML (e.g. recipes/lime-small.yaml, recipes/tiny.yaml)."),
    workdir: str = typer.Option(None, "--workdir", help="Folder for the recipe's datasets, rollouts and checkpoints "
                                "(default runs/recipe-<name>); a second run with the same folder skips the complete "
                                "stages and resumes the interrupted one."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Print every stage's command, its expected minutes and "
                                 "whether it is complete; run nothing."),
    workers: int = typer.Option(2, min=1, max=256, help="Process-pool workers of the mining and rollout stages."),
    threads: int = typer.Option(2, min=1, max=256, help="torch threads of the training stages."),
    ship: str = typer.Option(None, "--ship", help="Copy the final checkpoint (weights, config, report, curves, probe) "
                             "into this folder when every stage is complete (e.g. lime_sim/checkpoints/lime-small)."),
) -> None:
    """Run a training recipe: its stages in order, each skipped when its output is complete, times recorded."""
    from lime_sim.train.recipe import RecipeError, format_plan, load_recipe, plan, run_recipe

    try:
        r = load_recipe(file)
        wd = workdir or f"runs/recipe-{r.name}"
        if dry_run:
            typer.echo(format_plan(r, plan(r, file, wd, workers, threads)))
            return
        res = run_recipe(r, file, wd, workers, threads, ship=ship, log=typer.echo)
    except RecipeError as e:
        fail(str(e), code=1 if "failed with exit status" in str(e) or "did not write" in str(e) else 2)
    typer.echo(json.dumps({"final": res["final"], "stages_run": sum(not s["skipped"] for s in res["stages"]),
                           "minutes": round(sum(s["seconds"] for s in res["stages"]) / 60, 2)}))


def register(root: typer.Typer) -> None:
    root.add_typer(app, name="train")
    root.command("train-report")(report_cmd)
