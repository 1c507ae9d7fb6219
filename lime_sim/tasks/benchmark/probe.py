"""Grounding probes: does a policy move the camera where the intent points?

On target-approaching starts with the named target in view, each policy row measures (all on the
*mean* proposed motion, the translation mean and chordal mean rotation of its ``n`` samples):

* **bearing→yaw r**: Pearson correlation between the target's horizontal bearing in the start
  camera, ``atan2(x, z)`` of its AABB centre in the OpenCV camera frame (positive = right), and the
  yaw of the proposed motion about the camera's vertical axis, ``atan2(z'_x, z'_z)`` of the new
  optical axis written in the start camera frame (positive = turn right). The oracle gets ≈ +1.
* **step-1 direction error**: median angle between the world-horizontal direction of the proposed
  translation (of the new viewing direction when it translates less than ``MIN_TRANSLATION_M``)
  and the horizontal direction from the camera to the target.
* **closer**: fraction of starts where the camera centre after the proposed move is nearer the
  target's AABB than before.
* **mirror x r**: the image flipped left-right (and, for privileged policies, the target mirrored
  across the camera's vertical plane); correlation over starts between the lateral (camera x)
  translation on the original and on the mirrored image. Negative for a grounded policy.
* **name swap vs noise**: mean ‖Δt‖ of the mean motion when the intent names another object of the
  scene (same image, same rng seed), against ‖Δt‖ when only the rng seed changes (flow noise).
* **gain**: for policies with ``Proposal.gain_text``, how often the gain names the target (its
  category or a synonym) and, among gains with exactly one side word (left / right), how often
  that word matches the side of the image the target is on.

Starts come from ``val``-split scenes (never the benchmark's scenes), sampled like the benchmark's
target-approaching starts (:mod:`lime_sim.tasks.benchmark.generate`): free positions ≥ 0.5 m from
obstacles, camera 1.4–1.8 m high, eight jittered headings pitched 3–20° down, f ~ U(260, 350) px at
640×360, a target 1.8–6 m away covering at least 150 px (scaled with the render size). Or, with
``benchmark=FILE``, the target-approaching examples of a benchmark file (one per start pair).

``run_probe(ckpt, ...)`` runs the three standard rows (the checkpoint, the privileged ``oracle``
and the dataset's mean motion, a constant proposal of the mean ψ stored in the checkpoint) and
returns a JSON-ready dict; :func:`write_probe` writes ``probe.json`` and ``probe.md``.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lime_sim.geometry.camera import Intrinsics, project
from lime_sim.geometry.se3 import camera_pose, inv, mean_pose, psi_inverse, transform_points
from lime_sim.observation import Observation
from lime_sim.policy.base import CameraMotionPolicy, Proposal, check_request

if TYPE_CHECKING:
    from lime_sim.world.backend import Frame
    from lime_sim.world.scene import Instance

#: Width/height of the benchmark camera; the visibility threshold is defined there.
REF_W, REF_H = 640, 360
#: Target pixels needed at 640×360 (the benchmark's target-approaching rule), scaled by area.
MIN_TARGET_PX = 150
MIN_DIST_M, MAX_DIST_M = 1.8, 6.0
#: Below this horizontal translation the step-1 direction is the new viewing direction.
MIN_TRANSLATION_M = 0.1
#: Categories never used as targets (as in the benchmark generator).
SKIP_CATEGORIES = ("tv",)
#: The issue-13 "done when" thresholds, printed next to the table.
TARGETS = {"bearing_yaw_r": 0.6, "mirror_x_r": -0.3, "closer_frac": 0.9, "swap_over_noise": 3.0}
#: Intent templates of the val starts (the training phrasings of "go to an object").
PROBE_TEMPLATES = ("go to {obj}", "walk up to {obj}", "walk over to {obj}", "approach {obj}",
                   "move next to {obj}", "go and stand by {obj}")


class ProbeError(ValueError):
    """Bad probe input (checkpoint, benchmark file, split, sizes) or no usable start."""


# ------------------------------------------------------------------------------------------ math
def pearson(x: Iterable[float], y: Iterable[float]) -> float | None:
    """Pearson correlation; None with fewer than 3 pairs or a (near-)constant side."""
    a = np.asarray(list(x), dtype=np.float64)
    b = np.asarray(list(y), dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"pearson: {a.shape} vs {b.shape}")
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    if len(a) < 3:
        return None
    a = a - a.mean()
    b = b - b.mean()
    den = float(np.sqrt((a @ a) * (b @ b)))
    if den < 1e-12 or a.std() < 1e-9 or b.std() < 1e-9:
        return None
    return float(np.clip((a @ b) / den, -1.0, 1.0))


def bearing(T_world_cam: np.ndarray, point: np.ndarray) -> float:
    """Horizontal bearing of a world point in the OpenCV camera: ``atan2(x, z)`` (positive = right)."""
    p = transform_points(inv(T_world_cam), np.asarray(point, dtype=np.float64))[0]
    return float(np.arctan2(p[0], p[2]))


def motion_yaw(T_cam_target: np.ndarray) -> float:
    """Yaw of a relative motion about the camera's vertical (y) axis: ``atan2(z'_x, z'_z)`` (positive = right)."""
    z = np.asarray(T_cam_target, dtype=np.float64)[:3, 2]
    return float(np.arctan2(z[0], z[2]))


