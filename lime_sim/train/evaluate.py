"""Validation of a LIME model on held-out scenes (paper-style pose metrics and gain checks).

* gain cross-entropy and flow loss, teacher-forced, on a fixed subset;
* mean-of-5 (chordal mean of 5 samples) and best-of-5 translation (m) / rotation (°) errors;
* sample spread per intent kind (mean distance of the 5 sample positions to their mean, and mean
  angle of the 5 rotations to their chordal mean);
* target-naming rate: how often the generated gain names the intent's target object (its category or a
  synonym), next to the same rate for the ground-truth captions;
* the same numbers for held-out phrasings of the same intents;
* the dataset-mean-motion baseline.
"""

from __future__ import annotations

import numpy as np
import torch

from lime_sim.geometry.se3 import geodesic_angle, mean_pose, psi_inverse
from lime_sim.language.intents import target_words
from lime_sim.train.data import Examples


def _errors(T_hat: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    return float(np.linalg.norm(T_hat[:3, 3] - T[:3, 3])), float(np.degrees(geodesic_angle(T_hat[:3, :3], T[:3, :3])))


def _names(text: str, category: str | None) -> bool | None:
    if not category:
        return None
    t = f" {text.lower()} "
    return any(f" {w} " in t or f" {w}s " in t for w in target_words(category))


@torch.no_grad()
def teacher_forced(model, ex: Examples, idx: np.ndarray, batch_size: int = 64, seed: int = 0, device: str = "cpu") -> dict:
    """Mean gain CE and pose loss over ``idx`` (fixed noise, first phrasing)."""
    was = model.training
    model.eval()
    g = torch.Generator().manual_seed(seed)
    tot = {"gain": 0.0, "pose": 0.0}
    n = 0
    from lime_sim.train.data import add_grounding

    for s in range(0, len(idx), batch_size):
        b = idx[s : s + batch_size]
        texts = [ex.texts(int(e), None) for e in b]
        batch = model.make_batch(ex.images[ex.frame_of[b]], [t[0] for t in texts], [t[1] for t in texts], psi=ex.psi[b])
        batch = {k: v.to(device) for k, v in add_grounding(model, batch, ex, b, texts).items()}
        out = model.training_loss(batch, generator=g if device == "cpu" else None)
        for k in ("pointer", "direction"):
            if k in out:
                tot.setdefault(k, 0.0)
        for k in tot:
            tot[k] += float(out[k]) * len(b)
        n += len(b)
    model.train(was)
    return {k: v / max(n, 1) for k, v in tot.items()}


def mean_motion(train_psi: np.ndarray) -> np.ndarray:
    """The dataset-mean-motion baseline: chordal mean rotation and mean translation of the training targets."""
    return mean_pose(psi_inverse(np.asarray(train_psi, dtype=np.float64)))


@torch.no_grad()
def sample_metrics(model, ex: Examples, idx: np.ndarray, n_samples: int = 5, seed: int = 0, heldout: bool = False,
                   baseline: np.ndarray | None = None, max_gain_tokens: int = 40, noise_scale: float | None = None) -> dict:
    """Pose errors (mean-of-n, best-of-n), spread per kind, target-naming rate; optionally the baseline's errors.

    ``noise_scale`` < 1 starts the Euler integration from N(0, noise_scale²) instead of N(0, I) (a sampling
    temperature; None = the checkpoint's, what the ``lime`` policy does)."""
    model.eval()
    g = torch.Generator().manual_seed(seed)
    rows = []
    for e in idx:
        e = int(e)
        if heldout and not ex.has_heldout(e):
            continue
        intent, caption, anchor = ex.texts(e, None, heldout=heldout)
        rec = ex.records[ex.pair_of[e]]
        T = np.asarray(rec["T_start_goal"])
        pred = model.predict(ex.images[ex.frame_of[e]], intent, n_samples, g, max_gain_tokens, noise_scale=noise_scale)
        gain_text, psi_n = pred.gain_text, pred.psi
        Ts = psi_inverse(psi_n)
        m_t, m_r = _errors(mean_pose(Ts), T)
        errs = [_errors(Ti, T) for Ti in Ts]
        best = min(errs, key=lambda x: max(x[0] / 0.1, x[1] / 10.0))
        mu = mean_pose(Ts)
        spread_t = float(np.mean(np.linalg.norm(Ts[:, :3, 3] - mu[:3, 3], axis=1)))
        spread_r = float(np.mean([np.degrees(geodesic_angle(Ti[:3, :3], mu[:3, :3])) for Ti in Ts]))
        cat = rec.get("targets", {}).get(anchor)
        row = {"kind": ex.kinds[e], "mean_t": m_t, "mean_r": m_r, "best_t": best[0], "best_r": best[1],
               "spread_t": spread_t, "spread_r": spread_r, "names_target": _names(gain_text or "", cat),
               "gt_names_target": _names(caption, cat), "gain": gain_text, "intent": intent}
        if baseline is not None:
            row["base_t"], row["base_r"] = _errors(baseline, T)
        rows.append(row)
    return summarize(rows)


def summarize(rows: list[dict]) -> dict:
    def agg(rs):
        if not rs:
            return {}
        out = {k: float(np.mean([r[k] for r in rs])) for k in ("mean_t", "mean_r", "best_t", "best_r", "spread_t", "spread_r")}
        if "base_t" in rs[0]:
            out["base_t"] = float(np.mean([r["base_t"] for r in rs]))
            out["base_r"] = float(np.mean([r["base_r"] for r in rs]))
        nt = [r["names_target"] for r in rs if r["names_target"] is not None]
        gt = [r["gt_names_target"] for r in rs if r["gt_names_target"] is not None]
        out["target_named_rate"] = float(np.mean(nt)) if nt else None
        out["gt_caption_target_rate"] = float(np.mean(gt)) if gt else None
        out["n"] = len(rs)
        return out

    kinds = sorted({r["kind"] for r in rows})
    return {"all": agg(rows), "by_kind": {k: agg([r for r in rows if r["kind"] == k]) for k in kinds},
            "examples": [{k: r[k] for k in ("kind", "intent", "gain", "mean_t", "mean_r")} for r in rows[:12]]}
