"""Generating the benchmark set: deterministic examples on held-out scenes, saved as versioned JSON.

Three families with the paper's proportions (152 target-approaching, 142 exploration, 131
perspective-shift). Each start–reference pair carries one or two intents phrased from the templates
the data engine keeps out of training (``lime_sim.language.intents.HELDOUT_TEMPLATES``), so the
benchmark tests understanding of the intent rather than recall of training phrasings. Scenes come
from the ``bench`` seed split, disjoint from training and validation.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose, look_at
from lime_sim.language.intents import Referent, make_intents
from lime_sim.policy.base import MAX_INTENT_CHARS
from lime_sim.registry import did_you_mean
from lime_sim.tasks.benchmark.judges import (
    aabb_distance,
    adaptive_threshold,
    clearance_ok,
    perspective_ok,
    visibility,
)
from lime_sim.tasks.components import check_intent_template
from lime_sim.tasks.config import MAX_CAMERA_SIDE
from lime_sim.world.generator import PRESETS
from lime_sim.world.splits import SPLITS

if TYPE_CHECKING:
    from lime_sim.world.backend import Frame
    from lime_sim.world.scene import Instance, Scene

VERSION = "lime-bench-v2"
FAMILIES = ("target_approaching", "exploration", "perspective_shift")
QUOTAS = {"target_approaching": 152, "exploration": 142, "perspective_shift": 131}
W, H = 640, 360
#: Phrasings for "look at X from above": not in any training template (held out by construction).
ABOVE_TEMPLATES = ("look down at {obj} from above", "view {obj} from overhead", "get a bird's-eye view of {obj}")
UNDER_CATS = ("dining table", "coffee table", "desk")
ABOVE_CATS = ("dining table", "coffee table", "desk", "bed", "counter", "cabinet", "tv stand")
FREE_CATS = ("armchair", "plant", "floor lamp", "chair", "dining table", "coffee table")
P10_P90_DEFAULT = (0.2, 2.0)


@dataclass
class GenContext:
    """What generating one scene's benchmark items works with: the scene, its backend, the generator and its seed
    (the grounding probes build one too, to draw their start positions the benchmark's way)."""

    scene: Any
    backend: Any
    rng: np.random.Generator
    seed: int


def _render(ctx: GenContext, intr: Intrinsics, T: np.ndarray) -> Frame:
    return ctx.backend.render(intr, T)


def start_positions(ctx: GenContext, n: int) -> list[np.ndarray]:
    """``n`` camera start positions drawn from the scene's free cells (the benchmark's starts)."""
    occ = ctx.scene.occupancy()
    cells = occ.free_cells()
    d = occ.distance[cells[:, 1], cells[:, 0]]
    ok = cells[d > 0.5]
    if len(ok) == 0:
        return []
    xy = occ.cell_centers(ok[ctx.rng.choice(len(ok), size=min(n, len(ok)), replace=False)])
    return [np.array([x, y, float(ctx.rng.uniform(1.4, 1.8))]) for x, y in xy]


def _ref_name(scene: Scene, inst: Instance) -> Referent:
    rel = None
    if inst.parent is not None:
        rel = f"on the {scene.by_name(inst.parent).category}"
    return Referent(inst.name, inst.category, inst.color, rel)


def _pose_json(T: np.ndarray) -> list[list[float]]:
    return [[round(float(v), 6) for v in row] for row in T]


def _unambiguous(ctx: GenContext, ref: Referent, text: str) -> bool:
    """A phrase names its object unambiguously: with colour or relation when the category repeats."""
    from lime_sim.language.intents import target_words

    words = target_words(ref.category)
    same = [o for o in ctx.scene.objects if o.category == ref.category or o.category in words]
    if len(same) <= 1:
        return True
    same_colour = [o for o in same if o.color == ref.color]
    if ref.color in text and len(same_colour) == 1:
        return True
    return bool(ref.relation and ref.relation in text and ref.color in text)


def _intents(ctx: GenContext, kind: str, situation: str, ref: Referent | None, n: int, templates: tuple[str, ...] | None = None) -> list[str]:
    out: list[str] = []
    for _ in range(12):
        if templates is not None:
            order = ctx.rng.permutation(len(templates))[:n]
            cand = [templates[int(k)].format(obj=ref.phrase(ctx.rng)) for k in order]  # type: ignore[union-attr]
        else:
            cand = make_intents(kind, situation, ctx.rng, n, ref=ref, heldout=True)
        for t in cand:
            if (ref is None or _unambiguous(ctx, ref, t)) and t not in out:
                out.append(t)
        if len(out) >= n:
            break
    return out[:n]


def _standoff_pose(ctx: GenContext, inst: Instance, from_xy: np.ndarray, dist: float, height: float | None = None) -> np.ndarray:
    lo, hi = inst.aabb
    c = (lo + hi) / 2
    d = from_xy - c[:2]
    n = np.linalg.norm(d)
    d = d / n if n > 1e-6 else np.array([1.0, 0.0])
    half = float(np.abs(d) @ ((hi - lo)[:2] / 2))
    p = c[:2] + d * (half + dist)
    z = height if height is not None else float(np.clip(hi[2] + 0.45, 1.0, 1.7))
    return look_at([p[0], p[1], z], c)


def _valid_camera(ctx: GenContext, T: np.ndarray) -> bool:
    return ctx.scene.room_of(T[:3, 3]) is not None and clearance_ok(ctx.scene, T) and 0.2 < T[2, 3] < ctx.scene.wall_height - 0.2


def _views(ctx: GenContext, pos: np.ndarray, intr: Intrinsics) -> Iterator[tuple[np.ndarray, Frame]]:
    for yaw in ctx.rng.permutation(np.linspace(-np.pi, np.pi, 8, endpoint=False)):
        T = camera_pose(pos, yaw=float(yaw + ctx.rng.uniform(-0.2, 0.2)), pitch=float(ctx.rng.uniform(-0.35, -0.05)))
        yield T, _render(ctx, intr, T)


def _example(ctx: GenContext, family: str, kind: str, pair_id: str, T0: np.ndarray, intr: Intrinsics, intents: list[str],
             intent_kind: str, Tref: np.ndarray, inst: Instance, predicate: dict[str, Any]) -> list[dict]:
    out: list[dict] = []
    for k, text in enumerate(intents):
        out.append({
            "id": f"{pair_id}-{k}", "pair_id": pair_id, "family": family, "intent": text, "intent_kind": intent_kind,
            "scene": {"preset": "apartment", "seed": ctx.seed},
            "start": {"T_world_cam": _pose_json(T0), "intrinsics": intr.to_dict()},
            "reference": {"T_world_cam": _pose_json(Tref)},
            "target": {"instance_id": inst.id, "name": inst.name, "category": inst.category,
                       "aabb": [[round(float(v), 5) for v in inst.aabb[0]], [round(float(v), 5) for v in inst.aabb[1]]],
                       "max_side": round(float((inst.aabb[1] - inst.aabb[0]).max()), 5)},
            "predicate": predicate, "template_heldout": True, "kind": kind,
        })
    return out


def _approach(ctx: GenContext, T0: np.ndarray, f0: Frame, intr: Intrinsics, inst: Instance, pair_id: str,
              n_int: int) -> list[dict]:
    vis0 = visibility(inst, f0.seg, f0.depth, intr, T0)
    d0 = aabb_distance(T0[:3, 3], inst.aabb)
    if vis0.visible_px < 150 or not (1.8 <= d0 <= 6.0):
        return []
    for dist in (0.55, 0.45, 0.7):
        Tref = _standoff_pose(ctx, inst, T0[:3, 3][:2], dist)
        if not _valid_camera(ctx, Tref):
            continue
        f = _render(ctx, intr, Tref)
        if visibility(inst, f.seg, f.depth, intr, Tref).recognisable and aabb_distance(Tref[:3, 3], inst.aabb) < 0.8:
            ref = _ref_name(ctx.scene, inst)
            intents = _intents(ctx, "navigate", "object", ref, n_int)
            return _example(ctx, "target_approaching", "approach", pair_id, T0, intr, intents, "navigate", Tref, inst,
                            {"type": "approach", "start_distance": round(d0, 4)})
    return []


def _explore(ctx: GenContext, T0: np.ndarray, f0: Frame, intr: Intrinsics, inst: Instance, pair_id: str,
             n_int: int) -> list[dict]:
    if (f0.seg == inst.id).any():
        return []
    c = inst.center
    best = None
    for _ in range(10):
        a = ctx.rng.uniform(-np.pi, np.pi)
        r = ctx.rng.uniform(0.9, 2.0) + float((inst.aabb[1] - inst.aabb[0])[:2].max()) / 2
        p = np.array([c[0] + r * np.cos(a), c[1] + r * np.sin(a), ctx.rng.uniform(1.2, 1.7)])
        Tref = look_at(p, c)
        if not _valid_camera(ctx, Tref):
            continue
        f = _render(ctx, intr, Tref)
        if visibility(inst, f.seg, f.depth, intr, Tref).recognisable:
            dd = np.linalg.norm(p - T0[:3, 3])
            if best is None or dd < best[0]:
                best = (dd, Tref)
    if best is None:
        return []
    ref = _ref_name(ctx.scene, inst)
    intents = _intents(ctx, "find", "object", ref, n_int)
    return _example(ctx, "exploration", "evidence", pair_id, T0, intr, intents, "find", best[1], inst,
                    {"type": "evidence_visible"})


def _perspective(ctx: GenContext, T0: np.ndarray, f0: Frame, intr: Intrinsics, inst: Instance, pair_id: str,
                 n_int: int) -> list[dict]:
    vis0 = visibility(inst, f0.seg, f0.depth, intr, T0)
    if vis0.visible_px < 300:
        return []
    cat = inst.category
    kinds = []
    if cat in UNDER_CATS:
        kinds.append("under")
    if cat in ABOVE_CATS:
        kinds.append("above")
    if cat in FREE_CATS and inst.placement == "floor":
        kinds += ["behind", "other_side"]
    if aabb_distance(T0[:3, 3], inst.aabb) > 1.6:
        kinds.append("closer")
    if not kinds:
        return []
    if len(kinds) > 1 and "closer" in kinds and ctx.rng.random() < 0.75:
        kinds.remove("closer")  # keep "closer" from dominating the family
    kind = str(ctx.rng.choice(kinds))
    lo, hi = inst.aabb
    c = (lo + hi) / 2
    To = inst.T_world_obj
    for _ in range(8):
        if kind == "under":
            side = To[:3, :3] @ np.array([np.cos(a := ctx.rng.uniform(-np.pi, np.pi)), np.sin(a), 0.0])
            half = float(np.abs(side[:2]) @ ((hi - lo)[:2] / 2))
            p = c + side * (half + ctx.rng.uniform(0.6, 1.2))
            p[2] = ctx.rng.uniform(0.25, max(0.3, hi[2] - 0.2))
            region = np.array([c[0], c[1], lo[2] + 0.5 * (hi[2] - lo[2])])
            Tref = look_at(p, region)
        elif kind == "above":
            off = ctx.rng.uniform(-np.pi, np.pi)
            p = c + np.array([np.cos(off), np.sin(off), 0.0]) * ctx.rng.uniform(0.2, 0.6)
            p[2] = min(hi[2] + ctx.rng.uniform(0.7, 1.1), ctx.scene.wall_height - 0.3)
            Tref = look_at(p, c)
        elif kind == "behind":
            back = -To[:3, 0]
            back[2] = 0
            back /= np.linalg.norm(back)
            lat = np.cross([0, 0, 1.0], back) * ctx.rng.uniform(-0.4, 0.4)
            p = c + back * (float((hi - lo)[:2].max()) / 2 + ctx.rng.uniform(0.6, 1.3)) + lat
            p[2] = ctx.rng.uniform(1.0, 1.6)
            Tref = look_at(p, c)
        elif kind == "other_side":
            s = c[:2] - T0[:3, 3][:2]
            s /= np.linalg.norm(s)
            Tref = _standoff_pose(ctx, inst, c[:2] + s * 3.0, ctx.rng.uniform(0.7, 1.4), height=float(ctx.rng.uniform(1.2, 1.7)))
        else:  # closer
            Tref = _standoff_pose(ctx, inst, T0[:3, 3][:2], 0.5 * aabb_distance(T0[:3, 3], inst.aabb) * ctx.rng.uniform(0.3, 0.8))
        if not _valid_camera(ctx, Tref):
            continue
        f = _render(ctx, intr, Tref)
        v = visibility(inst, f.seg, f.depth, intr, Tref)
        if perspective_ok(kind, inst, Tref, T0, v, intr, f.seg, f.depth) and not perspective_ok(kind, inst, T0, T0, vis0, intr, f0.seg, f0.depth):
            ref = _ref_name(ctx.scene, inst)
            if kind == "above":
                intents, ik = _intents(ctx, "", "", ref, n_int, ABOVE_TEMPLATES), "inspect"
            else:
                situation = {"under": ("explore", "under"), "behind": ("explore", "behind"),
                             "other_side": ("inspect", "side"), "closer": ("inspect", "closer")}[kind]
                intents, ik = _intents(ctx, *situation, ref, n_int), situation[0]
            return _example(ctx, "perspective_shift", kind, pair_id, T0, intr, intents, ik, Tref, inst,
                            {"type": kind})
    return []


def generate_benchmark(n_scenes: int = 105, quotas: dict[str, int] | None = None, seed: int = 0, progress: bool = True,
                       max_scenes: int = 400, split: str = "bench", offset: int = 0) -> dict:
    """Generate the benchmark set (deterministic for a given ``seed``).

    ``split`` / ``offset``: where its scene seeds come from. The shipped lime-bench-v2 is ``bench`` from offset
    0; a set from ``val`` (e.g. offset 500, past the mined validation scenes) is for choosing settings without
    touching the benchmark's scenes. Any other split gets the version name ``lime-bench-v2-<split>``."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r} (known: {', '.join(SPLITS)})")
    if not 0 <= offset < len(SPLITS[split]):
        raise ValueError(f"offset {offset} is outside the {split} split ({len(SPLITS[split])} seeds)")
    from lime_sim.world.catalog import load_scene

    quotas = dict(quotas or QUOTAS)
    total = sum(quotas.values())
    counts = dict.fromkeys(FAMILIES, 0)
    examples: list[dict] = []
    be = _bench_backend()
    renderer = be.renderer
    seeds = list(SPLITS[split])[offset:]
    per_scene = total / n_scenes
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc="benchmark examples", unit="ex")
    used_scenes = 0
    for si, sseed in enumerate(seeds[:max_scenes]):
        if all(counts[f] >= quotas[f] for f in FAMILIES):
            break
        scene = load_scene("apartment", sseed)
        be.load_scene(scene)
        ctx = GenContext(scene, be, np.random.default_rng([seed, sseed]), sseed)
        budget = int(np.ceil(per_scene * (si + 1))) - len(examples)
        _scene_examples(ctx, budget, quotas, counts, examples, bar)
        used_scenes += 1
    if bar is not None:
        bar.close()
    be.close()
    # the adaptive approach threshold is defined over the benchmark's target-approaching targets
    sides = [e["target"]["max_side"] for e in examples if e["family"] == "target_approaching"]
    p10, p90 = (float(np.percentile(sides, 10)), float(np.percentile(sides, 90))) if sides else P10_P90_DEFAULT
    for example in examples:
        if example["family"] == "target_approaching":
            example["predicate"]["threshold"] = round(adaptive_threshold(example["target"]["max_side"], p10, p90), 4)
    quick = _quick_subset(examples, 10)
    body = {"version": VERSION if split == "bench" else f"{VERSION}-{split}", "generator_seed": seed,
            "scene_split": split, **({"scene_offset": offset} if offset else {}), "scene_preset": "apartment",
            "n_scenes": len({e["scene"]["seed"] for e in examples}), "scenes_tried": used_scenes,
            "renderer": renderer, "n_pairs": len({e["pair_id"] for e in examples}), "n_examples": len(examples), "counts": counts,
            "size_percentiles": {"p10": round(p10, 5), "p90": round(p90, 5)}, "quick_subset": quick,
            "examples": examples}
    body["sha256"] = benchmark_hash(body)
    return body


def _bench_backend() -> Any:
    """The generator's PyBullet backend. The judges read rendered depth and segmentation, so the renderer is part
    of the recipe: EGL (the shipped file was made with it), with a warning when only TinyRenderer can be had."""
    from lime_sim.world.backend import make_backend

    try:
        return make_backend("pybullet", renderer="egl")
    except RuntimeError as e:
        import warnings

        warnings.warn(f"benchmark generation falls back to TinyRenderer ({e}); examples may differ from the "
                      "shipped file, which was generated with EGL", stacklevel=3)
        return make_backend("pybullet", renderer="tiny")


def _scene_examples(ctx: GenContext, budget: int, quotas: dict[str, int], counts: dict[str, int],
                    examples: list[dict], bar: Any) -> None:
    """Up to ``budget`` examples from one scene (``examples`` and ``counts`` grow by them): from each start
    position and view in turn, one example of the family furthest behind its quota."""
    made = 0
    for pos in start_positions(ctx, 6):
        if made >= budget:
            break
        intr = Intrinsics.from_focal(W, H, float(ctx.rng.uniform(260, 350)))
        for T0, f0 in _views(ctx, pos, intr):
            if made >= budget:
                break
            need = [f for f in FAMILIES if counts[f] < quotas[f]]
            if not need:
                break
            fam = need[int(np.argmin([counts[f] / quotas[f] for f in need]))]
            ex = _view_example(ctx, fam, T0, f0, intr, quotas[fam] - counts[fam], examples)
            if ex:
                examples += ex
                counts[fam] += len(ex)
                made += len(ex)
                if bar is not None:
                    bar.update(len(ex))


def _view_example(ctx: GenContext, fam: str, T0: np.ndarray, f0: Frame, intr: Intrinsics, left: int,
                  examples: list[dict]) -> list[dict]:
    """The first example of family ``fam`` from view ``T0`` on one of up to 12 shuffled objects (at most ``left``
    intents), else none."""
    objs = [o for o in ctx.scene.objects if o.category not in ("tv",)]
    ctx.rng.shuffle(objs)
    for inst in objs[:12]:
        n_int = 1 + int(ctx.rng.random() < 0.64)
        n_int = min(n_int, left)
        pair_id = f"s{ctx.seed}-p{len({e['pair_id'] for e in examples})}"
        fn = {"target_approaching": _approach, "exploration": _explore, "perspective_shift": _perspective}[fam]
        ex = fn(ctx, T0, f0, intr, inst, pair_id, n_int)
        if ex:
            return ex
    return []


def _quick_subset(examples: list[dict], per_family: int) -> list[str]:
    out = []
    for fam in FAMILIES:
        ids = sorted((hashlib.sha1(e["id"].encode()).hexdigest(), e["id"]) for e in examples if e["family"] == fam)
        out += [i for _, i in ids[:per_family]]
    return out


def benchmark_hash(body: dict) -> str:
    """SHA-256 over the examples (canonical JSON); the report prints it.

    The stored ``sha256`` covers the examples; every other field that changes results (``quick_subset``,
    ``size_percentiles``, ``counts``) is derived from the examples and checked against them on load
    (:func:`check_derived_fields`), so an edit to any of them is refused just like an edited example.
    """
    return hashlib.sha256(json.dumps(body["examples"], sort_keys=True).encode()).hexdigest()


def _size_percentiles(examples: list[dict]) -> dict:
    sides = [e["target"]["max_side"] for e in examples if e["family"] == "target_approaching"]
    p10, p90 = (float(np.percentile(sides, 10)), float(np.percentile(sides, 90))) if sides else P10_P90_DEFAULT
    return {"p10": round(p10, 5), "p90": round(p90, 5)}


def check_derived_fields(body: dict, path: str) -> None:
    """``quick_subset``, ``size_percentiles`` and ``counts`` must be what the examples give (ValueError otherwise)."""
    ex = body["examples"]
    if body.get("quick_subset") != _quick_subset(ex, 10):
        raise ValueError(f"{path}: quick_subset does not match the examples (file edited or corrupted; it is derived "
                         f"from the example ids, 10 per family)")
    sp = body.get("size_percentiles")
    want = _size_percentiles(ex)
    if not isinstance(sp, dict) or set(sp) != {"p10", "p90"} or any(
            not isinstance(sp[k], int | float) or abs(float(sp[k]) - want[k]) > 1e-9 for k in want):
        raise ValueError(f"{path}: size_percentiles {sp!r} do not match the examples' target sizes {want} "
                         f"(file edited or corrupted)")
    if "counts" in body and body["counts"] != {f: sum(e.get("family") == f for e in ex) for f in FAMILIES}:
        raise ValueError(f"{path}: counts {body['counts']!r} do not match the examples (file edited or corrupted)")


#: the scene preset of every benchmark example: the evaluator builds each example's scene as this preset and its seed
BENCH_PRESETS = ("apartment",)
PERSPECTIVE_KINDS = ("under", "above", "behind", "other_side", "closer")
#: each family's example kinds, and each kind's predicate type
FAMILY_KINDS = {"target_approaching": ("approach",), "exploration": ("evidence",), "perspective_shift": PERSPECTIVE_KINDS}
PREDICATE_TYPES = {"approach": "approach", "evidence": "evidence_visible", **{k: k for k in PERSPECTIVE_KINDS}}
INTENT_KINDS = ("find", "explore", "inspect", "navigate")
EXAMPLE_KEYS = ("id", "pair_id", "family", "intent", "intent_kind", "scene", "start", "reference", "target", "predicate",
                "template_heldout", "kind")
#: largest benchmark file read (bytes; the shipped one has 0.6 MB)
MAX_BENCHMARK_BYTES = 64 * 1024 * 1024
#: a rotation block counts as rigid when RᵀR is within this of I (poses are stored to 6 decimals)
RIGID_TOL = 1e-4


class _Bad(ValueError):
    """One field of one example: ``key`` is its path inside the example."""

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key}: {problem}")
        self.key, self.problem = key, problem


def _finite(v: object, key: str, lo: float | None = None, hi: float | None = None, strict_lo: bool = True) -> float:
    """``v`` as a finite number in (lo, hi] (``strict_lo=False``: [lo, hi]); else :class:`_Bad` naming ``key``."""
    if (type(v) is float or type(v) is int) and math.isfinite(v) and \
            (lo is None or (v > lo if strict_lo else v >= lo)) and (hi is None or v <= hi):  # not bool: type is
        return float(v)
    want = "a finite number" + (f" {'>' if strict_lo else '≥'} {lo:g}" if lo is not None else "") + \
        (f" and ≤ {hi:g}" if hi is not None else "")
    raise _Bad(key, f"expected {want}, got {v!r:.60}")


def _text(v: object, key: str) -> str:
    if not isinstance(v, str) or not v.strip():
        raise _Bad(key, f"expected a non-empty string, got {v!r:.60}")
    return v


def _mapping(v: object, key: str, needs: tuple[str, ...]) -> dict:
    if not isinstance(v, dict):
        raise _Bad(key, f"expected an object with {', '.join(needs)}, got {type(v).__name__}")
    missing = [k for k in needs if k not in v]
    if missing:
        raise _Bad(key, f"missing {', '.join(missing)}")
    return v


def _matrix(v: object, key: str) -> list[list[float]]:
    """A 4×4 matrix of numbers (their values are checked with every other example's by :func:`_rigid_mask`)."""
    if not (type(v) is list and len(v) == 4 and all(type(r) is list and len(r) == 4 for r in v)):
        raise _Bad(key, "expected a 4×4 matrix (4 rows of 4 numbers)")
    for i, row in enumerate(v):  # type: ignore[arg-type]
        for j, x in enumerate(row):
            if not (type(x) is float or type(x) is int):
                raise _Bad(f"{key}[{i}][{j}]", f"expected a finite number, got {x!r:.60}")
    return v  # type: ignore[return-value]


def _rigid_mask(mats: list[list[list[float]]]) -> np.ndarray:
    """Per 4×4 matrix: finite, last row 0 0 0 1, rotation block orthonormal (within :data:`RIGID_TOL`) with
    determinant +1 (vectorised: a benchmark holds hundreds of poses and loads in milliseconds)."""
    flat = itertools.chain.from_iterable(itertools.chain.from_iterable(mats))
    A = np.fromiter(flat, np.float64, count=16 * len(mats)).reshape(-1, 4, 4)
    with np.errstate(all="ignore"):
        R = A[:, :3, :3]
        err = np.abs(np.einsum("nki,nkj->nij", R, R) - np.eye(3)).max(axis=(1, 2), initial=0.0)
        det = np.linalg.det(R) if len(A) else np.zeros(0)
        last = np.abs(A[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1, initial=0.0)
        return np.isfinite(A).all(axis=(1, 2)) & (last <= 1e-6) & (err <= RIGID_TOL) & (det > 0)


def _pose_problem(v: list[list[float]], key: str) -> _Bad:
    """Why :func:`_rigid_mask` refused the matrix ``v`` (read element by element)."""
    for i, row in enumerate(v):
        for j, x in enumerate(row):
            if not math.isfinite(x):
                return _Bad(f"{key}[{i}][{j}]", f"expected a finite number, got {x!r}")
    if any(abs(v[3][j] - (1.0 if j == 3 else 0.0)) > 1e-6 for j in range(4)):
        return _Bad(key, f"the last row must be [0, 0, 0, 1], got {v[3]}")
    R = np.asarray(v, dtype=np.float64)[:3, :3]
    return _Bad(key, f"the rotation block is not a rotation (RᵀR differs from I by {np.abs(R.T @ R - np.eye(3)).max():.2g}, "
                     f"determinant {np.linalg.det(R):.3g}); a camera pose is rigid")


def _check_example(e: dict, known_ids: set[str], poses: list[tuple[list[list[float]], str]]) -> None:
    """Every field of one benchmark example as the evaluator and the judges read it (raises :class:`_Bad`); its
    two camera poses are appended to ``poses`` (matrix, key) for :func:`_rigid_mask`."""
    extra = sorted(set(e) - set(EXAMPLE_KEYS), key=str)
    if extra:
        raise _Bad(str(extra[0]), f"unknown field{did_you_mean(extra[0], EXAMPLE_KEYS)} (an example has "
                                  f"{', '.join(EXAMPLE_KEYS)})")
    missing = [k for k in EXAMPLE_KEYS if k not in e]
    if missing:
        raise _Bad(missing[0], f"missing (an example has {', '.join(EXAMPLE_KEYS)})")
    if e["id"] in known_ids:
        raise _Bad("id", f"{e['id']!r} is the id of an earlier example; ids are unique")
    _text(e["pair_id"], "pair_id")
    fam = e["family"]
    if fam not in FAMILIES:
        raise _Bad("family", f"unknown family {fam!r}{did_you_mean(fam, FAMILIES)} (known: {', '.join(FAMILIES)})")
    if e["kind"] not in FAMILY_KINDS[fam]:
        raise _Bad("kind", f"{e['kind']!r} is not a kind of {fam} (known: {', '.join(FAMILY_KINDS[fam])})")
    text = e["intent"]
    # printable text without a format field passes check_intent_template (which reads it character by character)
    if not (isinstance(text, str) and text.isprintable() and text.strip() and len(text) <= MAX_INTENT_CHARS
            and "{" not in text):
        try:
            check_intent_template(text)
        except ValueError as err:
            raise _Bad("intent", str(err)) from None
    if e["intent_kind"] not in INTENT_KINDS:
        raise _Bad("intent_kind", f"expected one of {', '.join(INTENT_KINDS)}, got {e['intent_kind']!r:.60}")
    if not isinstance(e["template_heldout"], bool):
        raise _Bad("template_heldout", f"expected true or false, got {e['template_heldout']!r:.60}")
    _check_scene_field(e["scene"])
    _check_start_field(e, poses)
    _check_target_field(e["target"])
    _check_predicate_field(e["predicate"], fam, e["kind"])


def _check_scene_field(scene: object) -> None:
    """An example's ``scene``: the benchmark's preset and a seed it can be built from."""
    sc = _mapping(scene, "scene", ("preset", "seed"))
    if sc["preset"] not in BENCH_PRESETS:
        why = (f"benchmark scenes are built from the preset {BENCH_PRESETS[0]!r} (the evaluator builds no other)"
               if sc["preset"] in PRESETS else
               f"unknown scene preset{did_you_mean(sc['preset'], [*BENCH_PRESETS, *PRESETS], n=1, cutoff=0.6)} "
               f"(benchmark scenes are the procedural preset {BENCH_PRESETS[0]!r})")
        raise _Bad("scene.preset", f"{sc['preset']!r:.60}: {why}")
    seed = sc["seed"]
    if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63):
        raise _Bad("scene.seed", f"expected an integer from 0 to 2^63 - 1, got {seed!r:.60}")


def _check_start_field(e: dict, poses: list[tuple[list[list[float]], str]]) -> None:
    """An example's start and reference camera poses (appended to ``poses``) and its start intrinsics (square
    pixels, centred principal point: the evaluator renders with width, height and fx alone)."""
    start = _mapping(e["start"], "start", ("T_world_cam", "intrinsics"))
    poses.append((_matrix(start["T_world_cam"], "start.T_world_cam"), "start.T_world_cam"))
    ref = _mapping(e["reference"], "reference", ("T_world_cam",))
    poses.append((_matrix(ref["T_world_cam"], "reference.T_world_cam"), "reference.T_world_cam"))
    K = _mapping(start["intrinsics"], "start.intrinsics", ("width", "height", "fx", "fy", "cx", "cy"))
    for k in ("width", "height"):
        v = K[k]
        if not (isinstance(v, int) and not isinstance(v, bool) and 0 < v <= MAX_CAMERA_SIDE):
            raise _Bad(f"start.intrinsics.{k}", f"expected an integer from 1 to {MAX_CAMERA_SIDE} (pixels), got {v!r:.60}")
    side = max(K["width"], K["height"])
    fx = _finite(K["fx"], "start.intrinsics.fx", 0.0, 100.0 * side)
    fy = _finite(K["fy"], "start.intrinsics.fy", 0.0, 100.0 * side)
    cx = _finite(K["cx"], "start.intrinsics.cx")
    cy = _finite(K["cy"], "start.intrinsics.cy")
    # the evaluator renders with width, height and fx alone (square pixels, centred principal point)
    if abs(fx - fy) > 1e-6 * fx:
        raise _Bad("start.intrinsics.fy", f"{fy!r} differs from fx {fx!r}; benchmark pixels are square")
    for k, v, want in (("cx", cx, (K["width"] - 1) / 2), ("cy", cy, (K["height"] - 1) / 2)):
        if abs(v - want) > 1e-6:
            raise _Bad(f"start.intrinsics.{k}", f"{v!r} is not the image centre {want:g}; the principal point is centred")


def _check_target_field(target: object) -> None:
    """An example's ``target``: instance id, name, category, a well-formed box and its longest side."""
    t = _mapping(target, "target", ("instance_id", "name", "category", "aabb", "max_side"))
    iid = t["instance_id"]
    if not (isinstance(iid, int) and not isinstance(iid, bool) and iid > 0):
        raise _Bad("target.instance_id", f"expected a positive integer, got {iid!r:.60}")
    _text(t["name"], "target.name")
    _text(t["category"], "target.category")
    box = t["aabb"]
    if not (isinstance(box, list) and len(box) == 2 and all(isinstance(c, list) and len(c) == 3 for c in box)):
        raise _Bad("target.aabb", "expected [[x, y, z] low corner, [x, y, z] high corner]")
    lo = [_finite(v, f"target.aabb[0][{j}]") for j, v in enumerate(box[0])]
    hi = [_finite(v, f"target.aabb[1][{j}]") for j, v in enumerate(box[1])]
    if any(a > b for a, b in zip(lo, hi, strict=True)):
        raise _Bad("target.aabb", f"the low corner {box[0]} lies above the high corner {box[1]}")
    side_m = _finite(t["max_side"], "target.max_side", 0.0)
    if abs(side_m - max(b - a for a, b in zip(lo, hi, strict=True))) > 1e-4:
        raise _Bad("target.max_side", f"{side_m!r} is not the box's longest side "
                                      f"{max(b - a for a, b in zip(lo, hi, strict=True)):.5f}")


def _check_predicate_field(pred: object, fam: str, kind: str) -> None:
    """An example's ``predicate``: the type its kind has, and a target-approaching one's two distances."""
    if not isinstance(pred, dict) or pred.get("type") != PREDICATE_TYPES[kind]:
        raise _Bad("predicate.type", f"a {kind} example's predicate has type {PREDICATE_TYPES[kind]!r}, "
                                     f"got {pred.get('type') if isinstance(pred, dict) else pred!r:.60}")
    allowed = {"type", "threshold", "start_distance"} if fam == "target_approaching" else {"type"}
    extra = sorted(set(pred) - allowed, key=str)
    if extra:
        raise _Bad(f"predicate.{extra[0]}", f"unknown field (a {fam} predicate has {', '.join(sorted(allowed))})")
    if fam == "target_approaching":
        for k in ("threshold", "start_distance"):
            if k not in pred:
                raise _Bad(f"predicate.{k}", "missing (a target-approaching example's success distance and start "
                                             "distance, metres)")
        _finite(pred["threshold"], "predicate.threshold", 0.0, 100.0)
        _finite(pred["start_distance"], "predicate.start_distance", 0.0, strict_lo=False)


def check_examples(body: dict, path: str) -> None:
    """Every example field by field (ids unique, family and kind known, the scene preset the evaluator builds, rigid
    finite poses, bounded intrinsics, a target, finite positive thresholds): a recomputed hash does not make a bad
    example good. Raises ValueError naming the file, the example (index and id) and the key path."""
    if "scene_preset" in body and body["scene_preset"] not in BENCH_PRESETS:
        raise ValueError(f"{path}: scene_preset: {body['scene_preset']!r:.60} is not the preset the evaluator builds "
                         f"({', '.join(BENCH_PRESETS)})")
    ids: set[str] = set()
    poses: list[tuple[list[list[float]], str]] = []
    owner: list[int] = []  # the example of each pose
    first_bad: tuple[int, _Bad] | None = None
    for i, e in enumerate(body["examples"]):
        try:
            _text(e.get("id"), "id")
            _check_example(e, ids, poses)
        except _Bad as err:
            first_bad = (i, err)
            break
        ids.add(e["id"])
        owner += [i] * (len(poses) - len(owner))
    n_ok = len(owner)
    good = _rigid_mask([m for m, _ in poses[:n_ok]])
    if not good.all():  # a pose of an example before any other problem
        k = int(np.argmin(good))
        first_bad = (owner[k], _pose_problem(*poses[k]))
    if first_bad is not None:
        i, bad = first_bad
        eid = body["examples"][i].get("id")
        raise ValueError(f"{path}: examples[{i}].{bad.key}" + (f" (example {eid!r:.60})" if isinstance(eid, str) else "")
                         + f": {bad.problem}")


DEFAULT_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                            "assets", "scenes", "benchmarks", f"{VERSION}.json")


def load_benchmark(path: str | None = None, subset: str | None = None) -> dict:
    """Load the benchmark file, checking its hash; ``subset='quick'`` keeps the quick examples.

    Every problem with the file (missing, a directory, not JSON, not a benchmark object, an edited
    example or derived field, an invalid example field (:func:`check_examples`), an empty subset) raises
    FileNotFoundError or ValueError naming the file.
    """
    path = path or DEFAULT_PATH
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: benchmark file not found (generate it with `lime-sim evaluate generate`)")
    if os.path.isdir(path):
        raise ValueError(f"{path}: is a directory, not a benchmark JSON file")
    if not os.path.isfile(path):
        raise ValueError(f"{path}: not a regular file (a pipe, device or socket); a benchmark is a JSON file on disk")
    if os.path.getsize(path) > MAX_BENCHMARK_BYTES:
        raise ValueError(f"{path}: {os.path.getsize(path):,} bytes; a benchmark file may hold at most "
                         f"{MAX_BENCHMARK_BYTES:,}")
    try:
        with open(path, encoding="utf-8") as f:
            body = json.load(f)
    except (ValueError, RecursionError) as e:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise ValueError(f"{path}: not a benchmark JSON file ({type(e).__name__}: {str(e)[:200]})") from None
    except OSError as e:
        raise ValueError(f"{path}: cannot read the benchmark file: {e.strerror or e}") from None
    if not isinstance(body, dict):
        raise ValueError(f"{path}: expected a JSON object with version, examples, quick_subset, size_percentiles and "
                         f"sha256 at the top level, got a {type(body).__name__}")
    missing = [k for k in ("examples", "sha256", "quick_subset", "size_percentiles") if k not in body]
    if missing:
        raise ValueError(f"{path}: malformed benchmark file (missing {', '.join(missing)})")
    if not isinstance(body["examples"], list) or not all(isinstance(e, dict) for e in body["examples"]):
        raise ValueError(f"{path}: examples must be a list of objects")
    if benchmark_hash(body) != body.get("sha256"):
        raise ValueError(f"{path}: examples do not match the stored sha256 (file edited or corrupted)")
    check_examples(body, path)
    try:
        check_derived_fields(body, path)
    except (KeyError, TypeError, AttributeError) as e:
        raise ValueError(f"{path}: malformed benchmark example ({type(e).__name__}: {e})") from None
    if subset == "quick":
        keep = set(body["quick_subset"])
        if not keep:
            raise ValueError(f"{path}: the quick subset is empty")
        body = {**body, "examples": [e for e in body["examples"] if e["id"] in keep]}
    elif subset not in (None, "full"):
        raise ValueError(f"unknown subset {subset!r} (quick, full)")
    if not body["examples"]:
        raise ValueError(f"{path}: no examples{' in the quick subset' if subset == 'quick' else ''}")
    return body


def save_benchmark(body: dict, path: str | None = None) -> str:
    path = path or DEFAULT_PATH
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(body, f, indent=1)
    os.replace(tmp, path)
    return path


