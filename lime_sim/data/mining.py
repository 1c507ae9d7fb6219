"""Pair mining: trajectories → temporally ordered start–goal pairs → labels → dataset shards.

``mine(config)`` runs scenes in a process pool (each worker owns one rendering backend and reuses it
across scenes), writes one shard per ``scenes_per_shard`` scenes, skips shards already done (resume),
then balances the examples and writes ``index.json``, ``stats.json`` and the plots.
External egocentric folders (:func:`load_external`) go through the same pair selection and labelling.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from lime_sim.data.balance import BalanceConfig, balance, distribution, examples_of, plot_balance
from lime_sim.data.dataset import FORMAT, LimeDataset, encode_jpeg, shard_done, write_shard
from lime_sim.data.labellers.base import PairContext, make_labeller
from lime_sim.data.pose import DisplacementFilter, RelativeMotion, pose_summary
from lime_sim.data.trajectories import (
    ROUTE_KINDS,
    Trajectory,
    TrajectoryConfig,
    camera_ok,
    render_trajectory,
    scene_trajectories,
)
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import relative
from lime_sim.world.backend import check_backend_name

#: frame sides a mined dataset may have (px): a 0-pixel frame mines nothing, a 100000-pixel one tens of gigabytes
MIN_FRAME_SIDE = 16
MAX_FRAME_SIDE = 4096
MAX_WORKERS = 256


@dataclass
class MineConfig:
    """Everything a mining run depends on (saved in ``dataset.json``)."""

    scenes: int = 200
    split: str = "train"
    offset: int = 0
    preset: str = "apartment"
    workers: int = 1
    scenes_per_shard: int = 4
    pairs_per_tour: int = 30
    pairs_per_interaction: int = 8
    labeller: str = "privileged"
    labeller_options: dict = field(default_factory=dict)
    heldout_per_intent: int = 1
    jpeg_quality: int = 90
    seed: int = 0
    filter: DisplacementFilter = field(default_factory=DisplacementFilter)
    trajectories: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    balance: BalanceConfig = field(default_factory=BalanceConfig)
    renderer: str = "auto"
    backend: str = "pybullet"  # pybullet or sapien (datasets mined before this field default to pybullet)

    def __post_init__(self) -> None:
        self.backend = check_backend_name(self.backend)
        if isinstance(self.filter, dict):
            self.filter = DisplacementFilter(**self.filter)
        if isinstance(self.trajectories, dict):
            self.trajectories = TrajectoryConfig(**self.trajectories)
        if isinstance(self.balance, dict):
            self.balance = BalanceConfig(**self.balance)
        problems = self.problems()
        if problems:
            raise ValueError("; ".join(problems))

    def problems(self) -> list[str]:
        """``field: what was expected`` for every value that would mine nothing, hang or blow up memory."""
        import math

        t, flt = self.trajectories, self.filter
        out = [f"{k} must be ≥ 1, got {v!r}" for k, v in (("scenes", self.scenes), ("workers", self.workers),
                                                          ("scenes_per_shard", self.scenes_per_shard))
               if not (isinstance(v, int) and v >= 1)]
        if self.workers > MAX_WORKERS:
            out.append(f"workers must be at most {MAX_WORKERS}, got {self.workers}")
        if self.offset < 0:
            out.append(f"offset must be ≥ 0, got {self.offset}")
        for k, v in (("width", t.width), ("height", t.height)):
            if not MIN_FRAME_SIDE <= v <= MAX_FRAME_SIDE:
                out.append(f"{k} must be {MIN_FRAME_SIDE}–{MAX_FRAME_SIDE} px, got {v}")
        if t.tours < 0 or t.interactions < 0 or t.tours + t.interactions < 1:
            out.append(f"tours and interactions must be ≥ 0 and not both 0 (nothing to mine), got tours {t.tours}, "
                       f"interactions {t.interactions}")
        for name, x in (("max_translation", flt.max_translation), ("max_rotation", flt.max_rotation_deg)):
            if not (isinstance(x, int | float) and math.isfinite(x) and x > 0):
                out.append(f"{name} must be a positive finite number, got {x!r}")
        if not (isinstance(self.balance.keep_fraction, int | float) and 0 < self.balance.keep_fraction <= 1):
            out.append(f"keep_fraction must be in (0, 1], got {self.balance.keep_fraction!r}")
        return out

    def seeds(self) -> list[int]:
        from lime_sim.world.splits import split_seeds

        return split_seeds(self.split, self.scenes, self.offset)


def frame_valid(frame, min_valid: float = 0.6, min_median: float = 0.3) -> bool:
    """Geometry is usable: most pixels have depth and the camera is not staring into a surface."""
    d = frame.depth
    ok = d > 0
    return bool(ok.mean() >= min_valid and np.median(d[ok]) >= min_median) if ok.any() else False


#: the most frames between a :func:`~lime_sim.data.trajectories.walk_to` pair's start and goal (6 × 0.35 m)
WALK_TO_MAX_GAP = 6


def select_pairs(traj: Trajectory, valid: np.ndarray, flt: DisplacementFilter, n: int,
                 rng: np.random.Generator) -> list[tuple[int, int]]:
    """Up to ``n`` temporally ordered pairs (i < j) of valid frames passing the displacement filter.

    Interaction clips always try their first → last pair (the whole action) first.
    """
    N = len(traj)
    cands = [(i, j) for i in range(N) for j in range(i + 1, N)
             if valid[i] and valid[j] and flt.accepts(relative(traj.T_world_cam[i], traj.T_world_cam[j]))]
    out: list[tuple[int, int]] = []
    if traj.activity in ROUTE_KINDS:  # the next metre or two of a long walk: arrivals and the first steps always in
        cands = [(i, j) for i, j in cands if j - i <= WALK_TO_MAX_GAP]
        ends = [c for c in cands if c[1] == N - 1]
        firsts = [c for c in cands if c[0] == 0 and c[1] != N - 1]
        for pool in (ends, firsts):
            for e in [pool[int(i)] for i in rng.permutation(len(pool))[: max(1, n // 4)]]:
                if e in cands:
                    out.append(e)
                    cands.remove(e)
    elif traj.source == "interaction" and (0, N - 1) in cands:
        out.append((0, N - 1))
        cands.remove((0, N - 1))
    if traj.activity == "approach":  # walking up to an object: every start ends where it is recognisable
        ends = [(i, N - 1) for i in range(1, N - 2) if (i, N - 1) in cands]
        for e in [ends[int(i)] for i in rng.permutation(len(ends))[: max(0, n // 2 - 1)]]:
            out.append(e)
            cands.remove(e)
    if cands:
        k = min(n - len(out), len(cands))
        out += [cands[int(i)] for i in rng.choice(len(cands), size=k, replace=False)]
    return sorted(out)


def label_pairs(traj: Trajectory, pairs, labeller, scene, rng, heldout_n: int, key_prefix: str,
                split: str | None) -> tuple[list[dict], set[int]]:
    """Label each pair; returns the records and the frame indices they use."""
    from lime_sim.data.labellers.privileged import heldout_intentions

    recs: list[dict] = []
    used: set[int] = set()
    # a walk to an object: every pair is a step of the way to it (the labeller names it even when out of view)
    route = None
    if traj.activity in ROUTE_KINDS and scene is not None and traj.target is not None:
        route = next((o for o in scene.objects if o.name == traj.target), None)
    for i, j in pairs:
        fi, fj = traj.frames[i], traj.frames[j]
        Ti, Tj = traj.T_world_cam[i], traj.T_world_cam[j]
        Tsg = relative(Ti, Tj)
        summ = pose_summary(Tsg)
        ctx = PairContext(fi.rgb, fj.rgb, Ti, Tj, traj.intrinsics, summ, fi.depth, fj.depth, fi.seg, fj.seg, scene)
        if route is not None:
            ctx.extras["route_target"] = route
            ctx.extras["route_kind"] = ROUTE_KINDS[traj.activity]
        lab = labeller.label(ctx, rng)
        if lab is None:
            continue
        m = RelativeMotion.of(Tsg)
        specs = ctx.extras.get("intent_specs", [])
        recs.append({
            "id": f"{key_prefix}/{i:03d}-{j:03d}", "scene_seed": traj.scene_seed, "split": split,
            "source": traj.source, "activity": traj.activity, "trajectory": traj.name, "target_hint": traj.target,
            "start": f"{key_prefix}/{i:03d}", "goal": f"{key_prefix}/{j:03d}",
            "T_world_start": np.round(Ti, 6).tolist(), "T_world_goal": np.round(Tj, 6).tolist(),
            "T_start_goal": np.round(Tsg, 6).tolist(), "intrinsics": traj.intrinsics.to_dict(),
            "pose_summary": summ, "translation_m": round(m.distance, 4), "rotation_deg": round(float(np.degrees(m.angle)), 3),
            "motion_type": lab.motion_type, "labeller": labeller.name, "label": lab.model_dump(),
            "heldout_intentions": heldout_intentions(specs, rng, heldout_n) if specs else [],
            "targets": ctx.extras.get("targets", {}),
            "intent_meta": ctx.extras.get("intent_meta", []),
        })
        used.update((i, j))
    return recs, used


def mine_scene(seed: int, backend, cfg: MineConfig, labeller=None) -> tuple[dict[str, bytes], list[dict], dict]:
    """Trajectories, rendering, pairs and labels for one generated scene."""
    from lime_sim.world.generator import generate_apartment
    from lime_sim.world.scene import build_scene

    t0 = time.perf_counter()
    labeller = labeller or make_labeller(cfg.labeller, **cfg.labeller_options)
    scene = build_scene(generate_apartment(seed, cfg.preset))
    backend.load_scene(scene)
    rng = np.random.default_rng([cfg.seed, seed])
    trajs = scene_trajectories(scene, rng, cfg.trajectories)
    frames: dict[str, bytes] = {}
    records: list[dict] = []
    n_frames = 0
    for traj in trajs:
        render_trajectory(backend, traj)
        n_frames += len(traj)
        valid = np.array([frame_valid(f) and camera_ok(scene, T) for f, T in zip(traj.frames, traj.T_world_cam, strict=True)])
        n = cfg.pairs_per_tour if traj.source == "room_tour" else cfg.pairs_per_interaction
        if traj.activity in ROUTE_KINDS:  # a long walk holds more steps than a short clip
            n = 2 * cfg.pairs_per_interaction
        pairs = select_pairs(traj, valid, cfg.filter, n, rng)
        prefix = f"s{seed}/{traj.name}"
        recs, used = label_pairs(traj, pairs, labeller, scene, rng, cfg.heldout_per_intent, prefix, cfg.split)
        records += recs
        for k in sorted(used):
            frames[f"{prefix}/{k:03d}"] = encode_jpeg(traj.frames[k].rgb, cfg.jpeg_quality)
        traj.frames = []
    return frames, records, {"seed": seed, "trajectories": len(trajs), "rendered": n_frames,
                             "seconds": time.perf_counter() - t0}


# --------------------------------------------------------------------------------------- workers
def init_worker(renderer: str, threads: int = 1, backend: str = "pybullet") -> None:
    """The process's worker builds one rendering backend, reused across its shards (``renderer`` is PyBullet's
    auto/egl/tiny; SAPIEN takes it too and maps anything but a shader name to its minimal shader)."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    from lime_sim.tasks.worker import Worker

    Worker.default().backend(renderer, backend)


