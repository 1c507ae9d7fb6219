"""The training loop of LIME-small (paper §3: L = L_gain + λ·L_pose, teacher-forced gain, flow-matching pose).

AdamW (weight decay 0.1), linear warm-up over 3 % of the steps then cosine decay, gradient-norm
clip 1.0, λ_pose = 1 and hidden-state noise 0.01 (the model's config). Validation on held-out
scenes (a separately mined ``val`` split): teacher-forced gain CE / pose loss every ``eval_every``
steps, and the sampling metrics of :mod:`lime_sim.train.evaluate` before training (the untrained
model) and at the end. The output folder is a loadable checkpoint at every save::

    OUT/config.json, OUT/model.safetensors       the model (lime_sim.policy.checkpoint)
    OUT/train_state/optimizer.safetensors, state.json   optimizer moments, step, schedule, RNG, history
    OUT/train_config.json, OUT/metrics.jsonl, OUT/curves.png, OUT/eval.json

``resume=True`` continues from ``OUT/train_state`` (same total steps and schedule). With
``max_minutes`` and neither ``steps`` nor ``epochs``, the cosine schedule follows the clock so the run
(validation included) ends within the budget; with ``steps`` or ``epochs`` the schedule is by step
and ``max_minutes`` only caps the run.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lime_sim.policy.checkpoint import load_checkpoint, save_checkpoint
from lime_sim.policy.model import Normalization, build_small_model
from lime_sim.train.data import (
    MIRROR_PSI_SIGN,
    add_grounding,
    load_examples,
    mirror_examples,
    vocabulary_texts,
)
from lime_sim.train.evaluate import mean_motion, sample_metrics, teacher_forced


@dataclass
class TrainConfig:
    """A training run (saved as ``train_config.json``)."""

    data: str
    out: str
    val_data: str | None = None
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 0.1
    warmup_ratio: float = 0.03
    min_lr_ratio: float = 0.05
    grad_clip: float = 1.0
    steps: int | None = None
    epochs: float | None = None
    max_minutes: float | None = None
    eval_every: int = 400
    save_every_minutes: float = 5.0
    val_examples: int = 384  # teacher-forced subset
    val_sample_examples: int = 240  # sampling-metrics subset
    threads: int | None = None
    device: str = "auto"
    seed: int = 0
    vocab_min_count: int = 2
    backbone: dict = field(default_factory=dict)
    backbone_type: str = "small"  # or "qwen3-vl" (needs model_path: a local Qwen3-VL directory, the [qwen] extra)
    model_path: str | None = None
    #: LoRA adapters added to a warm-started qwen3-vl LIME (``init_from``): {"rank", "alpha", "dropout"} — the
    #: paper's robot-adaptation recipe is rank 64, alpha 128, dropout 0 with the head fine-tuned
    adapt_lora: dict | None = None
    head: dict = field(default_factory=dict)
    model: dict = field(default_factory=dict)
    final_eval: bool = True
    init_from: str | None = None  # warm start: weights, vocabulary and normalisation of this checkpoint
    #: probability that a training example is mirrored left-right (image, ψ, left/right words, grounding
    #: targets): the pose can then only get its lateral sign from the image. 0 = off (the paper's recipe).
    mirror: float = 0.0
    #: probability that a training intent about an object is said another way (lime_sim.language.intents.PARAPHRASES,
    #: never a held-out phrasing); 0 = the mined phrasings only
    paraphrase: float = 0.0
    #: the smallest share of the start frame a named target must cover for the pointer to be taught to point at it
    #: (training and validation); None = the labeller's ``visible`` flag (0.3 %). The benchmark's targets start as
    #: small as 0.07 % of the image, and the pointer said "absent" for most of those under 1 patch (error budget, v11)
    pointer_min_frac: float | None = None

    def __post_init__(self) -> None:
        if self.batch_size < 1 or self.lr <= 0 or not 0 <= self.warmup_ratio < 1 or self.grad_clip <= 0:
            raise ValueError(f"invalid TrainConfig: {self}")
        if self.backbone_type not in ("small", "qwen3-vl"):
            raise ValueError(f"TrainConfig.backbone_type must be 'small' or 'qwen3-vl', got {self.backbone_type!r}")
        if self.backbone_type == "qwen3-vl" and not self.model_path and not self.init_from:
            raise ValueError("TrainConfig: backbone_type 'qwen3-vl' needs model_path (a local Qwen3-VL directory) or init_from")
        if self.adapt_lora is not None and not self.init_from:
            raise ValueError("TrainConfig.adapt_lora adds adapters to a trained LIME: give init_from")
        if not 0.0 <= self.mirror <= 1.0:
            raise ValueError(f"TrainConfig.mirror must be in [0, 1], got {self.mirror}")
        if not 0.0 <= self.paraphrase <= 1.0:
            raise ValueError(f"TrainConfig.paraphrase must be in [0, 1], got {self.paraphrase}")
        if self.pointer_min_frac is not None and not 0.0 < self.pointer_min_frac < 1.0:
            raise ValueError(f"TrainConfig.pointer_min_frac must be in (0, 1), got {self.pointer_min_frac}")
        if self.steps is None and self.epochs is None and self.max_minutes is None:
            raise ValueError("TrainConfig: give steps, epochs or max_minutes")


def lr_at(step: int, total: int, cfg: TrainConfig) -> float:
    """Linear warm-up over ``warmup_ratio`` of the steps, then cosine decay to ``min_lr_ratio``·lr."""
    warm = max(1, round(cfg.warmup_ratio * total))
    if step < warm:
        return cfg.lr * (step + 1) / warm
    p = min(1.0, (step - warm) / max(1, total - warm))
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * p)))


def lr_at_fraction(f: float, cfg: TrainConfig) -> float:
    """The same schedule over the fraction ``f`` ∈ [0, 1] of a time budget (``--max-minutes`` without ``--steps``):
    on a shared machine the step rate changes, so the schedule follows the clock and always anneals by the deadline."""
    f = min(max(f, 0.0), 1.0)
    if f < cfg.warmup_ratio:
        return cfg.lr * max(f / cfg.warmup_ratio, 1e-3)
    p = (f - cfg.warmup_ratio) / (1 - cfg.warmup_ratio)
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * p)))


# ------------------------------------------------------------------------------- optimizer state
def save_optimizer(opt: torch.optim.Optimizer, path: Path) -> None:
    from safetensors.torch import save_file

    sd = opt.state_dict()
    tensors = {}
    for pid, st in sd["state"].items():
        for k, v in st.items():
            tensors[f"{pid}.{k}"] = (v if torch.is_tensor(v) else torch.tensor(float(v))).detach().cpu().contiguous()
    save_file(tensors, str(path))
    path.with_suffix(".json").write_text(json.dumps(sd["param_groups"]))


def load_optimizer(opt: torch.optim.Optimizer, path: Path) -> None:
    from safetensors.torch import load_file

    t = load_file(str(path))
    state: dict = {}
    for k, v in t.items():
        pid, name = k.split(".", 1)
        state.setdefault(int(pid), {})[name] = v
    opt.load_state_dict({"state": state, "param_groups": json.loads(path.with_suffix(".json").read_text())})


# ---------------------------------------------------------------------------------------- train
def _device(name: str) -> str:
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return name


def train(cfg: TrainConfig, progress: bool = True, log=print) -> dict:
    """Run (or resume) training; returns the final summary (also written to ``OUT/eval.json``)."""
    t_start = time.perf_counter()
    out = Path(cfg.out)
    state_dir = out / "train_state"
    resume = (state_dir / "state.json").is_file()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    device = _device(cfg.device)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    tr, va, t_load = _load_data(cfg, log)
    if resume:
        model, st = _resume_model(cfg, out, state_dir, log)
    else:
        model = _new_model(cfg, tr, log)
        st = {"step": 0, "total_steps": None, "history": [], "elapsed_s": 0.0, "examples_seen": 0, "epoch": 0,
              "perm_pos": 0, "evals": {}}
    if not model.config.use_gain:
        log("w/o gain (use_gain=false): no gain tokens, no gain loss"
            + ("" if model.config.pose_grad else "; the pose loss is detached (pose_grad=false), so only the head "
               "trains and the backbone keeps its initial weights (pass --pose-grad to train it)"))
    opt = _optimizer(model, cfg, device)
    if resume:
        load_optimizer(opt, state_dir / "optimizer.safetensors")
        rng = np.random.default_rng([cfg.seed, st["step"]])
        torch.manual_seed(cfg.seed + st["step"])
    out.mkdir(parents=True, exist_ok=True)
    (out / "train_config.json").write_text(json.dumps(asdict(cfg), indent=1))
    v_idx, s_idx = _val_subsets(va, cfg)
    baseline = mean_motion(tr.psi)

    def full_eval(tag: str) -> dict:
        return _full_eval(model, va, v_idx, s_idx, baseline, device, tag, log)

    if not resume and cfg.final_eval:
        st["evals"]["initial" if cfg.init_from else "untrained"] = full_eval("initial" if cfg.init_from else "untrained")
    run = _run_steps(model, opt, tr, va, v_idx, st, rng, cfg, out, device, t_start, progress, log)
    train_s = time.perf_counter() - run["t_run0"]
    st["elapsed_s"] = run["elapsed0"] + train_s
    st["train_seconds_this_run"] = train_s
    st["examples_per_s"] = run["ex_n"] / max(train_s, 1e-9)
    st["stopped_by_time"] = run["stopped_by_time"]
    if va is not None and v_idx is not None:
        st["history"][-1].update({f"val_{k}": v for k, v in teacher_forced(model, va, v_idx, device=device).items()})
    _save(model, opt, st, out, cfg, len(tr))
    if cfg.final_eval:
        st["evals"]["trained"] = full_eval("trained")
    N, total, time_mode = len(tr), run["total"], run["time_mode"]
    summary = {"steps": st["step"], "total_steps": total if not time_mode else st["step"],
               "schedule": "time-budgeted cosine" if time_mode else "step cosine", "epochs": st["examples_seen"] / N, "examples_seen": st["examples_seen"],
               "train_examples": N, "train_frames": len(tr.images), "val_examples": len(va) if va is not None else 0,
               "train_seconds": st["elapsed_s"], "examples_per_s": st["examples_per_s"], "load_seconds": t_load,
               "stopped_by_time": run["stopped_by_time"], "device": device, "threads": torch.get_num_threads(),
               "evals": st["evals"], "baseline_mean_motion_psi": [float(v) for v in baseline.ravel()],
               "wall_seconds": time.perf_counter() - t_start}
    _save(model, opt, st, out, cfg, len(tr))
    (out / "eval.json").write_text(json.dumps(summary, indent=1))
    plot_curves(st["history"], out / "curves.png")
    log(f"done: {st['step']} steps, {st['examples_per_s']:.1f} examples/s, {st['elapsed_s'] / 60:.1f} min of training")
    return summary


def _load_data(cfg: TrainConfig, log):
    """The training examples (balanced) and the validation examples (all), at the model's input size."""
    iw, ih = _input_size(cfg)
    t0 = time.perf_counter()
    tr = load_examples(cfg.data, iw, ih)
    tr.paraphrase = cfg.paraphrase
    va = load_examples(cfg.val_data, iw, ih, balanced=False) if cfg.val_data else None
    tr.pointer_min_frac = cfg.pointer_min_frac
    if va is not None:
        va.pointer_min_frac = cfg.pointer_min_frac
    t_load = time.perf_counter() - t0
    if len(tr) == 0:
        raise ValueError(f"{cfg.data} has no training examples")
    log(f"data: {len(tr)} training examples ({len(tr.images)} start frames)"
        + (f", {len(va)} validation examples" if va is not None else "") + f", loaded in {t_load:.1f} s")
    return tr, va, t_load


