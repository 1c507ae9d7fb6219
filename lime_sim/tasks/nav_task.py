"""The navigation task: held-out episodes, its Gym episode, its outcome and table, and the resumable table runner.

:class:`NavigateTask` is registered as ``navigate`` in :data:`~lime_sim.tasks.task.TASKS`. :func:`navigate_table`
runs ``episodes`` held-out episodes per policy into one folder: ``navigation_table.yaml`` (the table's parameters,
read back by ``resume``), one resumable run folder per policy and ``navigation.md`` / ``navigation.json``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lime_sim.tasks.task import TASKS, Outcome, Task

#: the parameters of a navigation table, read back by ``resume``
TABLE_FILE = "navigation_table.yaml"


def policy_params(policy: str, ckpt: str | None) -> dict | None:
    """The policy parameters of a table row: the LIME checkpoint, when one is given."""
    return {"checkpoint": ckpt} if (ckpt and policy == "lime") else None


@TASKS.register("navigate")
@dataclass
class NavigateTask(Task):
    """Mid-distance navigation: repeat "go to the <target>" until the robot stops itself; a success when the
    target-approaching judge accepts the frame it stopped in (:func:`~lime_sim.tasks.navigation.nav_success`).

    ``gym_pool``: how many held-out episodes (from seed 0) a Gym environment draws its resets from."""

    gym_pool: int = 3
    _pool: list = field(default_factory=list, init=False, repr=False)

    name = "navigate"

    def run_config(self, **options: Any):
        from lime_sim.tasks.navigation import nav_run_config

        return nav_run_config(**options)

    def gym_episode(self, seed: int, rng: np.random.Generator):
        from lime_sim.tasks.navigation import heldout_episodes, nav_episode_config

        if not self._pool:
            self._pool = heldout_episodes(self.gym_pool, seed=0)
        s, d = self._pool[int(rng.integers(len(self._pool)))]
        # the Gym agent's actions have no stop: its episodes terminate on the judge's success, as Gym's API has it
        return nav_episode_config("apartment", s, d, "random", seed=seed, pictures=False, stop="judge")

    def outcome(self, record: dict) -> Outcome:
        """Success and reward: the own-stop success; ``spl`` on it, ``ever_within`` the judge's success at any step."""
        from lime_sim.tasks.navigation import nav_spl, nav_success

        ok = nav_success(record)
        m = record.get("metrics") or {}
        info = {k: float(m[k]) for k in ("base_path_m", "shortest_path_m") if m.get(k) is not None}
        info.update(spl=nav_spl(record), ever_within=float(record.get("status") == "ok" and bool(record.get("success"))))
        return Outcome(ok, float(ok), info)

    def table(self, records: list[dict]) -> dict:
        from lime_sim.tasks.navigation import nav_table

        return nav_table(records)

    def report(self, run_dir: str) -> str:
        return os.path.join(run_dir, "navigation.md") if os.path.exists(os.path.join(run_dir, "navigation.md")) else \
            super().report(run_dir)


