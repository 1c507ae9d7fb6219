"""Run folders: many episodes of one configuration, serial or in a process pool, resumable.

Layout of ``runs/<task>-<UTC time>-<short id>/`` (or ``--out DIR``)::

    config.yaml        the resolved RunConfig (what --resume reads back)
    episodes.jsonl     one EpisodeResult per finished episode (appended atomically; sorted by id at the end)
    episodes/ep_00000/ steps.jsonl, camera.gif, topdown.png, ... (the episode's recorders)
    summary.json       aggregate numbers
    report.md          tables and the per-episode pictures

An episode is written to ``episodes.jsonl`` only once it has finished, with a single ``write`` of
one line on an ``O_APPEND`` descriptor followed by ``fsync``; a torn last line (a kill mid-write)
is dropped on resume. ``--resume`` re-runs every episode that has no line (its folder is cleared
first) and never duplicates one.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field

from lime_sim.tasks.config import EpisodeConfig
from lime_sim.tasks.recorders import dumps
from lime_sim.tasks.records import strip_timing

RUNS_DIR = "runs"


class RunConfig(BaseModel):
    """A run: ``episodes`` episodes of ``episode`` (ids 0 … n−1), all from one run seed."""

    model_config = ConfigDict(extra="forbid")

    task: str = "run"
    seed: int = 0
    episodes: int = Field(1, ge=1, le=100_000)
    vary_scene_seed: bool = Field(False, description="Episode i uses scene seed episode.scene_seed + i.")
    episode: EpisodeConfig = Field(default_factory=EpisodeConfig)
    overrides: list[dict[str, Any]] = Field(
        default_factory=list, description="Per-episode field overrides of `episode` (heterogeneous runs: benchmark, "
                                          "comparisons); when given, `episodes` is its length.")
    provenance: list[dict[str, Any]] = Field(
        default_factory=list, description="What the run ran, written when it starts (policy, checkpoint name, version "
                                          "and sha256, strategy, stop rule, judge); informational, never read back.")

    def episode_configs(self, run_dir: str | None) -> list[EpisodeConfig]:
        out = []
        n = len(self.overrides) if self.overrides else self.episodes
        base = self.episode.model_dump(mode="json")
        for i in range(n):
            upd: dict[str, Any] = {"task": self.task, "run_seed": self.seed, "episode_id": i,
                                   "out_dir": os.path.join(run_dir, "episodes", f"ep_{i:05d}") if run_dir else None}
            if self.vary_scene_seed:
                upd["scene_seed"] = self.episode.scene_seed + i
            if self.overrides:
                merged = {**base, **self.overrides[i], **{k: v for k, v in upd.items() if k != "run_seed"}}
                merged.setdefault("run_seed", self.seed)
                if "run_seed" not in self.overrides[i]:
                    merged["run_seed"] = self.seed
                out.append(EpisodeConfig.model_validate(merged))
            else:
                out.append(self.episode.model_copy(update=upd))
        return out


class RunConfigError(ValueError):
    """A run folder's config.yaml cannot be read back (missing, not YAML, not a RunConfig); names file and why."""


