"""The plug-ins a task configures the loop with: intent sources, judges, metrics, stop rules.

Each is a small class registered by name; the runner builds it from a
:class:`~lime_sim.tasks.config.Component` (name + params). Judges and metrics follow habitat-lab's
``reset`` / ``update`` pattern: ``reset(ctx, obs0)`` at the start view, ``update(ctx, obs, step)``
after every executed step. A judge's ``update`` returns a dict with at least ``success``; the
runner ignores success on frames past the budget (``step.eligible`` False).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import numpy as np

from lime_sim.embodiment.base import Embodiment, body_of

if TYPE_CHECKING:
    from lime_sim.planning.obstacles import RobotObstacles
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.scan import ScanState
    from lime_sim.tasks.task import Task
    from lime_sim.world.backend import Backend
    from lime_sim.world.scene import Instance, Scene
from lime_sim.observation import Observation
from lime_sim.registry import Registry
from lime_sim.tasks.records import StepRecord

INTENTS: Registry[type[IntentSource]] = Registry("intent source")
JUDGES: Registry[type[Judge]] = Registry("judge")
METRICS: Registry[type[Metric]] = Registry("metric")
STOP_RULES: Registry[type[StopRule]] = Registry("stop rule")

S = TypeVar("S", bound="TaskState")


class LoopRobot(Embodiment, Protocol):
    """The robot as the loop's plug-ins use it: the :class:`~lime_sim.embodiment.base.Embodiment` protocol and what
    its capabilities add (``base``: ``footprint``; ``contact``: ``in_collision``), read after ``body_of(robot).has``."""

    @property
    def footprint(self) -> tuple[float, float]: ...

    def in_collision(self) -> bool: ...


@dataclass
class TaskState:
    """A task's per-episode state on the context (``ctx.task_state``, made by :meth:`Task.new_state`): what the
    episode's plug-ins publish into the observation extras and the coverage judges' fused scan; a task keeps its own
    fields in a subclass (read back with ``ctx.state(MyState)``)."""

    extras: dict[str, Any] = field(default_factory=dict)  # published observation extras (e.g. the scan volume)
    scan: ScanState | None = None  # the scan judge's fused volume and curve (tasks/scan.py; a team shares one)


@dataclass
class TeamLink:
    """What a team of robots sharing one scene gives each member's context (tasks/multi.py); None alone."""

    shared: dict[str, Any] = field(default_factory=dict)  # the team's shared state (e.g. its one scan state)
    obstacles: Callable[[], RobotObstacles] | None = None  # the other robots now, for this robot's planner
    on_waypoint: Callable[[EpisodeContext, Any], None] | None = None  # called at every executed waypoint


def _loop_task() -> Task[Any]:
    from lime_sim.tasks.task import LoopTask

    return LoopTask()


