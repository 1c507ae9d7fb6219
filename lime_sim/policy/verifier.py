"""The category verifier: is the thing at a pixel of the robot's own view an object of the named category?

LIME's target pointer sometimes sees the named object where there is none — most often another object of the named
colour ("the black chair" at a black tv stand), and navigation's own stop then ends the episode there. The
verifier is a second, independent look: a small convolutional network that sees two square crops of the robot's RGB
and depth image around a pixel (the pointed one) and says, for every category of the asset library, whether an
object of that category lies at the crop's centre.

* **Input** (:func:`crops`): two crops centred at the pixel, ``CROP_M`` metres across at the depth there (0.5 m and
  1.6 m: a mug and a sofa), each resized to ``side`` × ``side`` pixels with four channels — RGB and the depth relative
  to the centre's, in units of the crop's width, clipped to ±1. A crop's metric size makes an object's size a cue
  (a toy brick is not a chair however alike its colour).
* **Output**: one independent probability per category (:data:`CATEGORIES`, a sigmoid each): whether an object of
  that category covers at least ``CENTRE_MIN`` of the crops' centre window (the pixels within ``centre_px`` of the
  pixel). Walls, floors and ceilings are no category: at a wall every probability is low.
* **Training data** (:func:`lime_sim.data.verifier_crops.mine_crops`, ``lime-sim verifier mine``): views rendered in generated apartments from the
  given split (eye 1.0–1.7 m, looking at an object from 0.5–4 m half of the time, anywhere the other half), and pixels
  on those views (half on objects, half anywhere); the labels come from the renderer's instance segmentation, as the
  privileged labeller's do for LIME. Training (:func:`train_verifier`, ``lime-sim verifier train``) is binary
  cross-entropy per category.

At run time (:meth:`CategoryVerifier.prob`) it reads the robot's own RGB and depth image, the pixel (the policy's
pointer) and the intent's words, which name the category (:func:`named_categories`, with the category names and
synonyms the checkpoint was trained with): never a segmentation, a box or a pose. The shipped weights lie in ``lime_sim/checkpoints/verifier`` (made by ``recipes/verifier.yaml``).
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: the categories the verifier knows: the asset library's object categories (walls, floors and ceilings are none)
CATEGORIES: tuple[str, ...] = ('apple', 'armchair', 'bed', 'book', 'bottle', 'bowl', 'box', 'bunny', 'cabinet', 'chair',
                               'coffee table', 'counter', 'desk', 'dining table', 'floor lamp', 'fridge', 'laptop', 'mug',
                               'orange', 'oven', 'plant', 'remote', 'rubber duck', 'scanned mug', 'shelf', 'small plant',
                               'soccer ball', 'sofa', 'teddy bear', 'toy brick', 'tv', 'tv stand', 'vase')
#: the two crops' widths (m) at the pixel's depth
CROP_M: tuple[float, float] = (0.5, 1.6)
#: a category counts as at the centre when its pixels cover at least this fraction of the centre window
CENTRE_MIN = 0.2
#: where the shipped weights lie
SHIPPED = Path(__file__).resolve().parent.parent / "checkpoints" / "verifier"


def named_categories(intent: str, words: dict[str, list[str]]) -> list[str]:
    """The categories the intent names, from its words alone: those with the longest of ``words`` (category → its
    names and synonyms) in it, as whole words ("the small plant" is a small plant, not a plant; "the mug" is a mug or
    a scanned mug); empty when it names none."""
    text = " " + re.sub(r"[^a-z0-9]+", " ", intent.lower()) + " "
    best, cats = 0, []
    for cat, names in words.items():
        n = max((len(w) for w in (re.sub(r"[^a-z0-9]+", " ", x.lower()).strip() for x in names)
                 if w and f" {w} " in text), default=0)
        if n and n > best:
            best, cats = n, [cat]
        elif n and n == best:
            cats.append(cat)
    return cats


def _pixel_depth(depth: np.ndarray, x: int, y: int, r: int = 4) -> float:
    d = np.asarray(depth, dtype=np.float64)[max(0, y - r): y + r + 1, max(0, x - r): x + r + 1]
    d = d[np.isfinite(d) & (d > 0)]
    return float(np.median(d)) if d.size else float("nan")


def crops(rgb: np.ndarray, depth: np.ndarray, fx: float, x: int, y: int, side: int = 40) -> np.ndarray | None:
    """The verifier's input at pixel ``(x, y)``: (2, 4, side, side) float32 (module docstring); None without a depth
    return near the pixel."""
    import cv2

    d0 = _pixel_depth(depth, x, y)
    if not np.isfinite(d0):
        return None
    out = np.zeros((len(CROP_M), 4, side, side), dtype=np.float32)
    dep = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    for k, m in enumerate(CROP_M):
        half = max(4.0, 0.5 * fx * m / d0)
        # an affine warp of the square [x - half, x + half] onto the crop: the image's outside reads as zero
        s = side / (2 * half)
        A = np.array([[s, 0, side / 2 - s * x], [0, s, side / 2 - s * y]], dtype=np.float64)
        c = cv2.warpAffine(rgb, A, (side, side), flags=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        dz = cv2.warpAffine(dep, A, (side, side), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        out[k, :3] = c.transpose(2, 0, 1).astype(np.float32) / 255.0
        rel = np.where(dz > 0, np.clip((dz - d0) / m, -1.0, 1.0), 1.0)  # no return: far
        out[k, 3] = rel
    return out


def quantise(c: np.ndarray) -> np.ndarray:
    """A crop pair as stored (uint8): RGB × 255, relative depth (−1…1) → 0…255."""
    q = np.empty(c.shape, dtype=np.uint8)
    q[:, :3] = np.clip(np.round(c[:, :3] * 255.0), 0, 255)
    q[:, 3] = np.clip(np.round((c[:, 3] + 1.0) * 127.5), 0, 255)
    return q


def dequantise(q: np.ndarray) -> np.ndarray:
    """Stored crops (uint8, (..., 4, S, S)) back to the network's input (float32)."""
    x = q.astype(np.float32)
    x[..., :3, :, :] /= 255.0
    x[..., 3, :, :] = x[..., 3, :, :] / 127.5 - 1.0
    return x


