"""Balanced subsampling of training examples (pair × intent kind) across source, intent kind, motion
type and translation / rotation magnitude bins, and the dataset-balance plots.

Every joint bin (source, kind, motion type, translation bin, rotation bin) keeps at most ``quota``
examples, drawn at random; the quota is the largest one that keeps ``keep_fraction`` of the
examples (or is given). Rare bins are kept whole, frequent ones thinned, so no single kind of move
dominates — the capped-stratified scheme the paper's balance figure suggests.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from lime_sim.data.pose import rotation_bin, translation_bin

FACTORS = ("source", "kind", "motion_type", "tbin", "rbin")
INTENT_KINDS = ("find", "inspect", "navigate", "explore")


@dataclass(frozen=True)
class BalanceConfig:
    keep_fraction: float = 0.8
    quota: int | None = None
    seed: int = 0
    #: intent kinds whose examples the balanced set keeps (None: all); a supplementary dataset keeps the kinds its
    #: clips are about (e.g. inspect, explore, navigate for views from above and behind)
    kinds: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not 0 < self.keep_fraction <= 1 or (self.quota is not None and self.quota < 1):
            raise ValueError(f"invalid BalanceConfig: {self}")
        if self.kinds is not None:
            object.__setattr__(self, "kinds", tuple(self.kinds))
            bad = sorted(set(self.kinds) - set(INTENT_KINDS))
            if bad or not self.kinds:
                raise ValueError(f"BalanceConfig.kinds: unknown intent kinds {bad or '(none)'} (known: {', '.join(INTENT_KINDS)})")


def examples_of(records: list[dict]) -> list[dict]:
    """One example per (pair, intent kind present in its label), with its bin factors."""
    out = []
    for r in records:
        lab = r["label"]
        if not lab["info_gain_present"]:
            continue
        for kind in sorted({it["kind"] for it in lab["intentions"]}):
            out.append({"id": r["id"], "kind": kind, "source": r["source"], "motion_type": lab["motion_type"],
                        "tbin": translation_bin(r["translation_m"]), "rbin": rotation_bin(np.deg2rad(r["rotation_deg"]))})
    return out


def _key(e: dict) -> tuple:
    return tuple(e[f] for f in FACTORS)


def choose_quota(counts: list[int], keep: int) -> int:
    """Smallest cap q with Σ min(n_b, q) ≥ keep."""
    lo, hi = 1, max(counts, default=1)
    while lo < hi:
        mid = (lo + hi) // 2
        if sum(min(c, mid) for c in counts) >= keep:
            hi = mid
        else:
            lo = mid + 1
    return lo


def balance(examples: list[dict], config: BalanceConfig | None = None) -> tuple[list[dict], int]:
    """The kept examples (each joint bin ≤ quota) and the quota."""
    c = config or BalanceConfig()
    if c.kinds is not None:
        examples = [e for e in examples if e["kind"] in c.kinds]
    groups: dict[tuple, list[int]] = {}
    for i, e in enumerate(examples):
        groups.setdefault(_key(e), []).append(i)
    q = c.quota or choose_quota([len(v) for v in groups.values()], int(np.ceil(c.keep_fraction * len(examples))))
    rng = np.random.default_rng(c.seed)
    keep: list[int] = []
    for _, idx in sorted(groups.items()):
        keep += list(rng.choice(idx, size=q, replace=False)) if len(idx) > q else idx
    return [examples[i] for i in sorted(keep)], q


def distribution(examples: list[dict]) -> dict[str, dict[str, int]]:
    return {f: dict(sorted(Counter(e[f] for e in examples).items())) for f in FACTORS}


def plot_balance(before: list[dict], after: list[dict], path: str, records: list[dict] | None = None) -> str:
    """Bar charts per factor (before / after) and translation / rotation histograms."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    db, da = distribution(before), distribution(after)
    for ax, f in zip(axes.flat, FACTORS, strict=False):
        keys = sorted(set(db[f]) | set(da[f]), key=str)
        x = np.arange(len(keys))
        ax.bar(x - 0.2, [db[f].get(k, 0) for k in keys], 0.4, label="mined")
        ax.bar(x + 0.2, [da[f].get(k, 0) for k in keys], 0.4, label="balanced")
        ax.set_xticks(x, keys, rotation=45, ha="right", fontsize=7)
        ax.set_title(f)
    axes.flat[0].legend()
    ax = axes.flat[5]
    if records:
        ax.hist([r["translation_m"] for r in records], bins=30, alpha=0.7, label="translation (m)")
        ax2 = ax.twiny()
        ax2.hist([r["rotation_deg"] for r in records], bins=30, alpha=0.4, color="C3", label="rotation (°)")
        ax.set_title("pair translation (blue, m) / rotation (red, °)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