def mirror_point(T_world_cam: np.ndarray, point: np.ndarray) -> np.ndarray:
    """A world point reflected across the camera's y–z plane (what a left-right image flip shows)."""
    T = np.asarray(T_world_cam, dtype=np.float64)
    p = transform_points(inv(T), np.asarray(point, dtype=np.float64))[0]
    p[0] = -p[0]
    return transform_points(T, p)[0]


def _angle_between_2d(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-9 or nb < 1e-9:
        return float("nan")
    return float(np.arccos(np.clip(a @ b / (na * nb), -1.0, 1.0)))


def direction_error(T_world_cam: np.ndarray, T_cam_target: np.ndarray, target_center: np.ndarray,
                    min_translation: float = MIN_TRANSLATION_M) -> float:
    """Angle (rad) between the horizontal step direction (or new view direction) and the direction to the target."""
    T_wc = np.asarray(T_world_cam, dtype=np.float64)
    T_wt = T_wc @ np.asarray(T_cam_target, dtype=np.float64)
    to_target = np.asarray(target_center, dtype=np.float64)[:2] - T_wc[:2, 3]
    step = T_wt[:2, 3] - T_wc[:2, 3]
    if np.linalg.norm(step) < min_translation:
        step = T_wt[:2, 2]  # barely moves: where it ends up looking
    return _angle_between_2d(step, to_target)


def aabb_distance(p: np.ndarray, aabb: tuple[np.ndarray, np.ndarray]) -> float:
    lo, hi = (np.asarray(v, dtype=np.float64) for v in aabb)
    d = np.maximum(np.maximum(lo - p, 0.0), p - hi)
    return float(np.linalg.norm(d))


_SIDE = {"left": re.compile(r"\bleft\b"), "right": re.compile(r"\bright\b")}


def side_word(text: str | None) -> str | None:
    """'left' or 'right' when the text has exactly one of the two side words, else None."""
    if not text:
        return None
    t = text.lower()
    found = [s for s, rx in _SIDE.items() if rx.search(t)]
    return found[0] if len(found) == 1 else None


def names_category(text: str | None, category: str) -> bool:
    """The text names an object of ``category`` (category, display name or a synonym, whole words)."""
    if not text:
        return False
    from lime_sim.language.intents import target_words

    t = text.lower()
    return any(re.search(r"\b" + re.escape(w.lower()) + r"\b", t) for w in target_words(category))


def min_target_px(width: int, height: int) -> int:
    return max(8, round(MIN_TARGET_PX * (width * height) / (REF_W * REF_H)))


# ---------------------------------------------------------------------------------------- starts
@dataclass
class ProbeObject:
    instance_id: int
    name: str
    category: str
    color: str
    center: np.ndarray
    aabb: tuple[np.ndarray, np.ndarray]
    visible_px: int = 0

    @classmethod
    def of(cls, inst: Any, seg: np.ndarray | None = None) -> ProbeObject:
        lo, hi = inst.aabb
        px = int((seg == inst.id).sum()) if seg is not None else 0
        return cls(int(inst.id), inst.name, inst.category, inst.color, ((lo + hi) / 2).astype(np.float64),
                   (np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)), px)

    def to_json(self) -> dict:
        return {"instance_id": self.instance_id, "name": self.name, "category": self.category, "color": self.color,
                "center": [round(float(v), 4) for v in self.center], "visible_px": self.visible_px}


