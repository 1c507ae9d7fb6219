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
first) and never duplicates one; a line that is not a finished episode of this run (an id outside it, a
record without its keys) is moved to ``episodes.stale.jsonl`` with a warning and never counted.

Every config is checked whole (:func:`check_run_config`) before its run folder exists.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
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
    seed: int = Field(0, ge=0, le=2**63 - 1)
    episodes: int = Field(1, ge=1, le=100_000)
    vary_scene_seed: bool = Field(False, description="Episode i uses scene seed episode.scene_seed + i.")
    episode: EpisodeConfig = Field(default_factory=EpisodeConfig)
    overrides: list[dict[str, Any]] = Field(
        default_factory=list, max_length=100_000, description="Per-episode field overrides of `episode` (heterogeneous runs: benchmark, "
                                          "comparisons); when given, `episodes` is its length.")
    provenance: list[dict[str, Any]] = Field(
        default_factory=list, description="What the run ran, written when it starts (policy, checkpoint name, version "
                                          "and sha256, close-ups and their overrule, strategy, stop rule, judge); read back only to resume "
                                          "a run that started before one of LIME's later behaviours without it.")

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
        before = self.lime_before()
        if before:
            out = [_lime_as_before(c, before) for c in out]
        return out

    def before_close_ups(self) -> bool:
        """A run that started before LIME's pointer had close-ups (its provenance names a ``lime`` row without
        ``close_ups``): its LIME episodes run and are analysed without them, as they started."""
        return "zoom" in self.lime_before()

    def lime_before(self) -> dict[str, float]:
        """The LIME parameters a run that started before a behaviour existed keeps as it started (a ``lime`` row of
        its provenance without that behaviour's key, :data:`LIME_SINCE`): ``{param: the value before}``."""
        out: dict[str, float] = {}
        for d in self.provenance:
            if d.get("policy") != "lime":
                continue
            for key, param, value in LIME_SINCE:
                if key not in d:
                    out.setdefault(param, value)
        return out


#: LIME behaviours added after runs existed: (the provenance key that records it, the policy parameter, its value in
#: runs that started before it) — the pointer's close-ups, then a confident close-up overruling the whole image
LIME_SINCE = (("close_ups", "zoom", 0.0), ("close_up_overrule_px", "zoom_overrule", 0.0))


def _lime_as_before(c: EpisodeConfig, before: dict[str, float]) -> EpisodeConfig:
    if c.policy.name != "lime":
        return c
    params = {**{k: v for k, v in before.items() if k not in c.policy.params}, **c.policy.params}
    return c.model_copy(update={"policy": c.policy.model_copy(update={"params": params})})


class RunConfigError(ValueError):
    """A run config (a --config file or a run folder's config.yaml) that cannot be read or is invalid; names file and why."""


#: the largest config.yaml / --config file read (bytes)
MAX_CONFIG_BYTES = 64 * 1024 * 1024

#: run-folder tasks written by a command other than ``lime-sim run`` → that command (its --resume finishes them
#: with the right report; ``run --resume`` would overwrite it with a generic one)
TASK_COMMANDS = {"evaluate": "evaluate", "navigate": "navigate", "scan": "scan", "compare-scan": "compare",
                 "throughput": "perf throughput", "mission": "mission"}


def read_run_config(path: str, what: str = "run config") -> RunConfig:
    """A RunConfig YAML file read with the one safe loader (regular file, size, UTF-8, alias and depth budget) and
    validated; :class:`RunConfigError` naming the file, the key path and the expectation."""
    from pydantic import ValidationError

    from lime_sim.world.spec import read_yaml_file

    data = read_yaml_file(path, what, MAX_CONFIG_BYTES, RunConfigError)
    if not isinstance(data, dict):
        raise RunConfigError(f"{path}: expected a RunConfig mapping (task, seed, episodes, episode, ...), "
                             f"got {type(data).__name__}")
    data.pop("type", None)
    try:
        return RunConfig.model_validate(data)
    except ValidationError as e:
        probs = "; ".join(f"{'.'.join(str(p) for p in err.get('loc', ())) or 'value'}: "
                          f"{str(err.get('msg', '')).removeprefix('Value error, ')}" for err in e.errors()[:5])
        raise RunConfigError(f"{path}: not a valid RunConfig ({e.error_count()} problem"
                             f"{'s' if e.error_count() > 1 else ''}: {probs})") from None
    except RecursionError:
        raise RunConfigError(f"{path}: nested too deeply") from None


