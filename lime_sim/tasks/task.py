"""The task contract: what a task is to the loop, in one place.

A task (the benchmark evaluation, navigation, scanning, the Gym camera-motion task) is one class
``Task[C]`` registered in :data:`TASKS` where it is defined, ``C`` its config (the options of a run of it:
``config_type``, a dataclass or pydantic model; a plain mapping of keyword options where it has none). It

* **makes its episodes**: :meth:`Task.episodes` yields the :class:`~lime_sim.tasks.config.EpisodeConfig` of a
  config (:meth:`Task.run_config` packs them into a resumable :class:`~lime_sim.tasks.runs.RunConfig`; a task may
  define either); bookkeeping such as method / run / example goes into ``EpisodeConfig.labels``, which never reaches
  a policy;
* **draws one episode for Gym**: :meth:`Task.gym_episode` (one of its default episodes unless it draws its own);
* **owns its judge and per-episode state**: :meth:`Task.judge` builds the episode's judge,
  :meth:`Task.new_state` its ``ctx.task_state``;
* **evaluates** — the one place success, reward and metrics come from: :meth:`Task.step_success` decides a live
  step's success (the loop asks the episode's task through ``ctx.task``), :meth:`Task.step_outcome` adds the step's
  reward (Gym's) and :meth:`Task.outcome` judges a finished episode's record;
* **aggregates and reports**: :meth:`Task.aggregate` (also ``table``) over finished records, :meth:`Task.report`
  for a run folder.

A new task is one module with one ``@TASKS.register("name")`` class (``examples/reach_task.py``); the Gym
environment, ``lime-sim run NAME --config F`` and :func:`task_of` find it by name (unknown names get one
"did you mean"). An episode whose ``task`` names no registered task runs as :class:`LoopTask`.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
from abc import ABC
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar, cast

import numpy as np

from lime_sim.registry import Registry

if TYPE_CHECKING:
    from lime_sim.tasks.components import EpisodeContext, Judge, TaskState
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.episode import RobotLoop
    from lime_sim.tasks.records import StepRecord
    from lime_sim.tasks.runs import RunConfig

#: a task's config type (``Task[C]``)
C = TypeVar("C")


@dataclass(frozen=True)
class Outcome:
    """A task's verdict on a live step or a finished episode.

    ``success``: the task's success so far (budget-eligible frames only); ``reward``: the step's reward (Gym) or the
    episode's return; ``metrics``: the task's headline numbers (finite floats)."""

    success: bool
    reward: float = 0.0
    metrics: dict[str, float] = field(default_factory=dict)


class Task(ABC, Generic[C]):
    """Base class of the registered tasks (see the module docstring); ``C`` is the task's config type.

    A task defines at least one of :meth:`episodes`, :meth:`run_config` and :meth:`gym_episode`; the rest have
    defaults that run the loop's judge as it is configured. ``aggregate`` and ``table`` are one method: a subclass
    overrides either name."""

    name: ClassVar[str] = ""
    #: the class of ``C`` (a dataclass or pydantic model) built from a ``--config`` file's options; None: the options
    #: stay a mapping of keyword arguments to :meth:`run_config`
    config_type: ClassVar[type | None] = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        own = vars(cls)
        if "table" in own and "aggregate" not in own:
            cls.aggregate = own["table"]  # type: ignore[method-assign]
        elif "aggregate" in own and "table" not in own:
            cls.table = own["aggregate"]  # type: ignore[method-assign]
        makes = ("episodes", "run_config", "gym_episode")
        if not inspect.isabstract(cls) and all(getattr(cls, m) is getattr(Task, m) for m in makes):
            raise TypeError(f"task class {cls.__name__} defines none of {', '.join(makes)}: it has no episodes")

    # ------------------------------------------------------------------ episodes
    def make_config(self, options: Mapping[str, Any] | None = None) -> C:
        """The task's config from ``options`` (a ``--config`` file's mapping): ``config_type(**options)`` (a pydantic
        model validates them); unknown options raise TypeError / ValueError naming them."""
        opts = dict(options or {})
        t = self.config_type
        if t is None:
            return cast(C, opts)
        validate = getattr(t, "model_validate", None)
        return cast(C, validate(opts) if validate is not None else t(**opts))

    def episodes(self, cfg: C) -> Iterator[EpisodeConfig]:
        """The episodes of a run of ``cfg`` (default: those of :meth:`run_config` built from its options)."""
        if type(self).run_config is Task.run_config:
            raise NotImplementedError(f"task {self.name!r} makes no episodes")
        yield from self.run_config(**_options(cfg)).episode_configs(None)

    def run_config(self, **options: Any) -> RunConfig:
        """A resumable run of the task (default: :meth:`episodes` of ``make_config(options)``, one run seed)."""
        if type(self).episodes is Task.episodes:
            raise NotImplementedError(f"task {self.name!r} makes no run config")
        return run_config_of(self.name, list(self.episodes(self.make_config(options))))

    def gym_episode(self, seed: int, rng: np.random.Generator) -> EpisodeConfig:
        """One episode for a Gym reset (default: one of the default config's episodes, drawn with ``rng``, run seed
        ``seed``)."""
        if type(self).episodes is Task.episodes:
            raise NotImplementedError(f"task {self.name!r} has no Gym episode")
        eps = list(self.episodes(self.make_config()))
        ep = eps[int(rng.integers(len(eps)))]
        return ep.model_copy(update={"task": self.name, "run_seed": int(seed), "episode_id": 0})

    # ------------------------------------------------------------------ a live episode
    def new_state(self, cfg: EpisodeConfig) -> TaskState:
        """The task's per-episode state (``ctx.task_state``); a task keeps its own fields in a subclass."""
        from lime_sim.tasks.components import TaskState

        return TaskState()

    def judge(self, cfg: EpisodeConfig) -> Judge:
        """The episode's judge (default: the registered judge ``cfg.judge`` names, built with its params)."""
        from lime_sim.tasks.components import JUDGES, build

        return cast("Judge", build(JUDGES, cfg.judge.name, cfg.judge.params))

    def step_success(self, ctx: EpisodeContext, step: StepRecord) -> bool:
        """Whether a live step succeeded (the loop asks this for every step; ``step.judge`` holds the judge's
        verdict): the judge's ``success`` on a budget-eligible frame."""
        return bool(step.judge.get("success", False)) and step.eligible

    def start_outcome(self, ctx: EpisodeContext, loop: RobotLoop) -> Outcome:
        """At the start view of a live episode (before any step)."""
        return Outcome(False)

    def step_outcome(self, ctx: EpisodeContext, loop: RobotLoop, k: int, previous: Outcome) -> Outcome:
        """After step ``k`` of a live episode: +1 at the first success, minus the step's motion cost over the budget."""
        rec = ctx.steps[-1]
        first = bool(rec.success and loop.first_success == k)
        return Outcome(bool(loop.first_success is not None), float(first) - rec.cost / ctx.config.stop.budget,
                       {"cum_cost": float(rec.cum_cost)})

    # ------------------------------------------------------------------ finished episodes
    def outcome(self, record: dict) -> Outcome:
        """A finished episode's record (``episodes.jsonl``): its success and return (+1 on success minus cost/budget
        is left to tasks that know their budget; the base returns the success alone)."""
        ok = record.get("status") == "ok"
        return Outcome(bool(ok and record.get("success")), float(bool(ok and record.get("success"))),
                       _finite(record.get("metrics") or {}))

    def aggregate(self, records: list[dict]) -> dict:
        """The task's table over finished records: episodes, errors and success rate (tasks add their columns)."""
        return _sr_table(self, records)

    def table(self, records: list[dict]) -> dict:
        """:meth:`aggregate` (the older name)."""
        return _sr_table(self, records)

    def report(self, run_dir: str) -> str:
        """Write the task's report of a finished run folder; returns its path (the generic run report by default)."""
        return os.path.join(run_dir, "report.md")