def _resume_model(cfg: TrainConfig, out: Path, state_dir: Path, log):
    """The model and training state of an interrupted run in ``out``."""
    model = load_checkpoint(out)
    if "use_gain" in cfg.model and bool(cfg.model["use_gain"]) != model.config.use_gain:
        raise ValueError(f"{out} was trained with use_gain={model.config.use_gain}; resuming with "
                         f"use_gain={cfg.model['use_gain']} (--no-gain) would mix two models")
    for k, v in cfg.model.items():  # training-only switches (e.g. noise_draws) may change on resume
        if k in ("noise_draws", "hidden_noise", "lambda_pose", "pose_grad", "lambda_aux", "gain_input_noise"):
            setattr(model.config, k, v)
    st = json.loads((state_dir / "state.json").read_text())
    log(f"resuming from step {st['step']} of {st['total_steps']}")
    return model, st


def _warm_start(cfg: TrainConfig, log):
    """A second stage: the architecture, vocabulary and ψ normalisation come from ``cfg.init_from``; the
    optimizer, schedule and step count start afresh."""
    assert cfg.init_from is not None
    model = load_checkpoint(cfg.init_from)
    for k, v in cfg.model.items():
        setattr(model.config, k, v)
    log(f"warm start from {cfg.init_from}")
    if model.config.pointer_frame and not getattr(getattr(model.backbone, "config", None), "pointer", False):
        raise ValueError(f"pointer_frame needs a backbone with a target pointer; {cfg.init_from} has none")
    if cfg.adapt_lora is not None:
        if not hasattr(model.backbone, "add_lora"):
            raise ValueError(f"adapt_lora: the {model.backbone.name} backbone of {cfg.init_from} has no LoRA path "
                             "(only qwen3-vl does)")
        lo = cfg.adapt_lora
        model.backbone.add_lora(int(lo.get("rank", 64)), int(lo.get("alpha", 128)), float(lo.get("dropout", 0.0)))
        log(f"LoRA adapters on the backbone (rank {model.backbone.config.lora_rank}, alpha "
            f"{model.backbone.config.lora_alpha}, dropout {model.backbone.config.lora_dropout}); the head trains fully")
    return model


