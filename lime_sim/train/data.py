"""Training examples from a mined dataset: (start image, intent text, gain caption, ψ target).

Each balanced index entry (pair, intent kind) yields one example per epoch whose intent text is drawn
at random among the pair's intentions of that kind ("one intent per intent kind per pair").
Start frames are decoded and resized to the model's input size once, at load time.

Datasets mined with per-intent metadata (``intent_meta``, format v3) give each (pair, intention) its own
gain caption about the intention's object, written from what the start image and the intent support,
and its target as the start frame sees it; :meth:`Examples.grounding` turns the latter into the
training-time pointer / direction targets. Older datasets fall back to the pair's ``caption_short``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from lime_sim.data.balance import examples_of
from lime_sim.data.dataset import LimeDataset, decode_jpeg
from lime_sim.geometry.se3 import psi
from lime_sim.language.intents import rephrase


@dataclass
class Examples:
    """Arrays of one split: images uint8 (N_frames, h, w, 3); per example its frame, pair and kind."""

    images: np.ndarray
    frame_of: np.ndarray  # (E,) index into images
    pair_of: np.ndarray  # (E,) index into records
    kinds: list[str]
    records: list[dict]
    psi: np.ndarray  # (E, 9)
    #: training only: the probability that an intent about an object is said another way
    #: (:func:`lime_sim.language.intents.rephrase`, ``TrainConfig.paraphrase``); held-out phrasings are never drawn
    paraphrase: float = 0.0
    #: the pointer's "in view" rule: None = the labeller's ``visible`` flag (≥ 0.3 % of the start frame); a
    #: fraction = a target covering at least that share of the start frame is pointed at (``TrainConfig.pointer_min_frac``)
    pointer_min_frac: float | None = None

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
        meta = self.meta(e, it["anchor"])
        text = it["text"]
        if self.paraphrase > 0 and rng is not None and not heldout and meta and rng.random() < self.paraphrase:
            text = rephrase(text, self.kinds[e], meta.get("situation", ""), rng)
        return text, meta["caption"] if meta else r["label"]["caption_short"], it["anchor"]

    def meta(self, e: int, anchor: str | None) -> dict | None:
        """The per-intent metadata of example ``e`` for the intention about ``anchor`` (None for old datasets)."""
        r = self.records[self.pair_of[e]]
        for m in r.get("intent_meta") or ():
            if m["kind"] == self.kinds[e] and m["anchor"] == anchor:
                return m
        return None

    def grounding(self, items: list[tuple[int, str | None]], grid: tuple[int, int]) -> dict[str, np.ndarray]:
        """Training-time targets for (example, anchor) rows on a ``grid`` = (rows, cols) patch grid.

        ``ptr_target`` (B, P + 1): the named target's pixel mass per patch (normalised), or all mass on the
        last entry ("not in view") when the start frame does not show it; ``ptr_mask`` (B,): the intention
        names an object; ``dir_target`` (B, 4): (sin, cos) of its bearing, its elevation (rad) and log
        distance in the start camera; ``dir_mask`` = ``ptr_mask``.
        """
        from lime_sim.data.labellers.privileged import GRID_H, GRID_W, grid_dense

        gh, gw = grid
        B, P = len(items), gh * gw
        ptr = np.zeros((B, P + 1), np.float32)
        pm = np.zeros(B, np.float32)
        dt = np.zeros((B, 4), np.float32)
        for b, (e, anchor) in enumerate(items):
            m = self.meta(e, anchor)
            t = m.get("target") if m else None
            if not t:
                ptr[b, P] = 1.0
                continue
            g = grid_dense(t["grid"])
            if (gh, gw) != (GRID_H, GRID_W):
                g = _resample_grid(g, gh, gw)
            if self.in_view(t) and g.sum() > 0:
                ptr[b, :P] = g.ravel() / g.sum()
            else:
                ptr[b, P] = 1.0
            pm[b] = 1.0
            x, y, z = t["c_start"]
            bearing = np.arctan2(x, z)
            dist = max(float(np.linalg.norm([x, y, z])), 0.1)
            dt[b] = [np.sin(bearing), np.cos(bearing), np.arctan2(-y, np.hypot(x, z)), np.log(dist)]
        return {"ptr_target": ptr, "ptr_mask": pm, "dir_target": dt, "dir_mask": pm.copy()}

    def in_view(self, t: dict) -> bool:
        """Whether the pointer is taught to point at target ``t`` (an intent_meta ``target``) in the start frame."""
        if self.pointer_min_frac is None:
            return bool(t["visible"])
        return float(t.get("px_frac", 0.0)) >= self.pointer_min_frac

    def target_bearings(self) -> np.ndarray:
        """(E,) the start-camera bearing (rad, + = right) of each example's named target where its first
        phrasing names one that the start frame shows, else 0: the ideal pointer-frame yaw."""
        out = np.zeros(len(self), np.float64)
        for e in range(len(self)):
            r = self.records[self.pair_of[e]]
            opts = [i for i in r["label"]["intentions"] if i["kind"] == self.kinds[e]]
            m = self.meta(e, opts[0]["anchor"]) if opts else None
            t = m.get("target") if m else None
            if t and self.in_view(t):
                x, _, z = t["c_start"]
                out[e] = np.arctan2(x, z)
        return out

    def has_heldout(self, e: int) -> bool:
        r = self.records[self.pair_of[e]]
        return any(i["kind"] == self.kinds[e] for i in r["heldout_intentions"])


def data_folders(root: str) -> list[str]:
    """The dataset folders of a ``--data`` value: one folder, or several separated by commas."""
    out = [p.strip() for p in str(root).split(",") if p.strip()]
    if not out:
        raise ValueError(f"no dataset folder in {root!r}")
    return out


def merge_examples(parts: list[Examples]) -> Examples:
    """One :class:`Examples` of several datasets' (their frames, records and examples side by side)."""
    if len(parts) == 1:
        return parts[0]
    f_off = np.cumsum([0] + [len(p.images) for p in parts[:-1]])
    r_off = np.cumsum([0] + [len(p.records) for p in parts[:-1]])
    return Examples(
        images=np.concatenate([p.images for p in parts]),
        frame_of=np.concatenate([p.frame_of + f for p, f in zip(parts, f_off, strict=True)]),
        pair_of=np.concatenate([p.pair_of + r for p, r in zip(parts, r_off, strict=True)]),
        kinds=[k for p in parts for k in p.kinds],
        records=[r for p in parts for r in p.records],
        psi=np.concatenate([p.psi for p in parts]).astype(np.float32),
    )