def _sr_table(task: Task[Any], records: list[dict]) -> dict:
    outs = [task.outcome(r) for r in records if r.get("status") == "ok"]
    return {"episodes": len(records), "errors": len(records) - len(outs),
            **({"SR": float(np.mean([o.success for o in outs]))} if outs else {})}


def _options(cfg: object) -> dict[str, Any]:
    """A config as keyword options: a mapping as it is, a dataclass or pydantic model by its fields."""
    if isinstance(cfg, Mapping):
        return dict(cfg)
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}
    dump = getattr(cfg, "model_dump", None)
    if dump is None:
        raise TypeError(f"a task config is a mapping, a dataclass or a pydantic model, got {type(cfg).__name__}")
    return dict(dump())


def run_config_of(task: str, episodes: list[EpisodeConfig]) -> RunConfig:
    """A resumable run of these episodes (one episode: as it is; several: the first as base, each as an override)."""
    from lime_sim.tasks.runs import RunConfig

    if not episodes:
        raise ValueError(f"task {task!r} made no episodes")
    base = episodes[0]
    if len(episodes) == 1:
        return RunConfig(task=task, seed=base.run_seed, episodes=1, episode=base)
    over = [e.model_dump(mode="json", exclude={"task", "episode_id", "out_dir"}) for e in episodes]
    return RunConfig(task=task, seed=base.run_seed, episode=base, overrides=over)