def _mine_shard(args) -> dict:
    root, k, seeds, cfg_dict = args
    from lime_sim.tasks.worker import Worker

    cfg = MineConfig(**cfg_dict)
    worker = Worker.default()
    backend = worker.backend(cfg.renderer, cfg.backend)
    worker.scene_changed()  # mine_scene loads its scenes into the backend itself
    labeller = make_labeller(cfg.labeller, **cfg.labeller_options)
    t0 = time.perf_counter()
    frames: dict[str, bytes] = {}
    records: list[dict] = []
    per = []
    for s in seeds:
        try:
            fr, recs, info = mine_scene(s, backend, cfg, labeller)
        except Exception as e:  # a scene the generator cannot build is skipped, and said so
            per.append({"seed": s, "error": f"{type(e).__name__}: {e}"})
            continue
        frames.update(fr)
        records += recs
        per.append(info)
    summary = {"shard": k, "seeds": list(seeds), "scenes": per, "seconds": time.perf_counter() - t0,
               "rendered": sum(p.get("rendered", 0) for p in per)}
    if hasattr(labeller, "stats"):
        summary["labeller_stats"] = labeller.stats
    write_shard(root, k, frames, records, summary)
    return summary


def _cfg_dict(cfg: MineConfig) -> dict:
    d = asdict(cfg)
    d["filter"], d["trajectories"], d["balance"] = asdict(cfg.filter), asdict(cfg.trajectories), asdict(cfg.balance)
    return d