@dataclass
class EpisodeContext:
    """Everything plug-ins may read during an episode (built by the runner).

    Task-specific state lives in ``task_state`` (the task's :class:`TaskState`) and ``team_link`` (a team's
    :class:`TeamLink`); ``obs_extras``, ``scan``, ``team``, ``obstacles`` and ``on_waypoint`` read and write them."""

    config: EpisodeConfig
    scene: Scene
    backend: Backend
    robot: LoopRobot
    rng: np.random.Generator
    target: Instance | None = None  # the scene Instance of config.target, if any
    steps: list[StepRecord] = field(default_factory=list)
    visited: list[np.ndarray] = field(default_factory=list)  # world camera poses observed (start first)
    out_dir: str | None = None
    start_rgb: np.ndarray | None = None
    start_depth: np.ndarray | None = None  # (H, W) float32 metres of the start view
    start_base: tuple[float, float, float] | None = None
    task: Task[Any] = field(default_factory=_loop_task)  # the episode's task: its judge and its verdict on each step
    task_state: TaskState = field(default_factory=TaskState)
    team_link: TeamLink | None = None

    def state(self, kind: type[S]) -> S:
        """``task_state`` as the task's own state class (TypeError when the episode's task keeps another)."""
        if not isinstance(self.task_state, kind):
            raise TypeError(f"the episode's task state is a {type(self.task_state).__name__}, not a {kind.__name__}")
        return self.task_state

    @property
    def obs_extras(self) -> dict[str, Any]:
        """What plug-ins publish into the observation extras during the episode (``task_state.extras``)."""
        return self.task_state.extras

    @obs_extras.setter
    def obs_extras(self, value: dict[str, Any]) -> None:
        self.task_state.extras = value

    @property
    def scan(self) -> ScanState | None:
        """The scan judge's fused volume and curve (``task_state.scan``)."""
        return self.task_state.scan

    @scan.setter
    def scan(self, value: ScanState | None) -> None:
        self.task_state.scan = value

    def _link(self) -> TeamLink:
        if self.team_link is None:
            self.team_link = TeamLink()
        return self.team_link

    @property
    def team(self) -> dict[str, Any] | None:
        """A team's shared state (``team_link.shared``); None alone."""
        return self.team_link.shared if self.team_link is not None else None

    @team.setter
    def team(self, value: dict[str, Any] | None) -> None:
        self._link().shared = value if value is not None else {}

    @property
    def obstacles(self) -> Callable[[], RobotObstacles] | None:
        """The other robots now, as obstacles for this robot's planner (teams); None alone."""
        return self.team_link.obstacles if self.team_link is not None else None

    @obstacles.setter
    def obstacles(self, value: Callable[[], RobotObstacles] | None) -> None:
        self._link().obstacles = value

    @property
    def on_waypoint(self) -> Callable[[EpisodeContext, Any], None] | None:
        """Called at every executed waypoint (a team's overlap monitor); None alone."""
        return self.team_link.on_waypoint if self.team_link is not None else None

    @on_waypoint.setter
    def on_waypoint(self, value: Callable[[EpisodeContext, Any], None] | None) -> None:
        self._link().on_waypoint = value

    def extras(self) -> dict[str, Any]:
        """Privileged observation extras: the target (oracles, scanning baselines), the config's static
        extras (e.g. a benchmark example's reference pose) and what plug-ins publish in ``obs_extras``."""
        out: dict[str, Any] = {}
        if self.target is not None:
            lo, hi = self.target.aabb
            out["target"] = {"center": np.asarray(self.target.center, float), "standoff_m": self.config.target_standoff_m,
                             "name": self.target.name, "id": self.target.id, "size": float((hi - lo).max())}
        for k, v in (getattr(self.config, "extras", None) or {}).items():
            if k == "target" and isinstance(v, dict):
                t = dict(out.get("target", {}))
                t.update({kk: (np.asarray(vv, float) if kk in ("T_world_goal", "center") else vv) for kk, vv in v.items()})
                out["target"] = t
            else:
                out[k] = v
        out.update(self.obs_extras)
        return out


# ------------------------------------------------------------------------------------ intents
#: longest intent text (characters)
from lime_sim.policy.base import MAX_INTENT_CHARS  # noqa: E402  (one limit: policies truncate past it)


def check_intent_text(text: object) -> str:
    """A usable intent: non-empty text of at most :data:`MAX_INTENT_CHARS` characters, no control characters.

    Raises ValueError naming the problem (a control character is shown escaped, with its position).
    """
    import unicodedata

    if not isinstance(text, str):
        raise ValueError(f"an intent is text, got {type(text).__name__}")
    if not text.strip():
        raise ValueError("the intent is empty")
    if len(text) > MAX_INTENT_CHARS:
        raise ValueError(f"the intent has {len(text)} characters; at most {MAX_INTENT_CHARS}")
    for i, ch in enumerate(text):
        if unicodedata.category(ch) in ("Cc", "Cs") or "\u202a" <= ch <= "\u202e" or "\u2066" <= ch <= "\u2069":
            raise ValueError(f"the intent holds the control character {ch!r} at position {i}; give plain text on one line")
    return text


def check_intent_template(text: object) -> str:
    """:func:`check_intent_text`, and a ``{target}`` field whose format spec cannot blow it up: a spec such as
    ``{target:>1500000000}`` would expand 29 characters to gigabytes, so every width in a field's spec is bounded by
    :data:`MAX_INTENT_CHARS` before anything is expanded. Raises ValueError naming the field."""
    import re
    import string

    check_intent_text(text)
    assert isinstance(text, str)
    try:
        fields = list(string.Formatter().parse(text))
    except ValueError:  # unbalanced braces: fill_target then replaces {target} literally
        fields = []
    for _, name, spec, _ in fields:
        widths = [int(w) for w in re.findall(r"\d+", spec or "")]
        if name is not None and widths and max(widths) > MAX_INTENT_CHARS:
            raise ValueError(f"the intent's field {{{name}:{spec}}} pads or cuts to {max(widths):,} characters; "
                             f"an intent has at most {MAX_INTENT_CHARS} once {{target}} is filled in")
    return text


