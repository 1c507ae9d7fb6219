"""Disjoint scene-seed ranges for training, validation and the benchmark.

Every consumer (mining, training validation, the benchmark generator, held-out navigation
episodes) draws scene seeds from its own range, so no benchmark scene is ever trained on.
"""

from __future__ import annotations

SPLITS: dict[str, range] = {
    "train": range(1000, 5000),
    "val": range(5000, 6000),
    "bench": range(9000, 10000),
    "test": range(20000, 30000),  # held-out scenes for navigation / scanning experiments
}


def split_seeds(split: str, n: int, offset: int = 0) -> list[int]:
    """The first ``n`` seeds of ``split`` (after ``offset``); raises if the range is too small."""
    if split not in SPLITS:
        raise KeyError(f"unknown split {split!r} (known: {', '.join(SPLITS)})")
    r = SPLITS[split]
    if offset + n > len(r):
        raise ValueError(f"split {split!r} has only {len(r)} seeds, asked for {n} after offset {offset}")
    return list(r[offset : offset + n])


def split_of(seed: int) -> str | None:
    for name, r in SPLITS.items():
        if seed in r:
            return name
    return None