def check_resume(out: str | Path, cfg: MineConfig) -> None:
    """ValueError when ``out`` holds a dataset that ``cfg`` cannot resume (another split, seed or backend)."""
    root = Path(out)
    meta_path = root / "dataset.json"
    if not meta_path.is_file():
        return
    oc = json.loads(meta_path.read_text()).get("config", {})
    if oc.get("split") != cfg.split or oc.get("seed") != cfg.seed:
        raise ValueError(f"{root} holds a dataset mined with another split/seed; use a new --out")
    prev = oc.get("backend", "pybullet")  # datasets from before the field was added were mined with PyBullet
    if prev != cfg.backend and any((root / "shards").glob("shard-*.json")):  # one renderer per dataset
        raise ValueError(f"{root} holds a dataset mined with the {prev!r} backend; resume it with --backend {prev} "
                         "or use a new --out")
    pre = oc.get("preset", "apartment")
    if pre != cfg.preset and any((root / "shards").glob("shard-*.json")):  # one scene generator per dataset
        raise ValueError(f"{root} holds a dataset mined from {pre!r} scenes; resume it with --preset {pre} "
                         "or use a new --out")
    cam = (oc.get("trajectories") or {}).get("camera", "egocentric")  # older datasets: egocentric
    if cam != cfg.trajectories.camera and any((root / "shards").glob("shard-*.json")):
        raise ValueError(f"{root} holds a dataset mined with the {cam!r} camera; resume it with --camera {cam} "
                         "or use a new --out")


