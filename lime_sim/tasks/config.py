"""Typed episode configuration: everything an episode depends on, as plain data.

An :class:`EpisodeConfig` is the *only* input of :func:`lime_sim.tasks.episode.run_episode`, so an
episode can run in this process, a worker process or a Ray task and give the same result. Plug-ins
(intent source, judge, metrics, stop rule, recorders, policy) are referred to by registered name
plus JSON-able parameters; tasks configure the loop by choosing them.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

from lime_sim.planning.result import PlanningConfig
from lime_sim.registry import did_you_mean

#: bounds of an episode (a million samples per step or steps would run without end)
MAX_SAMPLES = 1024
MAX_STEPS = 1000


class Component(BaseModel):
    """A registered plug-in by name with its keyword parameters."""

    model_config = ConfigDict(extra="forbid")

    name: str
    params: dict[str, Any] = Field(default_factory=dict)


class CameraConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    width: int = Field(640, gt=0)
    height: int = Field(360, gt=0)
    f: float = Field(300.0, gt=0, description="Focal length in pixels at this width.")
    preview_width: int = Field(192, gt=0, description="Width of the frames rendered along paths (GIF).")


class StrategyConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = "mean"
    params: dict[str, Any] = Field(default_factory=dict)
    feasibility: bool = True
    fallback: str = Field("nearest", description="When no sample is feasible: 'nearest' (their nearest reachable poses), "
                                                "'stay', or 'then_nearest' (the feasible ones, then those nearest poses when "
                                                "the feasible ones fail to plan; scans use it).")
    max_attempts: int = Field(3, ge=1, description="Candidates tried (solve + plan) before the robot stays put.")


class StopConfig(BaseModel):
    """The default stop rule: budget spent, step limit, success (optional) or the policy's stop signal."""

    model_config = ConfigDict(extra="forbid")

    name: str = "default"
    max_steps: int = Field(8, ge=1, le=MAX_STEPS)
    budget: float = Field(60.0, gt=0, description="Cumulative motion cost (paper: 60 = 6 m or 600°).")
    stop_on_success: bool = False
    honour_policy_stop: bool = True


class EpisodeConfig(BaseModel):
    """One episode of the loop (defaults run out of the box with the random policy)."""

    model_config = ConfigDict(extra="forbid")

    task: str = "run"
    run_seed: int = 0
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