def load_run_config(run_dir: str) -> RunConfig:
    """The RunConfig recorded in ``run_dir/config.yaml``; :class:`RunConfigError` when it is unreadable or invalid."""
    from pydantic import ValidationError

    path = os.path.join(run_dir, "config.yaml")
    if not os.path.isfile(path):
        raise RunConfigError(f"{run_dir} is not a run folder (it has no config.yaml)")
    try:
        with open(path, "rb") as f:
            data = yaml.safe_load(f.read().decode("utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError, RecursionError) as e:
        raise RunConfigError(f"{path}: cannot be read as YAML ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                             f"the run folder's config is corrupt") from None
    if not isinstance(data, dict):
        raise RunConfigError(f"{path}: expected a RunConfig mapping (task, seed, episodes, episode, ...), "
                             f"got {type(data).__name__}; the run folder's config is corrupt")
    data.pop("type", None)
    try:
        return RunConfig.model_validate(data)
    except ValidationError as e:
        probs = "; ".join(f"{'.'.join(str(p) for p in err.get('loc', ())) or 'value'}: "
                          f"{str(err.get('msg', '')).removeprefix('Value error, ')}" for err in e.errors()[:5])
        raise RunConfigError(f"{path}: not a valid RunConfig ({e.error_count()} problem"
                             f"{'s' if e.error_count() > 1 else ''}: {probs})") from None
    except RecursionError:
        raise RunConfigError(f"{path}: nested too deeply; the run folder's config is corrupt") from None


def new_run_dir(task: str, root: str = RUNS_DIR) -> str:
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    return os.path.join(root, f"{task}-{stamp}-{uuid.uuid4().hex[:6]}")


def append_line(path: str, record: dict) -> None:
    """Append one JSON line atomically (one write on an O_APPEND descriptor, then fsync)."""
    data = (dumps(record) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


def read_episodes(path: str) -> list[dict]:
    """Finished episodes of a run; a torn (unparseable) last line is ignored, duplicates keep the first."""
    out: list[dict] = []
    seen: set = set()
    if not os.path.exists(path):
        return out
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if rec.get("episode_id") in seen:
                continue
            seen.add(rec.get("episode_id"))
            out.append(rec)
    return out


def _repair(path: str, records: list[dict]) -> None:
    """Rewrite episodes.jsonl from parsed records (drops a torn line), sorted by episode id, atomically."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        for r in sorted(records, key=lambda r: r["episode_id"]):
            f.write(dumps(r) + "\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _run_one(cfg_dict: dict) -> dict:
    from lime_sim.tasks.episode import run_episode

    cfg = EpisodeConfig.model_validate(cfg_dict)
    if cfg.out_dir and os.path.isdir(cfg.out_dir):
        shutil.rmtree(cfg.out_dir)  # leftovers of an interrupted attempt
    return run_episode(cfg).to_dict()


_WATCHING = False


def _exit_with_parent(parent_pid: int, interval_s: float = 0.5) -> None:
    """A daemon thread that ends this worker process as soon as its parent has gone (kill -9 of the parent
    would otherwise leave the pool's workers, and with them the resource tracker, blocked on a pipe for ever)."""
    import threading
    import time

    global _WATCHING
    if _WATCHING:  # once per process (a Ray worker calls the initializer for every task)
        return
    _WATCHING = True

    def watch() -> None:
        while True:
            time.sleep(interval_s)
            if os.getppid() != parent_pid:  # re-parented: the run that started us is dead
                os._exit(3)

    threading.Thread(target=watch, name="lime-sim-parent-watch", daemon=True).start()


def _init_worker(parent_pid: int | None = None) -> None:
    # the parent's pid comes from the parent: a worker that starts after its parent died must not take init's
    parent_pid = parent_pid or os.getppid()
    if os.getppid() != parent_pid:
        os._exit(3)
    _exit_with_parent(parent_pid)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass


def what_runs(config: RunConfig) -> list[dict[str, Any]]:
    """The distinct (policy, checkpoint, strategy, stop rule, judge) combinations of a run's episodes."""
    return what_episodes_run(config.episode_configs(None))


def what_episodes_run(configs: list[EpisodeConfig]) -> list[dict[str, Any]]:
    """:func:`what_runs` for a list of episode configs (a team's robots)."""
    from lime_sim.policy.checkpoint_info import checkpoint_summary

    seen: list[dict[str, Any]] = []
    for c in configs:
        d: dict[str, Any] = {"policy": c.policy.name}
        if "checkpoint" in c.policy.params or c.policy.name == "lime":
            d["checkpoint"] = checkpoint_summary(c.policy.params.get("checkpoint"))
        d.update(strategy=c.strategy.name, stop=c.stop.name, judge=c.judge.name)
        if d not in seen:
            seen.append(d)
    return seen


def format_what_runs(rows: list[dict[str, Any]]) -> list[str]:
    out = []
    for d in rows:
        ck = d.get("checkpoint")
        cks = ""
        if ck:
            cks = (f", checkpoint {ck['name']} ({ck['version']}, sha256 {ck['sha256'][:12]})" if ck.get("sha256")
                   else f", checkpoint {ck['name']} ({ck.get('error', 'unreadable')})")
        out.append(f"{d['policy']}{cks}, strategy {d['strategy']}, stop {d['stop']}, judge {d['judge']}")
    return out


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """The local process pool of a run: spawned workers that exit when this process dies (even by kill -9)."""
    import multiprocessing as mp

    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                               initargs=(os.getpid(),))


def run(config: RunConfig | None = None, out: str | None = None, resume: str | None = None, workers: int = 1,
        quiet: bool = False, root: str = RUNS_DIR, ray: str | None = None) -> str:
    """Run (or finish, with ``resume``) a run folder; returns its path.

    ``ray``: None for this machine (serial or ``workers`` processes), ``"auto"`` or a cluster address
    to run the same episode function as Ray tasks (:mod:`lime_sim.tasks.ray_runner`).
    """
    if resume:
        run_dir = resume
        config = load_run_config(run_dir)
    else:
        config = config or RunConfig()
        run_dir = out or new_run_dir(config.task, root)
        os.makedirs(run_dir, exist_ok=True)
        if os.path.exists(os.path.join(run_dir, "episodes.jsonl")) and read_episodes(os.path.join(run_dir, "episodes.jsonl")):
            raise FileExistsError(f"{run_dir} already holds finished episodes; use --resume {run_dir} to finish it")
        config = config.model_copy(update={"provenance": what_runs(config)})
        with open(os.path.join(run_dir, "config.yaml"), "w") as f:
            yaml.safe_dump({"type": "lime_sim.tasks.runs.RunConfig", **config.model_dump(mode="json")}, f, sort_keys=False)
    for line in format_what_runs(config.provenance or what_runs(config)):
        print(f"[{config.task}] {line}", flush=True)
    ep_path = os.path.join(run_dir, "episodes.jsonl")
    done = read_episodes(ep_path)
    _repair(ep_path, done)
    done_ids = {r["episode_id"] for r in done}
    todo = [c for c in config.episode_configs(run_dir) if c.episode_id not in done_ids]
    from tqdm import tqdm

    bar = tqdm(total=len(config.overrides) or config.episodes, initial=len(done_ids), desc=config.task, unit="ep", disable=quiet)
    if ray and todo:
        # the same pure episode function as Ray tasks; results merged exactly like the pool's
        from lime_sim.tasks.ray_runner import map_episodes

        for rec in map_episodes([c.model_dump(mode="json") for c in todo], address=ray, quiet=quiet):
            append_line(ep_path, rec)
            bar.update(1)
    elif workers <= 1:
        from lime_sim.tasks.episode import run_episode
        from lime_sim.tasks.worker import Worker

        worker = Worker.default()  # this process's backend, scenes and policies, kept between the run's episodes
        for c in todo:
            if c.out_dir and os.path.isdir(c.out_dir):
                shutil.rmtree(c.out_dir)
            rec = run_episode(c, progress=not quiet, worker=worker).to_dict()
            append_line(ep_path, rec)
            bar.update(1)
    elif todo:
        with worker_pool(workers) as ex:
            futs = [ex.submit(_run_one, c.model_dump(mode="json")) for c in todo]
            for fut in as_completed(futs):
                append_line(ep_path, fut.result())
                bar.update(1)
    bar.close()
    records = read_episodes(ep_path)
    _repair(ep_path, records)
    write_summary(run_dir, config, records)
    return run_dir


def _mean(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return float(np.mean(xs)) if xs else None


def summarize(records: list[dict]) -> dict:
    ok = [r for r in records if r["status"] == "ok"]
    n = len(ok)
    m = lambda k: _mean([r["metrics"].get(k) for r in ok])  # noqa: E731
    t = lambda k: _mean([r["timing"].get(k) for r in ok])  # noqa: E731
    return {
        "episodes": len(records), "errors": len(records) - n,
        "SR": sum(r["success"] for r in ok) / n if n else None,
        "CA_SR": sum(r["ca_success"] for r in ok) / n if n else None,
        "mean_steps": _mean([r["steps"] for r in ok]), "mean_cost": _mean([r["cost"] for r in ok]),
        "mean_steps_to_success": _mean([r["success_step"] for r in ok]),
        "mean_camera_path_m": m("camera_path_m"), "mean_base_path_m": m("base_path_m"),
        "plan_failures": sum(r["metrics"].get("plan_failures", 0) for r in ok),
        "plan_attempts": sum(r["metrics"].get("plan_attempts", 0) for r in ok),
        "collisions": sum(r["metrics"].get("collisions", 0) for r in ok),
        "timing": {"mean_policy_ms": t("mean_policy_ms"), "mean_plan_ms": t("mean_plan_ms"),
                   "mean_solve_ms": t("mean_solve_ms"), "mean_overhead_ms": t("mean_overhead_ms"),
                   "mean_step_ms": t("mean_step_ms"), "mean_episode_ms": t("episode_ms")},
    }


def write_summary(run_dir: str, config: RunConfig, records: list[dict]) -> dict:
    s = summarize(records)
    with open(os.path.join(run_dir, "summary.json"), "w") as f:
        json.dump(s, f, indent=2, sort_keys=True)
    ep = config.episode
    L = [f"# {config.task}: {ep.policy.name} / {ep.strategy.name} on {ep.scene} (run seed {config.seed})", "",
         f"Intent source `{ep.intent.name}` {json.dumps(ep.intent.params)}, judge `{ep.judge.name}`, "
         f"embodiment `{ep.embodiment}`, {ep.n_samples} samples per step, at most {ep.stop.max_steps} steps, "
         f"budget {ep.stop.budget:g}.", "",
         "| episodes | errors | SR | CA-SR | mean steps | mean cost | camera path (m) | plan failures / attempts | collisions |",
         "|---|---|---|---|---|---|---|---|---|",
         f"| {s['episodes']} | {s['errors']} | {_fmt(s['SR'])} | {_fmt(s['CA_SR'])} | {_fmt(s['mean_steps'])} | "
         f"{_fmt(s['mean_cost'])} | {_fmt(s['mean_camera_path_m'])} | {s['plan_failures']} / {s['plan_attempts']} | {s['collisions']} |",
         "", "Mean times per step (ms): " + ", ".join(f"{k.removeprefix('mean_').removesuffix('_ms')} {_fmt(v)}"
                                                      for k, v in s["timing"].items() if v is not None), "",
         "## Episodes", ""]
    for r in sorted(records, key=lambda r: r["episode_id"]):
        d = f"episodes/ep_{r['episode_id']:05d}"
        L.append(f"### Episode {r['episode_id']}: {'success' if r['success'] else 'no success'} "
                 f"({r['steps']} steps, cost {r['cost']:.1f}, stopped by {r['stopped_by']})")
        L.append("")
        if r["status"] != "ok":
            L += ["```", (r.get("error") or "").strip(), "```", ""]
            continue
        L.append(f"Intent: “{r['intent']}”")
        L.append("")
        arts = r.get("artefacts", {})
        if "topdown" in arts:
            L.append(f"![top-down map, episode {r['episode_id']}]({d}/{arts['topdown']})")
        if "gif" in arts:
            L.append(f"![hand camera, episode {r['episode_id']}]({d}/{arts['gif']})")
        L.append("")
    with open(os.path.join(run_dir, "report.md"), "w") as f:
        f.write("\n".join(L) + "\n")
    return s


def _fmt(v) -> str:
    return "–" if v is None else f"{v:.3g}" if isinstance(v, float) else str(v)


def comparable(records: list[dict]) -> list[dict]:
    """Records without timings and run-folder paths, for equality across runs."""
    return [strip_timing({k: v for k, v in r.items()}) for r in sorted(records, key=lambda r: r["episode_id"])]
