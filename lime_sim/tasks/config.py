"""Typed episode configuration: everything an episode depends on, as plain data.

An :class:`EpisodeConfig` is the *only* input of :func:`lime_sim.tasks.episode.run_episode`, so an
episode can run in this process, a worker process or a Ray task and give the same result. Plug-ins
(intent source, judge, metrics, stop rule, recorders, policy) are referred to by registered name
plus JSON-able parameters; tasks configure the loop by choosing them.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from lime_sim.planning.result import PlanningConfig
from lime_sim.registry import Registry, did_you_mean

#: bounds of an episode (a million samples per step or steps would run without end)
MAX_SAMPLES = 1024
MAX_STEPS = 1000
#: largest camera side in pixels (a 100000² camera would allocate tens of gigabytes per frame)
MAX_CAMERA_SIDE = 4096
#: largest seed (numpy seeds are unsigned; a negative one fails inside the episode)
MAX_SEED = 2**63 - 1
#: planner settings that bound the work of one plan: (lower, upper) bounds; a step of 1e-9 m or a billion
#: restarts would plan without end (the planner's own model, planning/result.py, only asks for > 0)
PLANNING_BOUNDS: dict[str, tuple[float, float]] = {
    "base_time_s": (1e-6, 600.0), "arm_time_s": (1e-6, 600.0), "camera_time_s": (1e-6, 600.0),
    "base_iterations": (0, 10_000_000), "arm_iterations": (0, 10_000_000), "camera_iterations": (0, 10_000_000),
    "base_restarts": (1, 64), "base_margin_m": (0.0, 1.0), "base_step_m": (1e-3, 1.0), "base_range_m": (0.0, 100.0),
    "arm_step_rad": (1e-3, 1.0), "camera_clearance_m": (0.0, 2.0), "camera_step_m": (1e-3, 1.0),
    "recheck_base_step_m": (1e-3, 1.0), "recheck_yaw_step_rad": (1e-3, 1.0), "recheck_arm_step_rad": (1e-3, 1.0),
    "recheck_body_every_m": (1e-3, 10.0), "exec_base_step_m": (1e-3, 1.0), "exec_arm_step_rad": (1e-3, 1.0),
    "stride_m": (1e-2, 5.0), "gait_cycle_m": (1e-2, 10.0),
}


class Component(BaseModel):
    """A registered plug-in by name with its keyword parameters."""

    model_config = ConfigDict(extra="forbid")

    name: str
    params: dict[str, Any] = Field(default_factory=dict)


class CameraConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    width: int = Field(640, gt=0, le=MAX_CAMERA_SIDE)
    height: int = Field(360, gt=0, le=MAX_CAMERA_SIDE)
    f: float = Field(300.0, gt=0, description="Focal length in pixels at this width.")
    preview_width: int = Field(192, gt=0, le=MAX_CAMERA_SIDE, description="Width of the frames rendered along paths (GIF).")


class StrategyConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: str = "mean"
    params: dict[str, Any] = Field(default_factory=dict)
    feasibility: bool = True
    fallback: str = Field("nearest", description="When no sample is feasible: 'nearest' (their nearest reachable poses), "
                                                "'stay', or 'then_nearest' (the feasible ones, then those nearest poses when "
                                                "the feasible ones fail to plan; scans use it).")
    max_attempts: int = Field(3, ge=1, description="Candidates tried (solve + plan) before the robot stays put.")


class StopConfig(BaseModel):
    """The default stop rule: budget spent, step limit, success (optional) or the policy's stop signal."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: str = "default"
    max_steps: int = Field(8, ge=1, le=MAX_STEPS)
    budget: float = Field(60.0, gt=0, description="Cumulative motion cost (paper: 60 = 6 m or 600°).")
    stop_on_success: bool = False
    honour_policy_stop: bool = True