def _finite(d: dict) -> dict[str, float]:
    out: dict[str, float] = {}
    for k, v in d.items():
        if isinstance(v, bool) or (isinstance(v, int | float) and np.isfinite(v)):
            out[k] = float(v)
    return out


TASKS: Registry[type[Task[Any]]] = Registry("task")


def task_of(name: str, **options: Any) -> Task[Any]:
    """The registered task ``name`` built with its ``options`` (the built-in tasks are imported first); an unknown name
    raises with "did you mean", an unknown option a TypeError naming it."""
    from lime_sim.tasks.components import build

    load_builtin_tasks()
    return cast("Task[Any]", build(TASKS, name, options))


def task_for(cfg: EpisodeConfig) -> Task[Any]:
    """The task of an episode: the registered task ``cfg.task`` names, built from its defaults; :class:`LoopTask`
    where none is registered under that name (``run``, comparisons, teams, throughput)."""
    load_builtin_tasks()
    cls = TASKS._items.get(cfg.task)  # a lookup without the registry's plug-in loading on a miss
    return cls() if cls is not None else LoopTask()


def load_builtin_tasks() -> None:
    """Import the modules that define (and register) the built-in tasks."""
    import lime_sim.tasks.benchmark.evaluate
    import lime_sim.tasks.nav_task
    import lime_sim.tasks.scan  # noqa: F401


def gym_tasks() -> tuple[str, ...]:
    """The registered tasks that make a Gym episode (their class overrides :meth:`Task.gym_episode` or
    :meth:`Task.episodes`): the Gym environments are registered from this list, so a new task with episodes gets its
    environment id."""
    load_builtin_tasks()
    return tuple(n for n in TASKS.names()
                 if TASKS.get(n).gym_episode is not Task.gym_episode or TASKS.get(n).episodes is not Task.episodes)


def gym_env_id(task: str) -> str:
    """The Gymnasium id of a task's environment: ``camera_motion`` → ``LimeSim/CameraMotion-v0``."""
    return "LimeSim/" + "".join(w.capitalize() for w in task.split("_")) + "-v0"


class LoopTask(Task["RunConfig"]):
    """The loop as it is configured: a :class:`~lime_sim.tasks.runs.RunConfig`'s episodes, judged by their judge
    (the task of episodes whose ``task`` names no registered task; not registered itself)."""

    name = "run"

    def episodes(self, cfg: RunConfig) -> Iterator[EpisodeConfig]:
        yield from cfg.episode_configs(None)

    def make_config(self, options: Mapping[str, Any] | None = None) -> RunConfig:
        from lime_sim.tasks.runs import RunConfig

        return RunConfig.model_validate(dict(options or {}))


# ------------------------------------------------------------------------------------ camera motion (Gym only)
@TASKS.register("camera_motion")
@dataclass
class CameraMotionTask(Task[dict[str, Any]]):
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


__all__ = ["TASKS", "CameraMotionTask", "LoopTask", "Outcome", "Task", "gym_env_id", "gym_tasks", "load_builtin_tasks",
           "run_config_of", "task_for", "task_of"]
