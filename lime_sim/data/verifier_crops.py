"""Training crops for the category verifier (:mod:`lime_sim.policy.verifier`): views rendered in generated apartments,
pixels on them, crops round the pixels and the categories at their centres from the renderer's segmentation (the
training side reads ground truth, as LIME's privileged labeller does)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from lime_sim.policy.verifier import CATEGORIES, centre_labels, crops, quantise


def category_words() -> dict[str, list[str]]:
    """Every verifier category's names: the asset library's category, its display name and synonyms."""
    from lime_sim.language.intents import target_words

    return {c: list(dict.fromkeys(target_words(c))) for c in CATEGORIES}


def _views(scene: Any, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """``n`` camera poses in ``scene``: on free floor (0.3 m from anything), eye 1.0–1.7 m; half looking at an object
    from 0.5–4 m, half in a random direction, 0–35° down."""
    from lime_sim.geometry.se3 import look_at

    occ = scene.occupancy()
    cells = occ.free_cells()
    xy_all = occ.cell_centers(cells)
    ok = occ.clearance(xy_all) > 0.3
    xy_all = xy_all[ok]
    objs = list(scene.objects)
    out: list[np.ndarray] = []
    tries = 0
    while len(out) < n and tries < 50 * n and len(xy_all):
        tries += 1
        z = float(rng.uniform(1.0, 1.7))
        if objs and rng.random() < 0.5:
            o = objs[int(rng.integers(len(objs)))]
            c = np.asarray(o.center, dtype=np.float64)
            d = np.linalg.norm(xy_all - c[:2], axis=1)
            near = np.nonzero((d > 0.5) & (d < 4.0))[0]
            if not len(near):
                continue
            xy = xy_all[int(rng.choice(near))]
            aim = c + rng.normal(0, 0.1, 3)
            out.append(look_at([xy[0], xy[1], z], aim))
        else:
            xy = xy_all[int(rng.integers(len(xy_all)))]
            yaw = rng.uniform(-np.pi, np.pi)
            pitch = np.radians(rng.uniform(0, 35))
            aim = np.array([xy[0] + np.cos(yaw) * np.cos(pitch), xy[1] + np.sin(yaw) * np.cos(pitch), z - np.sin(pitch)])
            out.append(look_at([xy[0], xy[1], z], aim))
    return out


def mine_crops(split: str = "train", scenes: int = 100, offset: int = 0, views: int = 12, pixels: int = 12,
               seed: int = 0, presets: tuple[str, ...] = ("apartment", "apartment-varied"), side: int = 40, centre_px: int = 12, progress: bool = True,
               backend: Any = None) -> dict[str, np.ndarray]:
    """Crops and labels from ``scenes`` generated scenes of ``split`` (module docstring): ``{"x": (N, 2, 4, side,
    side) uint8 (:func:`quantise`), "y": (N, C) uint8, "scene_seed": (N,) int32}``."""
    from lime_sim.embodiment.base import default_camera
    from lime_sim.world.backend import make_backend
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.splits import split_seeds

    intr = default_camera()
    be = backend if backend is not None else make_backend("pybullet")
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    ss: list[int] = []
    seeds = split_seeds(split, scenes, offset)
    it: Any = seeds
    if progress:
        from tqdm import tqdm

        it = tqdm(seeds, desc="verifier mine", unit="scene")
    for n_done, s in enumerate(it):
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(s), 0x7E21F]))
        scene = load_scene(presets[n_done % len(presets)], s)
        be.load_scene(scene)
        cat_of = {int(i.id): i.category for i in scene.instances if i.category in CATEGORIES}
        for T in _views(scene, rng, views):
            fr = be.render(intr, T)
            seg = np.asarray(fr.seg)
            valid = np.isfinite(fr.depth) & (fr.depth > 0)
            obj = np.isin(seg, list(cat_of)) & valid
            r = max(2, round(centre_px * intr.width / 640))
            for k in range(pixels):
                pool = obj if (k % 2 == 0 and obj.any()) else valid
                yy, xx = np.nonzero(pool)
                if not len(yy):
                    continue
                j = int(rng.integers(len(yy)))
                x, y = int(xx[j]), int(yy[j])
                c = crops(fr.rgb, fr.depth, intr.fx, x, y, side)
                if c is None:
                    continue
                xs.append(quantise(c))
                ys.append(centre_labels(seg, cat_of, x, y, r).astype(np.uint8))
                ss.append(int(s))
    if backend is None:
        be.close()
    if not xs:
        raise ValueError(f"verifier mine: no crops from {scenes} {split} scenes")
    return {"x": np.stack(xs), "y": np.stack(ys), "scene_seed": np.asarray(ss, dtype=np.int32)}


def save_crops(data: dict[str, np.ndarray], path: str | Path, meta: dict) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.npz")  # not a part until it is whole
    arrays: dict[str, Any] = {**data, "meta": np.asarray(json.dumps(meta))}
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)


def mine_parts(out: str | Path, split: str, scenes: int, offset: int = 0, part: int = 25, progress: bool = True,
               **kw: Any) -> Path:
    """:func:`mine_crops` in parts of ``part`` scenes, each written as ``out/part-NNNN.npz`` when done; parts already
    there are kept (an interrupted run resumes where it stopped). Returns ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"split": split, "scenes": scenes, "offset": offset, "part": part, **{k: v for k, v in kw.items()}}
    mf = out / "meta.json"
    if mf.is_file():
        old = json.loads(mf.read_text())
        if old != json.loads(json.dumps(meta)):
            raise ValueError(f"{out} holds crops mined with other settings ({old}); use another --out")
    else:
        mf.write_text(json.dumps(meta, indent=1))
    starts = list(range(0, scenes, part))
    it: Any = starts
    if progress:
        from tqdm import tqdm

        it = tqdm(starts, desc=f"verifier mine ({split})", unit="part")
    for a in it:
        f = out / f"part-{a // part:04d}.npz"
        if f.is_file():
            continue
        d = mine_crops(split, min(part, scenes - a), offset + a, progress=False, **kw)
        save_crops(d, f, {**meta, "first": a})
    return out


def load_crops(path: str | Path) -> dict[str, np.ndarray]:
    """Crops mined by :func:`mine_parts` (a folder of parts) or :func:`save_crops` (one file)."""
    path = Path(path)
    files = sorted(path.glob("part-*.npz")) if path.is_dir() else [path]
    if not files or not all(f.is_file() for f in files):
        raise FileNotFoundError(f"no crops at {path} (lime-sim verifier mine writes them)")
    xs, ys = [], []
    for f in files:
        with np.load(f) as z:
            xs.append(z["x"])
            ys.append(z["y"])
    out = {"x": np.concatenate(xs), "y": np.concatenate(ys)}
    if out["x"].ndim != 5 or out["y"].shape != (len(out["x"]), len(CATEGORIES)):
        raise ValueError(f"{path}: crops of shape {out['x'].shape} / labels {out['y'].shape} are not the verifier's")
    return out


