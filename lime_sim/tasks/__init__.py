"""Tasks: the one ``Episode`` loop (:func:`run_episode`), its plug-ins, and run folders.

A task configures the loop through :class:`EpisodeConfig`: an intent source (``INTENTS``), a judge
(``JUDGES``), metrics (``METRICS``), a stop rule (``STOP_RULES``), recorders (``RECORDERS``), the
policy, the selection strategy and the embodiment. New plug-ins are one class plus one
``@REGISTRY.register("name")`` line; :func:`lime_sim.tasks.runs.run` runs many episodes into a run
folder, serially or in a process pool, and resumes interrupted runs. A task itself (its episode
specs, Gym episode, outcomes, table and report) is one class in ``TASKS`` (:mod:`lime_sim.tasks.task`).
"""

# tasks that register plug-ins (judges, recorders): imported here so every process knows them
# (navigation: the "navigation" metric; multi: the "team_scan_coverage" judge; nav_task, scan, evaluate: their tasks)
from lime_sim.tasks import multi, nav_task, navigation, scan  # noqa: F401
from lime_sim.tasks.benchmark import evaluate as _bench  # noqa: F401
from lime_sim.tasks.budget import BudgetMeter, trajectory_costs
from lime_sim.tasks.components import INTENTS, JUDGES, METRICS, STOP_RULES, EpisodeContext
from lime_sim.tasks.config import CameraConfig, Component, EpisodeConfig, StopConfig, StrategyConfig
from lime_sim.tasks.episode import episode_rng, run_episode, setup_episode
from lime_sim.tasks.recorders import RECORDERS
from lime_sim.tasks.records import EpisodeResult, StepRecord, strip_timing
from lime_sim.tasks.runs import RunConfig, run
from lime_sim.tasks.task import TASKS, Outcome, Task, task_of

__all__ = [
    "INTENTS",
    "JUDGES",
    "METRICS",
    "RECORDERS",
    "STOP_RULES",
    "TASKS",
    "BudgetMeter",
    "CameraConfig",
    "Component",
    "EpisodeConfig",
    "EpisodeContext",
    "EpisodeResult",
    "Outcome",
    "RunConfig",
    "StepRecord",
    "StopConfig",
    "StrategyConfig",
    "Task",
    "episode_rng",
    "run",
    "run_episode",
    "setup_episode",
    "strip_timing",
    "task_of",
    "trajectory_costs",
]