@dataclass
class ProbeStart:
    """One probe start: the rendered start frame, the named target and the object of the name-swap intent."""

    id: str
    scene_seed: int
    T_world_cam: np.ndarray
    intrinsics: Intrinsics
    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray
    target: ProbeObject
    intent: str
    swap: ProbeObject
    swap_intent: str
    source: str = "val"
    extra: dict = field(default_factory=dict)

    def observation(self, mirror: bool = False, target: ProbeObject | None = None) -> Observation:
        """The start frame (flipped left-right with ``mirror``), with the privileged target in ``extras``."""
        tgt = target or self.target
        center = mirror_point(self.T_world_cam, tgt.center) if mirror else tgt.center
        imgs = [self.rgb, self.depth, self.seg]
        if mirror:
            imgs = [np.ascontiguousarray(a[:, ::-1]) for a in imgs]
        return Observation(imgs[0], imgs[1], imgs[2], self.intrinsics, self.T_world_cam.copy(),
                           extras={"target": {"center": center.tolist(), "standoff_m": 1.0}})

    @property
    def bearing(self) -> float:
        return bearing(self.T_world_cam, self.target.center)

    @property
    def distance(self) -> float:
        return aabb_distance(self.T_world_cam[:3, 3], self.target.aabb)

    def to_json(self) -> dict:
        return {"id": self.id, "source": self.source, "scene_seed": self.scene_seed, "intent": self.intent,
                "swap_intent": self.swap_intent, "target": self.target.to_json(), "swap": self.swap.to_json(),
                "bearing_deg": round(float(np.degrees(self.bearing)), 2), "distance_m": round(self.distance, 3),
                "T_world_cam": [[round(float(v), 6) for v in r] for r in self.T_world_cam],
                "intrinsics": self.intrinsics.to_dict(), **self.extra}


def _phrase(obj: ProbeObject | Any) -> str:
    from lime_sim.language.intents import display_category

    return f"the {obj.color} {display_category(obj.category)}"


def _unambiguous(scene: Any, inst: Any) -> bool:
    """Colour + category names exactly one object of the scene."""
    from lime_sim.language.intents import display_category

    key = (inst.color, display_category(inst.category))
    return sum((o.color, display_category(o.category)) == key for o in scene.objects) == 1


def _pick_swap(scene: Any, target: Any, seg: np.ndarray, min_px: int, rng: np.random.Generator) -> Any | None:
    """Another nameable object of a different category; one visible in the frame when there is one."""
    from lime_sim.language.intents import display_category

    cands = [o for o in scene.objects if o.id != target.id and o.category not in SKIP_CATEGORIES
             and display_category(o.category) != display_category(target.category) and _unambiguous(scene, o)]
    if not cands:
        return None
    vis = [o for o in cands if int((seg == o.id).sum()) >= min_px]
    pool = vis or cands
    return pool[int(rng.integers(len(pool)))]


def _ref_intrinsics(f: float, width: int, height: int) -> Intrinsics:
    base = Intrinsics.from_focal(REF_W, REF_H, f)
    return base if (width, height) == (REF_W, REF_H) else base.scaled(width, height)


def _check_size(width: int, height: int) -> None:
    if width < 16 or height < 16:
        raise ProbeError(f"render size {width}×{height} is too small (at least 16×16)")


