"""Navigation rollouts mined into training pairs (DAgger): the policy's own states, the route's next steps.

A policy trained on walks a person takes (:func:`~lime_sim.data.trajectories.walk_to`) drifts, in closed loop, into
states those walks never visit: the gaze sunk to the floor, facing a wall, past a doorway, in the wrong room. DAgger
(Ross et al., 2011) closes the gap by labelling the states the *policy* visits with what the expert would do there.
Here the expert is the privileged route: from each camera pose a rollout visited (``T_world_cam_before`` of every
step of a ``lime-sim navigate --split train`` table, and the pose after its last step), :func:`~lime_sim.data.
trajectories.walk_from` draws the way a person who knows the flat would go on — turn the gaze to the way, walk the
clearance-weighted shortest walk to the episode's target — and its frames are rendered again with the mining camera.
Pairs start at the visited state (frame 0) and end 2 to :data:`ROLLOUT_MAX_GAP` frames (0.7–1.75 m) along the way or
at the arrival (``gap``, ``mine --rollout-gap MIN:MAX``: longer pairs teach steps that cover more of the way — a
navigation episode has 12 steps, and in the rollouts of v10 every failure ran out of steps, not of budget); the privileged labeller asks "go to <the target>" for every pair (the episode's target is the walk's
``route_target``), in view or not.

Only rollouts on **train** scenes are mined (a val or test scene in training data would leak into the tables that
choose and report checkpoints): :func:`mine_rollouts` refuses any other seed. ``lime-sim mine --rollouts DIR[,DIR]``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from lime_sim.data.dataset import FORMAT, encode_jpeg, shard_done, write_shard
from lime_sim.data.labellers.base import make_labeller
from lime_sim.data.mining import MineConfig, _cfg_dict, finalize, frame_valid, label_pairs
from lime_sim.data.pose import DisplacementFilter
from lime_sim.data.trajectories import Trajectory, _Nav, camera_ok, render_trajectory, walk_from
from lime_sim.geometry.se3 import relative

#: the farthest frame along the way a rollout pair ends at (5 × 0.35 m) by default
ROLLOUT_MAX_GAP = 5
#: the default (nearest, farthest) frame a rollout pair ends at (the arrival when the walk is shorter)
ROLLOUT_GAP = (2, ROLLOUT_MAX_GAP)
#: the motions a rollout pair may hold: the paper's local range (a way behind the gaze is turned to by the left in
#: 45° steps, :data:`~lime_sim.data.trajectories.WALK_FROM_TURN_DEG`, so its pairs turn 90–135°, not an ambiguous 180°)
ROLLOUT_FILTER = DisplacementFilter()
EPISODES_PER_SHARD = 4


def rollout_table_dirs(paths: list[str]) -> list[Path]:
    """The run folders (each with config.yaml and episodes.jsonl) under the given navigate outputs: a run folder
    itself, or a ``navigate --episodes`` table folder holding one run folder per policy."""
    out: list[Path] = []
    for p in paths:
        root = Path(p)
        if (root / "config.yaml").is_file() and (root / "episodes.jsonl").is_file():
            out.append(root)
            continue
        subs = sorted(d for d in root.glob("*/") if (d / "config.yaml").is_file() and (d / "episodes.jsonl").is_file())
        if not subs:
            raise FileNotFoundError(f"{root}: not a navigate run (no config.yaml + episodes.jsonl here or one level down)")
        out += subs
    return out


#: what the expert does from a visited state, per episode family: walk the way to the target asking "go to <it>"
#: (navigation, target-approaching), walk the way to it asking "find <it>" (exploration: a search that knows where it
#: is turns toward it in its room and walks out through the door toward it when it is elsewhere), or move to the
#: example's goal view (perspective-shift)
EXPERTS = {"navigate": "walk_to", "target_approaching": "walk_to", "exploration": "search_to",
           "perspective_shift": "goal_view"}


def read_rollouts(paths: list[str]) -> list[dict]:
    """One dict per finished episode: run, episode id, preset, scene seed, target, family, goal view (benchmark
    runs) and the visited states (``T`` camera pose, ``base`` base xy before the step, ``step``).

    Navigate runs (``lime-sim navigate --split train``) give every visited state. Benchmark runs (``lime-sim
    evaluate --benchmark B``, B made by ``evaluate generate --split train``) give the states up to the first step
    whose view the judge passed (the example succeeded there; what the camera did after it is not asked), all of
    them and the last pose when it never did."""
    from lime_sim.tasks.runs import load_run_config, read_episodes
    from lime_sim.world.splits import split_of

    eps: list[dict] = []
    for ri, run_dir in enumerate(rollout_table_dirs(paths)):
        cfg = load_run_config(str(run_dir))
        if cfg.task not in ("navigate", "evaluate"):
            raise ValueError(f"{run_dir}: a {cfg.task!r} run; rollouts are navigate runs (lime-sim navigate --split "
                             "train) or benchmark runs on a train-split set (lime-sim evaluate --benchmark B)")
        ecfgs = {c.episode_id: c for c in cfg.episode_configs(None)}
        for rec in read_episodes(str(run_dir / "episodes.jsonl")):
            if rec.get("status") != "ok":
                continue
            ec = ecfgs[rec["episode_id"]]
            if split_of(ec.scene_seed) != "train":
                raise ValueError(f"{run_dir}: episode {rec['episode_id']} is on scene seed {ec.scene_seed} of the "
                                 f"{split_of(ec.scene_seed)!r} split; only train-split rollouts may become training data "
                                 "(lime-sim navigate --split train, lime-sim evaluate generate --split train)")
            steps_path = run_dir / "episodes" / f"ep_{rec['episode_id']:05d}" / "steps.jsonl"
            if not steps_path.is_file():
                raise FileNotFoundError(f"{steps_path}: the episode's steps (navigate and evaluate record them by default)")
            steps = [json.loads(line) for line in steps_path.read_text().splitlines() if line.strip()]
            family, goal = "navigate", None
            if cfg.task == "evaluate":
                family = str(ec.labels.get("family", ""))
                if family not in EXPERTS:
                    raise ValueError(f"{run_dir}: episode {rec['episode_id']} has no benchmark family (labels: {ec.labels})")
                goal = (ec.extras.get("target") or {}).get("T_world_goal")
                if family == "perspective_shift" and goal is None:
                    raise ValueError(f"{run_dir}: perspective-shift episode {rec['episode_id']} has no goal view")
                if rec.get("success") and rec.get("success_step") is not None:
                    steps = [s for s in steps if int(s["step"]) <= int(rec["success_step"])]
            states = []
            base = np.asarray(ec.start[:2], float) if ec.start is not None else None
            look = None  # what the own stop's look read in the state a step left the robot in (the next state)
            for s in steps:
                states.append({"step": int(s["step"]), "T": np.asarray(s["T_world_cam_before"], float), "base": base,
                               "look": look})
                base = np.asarray(s["base_xy_yaw"][:2], float) if s.get("base_xy_yaw") is not None else base
                look = step_look(s)
            if steps and not rec.get("success"):  # where the last step left it: the state it would have faced next
                states.append({"step": int(steps[-1]["step"]) + 1, "T": np.asarray(steps[-1]["T_world_cam"], float),
                               "base": base, "look": look})
            eps.append({"run": ri, "run_dir": str(run_dir), "episode_id": int(rec["episode_id"]), "preset": ec.scene,
                        "scene_seed": int(ec.scene_seed), "target": ec.target, "success": bool(rec.get("success")),
                        "family": family, "goal": None if goal is None else np.asarray(goal, float).tolist(),
                        "states": states})
    return eps


def step_look(step: dict) -> dict | None:
    """What a navigate step's record says of the view it ended in: ``said_in_view`` (the own stop's look:
    the pointer's not-in-view probability below the shipped rule's
    :data:`~lime_sim.tasks.nav_stop.OWN_STOP` threshold) and ``visible`` (the judge saw target pixels); None
    when the step recorded no look (``--stop judge`` runs, benchmark runs)."""
    from lime_sim.tasks.nav_stop import OWN_STOP

    sl, judge = step.get("stop_look"), step.get("judge")
    if not isinstance(sl, dict) or not isinstance(judge, dict) or sl.get("not_in_view") is None:
        return None
    return {"said_in_view": float(sl["not_in_view"]) < OWN_STOP.max_not_in_view,
            "visible": int(judge.get("visible_px") or 0) > 0}


#: which visited states :func:`select_states` keeps: ``all`` of them, or ``false_sightings``: those whose view the
#: pointer called "in view" while the judge saw none of the target (the pointer's hard negatives, found in closed loop)
STATE_SELECTIONS = ("all", "false_sightings")


def select_states(states: list[dict], which: str = "all") -> list[dict]:
    """The visited states :data:`STATE_SELECTIONS` ``which`` names, in order; ValueError for another name."""
    if which not in STATE_SELECTIONS:
        raise ValueError(f"unknown state selection {which!r}; known: {', '.join(STATE_SELECTIONS)}")
    if which == "all":
        return list(states)
    return [s for s in states if s.get("look") and s["look"]["said_in_view"] and not s["look"]["visible"]]


def check_gap(gap: tuple[int, int]) -> tuple[int, int]:
    """``gap`` as (nearest, farthest) frame indices; ValueError unless 1 ≤ nearest ≤ farthest ≤ 20."""
    lo, hi = (int(g) for g in gap)
    if not 1 <= lo <= hi <= 20:
        raise ValueError(f"rollout gap must be 1 ≤ MIN ≤ MAX ≤ 20 frames (0.35 m each), got {lo}:{hi}")
    return lo, hi


def rollout_pairs(traj: Trajectory, valid: np.ndarray, n: int, rng: np.random.Generator,
                  flt: DisplacementFilter = ROLLOUT_FILTER, gap: tuple[int, int] = ROLLOUT_GAP) -> list[tuple[int, int]]:
    """Up to ``n`` pairs (0, j) from the visited state: j from ``gap[0]`` (2) to ``gap[1]`` (:data:`ROLLOUT_MAX_GAP`)
    frames along the way, or the arrival (the last frame) when it is that near; nearer frames only when nothing that
    far passes."""
    lo, hi = check_gap(gap)
    N = len(traj)
    if N < 2 or not valid[0]:
        return []
    cands = [j for j in range(1, min(hi, N - 1) + 1)
             if valid[j] and flt.accepts(relative(traj.T_world_cam[0], traj.T_world_cam[j]))]
    far = [j for j in cands if j >= lo] or [j for j in cands if j >= min(2, lo)] or cands
    pick = sorted(int(far[i]) for i in rng.permutation(len(far))[:n])
    return [(0, j) for j in pick]


def mine_rollout_episode(ep: dict, backend, cfg: MineConfig, labeller, pairs_per_state: int = 2,
                         gap: tuple[int, int] = ROLLOUT_GAP) -> tuple[dict, list, dict]:
    """Frames and labelled pairs of one rollout episode (every visited state a :func:`walk_from` clip)."""
    from lime_sim.world.catalog import load_scene

    t0 = time.perf_counter()
    scene = load_scene(ep["preset"], ep["scene_seed"])
    backend.load_scene(scene)
    inst = scene.by_name(ep["target"])
    nav = _Nav(scene)
    rng = np.random.default_rng([cfg.seed, ep["scene_seed"], ep["run"], ep["episode_id"]])
    frames: dict[str, bytes] = {}
    records: list[dict] = []
    n_frames = skipped = 0
    expert = EXPERTS[ep.get("family", "navigate")]
    for st in ep["states"]:
        Ts: np.ndarray | None
        if expert == "goal_view":  # perspective-shift: the example's goal view, one move from wherever it stands
            Ts = np.stack([st["T"], np.asarray(ep["goal"], float)])
            activity = "goal_view"
        else:
            Ts = walk_from(nav, inst, rng, cfg.trajectories, st["T"], st["base"])
            activity = expert
        if Ts is None:
            skipped += 1
            continue
        Ts = Ts[: gap[1] + 1]
        traj = Trajectory("rollout", activity, Ts, cfg.trajectories.intrinsics(rng), ep["scene_seed"], target=inst.name,
                          name=f"r{ep['run']}e{ep['episode_id']}k{st['step']:02d}")
        render_trajectory(backend, traj)
        n_frames += len(traj)
        valid = np.array([frame_valid(f, 0.3, 0.15) if i == 0 else frame_valid(f) and camera_ok(scene, T)
                          for i, (f, T) in enumerate(zip(traj.frames, traj.T_world_cam, strict=True))])
        if expert == "goal_view":
            pairs = [(0, 1)] if valid.all() and ROLLOUT_FILTER.accepts(relative(Ts[0], Ts[1])) else []
        else:
            pairs = rollout_pairs(traj, valid, pairs_per_state, rng, gap=gap)
        prefix = f"s{ep['scene_seed']}/{traj.name}"
        recs, used = label_pairs(traj, pairs, labeller, scene, rng, cfg.heldout_per_intent, prefix, cfg.split)
        for r in recs:
            r["rollout"] = {"run_dir": ep["run_dir"], "episode_id": ep["episode_id"], "step": st["step"],
                            "family": ep.get("family", "navigate")}
        records += recs
        for k in sorted(used):
            frames[f"{prefix}/{k:03d}"] = encode_jpeg(traj.frames[k].rgb, cfg.jpeg_quality)
        traj.frames = []
    return frames, records, {"scene_seed": ep["scene_seed"], "episode_id": ep["episode_id"], "states": len(ep["states"]),
                             "skipped": skipped, "rendered": n_frames, "seconds": time.perf_counter() - t0}


def _mine_rollout_shard(args) -> dict:
    root, k, eps, cfg_dict, pairs_per_state, gap = args
    from lime_sim.tasks.worker import Worker

    cfg = MineConfig(**cfg_dict)
    worker = Worker.default()
    backend = worker.backend(cfg.renderer, cfg.backend)
    worker.scene_changed()
    labeller = make_labeller(cfg.labeller, **cfg.labeller_options)
    t0 = time.perf_counter()
    frames: dict[str, bytes] = {}
    records: list[dict] = []
    per = []
    for ep in eps:
        ep = {**ep, "states": [{**s, "T": np.asarray(s["T"]), "base": None if s["base"] is None else np.asarray(s["base"])}
                               for s in ep["states"]]}
        fr, recs, info = mine_rollout_episode(ep, backend, cfg, labeller, pairs_per_state, gap)
        frames.update(fr)
        records += recs
        per.append(info)
    summary = {"shard": k, "episodes": per, "seconds": time.perf_counter() - t0, "rendered": sum(p["rendered"] for p in per)}
    write_shard(root, k, frames, records, summary)
    return summary


def thin_states(states: list[dict], k: int | None) -> list[dict]:
    """At most ``k`` of an episode's visited states: the first (the episode's start) and ``k - 1`` spread evenly over
    the rest, in order; all of them when ``k`` is None or not smaller."""
    if k is None or len(states) <= k:
        return list(states)
    if k < 1:
        raise ValueError(f"states per episode must be ≥ 1, got {k}")
    rest = np.linspace(1, len(states) - 1, k - 1).round().astype(int) if k > 1 else np.array([], int)
    return [states[0]] + [states[int(i)] for i in rest]


def mine_rollouts(paths: list[str], out: str | Path, cfg: MineConfig | None = None, pairs_per_state: int = 2,
                  progress: bool = True, gap: tuple[int, int] = ROLLOUT_GAP, max_states: int | None = None,
                  states: str = "all") -> dict:
    """Mine the visited states of rollouts (train split only) into a dataset at ``out`` (resumable); pairs
    end ``gap`` frames along the way (:func:`rollout_pairs`); the states :func:`select_states` ``states`` keeps,
    at most ``max_states`` of them per episode (:func:`thin_states`)."""
    from tqdm import tqdm

    from lime_sim.data.mining import init_worker

    cfg = cfg or MineConfig(split="train")
    if cfg.split != "train":
        raise ValueError(f"rollout datasets are training data: MineConfig.split must be 'train', got {cfg.split!r}")
    if pairs_per_state < 1:
        raise ValueError(f"pairs_per_state must be ≥ 1, got {pairs_per_state}")
    gap = check_gap(gap)
    eps = [{**e, "states": thin_states(select_states(e["states"], states), max_states)} for e in read_rollouts(paths)]
    if not eps:
        raise ValueError(f"no finished episodes in {', '.join(paths)}")
    if states != "all":  # episodes without such a state give nothing to mine
        eps = [e for e in eps if e["states"]]
    if not eps:
        raise ValueError(f"no visited state of {', '.join(paths)} is one of the {states!r} states (false sightings "
                         "are read from the steps' stop_look: rollouts of `lime-sim navigate --stop look` or --stop own)")
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    meta_path = root / "dataset.json"
    sources = [str(Path(p).resolve()) for p in paths]
    if meta_path.is_file():
        old = json.loads(meta_path.read_text())
        if old.get("rollouts") != sources or old.get("config", {}).get("seed") != cfg.seed:
            raise ValueError(f"{root} holds a dataset mined from other rollouts or with another seed; use a new --out")
        if old.get("max_states") != max_states:
            raise ValueError(f"{root} holds a dataset mined with {old.get('max_states') or 'all'} states per episode, "
                             f"not {max_states or 'all'}; use a new --out")
        if old.get("state_selection", "all") != states:
            raise ValueError(f"{root} holds a dataset mined from {old.get('state_selection', 'all')!r} states, not {states!r}; "
                             "use a new --out")
        if tuple(old.get("gap", ROLLOUT_GAP)) != gap:
            raise ValueError(f"{root} holds a dataset mined with rollout gap {':'.join(map(str, old.get('gap', ROLLOUT_GAP)))}"
                             f", not {gap[0]}:{gap[1]}; use a new --out")
    d = _cfg_dict(cfg)
    seeds = sorted({e["scene_seed"] for e in eps})
    meta_path.write_text(json.dumps({"format": FORMAT, "config": d, "split": "train", "rollouts": sources,
                                     "seeds": [seeds[0], seeds[-1]], "n_seeds": len(seeds),
                                     "episodes": len(eps), "states": sum(len(e["states"]) for e in eps),
                                     "pairs_per_state": pairs_per_state, "gap": list(gap), "max_states": max_states, "state_selection": states, "created": time.strftime("%Y-%m-%d %H:%M:%S")},
                                    indent=1))
    plain = [{**e, "states": [{**s, "T": s["T"].tolist(), "base": None if s["base"] is None else s["base"].tolist()}
                              for s in e["states"]]} for e in eps]
    B = EPISODES_PER_SHARD
    jobs = [(str(root), k, plain[k * B : (k + 1) * B], d, pairs_per_state, gap) for k in range((len(plain) + B - 1) // B)]
    todo = [j for j in jobs if not shard_done(root, j[1])]
    bar = tqdm(total=len(plain), initial=len(plain) - sum(len(j[2]) for j in todo), unit="episode", disable=not progress)
    t0 = time.perf_counter()
    n_pairs = 0
    pool = None
    it: Iterator[dict]
    if cfg.workers == 1:
        it = map(_mine_rollout_shard, todo)
    else:
        import multiprocessing as mp

        pool = mp.get_context("spawn").Pool(cfg.workers, initializer=init_worker, initargs=(cfg.renderer, 1, cfg.backend))
        it = pool.imap_unordered(_mine_rollout_shard, todo)
    try:
        for s in it:
            bar.update(len(s["episodes"]))
            n_pairs += json.loads((root / "shards" / f"shard-{s['shard']:05d}.json").read_text())["pairs"]
            bar.set_postfix(pairs=n_pairs)
    finally:
        bar.close()
        if pool is not None:
            pool.close()
            pool.join()
    stats = finalize(root, cfg.balance)
    stats["mining"] = {"new_pairs": n_pairs, "seconds": time.perf_counter() - t0, "shards_mined": len(todo),
                       "shards_skipped": len(jobs) - len(todo), "episodes": len(eps)}
    (root / "stats.json").write_text(json.dumps(stats, indent=1))
    return stats


__all__ = ["EXPERTS", "ROLLOUT_FILTER", "ROLLOUT_GAP", "ROLLOUT_MAX_GAP", "STATE_SELECTIONS", "check_gap", "mine_rollout_episode", "mine_rollouts", "read_rollouts",
           "rollout_pairs", "rollout_table_dirs", "select_states", "step_look", "thin_states"]