def load_run_config(run_dir: str) -> RunConfig:
    """The RunConfig recorded in ``run_dir/config.yaml``; :class:`RunConfigError` when it is unreadable or invalid."""
    path = os.path.join(run_dir, "config.yaml")
    if not os.path.isfile(path):
        raise RunConfigError(f"{run_dir} is not a run folder (it has no config.yaml)")
    try:
        return read_run_config(path, "run folder config")
    except RunConfigError as e:
        raise RunConfigError(f"{e}; the run folder's config is corrupt") from None


def check_run_config(config: RunConfig, checkpoints: bool = False) -> None:
    """Everything about a run that can be checked without running it, before any run folder exists: every episode's
    config (overrides included) and every plug-in it names (registries, parameter names and values, recorder files
    inside the episode folder); with ``checkpoints`` also every checkpoint a policy names, loaded as the policy
    would. Raises :class:`RunConfigError` whose lines are ``key path: problem``."""
    from pydantic import ValidationError

    from lime_sim.tasks.config import component_problems

    n = len(config.overrides) if config.overrides else config.episodes
    base = config.episode.model_dump(mode="json")
    problems: list[str] = []
    seen: set[str] = set()
    for i in range(n):
        where = f"overrides[{i}]" if config.overrides else "episode"
        if config.overrides:
            try:
                c = EpisodeConfig.model_validate({**base, **config.overrides[i], "episode_id": i})
            except ValidationError as e:
                problems += [f"{where}.{'.'.join(str(p) for p in err.get('loc', ()))}: "
                             f"{str(err.get('msg', '')).removeprefix('Value error, ')}" for err in e.errors()[:3]]
                continue
        else:
            c = config.episode
        key = json.dumps([c.policy.model_dump(), c.intent.model_dump(), c.judge.model_dump(), c.strategy.model_dump(),
                          [m.model_dump() for m in c.metrics], [r.model_dump() for r in c.recorders], c.stop.name],
                         sort_keys=True, default=str)
        if key in seen:
            continue
        seen.add(key)
        problems += [f"{where}.{p}" for p in component_problems(c)]
        if len(problems) >= 10:
            break
    if not problems and checkpoints:
        problems += checkpoint_problems(config)
    if problems:
        more = f" (and more; the first {len(problems)} shown)" if len(problems) >= 10 else ""
        raise RunConfigError("; ".join(problems[:10]) + more)


def checkpoint_problems(config: RunConfig) -> list[str]:
    """``key path: why`` for every checkpoint of the run's policies that does not load as the policy would load it."""
    from lime_sim.policy.base import parse_policy_spec
    from lime_sim.policy.checkpoint import CheckpointError, verify_checkpoint
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    out: list[str] = []
    checked: set[str] = set()
    for c in config.episode_configs(None):
        name, spec = parse_policy_spec(c.policy.name)
        params = {**spec, **c.policy.params}
        if name != "lime":
            continue
        ck = params.get("checkpoint")
        if ck is None and (params.get("allow_random_init") or not (DEFAULT_CHECKPOINT / "config.json").is_file()):
            continue  # a random model, or the policy's own "no default checkpoint" error
        d = str(ck or DEFAULT_CHECKPOINT)
        if d in checked:
            continue
        checked.add(d)
        try:
            verify_checkpoint(d)
        except CheckpointError as e:
            where = "overrides" if config.overrides else "episode"
            out.append(f"{where}.policy.params.checkpoint: {d} is not a loadable LIME checkpoint: {e}")
    return out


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