def _backend() -> Any:
    from lime_sim.world.backend import make_backend

    return make_backend("pybullet")


def val_starts(n: int = 40, seed: int = 0, width: int = REF_W, height: int = REF_H, split: str = "val",
               per_scene: int = 2, max_scenes: int = 500, progress: bool = False, backend: Any = None) -> list[ProbeStart]:
    """``n`` target-visible approach starts on ``split`` scenes (deterministic for ``seed`` and renderer)."""
    from lime_sim.language.intents import fill
    from lime_sim.tasks.benchmark.generate import GenContext, start_positions
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.splits import SPLITS

    if split == "bench":
        raise ProbeError("probe starts never come from the bench split (use benchmark=FILE for benchmark starts)")
    if split not in SPLITS:
        raise ProbeError(f"unknown split {split!r} (known: {', '.join(s for s in SPLITS if s != 'bench')})")
    if n < 1:
        raise ProbeError(f"starts must be ≥ 1, got {n}")
    _check_size(width, height)
    thr = min_target_px(width, height)
    be = backend or _backend()
    out: list[ProbeStart] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="probe starts", unit="start")
    try:
        for sseed in list(SPLITS[split])[:max_scenes]:
            if len(out) >= n:
                break
            scene = load_scene("apartment", sseed)
            be.load_scene(scene)
            rng = np.random.default_rng([seed, sseed, 13])
            ctx = GenContext(scene, be, rng, sseed)
            objs = [o for o in scene.objects if o.category not in SKIP_CATEGORIES and _unambiguous(scene, o)]
            got = 0
            for pos in start_positions(ctx, 6):
                if got >= per_scene or len(out) >= n:
                    break
                intr = _ref_intrinsics(float(rng.uniform(260, 350)), width, height)
                start = _start_at(ctx, pos, intr, objs, thr)
                if start is None:
                    continue
                T0, frame, inst = start
                target = ProbeObject.of(inst, frame.seg)
                sw = _pick_swap(scene, inst, frame.seg, thr, rng)
                if sw is None:
                    continue
                tmpl = PROBE_TEMPLATES[int(rng.integers(len(PROBE_TEMPLATES)))]
                out.append(ProbeStart(
                    id=f"{split}-s{sseed}-{got}", scene_seed=sseed, T_world_cam=T0, intrinsics=intr,
                    rgb=frame.rgb, depth=frame.depth, seg=frame.seg, target=target,
                    intent=fill(tmpl, obj=_phrase(inst)), swap=ProbeObject.of(sw, frame.seg),
                    swap_intent=fill(tmpl, obj=_phrase(sw)), source=split, extra={"renderer": be.renderer}))
                got += 1
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if backend is None:
            be.close()
    if not out:
        raise ProbeError(f"no target-visible start found on {split} scenes")
    return out


def _start_at(ctx: Any, pos: np.ndarray, intr: Intrinsics, objs: list[Instance],
              thr: int) -> tuple[np.ndarray, Frame, Instance] | None:
    """First of eight jittered headings (the benchmark's) that sees a nameable object 1.8–6 m away."""
    rng = ctx.rng
    for yaw in rng.permutation(np.linspace(-np.pi, np.pi, 8, endpoint=False)):
        T = camera_pose(pos, yaw=float(yaw + rng.uniform(-0.2, 0.2)), pitch=float(rng.uniform(-0.35, -0.05)))
        order = rng.permutation(len(objs))
        cands = []
        for k in order:
            o = objs[int(k)]
            if not MIN_DIST_M <= aabb_distance(pos, o.aabb) <= MAX_DIST_M:
                continue
            uv, z = project(o.center[None], intr.K, T)
            if z[0] <= 0.1 or not (0 <= uv[0, 0] < intr.width and 0 <= uv[0, 1] < intr.height):
                continue  # its centre is out of view: no need to render for it
            cands.append(o)
        if not cands:
            continue
        frame = ctx.backend.render(intr, T)
        for o in cands:
            if int((frame.seg == o.id).sum()) >= thr:
                return T, frame, o
    return None


