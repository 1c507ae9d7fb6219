"""Supplementary sampler study: mean-of-5 / best-of-5 / spread when the Euler integration starts from
N(0, τ²) instead of N(0, I), on the same validation examples as ``lime-sim train``'s final evaluation.

    .venv/bin/python scripts/eval_temperature.py CKPT_DIR --data TRAIN_DIR --val-data VAL_DIR [--tau 1,0.5,0]

Writes CKPT_DIR/eval_temperature.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ckpt")
    ap.add_argument("--data", required=True)
    ap.add_argument("--val-data", required=True)
    ap.add_argument("--tau", default="1,0.5,0")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    from lime_sim.policy.checkpoint import load_checkpoint
    from lime_sim.train.data import load_examples
    from lime_sim.train.evaluate import mean_motion, sample_metrics
    from lime_sim.train.loop import TrainConfig

    cfg = TrainConfig(data=a.data, out=a.ckpt, val_data=a.val_data, steps=1)
    model = load_checkpoint(a.ckpt)
    bb = model.backbone.config
    tr = load_examples(a.data, bb.image_width, bb.image_height)
    va = load_examples(a.val_data, bb.image_width, bb.image_height, balanced=False)
    vrng = np.random.default_rng(12345)  # the same subsets as lime_sim.train.loop.train
    vrng.choice(len(va), size=min(cfg.val_examples, len(va)), replace=False)
    s_idx = np.sort(vrng.choice(len(va), size=min(cfg.val_sample_examples, len(va)), replace=False))
    base = mean_motion(tr.psi)
    out = {}
    for t in (float(x) for x in a.tau.split(",")):
        r = sample_metrics(model, va, s_idx, seed=1, baseline=base, noise_scale=t)
        out[f"{t:g}"] = {"all": r["all"], "by_kind": r["by_kind"]}
        d = r["all"]
        print(f"tau {t:g}: mean-of-5 t {d['mean_t']:.3f} m r {d['mean_r']:.1f}°, best-of-5 t {d['best_t']:.3f} r {d['best_r']:.1f}°, "
              f"spread t {d['spread_t']:.3f} r {d['spread_r']:.1f}°", flush=True)
    (Path(a.ckpt) / "eval_temperature.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