def navigate_table(episodes: int = 0, policies: list[str] | None = None, seed: int = 0, ckpt: str | None = None,
                   strategy: str | None = None, steps: int = 12, samples: int = 5, preset: str = "apartment", out: str | None = None,
                   workers: int = 1, ray: str | None = None, quiet: bool = False, renderer: str = "auto",
                   camera: dict | None = None, backend: str = "pybullet", robot: str = "legged_arm",
                   resume: str | None = None, split: str = "test", split_offset: int = 0, stop: str = "own") -> str:
    """``episodes`` held-out episodes per policy; writes ``navigation.md`` / ``navigation.json``; returns the folder.

    Layout: ``<root>/navigation_table.yaml`` (the table's parameters), one run folder per policy
    (``<root>/<policy>/``, resumable) and the table. ``resume``: finish an interrupted table with the
    parameters it was started with (only ``workers``, ``ray`` and ``quiet`` come from the call); every
    policy's run folder continues where it stopped. A folder that already holds a table raises
    FileExistsError (use ``resume``). ``strategy``: default navigation's (:data:`~.navigation.NAV_STRATEGY`);
    ``stop``: ``own`` (the robot's own stop) or ``judge`` (the old rule: the judge's first success ends an episode).
    """
    import yaml

    from lime_sim.tasks.navigation import NAV_STOPS, NAV_STRATEGY, nav_table_markdown
    from lime_sim.tasks.runs import MAX_CONFIG_BYTES, RunConfigError, new_run_dir, read_episodes, run
    from lime_sim.world.spec import read_yaml_file

    task = NavigateTask()

    if resume:
        root = resume
        path = os.path.join(root, TABLE_FILE)
        if not os.path.exists(path):
            raise FileNotFoundError(f"{root} is not a navigation table (no {TABLE_FILE})")
        spec = read_yaml_file(path, "navigation table", MAX_CONFIG_BYTES, RunConfigError)
        need = ("episodes", "policies", "seed", "strategy", "steps", "samples", "preset", "renderer", "backend")
        if not isinstance(spec, dict) or any(k not in spec for k in need):
            got = sorted(spec) if isinstance(spec, dict) else type(spec).__name__
            raise RunConfigError(f"{path}: not a navigation table's parameters (expected the keys {', '.join(need)}; "
                                 f"got {got})")
        episodes, policies, seed, ckpt = spec["episodes"], spec["policies"], spec["seed"], spec.get("ckpt")
        strategy, steps, samples, preset = spec["strategy"], spec["steps"], spec["samples"], spec["preset"]
        renderer, camera, backend, robot = spec["renderer"], spec.get("camera"), spec["backend"], spec.get("robot", "legged_arm")
        split, split_offset = spec.get("split", "test"), spec.get("split_offset", 0)
        stop = spec.get("stop", "judge")  # tables from before the own stop ended at the judge's first success
    else:
        strategy = strategy or NAV_STRATEGY
        if stop not in NAV_STOPS:
            raise ValueError(f"navigate_table: stop must be {' or '.join(NAV_STOPS)}, not {stop!r}")
        policies = list(policies or ["oracle"])
        if episodes < 1:
            raise ValueError("navigate_table needs episodes >= 1")
        root = out or new_run_dir("navigate")
        for marker in (TABLE_FILE, "navigation.md", "config.yaml"):
            if os.path.exists(os.path.join(root, marker)):
                what = "a navigation table" if marker != "config.yaml" else "a run"
                raise FileExistsError(f"{root} already holds {what} ({marker}); use --resume {root} to finish it, "
                                      f"or give another --out")
        os.makedirs(root, exist_ok=True)
        spec = {"episodes": episodes, "policies": policies, "seed": seed, "ckpt": ckpt, "strategy": strategy, "steps": steps,
                "samples": samples, "preset": preset, "renderer": renderer, "camera": camera, "backend": backend,
                "robot": robot, "split": split, "split_offset": split_offset, "stop": stop}
        with open(os.path.join(root, TABLE_FILE), "w") as f:
            yaml.safe_dump(spec, f, sort_keys=False)
    rows, sheets = {}, {}
    for p in policies:
        sub = os.path.join(root, p)
        if resume and os.path.exists(os.path.join(sub, "config.yaml")):
            d = run(resume=sub, quiet=quiet, workers=workers, ray=ray)  # continues where this policy stopped
        else:
            rc = task.run_config(n=episodes, seed=seed, policy=p, policy_params=policy_params(p, ckpt), strategy=strategy,
                                 samples=samples, steps=steps, preset=preset, renderer=renderer, camera=camera,
                                 backend=backend, embodiment=robot, split=split, split_offset=split_offset, stop=stop)
            d = run(rc, out=sub, quiet=quiet, workers=workers, ray=ray)
        recs = read_episodes(os.path.join(d, "episodes.jsonl"))
        rows[p] = task.table(recs)
        sheets[p] = _topdown_sheet(recs, d, os.path.join(root, f"{p}_topdowns.jpg"))
    where = f"{split} split" + (f", after {split_offset} seeds" if split_offset else "")
    kind = "training-scene rollouts on" if split == "train" else "held-out"  # train: DAgger data, never a reported table
    md = (f"# Navigation on {episodes} {kind} {preset!r} scenes ({where}), seed {seed}, robot {robot}\n\n"
          f"Strategy {strategy}. " + _stop_note(stop) + "\n\n"
          "Judge: target-approaching (adaptive threshold, recognisable); SPL with the grid's shortest walk, on the SR.\n\n"
          + nav_table_markdown(rows))
    for p, sheet in sheets.items():
        if sheet:
            md += (f"\n## {p}: the top-down of every episode (green: success; orange: within at some step, not a "
                   f"success)\n\n![{p}]({os.path.basename(sheet)})\n")
    with open(os.path.join(root, "navigation.md"), "w") as f:
        f.write(md)
    with open(os.path.join(root, "navigation.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return root


def _stop_note(stop: str) -> str:
    if stop == "judge":
        return ("Stop: the judge's first success ends an episode (the old rule, for comparison): SR equals SR ever "
                "within.")
    return ("Stop: the robot's own (LIME: its target pointer says the object is in view and its own depth image puts "
            "it near; the oracle, privileged: at its verified stand-off; random and explorer never stop themselves). "
            "SR: stopped in a frame the judge accepts; SR ever within: the judge accepted some frame before the "
            "episode ended; stopped: episodes that ended by the robot's own stop.")


def _topdown_sheet(recs: list[dict], run_dir: str, out: str) -> str | None:
    """One contact sheet of the episodes' top-down pictures, labelled with id, outcome and intent (None if none)."""
    from lime_sim.viz.sheet import contact_sheet

    recs = sorted(recs, key=lambda r: r["episode_id"])
    paths = [os.path.join(run_dir, "episodes", f"ep_{r['episode_id']:05d}", (r.get("artefacts") or {}).get("topdown", "topdown.png"))
             for r in recs]
    if not any(os.path.exists(q) for q in paths):
        return None
    from lime_sim.tasks.navigation import nav_success

    def word(r: dict) -> str:
        return "ok" if nav_success(r) else "within" if r.get("success") else "fail" if r.get("status") == "ok" else "error"

    labels = [f"{r['episode_id']} {word(r)}: {(r.get('intent') or '')[:34]}" for r in recs]
    colors = [(30, 130, 60) if nav_success(r) else (200, 120, 20) if r.get("success") else (160, 40, 40) for r in recs]
    return contact_sheet(paths, labels, out, cols=6, tile_w=240, colors=colors)


__all__ = ["TABLE_FILE", "NavigateTask", "navigate_table", "policy_params"]