def fill_target(text: str, ctx: EpisodeContext) -> str:
    """``text`` with ``{target}`` replaced by the target's name; other braces (``{bogus}``) are kept as they are.

    The template is checked first (:func:`check_intent_template`) and the filled text may not pass
    :data:`MAX_INTENT_CHARS`: ValueError otherwise, never an expansion without bound."""
    check_intent_template(text)
    name = ctx.target.name.replace("_", " ") if ctx.target is not None else "object"
    try:
        out = text.format(target=name)
    except (KeyError, IndexError, ValueError, AttributeError, TypeError):
        out = text.replace("{target}", name)
    if len(out) > MAX_INTENT_CHARS:
        raise ValueError(f"the intent has {len(out)} characters once {{target}} is {name!r}; at most {MAX_INTENT_CHARS}")
    return out


class IntentSource(Protocol):
    def reset(self, ctx: EpisodeContext) -> None: ...
    def intent(self, ctx: EpisodeContext, step: int) -> str: ...


@INTENTS.register("fixed")
@dataclass
class FixedIntent:
    """The same text every step (the benchmark and scanning)."""

    text: str = "look around the room"

    def __post_init__(self) -> None:  # checked when the run's config is checked, before any folder exists
        if not isinstance(self.text, str) or not self.text.strip():
            raise ValueError("the fixed intent source needs a non-empty text")
        check_intent_template(self.text)

    def reset(self, ctx: EpisodeContext) -> None:
        self.__post_init__()

    def intent(self, ctx: EpisodeContext, step: int) -> str:
        return fill_target(self.text, ctx)


@INTENTS.register("cycle")
@dataclass
class CycleIntent:
    """Phrasings used in turn (navigation repeats an intent with varied wording)."""

    texts: list[str] = field(default_factory=lambda: ["go to the {target}"])

    def __post_init__(self) -> None:
        if not isinstance(self.texts, list) or not self.texts:
            raise ValueError("the cycle intent source needs a list of at least one text")
        for t in self.texts:
            check_intent_template(t)

    def reset(self, ctx: EpisodeContext) -> None:
        self.__post_init__()

    def intent(self, ctx: EpisodeContext, step: int) -> str:
        t = self.texts[(step - 1) % len(self.texts)]
        return fill_target(t, ctx)


# ------------------------------------------------------------------------------------ judges
class Judge(Protocol):
    def reset(self, ctx: EpisodeContext, obs: Observation) -> dict: ...
    def update(self, ctx: EpisodeContext, obs: Observation, step: StepRecord) -> dict: ...


@JUDGES.register("none")
@dataclass
class NoJudge:
    """Never succeeds (free exploration runs, perf)."""

    def reset(self, ctx: EpisodeContext, obs: Observation) -> dict:
        return {}

    def update(self, ctx: EpisodeContext, obs: Observation, step: StepRecord) -> dict:
        return {"success": False}