def load_examples(root: str, width: int, height: int, balanced: bool = True, limit: int | None = None,
                  seed: int = 0) -> Examples:
    """Load a dataset folder (or several, comma-separated: their examples side by side): the balanced index
    (or every example) with decoded start frames; ``limit`` applies per folder."""
    folders = data_folders(root)
    if len(folders) > 1:
        return merge_examples([load_examples(f, width, height, balanced, limit, seed) for f in folders])
    root = folders[0]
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


# ------------------------------------------------------------------------------- mirror augmentation
#: ψ of the left-right mirrored motion: with M = diag(−1, 1, 1) in the camera frame (x right, y down, z forward),
#: T' = M·T·M negates t_x, the y and z rows of the first rotation column and the x row of the second.
MIRROR_PSI_SIGN = np.array([-1, 1, 1, 1, -1, -1, -1, 1, 1], dtype=np.float32)
_SIDE = re.compile(r"\b(left|right)\b", re.IGNORECASE)


def mirror_text(text: str) -> str:
    """Swap the words "left" and "right" (case kept): the intent or caption of the mirrored image."""

    def swap(m: re.Match) -> str:
        w = m.group(0)
        new = "right" if w.lower() == "left" else "left"
        return new.capitalize() if w[0].isupper() else new

    return _SIDE.sub(swap, text)


def mirror_examples(images: np.ndarray, psi_rows: np.ndarray, texts: list, flip: np.ndarray):
    """Rows ``flip`` of a batch mirrored left-right: the image flipped, ψ mirrored, left/right swapped in the
    intent and the caption. Returns new (images, ψ, texts); the inputs are not modified."""
    images, psi_rows, texts = images.copy(), psi_rows.copy(), list(texts)
    images[flip] = images[flip][:, :, ::-1]
    psi_rows[flip] = psi_rows[flip] * MIRROR_PSI_SIGN
    for i in np.flatnonzero(flip):
        intent, caption, anchor = texts[i]
        texts[i] = (mirror_text(intent), mirror_text(caption), anchor)
    return images, psi_rows, texts


def mirror_grounding(g: dict[str, np.ndarray], grid: tuple[int, int], flip: np.ndarray) -> dict[str, np.ndarray]:
    """The grounding targets of mirrored rows: the pointer grid's columns reversed, the bearing's sine negated."""
    gh, gw = grid
    g = {k: v.copy() for k, v in g.items()}
    P = gh * gw
    p = g["ptr_target"]
    p[flip, :P] = p[flip, :P].reshape(-1, gh, gw)[:, :, ::-1].reshape(-1, P)
    g["dir_target"][flip, 0] *= -1.0
    return g


def add_grounding(model, batch: dict, ex: Examples, b, texts, flip: np.ndarray | None = None) -> dict:
    """Add the grounding targets of rows ``b`` (with their chosen ``texts``) to ``batch`` when the model's
    backbone has a target pointer (a no-op otherwise); rows ``flip`` get mirrored targets."""
    import torch

    cfg = getattr(model.backbone, "config", None)
    if cfg is None or not getattr(cfg, "pointer", False):
        return batch
    g = ex.grounding([(int(e), t[2]) for e, t in zip(b, texts, strict=True)], cfg.grid)
    if flip is not None and flip.any():
        g = mirror_grounding(g, cfg.grid, flip)
    batch.update({k: torch.from_numpy(v) for k, v in g.items()})
    return batch


def vocabulary_texts(ex: Examples) -> list[str]:
    """Every training intent and caption (the word vocabulary; held-out phrasings are not included)."""
    out = []
    for r in {int(p) for p in ex.pair_of}:
        lab = ex.records[r]["label"]
        out.append(lab["caption_short"])
        out += [i["text"] for i in lab["intentions"]]
        out += [m["caption"] for m in ex.records[r].get("intent_meta") or ()]
    return out


def _resample_grid(g: np.ndarray, gh: int, gw: int) -> np.ndarray:
    """Area-resample a (h, w) coverage grid to (gh, gw)."""
    import torch
    import torch.nn.functional as F

    t = torch.from_numpy(g)[None, None]
    return F.interpolate(t, size=(gh, gw), mode="area" if gh <= g.shape[0] else "bilinear").numpy()[0, 0]