def _swap_intent(intent: str, swap_phrase: str) -> str:
    """The benchmark intent with its object phrase replaced by ``swap_phrase`` (template-aware)."""
    from lime_sim.language.intents import HELDOUT_TEMPLATES, TEMPLATES

    temps = list(HELDOUT_TEMPLATES["navigate"]["object"]) + list(TEMPLATES["navigate"]["object"])
    for t in sorted(temps, key=len, reverse=True):
        pre, _, post = t.partition("{obj}")
        m = re.fullmatch(re.escape(pre) + r"(.+)" + re.escape(post), intent)
        if m:
            return pre + swap_phrase + post
    return f"go to {swap_phrase}"


def benchmark_starts(path: str, n: int = 40, seed: int = 0, width: int | None = None, height: int | None = None,
                     progress: bool = False, backend: Any = None) -> list[ProbeStart]:
    """The target-approaching examples of a benchmark file (first example of each pair, file order) whose target is in view."""
    from lime_sim.tasks.benchmark.generate import load_benchmark
    from lime_sim.world.catalog import load_scene

    try:
        body = load_benchmark(path)
    except (FileNotFoundError, ValueError) as err:  # load_benchmark's errors name the file and what is wrong
        raise ProbeError(str(err)) from None
    if n < 1:
        raise ProbeError(f"starts must be ≥ 1, got {n}")
    seen: set[str] = set()
    exs = []
    for e in body.get("examples", []):
        if e.get("family") == "target_approaching" and e["pair_id"] not in seen:
            seen.add(e["pair_id"])
            exs.append(e)
    if not exs:
        raise ProbeError(f"{path}: no target-approaching examples")
    be = backend or _backend()
    out: list[ProbeStart] = []
    loaded = None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=min(n, len(exs)), desc="probe starts (benchmark)", unit="start")
    try:
        for e in exs:
            if len(out) >= n:
                break
            key = (e["scene"]["preset"], int(e["scene"]["seed"]))
            if loaded is None or loaded[0] != key:
                scene = load_scene(*key)
                be.load_scene(scene)
                loaded = (key, scene)
            scene = loaded[1]
            intr = Intrinsics(**e["start"]["intrinsics"])
            w, h = width or intr.width, height or intr.height
            _check_size(w, h)
            if (w, h) != (intr.width, intr.height):
                intr = intr.scaled(w, h)
            T0 = np.asarray(e["start"]["T_world_cam"], dtype=np.float64)
            frame = be.render(intr, T0)
            inst = scene.by_id(int(e["target"]["instance_id"]))
            thr = min_target_px(w, h)
            if int((frame.seg == inst.id).sum()) < thr:
                continue
            rng = np.random.default_rng([seed, key[1], len(out)])
            sw = _pick_swap(scene, inst, frame.seg, thr, rng)
            if sw is None:
                continue
            out.append(ProbeStart(
                id=e["id"], scene_seed=key[1], T_world_cam=T0, intrinsics=intr, rgb=frame.rgb, depth=frame.depth,
                seg=frame.seg, target=ProbeObject.of(inst, frame.seg), intent=e["intent"],
                swap=ProbeObject.of(sw, frame.seg), swap_intent=_swap_intent(e["intent"], _phrase(sw)),
                source=f"benchmark:{body.get('version', '?')}", extra={"renderer": be.renderer}))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if backend is None:
            be.close()
    if not out:
        raise ProbeError(f"{path}: no target-approaching example has its target in view")
    return out


# -------------------------------------------------------------------------------------- policies
class ConstantPolicy:
    """Proposes the same relative motion for every observation and intent (e.g. the dataset's mean motion)."""

    def __init__(self, T_cam_target: np.ndarray, name: str = "constant") -> None:
        self.T = np.asarray(T_cam_target, dtype=np.float64).reshape(4, 4)
        self.name = name

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        check_request(observation, intent, n_samples, rng)
        return Proposal(T_cam_target=np.repeat(self.T[None], n_samples, axis=0))