def _new_model(cfg: TrainConfig, tr, log):
    """A model for a fresh run: warm-started, a Qwen3-VL or a small one, its ψ normalisation fitted on ``tr``."""
    if cfg.init_from:
        model = _warm_start(cfg, log)
    elif cfg.backbone_type == "qwen3-vl":
        from lime_sim.policy.model import build_qwen_model

        model = build_qwen_model(str(cfg.model_path), backbone=cfg.backbone, head=cfg.head, model=cfg.model)
        model.set_normalization(Normalization.fit(np.concatenate([tr.psi, tr.psi * MIRROR_PSI_SIGN]) if cfg.mirror > 0 else tr.psi))
    else:
        model = build_small_model(vocabulary_texts(tr), backbone=cfg.backbone, head=cfg.head, model=cfg.model,
                                  min_count=cfg.vocab_min_count)
        # mirrored examples are part of the training distribution: fit ψ's normalisation on both
        model.set_normalization(Normalization.fit(np.concatenate([tr.psi, tr.psi * MIRROR_PSI_SIGN]) if cfg.mirror > 0 else tr.psi))
    if model.config.pointer_frame:
        # the head's targets live in the pointer frame: fit ψ's normalisation there, turning each label by
        # its target's true bearing (what a perfect pointer would give)
        from lime_sim.policy.checkpoint import read_config

        init_pf = bool(cfg.init_from and read_config(cfg.init_from)["architecture"]["model"].get("pointer_frame"))
        if not init_pf:
            from lime_sim.policy.model import rotate_psi_yaw

            canon = rotate_psi_yaw(torch.from_numpy(tr.psi).double(), -torch.from_numpy(tr.target_bearings())).numpy()
            model.set_normalization(Normalization.fit(np.concatenate([canon, canon * MIRROR_PSI_SIGN]) if cfg.mirror > 0 else canon))
            log("pointer frame: the head predicts ψ turned toward the pointer's bearing; ψ normalisation refitted there")
    return model