def centre_labels(seg: np.ndarray, cat_of: dict[int, str], x: int, y: int, r: int) -> np.ndarray:
    """(len(CATEGORIES),) 0/1: the categories whose pixels cover at least :data:`CENTRE_MIN` of the window of radius
    ``r`` pixels round ``(x, y)`` (the training label, from the renderer's segmentation)."""
    win = seg[max(0, y - r): y + r + 1, max(0, x - r): x + r + 1].ravel()
    lab = np.zeros(len(CATEGORIES), dtype=np.float32)
    if not win.size:
        return lab
    ids, n = np.unique(win, return_counts=True)
    cover: dict[str, int] = {}
    for i, c in zip(ids.tolist(), n.tolist(), strict=True):
        cat = cat_of.get(int(i))
        if cat is not None:
            cover[cat] = cover.get(cat, 0) + c
    for cat, c in cover.items():
        if c >= CENTRE_MIN * win.size:
            lab[CATEGORIES.index(cat)] = 1.0
    return lab


# ------------------------------------------------------------------------------------------------ the network
def _net(width: int = 32) -> Any:
    import torch
    from torch import nn

    class VerifierNet(nn.Module):
        """A shared convolutional trunk over each crop (a strided first layer, then three 3 × 3 layers, two of them
        pooled), the two crops' features joined, one logit per category."""

        def __init__(self) -> None:
            super().__init__()
            w = width

            def conv(i: int, o: int, stride: int = 1) -> list[nn.Module]:
                return [nn.Conv2d(i, o, 3, stride=stride, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True)]

            self.trunk = nn.Sequential(*conv(4, w, 2), *conv(w, 2 * w), nn.MaxPool2d(2), *conv(2 * w, 4 * w),
                                       nn.MaxPool2d(2), *conv(4 * w, 4 * w), nn.AdaptiveAvgPool2d(1), nn.Flatten())
            self.head = nn.Sequential(nn.Linear(len(CROP_M) * 4 * w, 128), nn.ReLU(inplace=True), nn.Dropout(0.2),
                                      nn.Linear(128, len(CATEGORIES)))

        def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, 2, 4, S, S) → (B, C) logits
            B, K = x.shape[:2]
            f = self.trunk(x.reshape(B * K, *x.shape[2:])).reshape(B, -1)
            return self.head(f)

    return VerifierNet()