def mean_motion_policy(mean_psi: Iterable[float]) -> ConstantPolicy:
    """The constant proposal of a checkpoint's mean ψ (``model.normalization.mean``), via ψ⁻¹."""
    return ConstantPolicy(psi_inverse(np.asarray(list(mean_psi), dtype=np.float64)), name="mean_motion")


# ---------------------------------------------------------------------------------------- probing
def _mean_motion(policy: CameraMotionPolicy, obs: Observation, intent: str, n: int, seed: list[int]) -> tuple[np.ndarray, Proposal]:
    prop = policy.propose(obs, intent, n, np.random.default_rng(seed))
    return mean_pose(prop.T_cam_target), prop


def probe_policy(policy: CameraMotionPolicy, starts: list[ProbeStart], n_samples: int = 5, seed: int = 0,
                 label: str | None = None) -> dict:
    """Every probe metric of one policy on ``starts`` (see the module docstring); per-start records under ``per_start``."""
    if n_samples < 1:
        raise ProbeError(f"samples must be ≥ 1, got {n_samples}")
    recs = []
    t0 = time.perf_counter()
    ms = []
    for k, s in enumerate(starts):
        main = [seed, k, 0]
        M, prop = _mean_motion(policy, s.observation(), s.intent, n_samples, main)
        ms.append(prop.ms_total)
        Mn, _ = _mean_motion(policy, s.observation(), s.intent, n_samples, [seed, k, 1])
        Ms, prop_s = _mean_motion(policy, s.observation(target=s.swap), s.swap_intent, n_samples, main)
        Mm, _ = _mean_motion(policy, s.observation(mirror=True), s.intent, n_samples, main)
        T_wt = s.T_world_cam @ M
        d0, d1 = s.distance, aabb_distance(T_wt[:3, 3], s.target.aabb)
        gain = prop.gain_text
        side = side_word(gain)
        tgt_side = "right" if s.bearing > 0 else "left"
        recs.append({
            "id": s.id,
            "bearing_deg": float(np.degrees(s.bearing)),
            "yaw_deg": float(np.degrees(motion_yaw(M))),
            "t": [float(v) for v in M[:3, 3]],
            "dir_err_deg": float(np.degrees(direction_error(s.T_world_cam, M, s.target.center))),
            "dist_before_m": d0, "dist_after_m": d1, "closer": bool(d1 < d0),
            "x_mirror": float(Mm[0, 3]), "yaw_mirror_deg": float(np.degrees(motion_yaw(Mm))),
            "swap_dt_m": float(np.linalg.norm(Ms[:3, 3] - M[:3, 3])),
            "noise_dt_m": float(np.linalg.norm(Mn[:3, 3] - M[:3, 3])),
            "gain": gain, "gain_swap": prop_s.gain_text,
            "gain_names_target": names_category(gain, s.target.category) if gain is not None else None,
            "gain_swap_names_swap": names_category(prop_s.gain_text, s.swap.category) if prop_s.gain_text is not None else None,
            "gain_side": side, "target_side": tgt_side,
        })
    return {"policy": label or getattr(policy, "name", type(policy).__name__), **summarize(recs),
            "seconds": round(time.perf_counter() - t0, 2), "ms_propose_median": round(float(np.median(ms)), 2),
            "per_start": recs}


def _r(v: float | None, nd: int = 3) -> float | None:
    return None if v is None or not np.isfinite(v) else round(float(v), nd)


