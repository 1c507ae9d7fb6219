"""The navigation task: held-out episodes, its Gym episode, its outcome and table, and the resumable table runner.

:class:`NavigateTask` is registered as ``navigate`` in :data:`~lime_sim.tasks.task.TASKS`. :func:`navigate_table`
runs ``episodes`` held-out episodes per policy into one folder: ``navigation_table.yaml`` (the table's parameters,
read back by ``resume``), one resumable run folder per policy and ``navigation.md`` / ``navigation.json``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lime_sim.tasks.task import TASKS, Outcome, Task

if TYPE_CHECKING:
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.runs import RunConfig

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
    _pool: list[tuple[int, dict]] = field(default_factory=list, init=False, repr=False)

    name = "navigate"

    def run_config(self, **options: Any) -> RunConfig:
        from lime_sim.tasks.navigation import nav_run_config

        return nav_run_config(**options)

    def gym_episode(self, seed: int, rng: np.random.Generator) -> EpisodeConfig:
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
    task = NavigateTask()
    if resume:
        root, spec = resume, _read_table_spec(resume)
    else:
        root, spec = _new_table(out, {"episodes": episodes, "policies": policies, "seed": seed, "ckpt": ckpt,
                                      "strategy": strategy, "steps": steps, "samples": samples, "preset": preset,
                                      "renderer": renderer, "camera": camera, "backend": backend, "robot": robot,
                                      "split": split, "split_offset": split_offset, "stop": stop})
    rows, sheets = _run_policies(task, root, spec, resume, quiet=quiet, workers=workers, ray=ray)
    _write_table(root, spec, rows, sheets)
    return root


def _read_table_spec(root: str) -> dict:
    """The parameters an interrupted table was started with (``root``'s table file), older tables' defaults filled in."""
    from lime_sim.tasks.runs import MAX_CONFIG_BYTES, RunConfigError
    from lime_sim.world.spec import read_yaml_file

    path = os.path.join(root, TABLE_FILE)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{root} is not a navigation table (no {TABLE_FILE})")
    spec = read_yaml_file(path, "navigation table", MAX_CONFIG_BYTES, RunConfigError)
    need = ("episodes", "policies", "seed", "strategy", "steps", "samples", "preset", "renderer", "backend")
    if not isinstance(spec, dict) or any(k not in spec for k in need):
        got = sorted(spec) if isinstance(spec, dict) else type(spec).__name__
        raise RunConfigError(f"{path}: not a navigation table's parameters (expected the keys {', '.join(need)}; "
                             f"got {got})")
    # tables from before the own stop ended at the judge's first success
    return {"ckpt": None, "camera": None, "robot": "legged_arm", "split": "test", "split_offset": 0, "stop": "judge",
            **spec}


def _new_table(out: str | None, spec: dict) -> tuple[str, dict]:
    """A fresh table's folder and parameters (defaults filled in, checked, written to its table file)."""
    import yaml

    from lime_sim.tasks.navigation import NAV_STOPS, NAV_STRATEGY
    from lime_sim.tasks.runs import new_run_dir

    spec = {**spec, "strategy": spec["strategy"] or NAV_STRATEGY}
    if spec["stop"] not in NAV_STOPS:
        raise ValueError(f"navigate_table: stop must be {' or '.join(NAV_STOPS)}, not {spec['stop']!r}")
    spec["policies"] = list(spec["policies"] or ["oracle"])
    if spec["episodes"] < 1:
        raise ValueError("navigate_table needs episodes >= 1")
    root = out or new_run_dir("navigate")
    for marker in (TABLE_FILE, "navigation.md", "config.yaml"):
        if os.path.exists(os.path.join(root, marker)):
            what = "a navigation table" if marker != "config.yaml" else "a run"
            raise FileExistsError(f"{root} already holds {what} ({marker}); use --resume {root} to finish it, "
                                  f"or give another --out")
    os.makedirs(root, exist_ok=True)
    with open(os.path.join(root, TABLE_FILE), "w") as f:
        yaml.safe_dump(spec, f, sort_keys=False)
    return root, spec


def _run_policies(task: NavigateTask, root: str, spec: dict, resume: str | None, *, quiet: bool, workers: int,
                  ray: str | None) -> tuple[dict, dict]:
    """Each policy's run folder (continued on ``resume`` where it stopped): its table row and top-down sheet."""
    from lime_sim.tasks.runs import read_episodes, run

    rows, sheets = {}, {}
    for p in spec["policies"]:
        sub = os.path.join(root, p)
        if resume and os.path.exists(os.path.join(sub, "config.yaml")):
            d = run(resume=sub, quiet=quiet, workers=workers, ray=ray)  # continues where this policy stopped
        else:
            rc = task.run_config(n=spec["episodes"], seed=spec["seed"], policy=p, policy_params=policy_params(p, spec["ckpt"]),
                                 strategy=spec["strategy"], samples=spec["samples"], steps=spec["steps"],
                                 preset=spec["preset"], renderer=spec["renderer"], camera=spec["camera"],
                                 backend=spec["backend"], embodiment=spec["robot"], split=spec["split"],
                                 split_offset=spec["split_offset"], stop=spec["stop"])
            d = run(rc, out=sub, quiet=quiet, workers=workers, ray=ray)
        recs = read_episodes(os.path.join(d, "episodes.jsonl"))
        rows[p] = task.table(recs)
        sheets[p] = _topdown_sheet(recs, d, os.path.join(root, f"{p}_topdowns.jpg"))
    return rows, sheets


def _write_table(root: str, spec: dict, rows: dict, sheets: dict) -> None:
    """``navigation.md`` (the table, the stop rule, each policy's top-down sheet) and ``navigation.json``."""
    from lime_sim.tasks.navigation import nav_table_markdown

    split, split_offset = spec["split"], spec["split_offset"]
    where = f"{split} split" + (f", after {split_offset} seeds" if split_offset else "")
    kind = "training-scene rollouts on" if split == "train" else "held-out"  # train: DAgger data, never a reported table
    md = (f"# Navigation on {spec['episodes']} {kind} {spec['preset']!r} scenes ({where}), seed {spec['seed']}, "
          f"robot {spec['robot']}\n\n"
          f"Strategy {spec['strategy']}. " + _stop_note(spec["stop"]) + "\n\n"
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