class EpisodeConfig(BaseModel):
    """One episode of the loop (defaults run out of the box with the random policy)."""

    # NaN / infinite numbers are refused (a NaN start would otherwise fail inside the episode)
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    task: str = "run"
    run_seed: int = Field(0, ge=0, le=MAX_SEED)
    episode_id: int = Field(0, ge=0)
    scene: str = "apartment"
    scene_seed: int = 0
    embodiment: str = "legged_arm"
    robot_index: int = Field(0, ge=0, description="Which of the scene's robot spawns to start from.")
    start: tuple[float, float, float] | None = Field(None, description="(x, y, yaw°) override of the spawn.")
    start_height: float | None = Field(None, description="Free camera only: start camera height (m).")
    start_T_world_cam: list[list[float]] | None = Field(
        None, description="Exact start camera pose (4×4, OpenCV): set directly (free camera) or solved for (robots).")
    start_look_at: tuple[float, float, float] | None = Field(
        None, description="Aim the start camera at this world point (the robot solves for it from its spawn).")
    motion: str = Field("plan", description="plan: solve + OMPL + execute; teleport: the renderer applies the chosen "
                                            "pose directly (the paper's renderer-only benchmark protocol; free camera only).")
    extras: dict[str, Any] = Field(default_factory=dict, description="Static privileged observation extras (oracles).")
    labels: dict[str, Any] = Field(default_factory=dict, description="Run bookkeeping (method, run, group, example, "
                                   "family): kept with the run's config for its reports, never given to a policy.")
    backend: str = Field("pybullet", description="Simulator backend: pybullet or sapien.")
    renderer: str = "auto"
    camera: CameraConfig = Field(default_factory=CameraConfig)
    policy: Component = Field(default_factory=lambda: Component(name="random"))
    n_samples: int = Field(5, ge=1, le=MAX_SAMPLES)
    intent: Component = Field(default_factory=lambda: Component(name="fixed", params={"text": "look around the room"}))
    target: str | None = Field(None, description="Target object name: privileged info for the oracle and judges.")
    target_standoff_m: float = 1.0
    judge: Component = Field(default_factory=lambda: Component(name="none"))
    metrics: list[Component] = Field(default_factory=lambda: [Component(name="path"), Component(name="planning"),
                                                              Component(name="clearance")])
    stop: StopConfig = Field(default_factory=StopConfig)
    strategy: StrategyConfig = Field(default_factory=StrategyConfig)
    planning: PlanningConfig = Field(default_factory=PlanningConfig)
    recorders: list[Component] = Field(default_factory=lambda: [Component(name="steps"), Component(name="gif"),
                                                                Component(name="topdown")])
    render_stride: int = Field(4, ge=0, description="Render a preview frame every k executed waypoints (0: none).")
    preview_frames_per_step: int = Field(6, ge=0, description="At most this many preview frames of one step's path (the "
                                         "stride grows on long paths; 0: no cap).")
    ca_clearance_m: float = Field(0.15, ge=0, description="CA-SR margin: camera centre to scene point cloud.")
    out_dir: str | None = Field(None, description="Episode folder for recorders (None: record nothing to disk).")

    @field_validator("motion")
    @classmethod
    def _known_motion(cls, v: str) -> str:
        if v not in ("plan", "teleport"):
            raise ValueError(f"motion must be 'plan' or 'teleport', got {v!r}")
        return v

    @field_validator("embodiment")
    @classmethod
    def _known_embodiment(cls, v: str) -> str:
        import lime_sim.embodiment.fetch
        import lime_sim.embodiment.free_camera
        import lime_sim.embodiment.legged_arm  # noqa: F401
        from lime_sim.embodiment import ROBOTS, make_robot  # noqa: F401  (registers the built-in robots)

        if v not in ROBOTS:

            raise ValueError(f"unknown embodiment {v!r}" + did_you_mean(v, ROBOTS.names(), n=1, cutoff=0.6)
                             + f" (known: {', '.join(ROBOTS.names())})")
        return v

    @field_validator("backend")
    @classmethod
    def _known_backend(cls, v: str) -> str:
        from lime_sim.world.backend import check_backend_name

        return check_backend_name(v)

    @field_validator("start_T_world_cam")
    @classmethod
    def _pose(cls, v: list[list[float]] | None) -> list[list[float]] | None:
        if v is not None and (len(v) != 4 or any(len(row) != 4 for row in v)):
            raise ValueError(f"start_T_world_cam must be a 4×4 matrix (4 rows of 4 numbers), got rows of "
                             f"{[len(row) for row in v]}")
        return v

    @field_validator("planning")
    @classmethod
    def _planning(cls, v: PlanningConfig) -> PlanningConfig:
        for name, (lo, hi) in PLANNING_BOUNDS.items():
            x = getattr(v, name)
            if not (math.isfinite(x) and lo <= x <= hi):
                raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}], got {x!r}")
        return v

    @model_validator(mode="after")
    def _motion_fits_embodiment(self) -> EpisodeConfig:
        from lime_sim.embodiment.base import body_of

        if self.motion == "teleport" and not body_of(self.embodiment).camera_path:
            raise ValueError(f"motion 'teleport' applies the chosen pose directly: only an embodiment that is its camera "
                             f"(no base, e.g. free_camera) can do that, not {self.embodiment!r} (use motion: plan)")
        return self