def _optimizer(model, cfg: TrainConfig, device: str) -> torch.optim.Optimizer:
    """The model in training mode on ``device`` and its AdamW (no weight decay on vectors and position tables)."""
    model.train()
    model.to(device)
    model._mean, model._std = model._mean.to(device), model._std.to(device)
    params = [(n, p) for n, p in model.named_parameters() if p.requires_grad]  # frozen vision / LoRA base stay out
    decay = [p for n, p in params if p.ndim >= 2 and "pos_" not in n]
    no_decay = [p for n, p in params if not (p.ndim >= 2 and "pos_" not in n)]
    return torch.optim.AdamW([{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}],
                             lr=cfg.lr, betas=(0.9, 0.98))


def _val_subsets(va, cfg: TrainConfig) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The fixed validation subsets: teacher-forced (``val_examples``) and sampling metrics (``val_sample_examples``)."""
    vrng = np.random.default_rng(12345)
    v_idx: np.ndarray | None = None
    s_idx: np.ndarray | None = None
    if va is not None and len(va):
        v_idx = np.sort(vrng.choice(len(va), size=min(cfg.val_examples, len(va)), replace=False))
        s_idx = np.sort(vrng.choice(len(va), size=min(cfg.val_sample_examples, len(va)), replace=False))
    return v_idx, s_idx


def _full_eval(model, va, v_idx, s_idx, baseline, device: str, tag: str, log) -> dict:
    """The sampling metrics (seen and held-out phrasings) and the teacher-forced losses on the CPU."""
    if va is None or s_idx is None or v_idx is None:
        return {}
    t = time.perf_counter()
    model.cpu()
    model._mean, model._std = model._mean.cpu(), model._std.cpu()
    res: dict[str, Any] = {"seen": sample_metrics(model, va, s_idx, seed=1, baseline=baseline),
           "heldout": sample_metrics(model, va, s_idx, seed=1, heldout=True),
           "teacher_forced": teacher_forced(model, va, v_idx)}
    model.to(device)
    model._mean, model._std = model._mean.to(device), model._std.to(device)
    model.train()
    res["seconds"] = time.perf_counter() - t
    a = res["seen"]["all"]
    log(f"[{tag}] val mean-of-5 t {a['mean_t']:.3f} m r {a['mean_r']:.1f}°, best-of-5 t {a['best_t']:.3f} m "
        f"r {a['best_r']:.1f}°, mean-motion baseline t {a['base_t']:.3f} m r {a['base_r']:.1f}°, gain CE "
        f"{res['teacher_forced']['gain']:.3f}, target named {a['target_named_rate']} ({res['seconds']:.0f} s)")
    return res


def _schedule(cfg: TrainConfig, st: dict, N: int, t_start: float) -> dict:
    """Total steps (None: the schedule follows the clock), the time budget and what of it the steps may use."""
    budget_s = cfg.max_minutes * 60 if cfg.max_minutes else None
    final_eval_s = 0.8 * st["evals"].get("untrained", {}).get("seconds", 0.0) + 30
    total = cfg.steps or st["total_steps"]  # a resumed run may be given a new (longer) step count
    time_mode = cfg.steps is None and cfg.epochs is None and budget_s is not None  # steps/epochs: max_minutes is a cap
    if time_mode:
        total = None  # the schedule follows the clock (lr_at_fraction); the step count is what fits
    if total is None and not time_mode:
        if cfg.steps:
            total = cfg.steps
        elif cfg.epochs:
            total = math.ceil(cfg.epochs * N / cfg.batch_size)
    train_budget_s = 0.0  # read only in time mode
    if time_mode and budget_s is not None:
        train_budget_s = max(0.25 * budget_s, budget_s - (time.perf_counter() - t_start) - final_eval_s)
    return {"total": total, "time_mode": time_mode, "budget_s": budget_s, "final_eval_s": final_eval_s,
            "train_budget_s": train_budget_s}


def _next_batch(model, tr, cfg: TrainConfig, st: dict, perm: np.ndarray, rng: np.random.Generator, device: str):
    """The next batch of the epoch's permutation (a new epoch, and permutation, when it runs out)."""
    N = len(tr)
    if st["perm_pos"] + cfg.batch_size > N:
        st["epoch"] += 1
        st["perm_pos"] = 0
        perm = np.random.default_rng([cfg.seed, st["epoch"]]).permutation(N)
    b = perm[st["perm_pos"] : st["perm_pos"] + cfg.batch_size]
    st["perm_pos"] += cfg.batch_size
    texts = [tr.texts(int(e), rng) for e in b]
    imgs, psi_b, flip = tr.images[tr.frame_of[b]], tr.psi[b], None
    if cfg.mirror > 0:
        flip = rng.random(len(b)) < cfg.mirror
        imgs, psi_b, texts = mirror_examples(imgs, psi_b, texts, flip)
    batch = model.make_batch(imgs, [t[0] for t in texts], [t[1] for t in texts], psi=psi_b)
    batch = {k: v.to(device) for k, v in add_grounding(model, batch, tr, b, texts, flip).items()}
    return b, batch, perm