@dataclass
class VerifierConfig:
    side: int = 40
    width: int = 16
    centre_px: int = 12  # the centre window's radius at 640 px wide, scaled with the image width
    categories: tuple[str, ...] = CATEGORIES
    crop_m: tuple[float, float] = CROP_M


class CategoryVerifier:
    """The trained verifier (module docstring): :meth:`intent_prob` of what the intent names at the pointer."""

    def __init__(self, path: str | Path = SHIPPED) -> None:
        import torch
        from safetensors.torch import load_file

        path = Path(path)
        if not (path / "config.json").is_file() or not (path / "model.safetensors").is_file():
            raise FileNotFoundError(f"no category verifier at {path}: it needs config.json and model.safetensors "
                                    "(lime-sim verifier train writes them)")
        raw = json.loads((path / "config.json").read_text())
        kw: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in raw["config"].items()}
        cfg = VerifierConfig(**kw)
        if tuple(cfg.categories) != CATEGORIES or tuple(cfg.crop_m) != CROP_M:
            raise ValueError(f"{path}: the verifier was trained for other categories or crops than this version's")
        self.config, self.path = cfg, path
        #: category → the words that name it (the asset library's names and synonyms when it was trained)
        self.words: dict[str, list[str]] = {c: list(raw.get("words", {}).get(c, [c])) for c in CATEGORIES}
        self.net = _net(cfg.width)
        self.net.load_state_dict(load_file(str(path / "model.safetensors")))
        self.net.eval()
        self._torch = torch

    def named_categories(self, intent: str) -> list[str]:
        """The categories ``intent`` names (:func:`named_categories` with the verifier's words)."""
        return named_categories(intent, self.words)

    def intent_prob(self, rgb: np.ndarray, depth: np.ndarray, fx: float, u: float, v: float, intent: str) -> float | None:
        """The probability that the pointer ``(u, v)`` shows an object the intent names (the most probable of the
        categories it may mean); None when it names none or there is no depth at the pointer."""
        from lime_sim.geometry.camera import pointer_pixel

        cats = self.named_categories(intent)
        if not cats:
            return None
        x, y = pointer_pixel(np.shape(depth), u, v)
        p = self.probs(rgb, depth, fx, x, y)
        return None if p is None else float(max(p[CATEGORIES.index(c)] for c in cats))

    def probs(self, rgb: np.ndarray, depth: np.ndarray, fx: float, x: int, y: int) -> np.ndarray | None:
        """Every category's probability at pixel ``(x, y)`` (in :data:`CATEGORIES` order); None without depth there."""
        c = crops(rgb, depth, fx, x, y, self.config.side)
        if c is None:
            return None
        with self._torch.no_grad():
            z = self.net(self._torch.from_numpy(c[None]))
        return self._torch.sigmoid(z)[0].numpy().astype(np.float64)


_LOADED: dict[str, CategoryVerifier] = {}


def shipped_verifier(path: str | Path = SHIPPED) -> CategoryVerifier:
    """The verifier at ``path`` (the shipped one by default), loaded once per process."""
    key = str(Path(path).resolve())
    if key not in _LOADED:
        _LOADED[key] = CategoryVerifier(path)
    return _LOADED[key]