def summarize(recs: list[dict]) -> dict:
    """The row metrics from per-start records (see :func:`probe_policy`)."""
    if not recs:
        raise ProbeError("no starts to summarise")
    b = [r["bearing_deg"] for r in recs]
    x = [r["t"][0] for r in recs]
    errs = np.array([r["dir_err_deg"] for r in recs], dtype=np.float64)
    errs = errs[np.isfinite(errs)]
    swap = float(np.mean([r["swap_dt_m"] for r in recs]))
    noise = float(np.mean([r["noise_dt_m"] for r in recs]))
    gains = [r for r in recs if r["gain"] is not None]
    sided = [r for r in gains if r["gain_side"] is not None]
    return {
        "n": len(recs),
        "bearing_yaw_r": _r(pearson(b, [r["yaw_deg"] for r in recs])),
        "dir_err_median_deg": _r(float(np.median(errs)) if len(errs) else None, 1),
        "closer_frac": _r(float(np.mean([r["closer"] for r in recs]))),
        "mirror_x_r": _r(pearson(x, [r["x_mirror"] for r in recs])),
        "mirror_yaw_r": _r(pearson([r["yaw_deg"] for r in recs], [r["yaw_mirror_deg"] for r in recs])),
        "swap_dt_m": _r(swap), "noise_dt_m": _r(noise),
        "swap_over_noise": _r(swap / noise if noise > 1e-9 else None, 2),
        "translation_median_m": _r(float(np.median([np.linalg.norm(r["t"]) for r in recs]))),
        "gain_names_target": _r(float(np.mean([r["gain_names_target"] for r in gains]))) if gains else None,
        "gain_swap_names_swap": _r(float(np.mean([r["gain_swap_names_swap"] for r in gains]))) if gains else None,
        "gain_side_words": len(sided) if gains else None,
        "gain_side_correct": sum(r["gain_side"] == r["target_side"] for r in sided) if gains else None,
    }


def probe_policies(policies: dict[str, CameraMotionPolicy], starts: list[ProbeStart], n_samples: int = 5,
                   seed: int = 0) -> list[dict]:
    """One row per named policy, in order."""
    return [probe_policy(p, starts, n_samples, seed, label=name) for name, p in policies.items()]


def check_checkpoint(ckpt: str | Path) -> dict:
    """The checkpoint's config (raises :class:`~lime_sim.policy.checkpoint.CheckpointError` with the reason)."""
    from lime_sim.policy.checkpoint import read_config

    return read_config(ckpt)


def run_probe(ckpt: str | Path, starts: int = 40, seed: int = 0, benchmark: str | None = None, n_samples: int = 5,
              width: int = REF_W, height: int = REF_H, out: str | Path | None = None, progress: bool = False,
              threads: int | None = None, split: str = "val", start_list: list[ProbeStart] | None = None,
              device: str = "cpu") -> dict:
    """Probe a LIME checkpoint against the oracle and the dataset's mean motion; a JSON-ready dict.

    ``starts`` val starts (or the benchmark file's target-approaching starts with ``benchmark``),
    ``n_samples`` samples per proposal, ``seed`` for starts and rng; ``out`` writes probe.json and
    probe.md there. Raises :class:`ProbeError` / ``CheckpointError`` on bad input. The result's
    ``rows`` hold one dict per policy (``per_start`` records included), ``table`` the markdown table.
    """
    from lime_sim.policy.base import make_policy

    t_all = time.perf_counter()
    check_checkpoint(ckpt)
    policy: Any = make_policy("lime", checkpoint=str(ckpt), threads=threads, device=device)
    t_starts = time.perf_counter()
    if start_list is None:
        if benchmark is not None:
            start_list = benchmark_starts(benchmark, starts, seed, width, height, progress=progress)
        else:
            start_list = val_starts(starts, seed, width, height, split=split, progress=progress)
    t_starts = time.perf_counter() - t_starts
    policies = {
        f"lime ({Path(ckpt).name})": policy,
        "oracle": make_policy("oracle"),
        "mean_motion": mean_motion_policy(policy.model.normalization.mean),
    }
    rows = probe_policies(policies, start_list, n_samples, seed)
    result = {
        "checkpoint": str(ckpt),
        "starts_source": f"benchmark:{benchmark}" if benchmark else split,
        "n_starts": len(start_list), "seed": seed, "n_samples": n_samples,
        "render": {"width": start_list[0].intrinsics.width, "height": start_list[0].intrinsics.height,
                   "renderer": start_list[0].extra.get("renderer")},
        "targets": TARGETS,
        "seconds": {"starts": round(t_starts, 1), "total": round(time.perf_counter() - t_all, 1)},
        "rows": rows,
        "starts": [s.to_json() for s in start_list],
    }
    result["table"] = format_table(result)
    if out is not None:
        write_probe(result, out)
    return result