def _optimizer_step(model, opt, batch: dict, lr: float, cfg: TrainConfig, autocast) -> dict:
    """One AdamW step at ``lr`` (gradient-norm clipped); the step's record (losses, lr, gradient norm)."""
    for gr in opt.param_groups:
        gr["lr"] = lr
    if autocast is not None:
        with autocast:
            loss = model.training_loss(batch)
    else:
        loss = model.training_loss(batch)
    opt.zero_grad(set_to_none=True)
    loss["total"].backward()
    gn = float(torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip))
    opt.step()
    rec = {"lr": lr, "gain": loss["gain"].item(), "pose": loss["pose"].item(), "total": loss["total"].item(),
           "grad_norm": gn}
    for k in ("pointer", "direction"):
        if k in loss:
            rec[k] = loss[k].item()
    return rec


def _run_steps(model, opt, tr, va, v_idx, st: dict, rng: np.random.Generator, cfg: TrainConfig, out: Path, device: str,
               t_start: float, progress: bool, log) -> dict:
    """The optimizer steps until the step count or the time budget is reached, saving periodically."""
    from tqdm import tqdm

    N = len(tr)
    perm = np.random.default_rng([cfg.seed, st["epoch"]]).permutation(N)
    t_run0 = time.perf_counter()
    elapsed0 = st["elapsed_s"]
    sch = _schedule(cfg, st, N, t_start)
    total, time_mode, budget_s, final_eval_s = sch["total"], sch["time_mode"], sch["budget_s"], sch["final_eval_s"]
    bar = tqdm(total=total, initial=st["step"], unit="step", disable=not progress, mininterval=2.0)
    last_save = time.perf_counter()
    ex_t0, ex_n = time.perf_counter(), 0
    stopped_by_time = False
    autocast = torch.autocast("cuda", dtype=torch.bfloat16) if device == "cuda" else None
    while time_mode or st["step"] < total:
        step = st["step"]
        b, batch, perm = _next_batch(model, tr, cfg, st, perm, rng, device)
        frac = (time.perf_counter() - t_run0) / sch["train_budget_s"] if time_mode else 0.0
        if time_mode and frac >= 1.0:
            stopped_by_time = True
            log(f"time budget used: stopping at step {st['step']}")
            break
        lr = lr_at_fraction(frac, cfg) if time_mode else lr_at(step, total, cfg)
        rec = _optimizer_step(model, opt, batch, lr, cfg, autocast)
        st["step"] += 1
        st["examples_seen"] += len(b)
        ex_n += len(b)
        rec = {"step": st["step"], **rec}
        elapsed = elapsed0 + time.perf_counter() - t_run0
        st["total_steps"] = total if not time_mode else st["step"]
        if st["step"] % cfg.eval_every == 0 and va is not None and v_idx is not None:
            rec.update({f"val_{k}": v for k, v in teacher_forced(model, va, v_idx, device=device).items()})
        st["history"].append(rec)
        bar.update(1)
        if st["step"] % 10 == 0:
            bar.set_postfix(gain=f"{rec['gain']:.3f}", pose=f"{rec['pose']:.3f}", lr=f"{lr:.1e}",
                            ex_s=f"{ex_n / (time.perf_counter() - ex_t0):.0f}")
        if time.perf_counter() - last_save > cfg.save_every_minutes * 60:
            st["elapsed_s"] = elapsed
            _save(model, opt, st, out, cfg, len(tr))
            last_save = time.perf_counter()
        if not time_mode and budget_s is not None and time.perf_counter() - t_start > budget_s - final_eval_s:
            stopped_by_time = True
            log(f"time budget reached at step {st['step']} of {total}")
            break
    bar.close()
    return {"total": total, "time_mode": time_mode, "t_run0": t_run0, "elapsed0": elapsed0, "ex_n": ex_n,
            "stopped_by_time": stopped_by_time}


