"""Episodes on Ray: the same pure episode function (:func:`lime_sim.tasks.runs._run_one`) as Ray tasks.

``address``: ``"auto"`` joins the Ray instance running on this machine (``ray start --head``) or, if
there is none, starts a local one; ``"local"`` always starts a fresh local instance (``num_cpus``
CPUs); anything else (``"ray://host:10001"``, ``"host:6379"``) joins that
cluster. Results come back as plain dicts in completion order; the run folder merges them exactly as
it merges the process pool's (one atomic line per finished episode, sorted by id at the end), so a
Ray run equals a serial run with the same seeds.

Every node needs this package importable (the same image, or ``pip install -e .`` on each node);
episode folders are written by the workers, so on a multi-node cluster ``--out`` must be on a shared
file system (or set ``LIME_SIM_RAY_WORKING_DIR`` to ship the source as a Ray ``working_dir``).
Ray is imported lazily: it is the optional ``[ray]`` extra.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from types import ModuleType


def _import_ray() -> ModuleType:
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the extra
        raise ImportError("--ray needs the optional dependency: pip install 'lime_sim[ray]'") from e
    return ray


def init_ray(address: str = "auto", num_cpus: int | None = None, quiet: bool = True) -> dict:
    """Join (or for ``auto`` with none running, start) a Ray instance; returns its resources."""
    ray = _import_ray()
    if ray.is_initialized():
        return dict(ray.cluster_resources())
    env: dict = {"env_vars": {"OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}}
    if os.environ.get("LIME_SIM_RAY_WORKING_DIR"):
        env["working_dir"] = os.environ["LIME_SIM_RAY_WORKING_DIR"]
    kw = {"runtime_env": env, "log_to_driver": not quiet, "include_dashboard": False}
    if address == "local":
        _start_local(ray, num_cpus, kw)
    elif address == "auto":
        try:
            ray.init(address="auto", **kw)
        except ConnectionError:  # nothing running here: start a local instance
            _start_local(ray, num_cpus, kw)
    elif address.startswith("ray://"):  # Ray Client: the driver-side options do not apply
        ray.init(address=address, runtime_env=env)
    else:
        ray.init(address=address, **kw)
    return dict(ray.cluster_resources())


_REAPER = None


def _start_local(ray: ModuleType, num_cpus: int | None, kw: dict) -> None:
    """Start a Ray instance owned by this process, with a watchdog that kills it if this process is killed
    (``kill -9`` leaves Ray's agents running otherwise; see :mod:`lime_sim.tasks.reaper`)."""
    global _REAPER
    if _REAPER is None or _REAPER.poll() is not None:
        from lime_sim.tasks.reaper import start_reaper

        _REAPER = start_reaper()
    ray.init(num_cpus=num_cpus, **kw)


def _episode_task(cfg_dict: dict) -> dict:
    from lime_sim.tasks.runs import _init_worker, _run_one

    _init_worker()
    return _run_one(cfg_dict)


def map_episodes(cfg_dicts: list[dict], address: str = "auto", num_cpus: int | None = None,
                 cpus_per_episode: float = 1.0, quiet: bool = True) -> Iterator[dict]:
    """Run episode configs (plain dicts) as Ray tasks; yield each result as it finishes."""
    ray = _import_ray()
    init_ray(address, num_cpus, quiet)
    task = ray.remote(num_cpus=cpus_per_episode, max_retries=1)(_episode_task)
    pending = [task.remote(c) for c in cfg_dicts]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            yield ray.get(ref)


def shutdown() -> None:
    ray = _import_ray()
    if ray.is_initialized():
        ray.shutdown()


__all__ = ["init_ray", "map_episodes", "shutdown"]


def throughput(episodes: int = 6, workers: tuple[int, ...] = (1, 2), use_ray: bool = True, steps: int = 3,
               out_root: str | None = None) -> list[dict]:
    """Episodes per minute of one small fixed run (random policy, studio, 320×180, ``steps`` steps) on this machine.

    For each worker count: the local path (serial for 1, a process pool otherwise) and, with
    ``use_ray``, a fresh local Ray instance with that many CPUs. Ray's start-up is timed separately
    (``ray_start_s``) and excluded from the rate; the pool's start-up is included in its rate.
    """
    import tempfile
    import time

    from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig
    from lime_sim.tasks.runs import RunConfig, comparable, read_episodes, run

    ep = EpisodeConfig(scene="studio", camera={"width": 320, "height": 180, "f": 150.0, "preview_width": 96},
                       stop=StopConfig(max_steps=steps), recorders=[Component(name="steps")])
    rc = RunConfig(task="throughput", seed=0, episodes=episodes, episode=ep)
    root = out_root or tempfile.mkdtemp(prefix="lime-throughput-")
    rows, ref = [], None
    for w in workers:
        for mode in ("local", "ray") if use_ray else ("local",):
            d = os.path.join(root, f"{mode}-{w}")
            start_s = 0.0
            if mode == "ray":
                shutdown()
                t0 = time.perf_counter()
                init_ray("local", num_cpus=w)
                start_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            run(rc, out=d, quiet=True, workers=w, ray="auto" if mode == "ray" else None)
            dt = time.perf_counter() - t0
            if mode == "ray":
                shutdown()
            recs = read_episodes(os.path.join(d, "episodes.jsonl"))
            ref = ref if ref is not None else comparable(recs)
            rows.append({"mode": mode, "workers": w, "episodes": episodes, "seconds": dt, "episodes_per_min": 60 * episodes / dt,
                         "ray_start_s": start_s if mode == "ray" else None, "equal_to_first": comparable(recs) == ref,
                         "errors": sum(r["status"] != "ok" for r in recs)})
    return rows
