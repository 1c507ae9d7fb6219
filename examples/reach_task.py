"""A task in one file: "go to the <object>", judged by the camera's distance to the object's box centre. Imported
(or listed in the ``lime_sim.plugins`` entry-point group), it runs as ``lime-sim run reach --config reach.yaml`` (the
file holds ReachConfig's fields) and as ``LimeSimEnv(task="reach")`` (``LimeSim/Reach-v0``: lime_sim.gym.register_envs)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from lime_sim.tasks.config import CameraConfig, Component, EpisodeConfig, StopConfig
from lime_sim.tasks.task import TASKS, Task


@dataclass
class ReachConfig:
    scene: str = "studio"
    targets: tuple[str, ...] = ("teddy bear",)  # one episode per target
    policy: str = "oracle"
    steps: int = 4
    distance_m: float = 1.5
    seed: int = 0


@dataclass
class ReachJudge:
    """Success: the camera centre within ``distance_m`` of the target's box centre."""

    distance_m: float = 1.5

    def reset(self, ctx, obs) -> dict:
        return self.update(ctx, obs, None)
    def update(self, ctx, obs, step) -> dict:
        d = float(np.linalg.norm(obs.T_world_cam[:3, 3] - np.asarray(ctx.target.center)))
        return {"success": d <= self.distance_m, "distance_m": d}


@TASKS.register("reach")
class ReachTask(Task[ReachConfig]):
    name = "reach"
    config_type = ReachConfig

    def episodes(self, cfg: ReachConfig) -> Iterator[EpisodeConfig]:
        for t in cfg.targets:
            yield EpisodeConfig(task=self.name, run_seed=cfg.seed, scene=cfg.scene, target=t, embodiment="free_camera",
                                motion="teleport", renderer="tiny", camera=CameraConfig(width=64, height=36, f=30.0),
                                policy=Component(name=cfg.policy),
                                intent=Component(name="fixed", params={"text": "go to the {target}"}),
                                judge=Component(name="reach", params={"distance_m": cfg.distance_m}),
                                stop=StopConfig(max_steps=cfg.steps, stop_on_success=True), recorders=[])

    def judge(self, cfg: EpisodeConfig) -> ReachJudge:
        return ReachJudge(**cfg.judge.params)

    def aggregate(self, records: list[dict]) -> dict:
        ok = [r for r in records if r.get("status") == "ok"]
        final = [r["judge"]["final"]["distance_m"] for r in ok if r["judge"].get("final")]
        return {**super().aggregate(records), "mean_final_distance_m": float(np.mean(final)) if final else None}
