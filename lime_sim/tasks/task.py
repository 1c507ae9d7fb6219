"""The task contract: what a task is to the loop, in one place.

A task (the benchmark evaluation, navigation, scanning, the Gym camera-motion task) is one class
registered in :data:`TASKS` where it is defined. It

* **makes its episode specs**: :meth:`Task.run_config` returns a :class:`~lime_sim.tasks.runs.RunConfig`
  (one base :class:`~lime_sim.tasks.config.EpisodeConfig` plus per-episode overrides); bookkeeping such as
  method / run / example goes into ``EpisodeConfig.labels``, which never reaches a policy;
* **draws one episode for Gym**: :meth:`Task.gym_episode`;
* **evaluates** — the one place success, reward and metrics come from: :meth:`Task.step_outcome` after every
  step of a live episode (Gym's reward is its ``reward``) and :meth:`Task.outcome` for a finished episode's
  record;
* **aggregates and reports**: :meth:`Task.table` over finished records, :meth:`Task.report` for a run folder.

A new task is one module with one ``@TASKS.register("name")`` class; the Gym environment and
:func:`task_of` find it by name (unknown names get one "did you mean").
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from lime_sim.registry import Registry

if TYPE_CHECKING:
    from lime_sim.tasks.components import EpisodeContext
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.episode import RobotLoop
    from lime_sim.tasks.runs import RunConfig


@dataclass(frozen=True)
class Outcome:
    """A task's verdict on a live step or a finished episode.

    ``success``: the task's success so far (budget-eligible frames only); ``reward``: the step's reward (Gym) or the
    episode's return; ``metrics``: the task's headline numbers (finite floats)."""

    success: bool
    reward: float = 0.0
    metrics: dict[str, float] = field(default_factory=dict)


class Task:
    """Base class of the registered tasks (see the module docstring); subclasses override what they support."""

    name: ClassVar[str] = ""

    def run_config(self, **options: Any) -> RunConfig:
        raise NotImplementedError(f"task {self.name!r} makes no run config")

    def gym_episode(self, seed: int, rng: np.random.Generator) -> EpisodeConfig:
        raise NotImplementedError(f"task {self.name!r} has no Gym episode")

    def start_outcome(self, ctx: EpisodeContext, loop: RobotLoop) -> Outcome:
        """At the start view of a live episode (before any step)."""
        return Outcome(False)

    def step_outcome(self, ctx: EpisodeContext, loop: RobotLoop, k: int, previous: Outcome) -> Outcome:
        """After step ``k`` of a live episode: +1 at the first success, minus the step's motion cost over the budget."""
        rec = ctx.steps[-1]
        first = bool(rec.success and loop.first_success == k)
        return Outcome(bool(loop.first_success is not None), float(first) - rec.cost / ctx.config.stop.budget,
                       {"cum_cost": float(rec.cum_cost)})

    def outcome(self, record: dict) -> Outcome:
        """A finished episode's record (``episodes.jsonl``): its success and return (+1 on success minus cost/budget
        is left to tasks that know their budget; the base returns the success alone)."""
        ok = record.get("status") == "ok"
        return Outcome(bool(ok and record.get("success")), float(bool(ok and record.get("success"))),
                       _finite(record.get("metrics") or {}))

    def table(self, records: list[dict]) -> dict:
        """The task's aggregate over finished records: episodes, errors and success rate (tasks add their columns)."""
        outs = [self.outcome(r) for r in records if r.get("status") == "ok"]
        return {"episodes": len(records), "errors": len(records) - len(outs),
                **({"SR": float(np.mean([o.success for o in outs]))} if outs else {})}

    def report(self, run_dir: str) -> str:
        """Write the task's report of a finished run folder; returns its path (the generic run report by default)."""
        return os.path.join(run_dir, "report.md")


def _finite(d: dict) -> dict[str, float]:
    out = {}
    for k, v in d.items():
        if isinstance(v, bool) or (isinstance(v, int | float) and np.isfinite(v)):
            out[k] = float(v)
    return out


TASKS: Registry[type[Task]] = Registry("task")


def task_of(name: str, **options: Any) -> Task:
    """The registered task ``name`` built with its ``options`` (the built-in tasks are imported first); an unknown name
    raises with "did you mean", an unknown option a TypeError naming it."""
    from lime_sim.tasks.components import build

    load_builtin_tasks()
    return build(TASKS, name, options)


def load_builtin_tasks() -> None:
    """Import the modules that define (and register) the built-in tasks."""
    import lime_sim.tasks.benchmark.evaluate
    import lime_sim.tasks.nav_task
    import lime_sim.tasks.scan  # noqa: F401


def gym_tasks() -> tuple[str, ...]:
    """The registered tasks that make a Gym episode (their class overrides :meth:`Task.gym_episode`): the Gym
    environments are registered from this list, so a new task with a Gym episode gets its environment id."""
    load_builtin_tasks()
    return tuple(n for n in TASKS.names() if TASKS.get(n).gym_episode is not Task.gym_episode)


def gym_env_id(task: str) -> str:
    """The Gymnasium id of a task's environment: ``camera_motion`` → ``LimeSim/CameraMotion-v0``."""
    return "LimeSim/" + "".join(w.capitalize() for w in task.split("_")) + "-v0"


# ------------------------------------------------------------------------------------ camera motion (Gym only)
@TASKS.register("camera_motion")
@dataclass
class CameraMotionTask(Task):
    """The studio, "take a closer look at the <object>" (the target drawn per reset), judged like the benchmark's
    target-approaching family; a Gym task (``LimeSim-CameraMotion-v0``)."""

    name = "camera_motion"

    def gym_episode(self, seed: int, rng: np.random.Generator) -> EpisodeConfig:
        from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig
        from lime_sim.tasks.navigation import P10_P90, target_threshold
        from lime_sim.world.catalog import load_scene

        sc = load_scene("studio")
        objs = sorted({i.name for i in sc.objects if not i.is_structure})
        name = objs[int(rng.integers(len(objs)))]
        inst = sc.by_name(name)
        return EpisodeConfig(task="camera_motion", scene="studio", target=name,
                             intent=Component(name="fixed", params={"text": "take a closer look at the {target}"}),
                             judge=Component(name="benchmark", params={"family": "target_approaching",
                                                                       "threshold": target_threshold(inst),
                                                                       "max_side": float((inst.aabb[1] - inst.aabb[0]).max()),
                                                                       "p10": P10_P90[0], "p90": P10_P90[1]}),
                             stop=StopConfig(max_steps=8, stop_on_success=True))


__all__ = ["TASKS", "CameraMotionTask", "Outcome", "Task", "load_builtin_tasks", "task_of"]