def _input_size(cfg: TrainConfig) -> tuple[int, int]:
    """The model's input (width, height): start frames are resized to it once, at load time."""
    if cfg.init_from:
        from lime_sim.policy.checkpoint import read_config

        bb = read_config(cfg.init_from)["architecture"]["backbone"]["config"]
        if "image_width" in bb:
            return int(bb["image_width"]), int(bb["image_height"])
    if cfg.backbone_type == "qwen3-vl":
        from lime_sim.policy.backbones.qwen3vl import Qwen3VLBackboneConfig

        q = Qwen3VLBackboneConfig(model_path=str(cfg.model_path), **cfg.backbone)
        return q.image_width, q.image_height
    from lime_sim.policy.backbones.small import SmallBackboneConfig

    b = SmallBackboneConfig(**cfg.backbone)
    return b.image_width, b.image_height


def _save(model, opt, st: dict, out: Path, cfg: TrainConfig, n_train: int) -> None:
    sd = out / "train_state"
    sd.mkdir(parents=True, exist_ok=True)
    tc = asdict(cfg)
    for k in ("data", "val_data", "out", "init_from", "model_path"):
        tc[k] = portable_path(tc[k])
    prov = {"data": tc["data"], "val_data": tc["val_data"], "steps": st["step"], "total_steps": st["total_steps"],
            "train_examples": n_train, "examples_seen": st["examples_seen"], "train_config": tc}
    save_checkpoint(model, out, provenance=prov)  # the statistics are buffers that follow the model's device
    save_optimizer(opt, sd / "optimizer.safetensors")
    (sd / "state.json").write_text(json.dumps(st))
    with open(out / "metrics.jsonl", "w") as f:
        for r in st["history"]:
            f.write(json.dumps(r) + "\n")