# ---------------------------------------------------------------------------------------- output
def _fmt(v: Any, spec: str = ".2f") -> str:
    return "—" if v is None else format(v, spec)


def format_table(result: dict) -> str:
    """The probe table (markdown) of a :func:`run_probe` result (or any dict with ``rows``)."""
    head = ("| policy | bearing→yaw r | step-1 dir err (median °) | closer | mirror x r | name-swap Δt (m) "
            "| noise Δt (m) | swap / noise | median ‖t‖ (m) | gain names target | gain side right |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in result["rows"]:
        if r.get("gain_names_target") is None:
            names, side = "—", "—"
        else:
            names = f"{r['gain_names_target']:.0%}"
            side = f"{r['gain_side_correct']}/{r['gain_side_words']}"
        lines.append(
            f"| {r['policy']} | {_fmt(r['bearing_yaw_r'])} | {_fmt(r['dir_err_median_deg'], '.0f')} "
            f"| {_fmt(r['closer_frac'], '.0%')} | {_fmt(r['mirror_x_r'])} | {_fmt(r['swap_dt_m'])} "
            f"| {_fmt(r['noise_dt_m'])} | {_fmt(r['swap_over_noise'], '.1f')} | {_fmt(r['translation_median_m'])} "
            f"| {names} | {side} |")
    return "\n".join(lines)


def format_markdown(result: dict) -> str:
    t = result["targets"]
    n = result["n_starts"]
    lines = [
        "# Grounding probes",
        "",
        f"Checkpoint `{result['checkpoint']}`; {n} target-visible approach starts from "
        f"{result['starts_source']} (seed {result['seed']}, {result['render']['width']}×{result['render']['height']} "
        f"{result['render'].get('renderer') or ''} render); {result['n_samples']} samples per proposal, metrics on the mean proposed motion.",
        "",
        result["table"],
        "",
        f"Grounded means: bearing→yaw r ≥ {t['bearing_yaw_r']}, mirror x r ≤ {t['mirror_x_r']}, closer ≥ "
        f"{t['closer_frac']:.0%}, name-swap Δt ≥ {t['swap_over_noise']}× noise Δt (issue 13).",
        "",
        "- *bearing→yaw r*: Pearson r between the target's bearing atan2(x, z) in the start camera and the yaw of "
        "the proposed motion (positive = right for both).",
        "- *step-1 dir err*: angle between the horizontal direction of the proposed translation (of the new view "
        f"direction if it moves < {MIN_TRANSLATION_M} m) and the direction to the target.",
        "- *closer*: the camera centre ends nearer the target's AABB than it starts.",
        "- *mirror x r*: correlation of the lateral (x) translation on the image and on its left-right mirror.",
        "- *name-swap / noise Δt*: mean ‖Δt‖ when the intent names another object of the scene (same image, "
        "same seed) / when only the rng seed changes.",
        "- *gain names target*: the generated gain names the target's category; *gain side right*: correct side "
        "word among gains with exactly one of left/right.",
        "",
        f"Time: starts {result['seconds']['starts']} s, total {result['seconds']['total']} s.",
    ]
    for r in result["rows"]:
        if r.get("gain_names_target") is not None:
            ex = [p for p in r["per_start"] if p["gain"]][:5]
            lines += ["", f"## Gain examples ({r['policy']})", ""]
            lines += [f"- `{p['id']}` (target on the {p['target_side']}): {p['gain']!r}" for p in ex]
    return "\n".join(lines) + "\n"


def write_probe(result: dict, out: str | Path) -> Path:
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "probe.json").write_text(json.dumps(result, indent=1))
    (d / "probe.md").write_text(format_markdown(result))
    return d