# ------------------------------------------------------------------------------------------------ training
def evaluate(net: Any, x: np.ndarray, y: np.ndarray, batch: int = 256) -> dict:
    """Per-crop metrics on (x, y): for the crops with one category at the centre, the top-1 accuracy; over every
    (crop, category) pair, the rate of probabilities ≥ 0.5 among the positives (hits) and the negatives (false
    alarms); and how many crops with no category at the centre raise any above 0.5."""
    import torch

    net.eval()
    ps = []
    with torch.no_grad():
        for i in range(0, len(x), batch):
            ps.append(torch.sigmoid(net(torch.from_numpy(dequantise(x[i: i + batch])))).numpy())
    p = np.concatenate(ps)
    yb = y.astype(bool)
    one = yb.sum(axis=1) == 1
    top1 = float((p[one].argmax(axis=1) == yb[one].argmax(axis=1)).mean()) if one.any() else float("nan")
    return {"crops": len(x), "with_one_category": int(one.sum()), "top1": round(top1, 4),
            "hit_rate@0.5": round(float((p[yb] >= 0.5).mean()), 4) if yb.any() else None,
            "false_alarm_rate@0.5": round(float((p[~yb] >= 0.5).mean()), 4),
            "none_crops_any_alarm@0.5": round(float((p[~yb.any(axis=1)] >= 0.5).any(axis=1).mean()), 4)
            if (~yb.any(axis=1)).any() else None}


def train_verifier(train: dict[str, np.ndarray], val: dict[str, np.ndarray] | None, out: str | Path, epochs: int = 12,
                   batch: int = 128, lr: float = 2e-3, seed: int = 0, threads: int | None = None,
                   config: VerifierConfig | None = None, progress: bool = True,
                   words: dict[str, list[str]] | None = None) -> dict:
    """Train the verifier on mined crops and write ``out/model.safetensors``, ``out/config.json`` (with the
    training's metrics and ``words``, the names of every category the intent may use) — the checkpoint
    :class:`CategoryVerifier` loads."""
    import torch
    from safetensors.torch import save_file

    cfg = config or VerifierConfig(side=int(train["x"].shape[-1]))
    if threads:
        torch.set_num_threads(int(threads))
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = _net(cfg.width)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    n = len(train["x"])
    steps = epochs * max(1, n // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    pos = train["y"].mean(axis=0)
    pos_weight = torch.from_numpy(np.clip((1 - pos) / np.maximum(pos, 1e-3), 1.0, 20.0).astype(np.float32))
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=pos_weight)
    t0 = time.perf_counter()
    it: Any = range(epochs)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="verifier train", unit="epoch")
    history = []
    for ep in it:
        net.train()
        order = rng.permutation(n)
        tot = 0.0
        for i in range(0, n - batch + 1, batch):
            idx = order[i: i + batch]
            xb = torch.from_numpy(dequantise(train["x"][idx]))
            if rng.random() < 0.5:  # mirrored left-right: a category does not change
                xb = torch.flip(xb, dims=[-1])
            xb[:, :, :3] *= torch.from_numpy(rng.uniform(0.85, 1.15, (len(idx), 1, 1, 1, 1)).astype(np.float32))
            yb = torch.from_numpy(train["y"][idx].astype(np.float32))
            loss = loss_fn(net(xb), yb)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            tot += float(loss.detach()) * len(idx)
        row: dict[str, Any] = {"epoch": ep + 1, "train_loss": round(tot / max(1, n), 5)}
        if val is not None:
            row["val"] = evaluate(net, val["x"], val["y"])
        history.append(row)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    net.eval()
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(out / "model.safetensors"))
    info = {"config": {**asdict(cfg), "categories": list(cfg.categories), "crop_m": list(cfg.crop_m)},
            "train_crops": int(n), "val_crops": len(val["x"]) if val is not None else 0, "epochs": epochs,
            "batch": batch, "lr": lr, "seed": seed, "seconds": round(time.perf_counter() - t0, 1), "history": history,
            "val": history[-1].get("val") if history else None,
            "words": {c: list((words or {}).get(c, [c])) for c in CATEGORIES}}
    (out / "config.json").write_text(json.dumps(info, indent=1))
    return info
