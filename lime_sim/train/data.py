"""Training examples from a mined dataset: (start image, intent text, gain caption, ψ target).

Each balanced index entry (pair, intent kind) yields one example per epoch whose intent text is drawn
at random among the pair's intentions of that kind ("one intent per intent kind per pair").
Start frames are decoded and resized to the model's input size once, at load time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lime_sim.data.balance import examples_of
from lime_sim.data.dataset import LimeDataset, decode_jpeg
from lime_sim.geometry.se3 import psi


@dataclass
class Examples:
    """Arrays of one split: images uint8 (N_frames, h, w, 3); per example its frame, pair and kind."""

    images: np.ndarray
    frame_of: np.ndarray  # (E,) index into images
    pair_of: np.ndarray  # (E,) index into records
    kinds: list[str]
    records: list[dict]
    psi: np.ndarray  # (E, 9)

    def __len__(self) -> int:
        return len(self.kinds)

    def texts(self, e: int, rng: np.random.Generator | None, heldout: bool = False) -> tuple[str, str, str | None]:
        """(intent, gain caption, anchor) of example ``e``: a random phrasing of its kind (the first if no rng)."""
        r = self.records[self.pair_of[e]]
        src = r["heldout_intentions"] if heldout else r["label"]["intentions"]
        opts = [i for i in src if i["kind"] == self.kinds[e]]
        if not opts:
            raise KeyError("no intention of this kind")
        it = opts[int(rng.integers(len(opts)))] if rng is not None else opts[0]
        return it["text"], r["label"]["caption_short"], it["anchor"]

    def has_heldout(self, e: int) -> bool:
        r = self.records[self.pair_of[e]]
        return any(i["kind"] == self.kinds[e] for i in r["heldout_intentions"])


def load_examples(root: str, width: int, height: int, balanced: bool = True, limit: int | None = None,
                  seed: int = 0) -> Examples:
    """Load a dataset folder: the balanced index (or every example) with decoded start frames."""
    import torch

    from lime_sim.policy.backbones.small import images_to_tensor

    ds = LimeDataset(root)
    records, frames = ds.load()
    by_id = {r["id"]: i for i, r in enumerate(records)}
    idx = ds.index() if balanced else None
    pairs = [(by_id[p], k) for p, k in idx["examples"] if p in by_id] if idx else [
        (by_id[e["id"]], e["kind"]) for e in examples_of(records)]
    if limit is not None and len(pairs) > limit:
        rng = np.random.default_rng(seed)
        pairs = [pairs[int(i)] for i in sorted(rng.choice(len(pairs), size=limit, replace=False))]
    keys = sorted({records[p]["start"] for p, _ in pairs})
    kid = {k: i for i, k in enumerate(keys)}
    imgs = np.zeros((len(keys), height, width, 3), dtype=np.uint8)
    for s in range(0, len(keys), 256):
        chunk = np.stack([decode_jpeg(frames[k]) for k in keys[s : s + 256]])
        with torch.no_grad():
            x = images_to_tensor(chunk, width, height)
        imgs[s : s + len(chunk)] = (x.permute(0, 2, 3, 1).clamp(0, 1) * 255).round().byte().numpy()
    pair_of = np.array([p for p, _ in pairs], dtype=np.int64)
    frame_of = np.array([kid[records[p]["start"]] for p, _ in pairs], dtype=np.int64)
    P = np.stack([psi(np.asarray(records[p]["T_start_goal"])) for p, _ in pairs]) if pairs else np.zeros((0, 9))
    return Examples(imgs, frame_of, pair_of, [k for _, k in pairs], records, P.astype(np.float32))


def vocabulary_texts(ex: Examples) -> list[str]:
    """Every training intent and caption (the word vocabulary; held-out phrasings are not included)."""
    out = []
    for r in {int(p) for p in ex.pair_of}:
        lab = ex.records[r]["label"]
        out.append(lab["caption_short"])
        out += [i["text"] for i in lab["intentions"]]
    return out