def portable_path(p: str | Path | None) -> str | None:
    """A path as provenance may record it: relative to the working directory when inside it, else its last two
    parts (``lime-v3/train``), so no machine path ends up in a shipped checkpoint."""
    if p is None:
        return None
    if "," in str(p):  # several dataset folders (``--data A,B``)
        return ",".join(str(portable_path(q.strip())) for q in str(p).split(",") if q.strip())
    path = Path(p).resolve()
    try:
        return str(path.relative_to(Path.cwd().resolve()))
    except ValueError:
        return "/".join(path.parts[-2:])


def plot_curves(history: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        return
    s = np.array([h["step"] for h in history])

    def smooth(v, k=50):
        v = np.asarray(v, dtype=float)
        k = max(1, min(k, len(v) // 5 or 1))
        return np.convolve(v, np.ones(k) / k, mode="valid"), s[k - 1 :]

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for ax, key in zip(axes[:2], ("gain", "pose"), strict=True):
        v, x = smooth([h[key] for h in history])
        ax.plot(x, v, label=f"train {key} (smoothed)")
        vv = [(h["step"], h[f"val_{key}"]) for h in history if f"val_{key}" in h]
        if vv:
            ax.plot(*zip(*vv, strict=True), "o-", label=f"val {key}")
        ax.set_xlabel("step")
        ax.set_title("gain cross-entropy" if key == "gain" else "flow-matching pose loss")
        ax.legend()
    axes[2].plot(s, [h["lr"] for h in history])
    axes[2].set_title("learning rate")
    axes[2].set_xlabel("step")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