def aabb_surface_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Distance from a point to an axis-aligned box (0 inside)."""
    return float(np.linalg.norm(np.maximum(np.maximum(lo - p, 0.0), p - hi)))


@JUDGES.register("near_target")
@dataclass
class NearTarget:
    """Camera centre within ``distance_m`` of the target's AABB surface and ≥ ``min_pixels`` target pixels.

    A simple ground-truth judge for demos and tests; the benchmark issue adds the paper's adaptive
    two-stage judge through the same interface.
    """

    distance_m: float = 1.2
    min_pixels: int = 200

    def reset(self, ctx: EpisodeContext, obs: Observation) -> dict:
        if ctx.target is None:
            raise ValueError("the near_target judge needs config.target (an object name)")
        return self._eval(ctx, obs)

    def _eval(self, ctx: EpisodeContext, obs: Observation) -> dict:
        if ctx.target is None:
            raise ValueError("the near_target judge needs config.target (an object name)")
        lo, hi = ctx.target.aabb
        d = aabb_surface_distance(obs.T_world_cam[:3, 3], lo, hi)
        px = int((obs.seg == ctx.target.id).sum())
        return {"success": bool(d <= self.distance_m and px >= self.min_pixels), "distance_m": d, "pixels": px}

    def update(self, ctx: EpisodeContext, obs: Observation, step: StepRecord) -> dict:
        return self._eval(ctx, obs)


# ------------------------------------------------------------------------------------ metrics
class Metric(Protocol):
    def reset(self, ctx: EpisodeContext) -> None: ...
    def update(self, ctx: EpisodeContext, step: StepRecord) -> None: ...
    def value(self) -> dict: ...


@METRICS.register("path")
@dataclass
class PathMetric:
    """Camera path length and base path length (metres)."""

    camera_m: float = 0.0
    base_m: float = 0.0

    def reset(self, ctx: EpisodeContext) -> None:
        self.camera_m = self.base_m = 0.0

    def update(self, ctx: EpisodeContext, step: StepRecord) -> None:
        self.camera_m += step.camera_path_m
        bp = np.asarray(step.base_path)
        if len(bp) > 1:
            self.base_m += float(np.linalg.norm(np.diff(bp[:, :2], axis=0), axis=1).sum())

    def value(self) -> dict:
        return {"camera_path_m": self.camera_m, "base_path_m": self.base_m}


@METRICS.register("planning")
@dataclass
class PlanningMetric:
    """Attempts, planning failures, steps without motion, clipped targets."""

    attempts: int = 0
    failures: int = 0
    stayed: int = 0
    clipped: int = 0
    statuses: dict = field(default_factory=dict)

    def reset(self, ctx: EpisodeContext) -> None:
        self.attempts = self.failures = self.stayed = self.clipped = 0
        self.statuses = {}

    def update(self, ctx: EpisodeContext, step: StepRecord) -> None:
        for a in step.attempts:
            self.attempts += 1
            st = a.get("plan", {}).get("status", "not_planned")
            if st != "ok":
                self.failures += 1
                self.statuses[st] = self.statuses.get(st, 0) + 1
        self.stayed += int(not step.moved)
        self.clipped += int(step.clipped and step.moved)

    def value(self) -> dict:
        return {"plan_attempts": self.attempts, "plan_failures": self.failures, "steps_without_motion": self.stayed,
                "clipped_targets": self.clipped, "plan_failure_statuses": dict(sorted(self.statuses.items()))}


@METRICS.register("clearance")
@dataclass
class ClearanceMetric:
    """Minimum camera clearance to the scene point cloud over the observed frames, and robot collisions."""

    min_clearance: float = float("inf")
    collisions: int = 0

    def reset(self, ctx: EpisodeContext) -> None:
        self.min_clearance = float(ctx.scene.clearance(ctx.visited[0][:3, 3][None])[0]) if ctx.visited else float("inf")
        self.collisions = 0

    def update(self, ctx: EpisodeContext, step: StepRecord) -> None:
        self.min_clearance = min(self.min_clearance, step.clearance_m)
        if step.moved and body_of(ctx.robot).has("contact"):
            self.collisions += int(ctx.robot.in_collision())

    def value(self) -> dict:
        return {"min_clearance_m": self.min_clearance, "collisions": self.collisions}


# ------------------------------------------------------------------------------------ stop rules
class StopRule(Protocol):
    def reset(self, ctx: EpisodeContext) -> None: ...
    def should_stop(self, ctx: EpisodeContext, step: StepRecord, success_so_far: bool) -> str | None: ...


@STOP_RULES.register("default")
@dataclass
class DefaultStop:
    """Budget spent, step limit, success (when ``stop_on_success``) or the policy's stop signal."""

    max_steps: int = 8
    budget: float = 60.0
    stop_on_success: bool = False
    honour_policy_stop: bool = True

    def reset(self, ctx: EpisodeContext) -> None:
        pass

    def should_stop(self, ctx: EpisodeContext, step: StepRecord, success_so_far: bool) -> str | None:
        if step.cum_cost >= self.budget - 1e-9:
            return "budget"
        return common_stop(self, step, success_so_far)


class StopLimits(Protocol):
    """What :func:`common_stop` reads of a stop rule."""

    stop_on_success: bool
    honour_policy_stop: bool
    max_steps: int


def common_stop(rule: StopLimits, step: StepRecord, success_so_far: bool) -> str | None:
    """The checks every stop rule shares, in order: success (``stop_on_success``), the policy's own stop
    (``honour_policy_stop``), the step limit (``max_steps``)."""
    if rule.stop_on_success and success_so_far:
        return "success"
    if rule.honour_policy_stop and step.policy_stop:
        return "policy_stop"
    if step.step >= rule.max_steps:
        return "max_steps"
    return None


def build(registry: Registry, name: str, params: dict) -> Any:
    """Instantiate a registered plug-in; unknown parameters raise with the known ones."""
    cls = registry.get(name)
    try:
        return cls(**params)
    except TypeError as e:
        fields = ", ".join(getattr(cls, "__dataclass_fields__", {}))
        raise TypeError(f"bad parameters for {registry.kind} {name!r}: {e} (fields: {fields})") from e