#: keys every finished episode's record has (what the summary and the report read)
RECORD_KEYS = ("episode_id", "status", "success", "steps", "cost", "stopped_by")


def read_episodes(path: str) -> list[dict]:
    """Finished episodes of a run; a torn (unparseable) line, a line that is not UTF-8 and one that is not an episode
    record (no integer ``episode_id``) are ignored, duplicates keep the first."""
    out: list[dict] = []
    seen: set = set()
    if not os.path.isfile(path):
        return out
    with open(path, "rb") as f:
        for raw in f:
            try:
                line = raw.decode("utf-8").strip()
                rec = json.loads(line) if line else None
            except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
                continue
            eid = rec.get("episode_id") if isinstance(rec, dict) else None
            if not isinstance(rec, dict) or not isinstance(eid, int) or isinstance(eid, bool) or eid in seen:
                continue
            seen.add(eid)
            out.append(rec)
    return out


def split_stale(records: list[dict], n: int) -> tuple[list[dict], list[dict]]:
    """(records of this run's episodes 0 … n−1, the others): an id outside the run, or a record without the keys
    of a finished episode (``RECORD_KEYS``, a ``metrics`` and a ``timing`` mapping)."""
    ok: list[dict] = []
    stale: list[dict] = []
    for r in records:
        good = (0 <= r["episode_id"] < n and all(k in r for k in RECORD_KEYS)
                and isinstance(r.get("metrics", {}), dict) and isinstance(r.get("timing", {}), dict))
        (ok if good else stale).append(r)
    return ok, stale


def _repair(path: str, records: list[dict]) -> None:
    """Rewrite episodes.jsonl from parsed records (drops a torn line), sorted by episode id, atomically."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        for r in sorted(records, key=lambda r: r["episode_id"]):
            f.write(dumps(r) + "\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _drop_stale(run_dir: str, records: list[dict], n: int) -> list[dict]:
    """This run's records; the others are moved to ``episodes.stale.jsonl`` (kept, never counted) with a warning."""
    import sys

    ok, stale = split_stale(records, n)
    if stale:
        with open(os.path.join(run_dir, "episodes.stale.jsonl"), "a") as f:
            for r in stale:
                f.write(json.dumps(r, sort_keys=True, default=str) + "\n")
        ids = ", ".join(repr(r["episode_id"]) for r in stale[:5]) + (" ..." if len(stale) > 5 else "")
        print(f"warning: {len(stale)} record(s) of episodes.jsonl are not finished episodes of this run's {n} "
              f"(ids {ids}); moved to episodes.stale.jsonl, not counted (their episodes run again)",
              file=sys.stderr, flush=True)
    return ok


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


#: torch threads of every episode, whichever way it runs (serially, in a worker process, as a Ray task): a float
#: reduction split over another number of threads adds in another order, so the same seed would give other poses
EPISODE_TORCH_THREADS = 1


@contextmanager
def episode_threads() -> Iterator[None]:
    """This process runs episodes with :data:`EPISODE_TORCH_THREADS` torch threads (as the workers do) and gets its
    own setting back afterwards: serial, ``--workers N`` and ``--ray`` runs give the same records."""
    try:
        import torch
    except ImportError:  # pragma: no cover
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(EPISODE_TORCH_THREADS)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _init_worker(parent_pid: int | None = None) -> None:
    # the parent's pid comes from the parent: a worker that starts after its parent died must not take init's
    parent_pid = parent_pid or os.getppid()
    if os.getppid() != parent_pid:
        os._exit(3)
    _exit_with_parent(parent_pid)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(EPISODE_TORCH_THREADS)
    except ImportError:  # pragma: no cover
        pass


def what_runs(config: RunConfig) -> list[dict[str, Any]]:
    """The distinct (policy, checkpoint, strategy, stop rule, judge) combinations of a run's episodes."""
    return what_episodes_run(config.episode_configs(None))