def component_problems(cfg: EpisodeConfig) -> list[str]:
    """Every plug-in of an episode built from its name and params as the episode would (registries, parameter names
    and values), without running anything: ``"key path: problem"`` lines, empty when all are fine."""
    import lime_sim.tasks  # noqa: F401  (registers every task's plug-ins)
    from lime_sim.policy.base import POLICIES, parse_policy_spec
    from lime_sim.selection import STRATEGIES
    from lime_sim.tasks import components as C
    from lime_sim.tasks.recorders import RECORDERS, recorder_path_problem

    out: list[str] = []

    def build(where: str, registry: Registry[Any], name: str, params: dict) -> object | None:
        if params.get("setup_error"):  # a setup failure recorded on purpose: the episode fails at once, by design
            try:
                registry.get(name)
            except KeyError as e:
                out.append(f"{where}.name: {e}")
            return None
        try:
            return C.build(registry, name, params)
        except KeyError as e:  # RegistryError: unknown name, with "did you mean"
            out.append(f"{where}.name: {e}")
        except (TypeError, ValueError) as e:
            out.append(f"{where}.params: {e}")
        return None

    build("intent", C.INTENTS, cfg.intent.name, cfg.intent.params)
    if cfg.judge.params.get("setup_error"):
        build("judge", C.JUDGES, cfg.judge.name, cfg.judge.params)
    else:  # the episode's task builds its judge (the registered one cfg.judge names, unless the task has its own)
        from lime_sim.tasks.task import task_for

        try:
            task_for(cfg).judge(cfg)
        except KeyError as e:
            out.append(f"judge.name: {e}")
        except (TypeError, ValueError) as e:
            out.append(f"judge.params: {e}")
    for i, m in enumerate(cfg.metrics):
        build(f"metrics[{i}]", C.METRICS, m.name, m.params)
    for i, r in enumerate(cfg.recorders):
        rec = build(f"recorders[{i}]", RECORDERS, r.name, r.params)
        problem = recorder_path_problem(rec) if rec is not None else None
        if problem:
            out.append(f"recorders[{i}].params: {problem}")
    try:
        C.STOP_RULES.get(cfg.stop.name)
    except KeyError as e:
        out.append(f"stop.name: {e}")
    try:
        STRATEGIES.get(cfg.strategy.name)(**cfg.strategy.params)
    except KeyError as e:
        out.append(f"strategy.name: {e}")
    except (TypeError, ValueError) as e:
        out.append(f"strategy.params: {e}")
    if cfg.strategy.fallback not in ("nearest", "stay", "then_nearest"):
        out.append(f"strategy.fallback: must be nearest, stay or then_nearest, got {cfg.strategy.fallback!r}")
    try:
        base, spec_params = parse_policy_spec(cfg.policy.name)
        POLICIES.get(base)(**{**spec_params, **cfg.policy.params})
    except KeyError as e:
        out.append(f"policy.name: {e}")
    except (TypeError, ValueError) as e:
        out.append(f"policy.params: {e}")
    return out