def mine(out: str | Path, cfg: MineConfig, progress: bool = True) -> dict:
    """Mine ``cfg.scenes`` scenes into ``out`` (resuming finished shards); returns the run summary."""
    from tqdm import tqdm

    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    meta_path = root / "dataset.json"
    d = _cfg_dict(cfg)
    check_resume(root, cfg)
    seeds = cfg.seeds()
    meta_path.write_text(json.dumps({"format": FORMAT, "config": d, "split": cfg.split, "seeds": [seeds[0], seeds[-1]],
                                     "n_seeds": len(seeds), "created": time.strftime("%Y-%m-%d %H:%M:%S")}, indent=1))
    B = cfg.scenes_per_shard
    jobs = [(str(root), k, seeds[k * B : (k + 1) * B], d) for k in range((len(seeds) + B - 1) // B)]
    todo = [j for j in jobs if not shard_done(root, j[1])]
    t0 = time.perf_counter()
    n_pairs = 0
    summaries = []
    bar = tqdm(total=len(seeds), initial=len(seeds) - sum(len(j[2]) for j in todo), unit="scene", disable=not progress)
    it: Iterator[dict]
    if cfg.workers == 1:
        it = map(_mine_shard, todo)
        pool = None
    else:
        import multiprocessing as mp

        pool = mp.get_context("spawn").Pool(cfg.workers, initializer=init_worker, initargs=(cfg.renderer, 1, cfg.backend))
        it = pool.imap_unordered(_mine_shard, todo)
    try:
        for s in it:
            summaries.append(s)
            n_pairs += sum(1 for _ in ()) or 0
            bar.update(len(s["seeds"]))
            n_pairs += json.loads((root / "shards" / f"shard-{s['shard']:05d}.json").read_text())["pairs"]
            bar.set_postfix(pairs=n_pairs, pairs_s=f"{n_pairs / (time.perf_counter() - t0):.1f}")
    finally:
        bar.close()
        if pool is not None:
            pool.close()
            pool.join()
    secs = time.perf_counter() - t0
    stats = finalize(root, cfg.balance)
    this_run = {"new_pairs": n_pairs, "seconds": secs, "pairs_per_s": n_pairs / secs if secs > 0 else 0.0,
                "shards_mined": len(summaries), "shards_skipped": len(jobs) - len(todo)}
    if summaries or "mining" not in stats:  # a run that only resumed finished shards keeps the first run's figures
        stats["mining"] = this_run
    (root / "stats.json").write_text(json.dumps(stats, indent=1))
    return {**stats, "this_run": this_run}


def finalize(root: str | Path, bcfg: BalanceConfig | None = None) -> dict:
    """Balance every example of the dataset, write ``index.json``, ``stats.json`` and ``plots/balance.png``."""
    import lime_sim.data.dataset as dataset_mod

    ds = LimeDataset(root)
    (Path(root) / "README.md").write_text("# lime_sim dataset\n\n" + (dataset_mod.__doc__ or ""))
    records = list(ds.iter_records())
    ex = examples_of(records)
    kept, quota = balance(ex, bcfg)
    Path(root, "index.json").write_text(json.dumps({"quota": quota, "factors": ["source", "kind", "motion_type", "tbin", "rbin"],
                                                    "examples": [[e["id"], e["kind"]] for e in kept]}))
    (Path(root) / "plots").mkdir(exist_ok=True)
    try:
        plot_balance(ex, kept, str(Path(root) / "plots" / "balance.png"), records)
    except Exception as e:  # plotting must never lose a mined dataset
        print(f"warning: could not plot the balance figure: {e}")
    stats = dataset_stats(records, ex, kept)
    stats["quota"] = quota
    old = Path(root) / "stats.json"
    if old.is_file() and "mining" in (prev := json.loads(old.read_text())):
        stats["mining"] = prev["mining"]
    (Path(root) / "stats.json").write_text(json.dumps(stats, indent=1))
    return stats


def dataset_stats(records: list[dict], examples: list[dict], kept: list[dict]) -> dict:
    from collections import Counter

    lab = [r["label"] for r in records]
    tr = np.array([r["translation_m"] for r in records]) if records else np.zeros(1)
    ro = np.array([r["rotation_deg"] for r in records]) if records else np.zeros(1)
    return {
        "pairs": len(records),
        "scenes": len({r["scene_seed"] for r in records}),
        "info_gain_pairs": sum(lb["info_gain_present"] for lb in lab),
        "intentions": sum(len(lb["intentions"]) for lb in lab),
        "heldout_intentions": sum(len(r["heldout_intentions"]) for r in records),
        "examples_mined": len(examples),
        "examples_balanced": len(kept),
        "by_source_pairs": dict(Counter(r["source"] for r in records)),
        "by_activity_pairs": dict(Counter(r["activity"] for r in records)),
        "translation_m": {"mean": float(tr.mean()), "p50": float(np.median(tr)), "p90": float(np.percentile(tr, 90)), "max": float(tr.max())},
        "rotation_deg": {"mean": float(ro.mean()), "p50": float(np.median(ro)), "p90": float(np.percentile(ro, 90)), "max": float(ro.max())},
        "quality": dict(Counter(int(lb["quality_self_score"]) for lb in lab)),
        "mined": distribution(examples),
        "balanced": distribution(kept),
    }


# -------------------------------------------------------------------------------- external data
def load_external(folder: str | Path, stride: int = 1) -> Trajectory:
    """An external egocentric recording as a :class:`Trajectory` with frames (RGB only unless depth given).

    Folder layout: ``rgb/*.png|jpg`` (sorted by name), ``poses.txt`` (one row-major 4×4 OpenCV
    ``T_world_cam`` per line, 16 numbers) or ``poses.json`` (list of 4×4), ``intrinsics.json``
    ({fx, fy, cx, cy, width, height}); optional ``depth/*.npy`` (metres).
    """
    from lime_sim.data.dataset import decode_jpeg  # noqa: F401  (same image stack)
    from lime_sim.world.backend import Frame

    f = Path(folder)
    imgs = sorted([p for p in (f / "rgb").iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg")])
    if (f / "poses.json").is_file():
        poses = np.asarray(json.loads((f / "poses.json").read_text()), dtype=np.float64).reshape(-1, 4, 4)
    elif (f / "poses.txt").is_file():
        poses = np.loadtxt(f / "poses.txt", dtype=np.float64).reshape(-1, 4, 4)
    else:
        raise FileNotFoundError(f"{f}: needs poses.json or poses.txt (row-major 4×4 OpenCV T_world_cam per frame)")
    if len(poses) != len(imgs):
        raise ValueError(f"{f}: {len(imgs)} images but {len(poses)} poses")
    k = json.loads((f / "intrinsics.json").read_text())
    intr = Intrinsics(int(k["width"]), int(k["height"]), float(k["fx"]), float(k["fy"]), float(k["cx"]), float(k["cy"]))
    from PIL import Image

    frames = []
    depth_dir = f / "depth"
    for i, p in enumerate(imgs[::stride]):
        rgb = np.asarray(Image.open(p).convert("RGB"))
        dp = depth_dir / (p.stem + ".npy")
        depth = np.load(dp).astype(np.float32) if dp.is_file() else np.full(rgb.shape[:2], 1.0, np.float32)
        frames.append(Frame(rgb, depth, -np.ones(rgb.shape[:2], np.int32)))
        _ = i
    return Trajectory("external", "recording", poses[::stride], intr, None, frames=frames, name=f.name)


def mine_external(folder: str | Path, out: str | Path, cfg: MineConfig, labeller=None, max_pairs: int = 200) -> dict:
    """Mine one external folder into shard 0 of ``out`` (VLM labeller by default: no privileged data)."""
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    traj = load_external(folder)
    labeller = labeller or make_labeller(cfg.labeller if cfg.labeller != "privileged" else "vlm", **cfg.labeller_options)
    rng = np.random.default_rng(cfg.seed)
    valid = np.ones(len(traj), dtype=bool)
    pairs = select_pairs(traj, valid, cfg.filter, max_pairs, rng)
    recs, used = label_pairs(traj, pairs, labeller, None, rng, 0, f"ext/{traj.name}", "external")
    frames = {f"ext/{traj.name}/{k:03d}": encode_jpeg(traj.frames[k].rgb, cfg.jpeg_quality) for k in sorted(used)}
    (root / "dataset.json").write_text(json.dumps({"format": FORMAT, "config": _cfg_dict(cfg), "split": "external",
                                                   "source_folder": str(folder)}, indent=1))
    write_shard(root, 0, frames, recs, {"external": str(folder), "candidates": len(pairs)})
    return finalize(root, cfg.balance)