def what_episodes_run(configs: list[EpisodeConfig]) -> list[dict[str, Any]]:
    """:func:`what_runs` for a list of episode configs (a team's robots)."""
    from lime_sim.policy.checkpoint_info import checkpoint_summary
    from lime_sim.policy.lime import LimePolicyConfig

    seen: list[dict[str, Any]] = []
    summaries: dict[str | None, dict[str, Any]] = {}  # each checkpoint's config.json read once, not per episode
    for c in configs:
        d: dict[str, Any] = {"policy": c.policy.name}
        if "checkpoint" in c.policy.params or c.policy.name == "lime":
            path = c.policy.params.get("checkpoint")
            if path not in summaries:
                summaries[path] = checkpoint_summary(path)
            d["checkpoint"] = summaries[path]
        if c.policy.name == "lime":
            d["close_ups"] = float(c.policy.params.get("zoom", LimePolicyConfig.zoom))
            d["close_up_overrule_px"] = float(c.policy.params.get("zoom_overrule", LimePolicyConfig.zoom_overrule))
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
        if d.get("close_ups") is not None:
            cks += f", close-ups ×{d['close_ups']:g}" if d["close_ups"] else ", no close-ups"
            if d["close_ups"] and d.get("close_up_overrule_px"):
                cks += f" (overrule beyond {d['close_up_overrule_px']:g} px)"
        out.append(f"{d['policy']}{cks}, strategy {d['strategy']}, stop {d['stop']}, judge {d['judge']}")
    return out


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """The local process pool of a run: spawned workers that exit when this process dies (even by kill -9)."""
    import multiprocessing as mp

    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                               initargs=(os.getpid(),))


def run(config: RunConfig | None = None, out: str | None = None, resume: str | None = None, workers: int = 1,
        quiet: bool = False, root: str = RUNS_DIR, ray: str | None = None, header: bool = True) -> str:
    """Run (or finish, with ``resume``) a run folder; returns its path.

    ``ray``: None for this machine (serial or ``workers`` processes), ``"auto"`` or a cluster address
    to run the same episode function as Ray tasks (:mod:`lime_sim.tasks.ray_runner`). ``header``: print what the run
    runs (policy, checkpoint, strategy, stop rule, judge) first; a caller that already said it passes False.
    """
    if resume:
        run_dir = resume
        config = load_run_config(run_dir)
        check_run_config(config)
    else:
        config = config or RunConfig()
        check_run_config(config)  # before the folder exists
        run_dir = out or new_run_dir(config.task, root)
        os.makedirs(run_dir, exist_ok=True)
        if os.path.exists(os.path.join(run_dir, "episodes.jsonl")) and read_episodes(os.path.join(run_dir, "episodes.jsonl")):
            raise FileExistsError(f"{run_dir} already holds finished episodes; use --resume {run_dir} to finish it")
        config = config.model_copy(update={"provenance": what_runs(config)})
        with open(os.path.join(run_dir, "config.yaml"), "w") as f:
            yaml.safe_dump({"type": "lime_sim.tasks.runs.RunConfig", **config.model_dump(mode="json")}, f, sort_keys=False)
    for line in format_what_runs(config.provenance or what_runs(config)) if header else ():
        print(f"[{config.task}] {line}", flush=True)
    ep_path = os.path.join(run_dir, "episodes.jsonl")
    done = _drop_stale(run_dir, read_episodes(ep_path), len(config.overrides) or config.episodes)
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
        with episode_threads():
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
    records = split_stale(read_episodes(ep_path), len(config.overrides) or config.episodes)[0]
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


def _fmt(v: object) -> str:
    return "–" if v is None else f"{v:.3g}" if isinstance(v, float) else str(v)


def comparable(records: list[dict]) -> list[dict]:
    """Records without timings and run-folder paths, for equality across runs."""
    return [strip_timing({k: v for k, v in r.items()}) for r in sorted(records, key=lambda r: r["episode_id"])]
