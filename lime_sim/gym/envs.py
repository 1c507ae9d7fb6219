"""One Gymnasium environment class over :class:`~lime_sim.tasks.episode.RobotLoop`, configured per task.

Task Description
    Any registered task with episodes (:func:`~lime_sim.tasks.task.gym_tasks`), built with ``task_options``:
    its :meth:`~lime_sim.tasks.task.Task.gym_episode` per reset (e.g. ``camera_motion``: the studio, "take a
    closer look at the <object>"; ``scan``: the studio's teddy bear; ``navigate``: held-out apartments, an
    object 3–10 m away). Every ``step`` is one step of the loop: the action becomes the only proposal
    the strategy sees, then whole-body solve → OMPL → execute → render → judge, exactly as in
    ``run_episode``.
Observation
    ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres (0: no return), ``intent`` text; with
    ``action_type="index"`` also ``samples`` (n, 9): ψ of the policy's samples for this view.
Action
    ``"pose"``: ψ ∈ R⁹ (translation, first two rotation columns; Gram-Schmidt) of T_cam_target in
    the current OpenCV camera frame. ``"index"``: the sample to execute. Non-finite actions raise.
Reward, termination
    The task's :meth:`~lime_sim.tasks.task.Task.step_outcome` (the one place it comes from): navigate /
    camera_motion: +1 at the first success, minus motion cost / budget each step; scan: the gain in coverage@2cm. ``terminated`` on success (the judge's verdict, budget-eligible frames
    only); ``truncated`` when the motion budget is spent or the step limit is reached.
Randomizations
    ``reset(seed=s)``: the episode's run seed (so the loop's generator, OMPL seeds, the drawn target
    / scene) — the same seed gives the same observations and the same step results.

One environment per process at a time: it shares the process's PyBullet backend with the loop.
"""

from __future__ import annotations

import string
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lime_sim.geometry.se3 import psi, psi_inverse
from lime_sim.policy.base import Proposal
from lime_sim.tasks.config import Component

CHARSET = frozenset(string.printable) - frozenset("\t\n\r\x0b\x0c")


class _Action:
    """The policy slot of the loop: returns the environment's action as the only sample."""

    name = "action"

    def __init__(self) -> None:
        self.T: np.ndarray | None = None

    def propose(self, observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        assert self.T is not None
        return Proposal(self.T[None].copy(), gain_text=None)


class LimeSimEnv(gym.Env):
    """The loop as a Gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, task: str = "camera_motion", action_type: str = "pose", width: int = 160, height: int = 90,
                 f: float | None = None, n_samples: int = 5, policy: str = "random", policy_params: dict | None = None,
                 max_steps: int | None = None, renderer: str = "tiny", plan_time_s: float = 0.5,
                 render_mode: str | None = None, scan_gt_points: int = 4000, task_options: dict | None = None) -> None:
        from lime_sim.registry import RegistryError
        from lime_sim.tasks.task import TASKS, gym_tasks, task_of

        if task not in gym_tasks():  # the registered tasks with a Gym episode
            raise ValueError(f"unknown task {task!r} ({', '.join(gym_tasks())})")
        options = dict(task_options or {})
        if "gt_points" in getattr(TASKS.get(task), "__dataclass_fields__", {}):  # a coverage task's ground-truth sample
            options.setdefault("gt_points", scan_gt_points)
        try:
            self._task = task_of(task, **options)
        except RegistryError as e:
            raise ValueError(str(e)) from None
        if action_type not in ("pose", "index"):
            raise ValueError(f"action_type must be 'pose' or 'index', got {action_type!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.task, self.action_type, self.render_mode = task, action_type, render_mode
        self.camera = {"width": width, "height": height, "f": f or 300.0 * width / 640, "preview_width": min(width, 96)}
        self.n_samples, self.policy_name, self.policy_params = n_samples, policy, policy_params or {}
        self.max_steps, self.renderer, self.plan_time_s = max_steps, renderer, plan_time_s
        self.scan_gt_points = scan_gt_points
        obs: dict[str, spaces.Space[Any]] = {"rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
               "depth": spaces.Box(0.0, 1000.0, (height, width), np.float32),
               "intent": spaces.Text(max_length=256, min_length=1, charset=CHARSET)}
        if action_type == "index":
            obs["samples"] = spaces.Box(-1e3, 1e3, (n_samples, 9), np.float32)
            self.action_space = spaces.Discrete(n_samples)
        else:
            self.action_space = spaces.Box(-5.0, 5.0, (9,), np.float32)
        self.observation_space = spaces.Dict(obs)
        self._loop: Any = None  # RobotLoop of the current episode
        self._ctx: Any = None  # its EpisodeContext
        self._samples: np.ndarray | None = None

    # ------------------------------------------------------------------ configs
    def _config(self, seed: int, rng: np.random.Generator):
        """The task's Gym episode with this environment's camera, samples, renderer, planning time and step limit."""
        from lime_sim.tasks.config import StrategyConfig

        cfg = self._task.gym_episode(seed, rng)
        upd: dict[str, Any] = {"renderer": self.renderer, "n_samples": self.n_samples, "recorders": [],
                               "strategy": StrategyConfig(name="first", feasibility=True, max_attempts=1), "run_seed": seed,
                               "policy": Component(name=self.policy_name, params=self.policy_params)}
        upd["camera"] = cfg.camera.model_validate(self.camera)
        upd["planning"] = cfg.planning.model_copy(update={"base_time_s": self.plan_time_s, "arm_time_s": self.plan_time_s})
        if self.max_steps is not None:
            upd["stop"] = cfg.stop.model_copy(update={"max_steps": self.max_steps})
        return cfg.model_copy(update=upd)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        from lime_sim.tasks.episode import RobotLoop, new_result, setup_episode

        super().reset(seed=seed)
        self._close_episode()
        run_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31 - 1))
        cfg = self._config(run_seed, np.random.default_rng([run_seed, 5]))
        cfg = type(cfg).model_validate(cfg.model_dump())
        self._ctx = setup_episode(cfg)
        loop = RobotLoop(cfg, self._ctx, new_result(cfg))
        self._inner = loop.policy
        self._action = _Action()
        loop.policy = self._action
        loop.start()
        self._loop, self._k, self._cfg = loop, 0, cfg
        self._last = self._task.start_outcome(self._ctx, loop)
        return self._observation(), self._info()

    def step(self, action):
        if self._loop is None:
            raise RuntimeError("call reset() before step()")
        if self._loop.done:
            raise RuntimeError("the episode is over: call reset()")
        T = self._action_pose(action)
        self._action.T = T
        self._k += 1
        why = self._loop.step(self._k)
        rec = self._ctx.steps[-1]
        if why is None and self._k >= self._cfg.stop.max_steps:
            why = "max_steps"
        terminated = why == "success" or (rec.success and self._cfg.stop.stop_on_success)
        truncated = why is not None and not terminated
        out = self._task.step_outcome(self._ctx, self._loop, self._k, self._last)  # the task's verdict and reward
        self._last = out
        reward = out.reward
        info = self._info()
        info.update({"moved": rec.moved, "planner_status": rec.planner_status, "cost": rec.cost, "cum_cost": rec.cum_cost,
                     "success": rec.success, "stopped_by": why})
        return self._observation(), float(reward), bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode == "rgb_array" and self._loop is not None:
            return self._loop.obs.rgb
        return None

    def close(self) -> None:
        self._close_episode()

    # ------------------------------------------------------------------ helpers
    def _action_pose(self, action) -> np.ndarray:
        if self.action_type == "index":
            a = np.asarray(action)
            if a.size != 1 or not np.all(np.isfinite(a.astype(np.float64))):
                raise ValueError(f"index action must be one finite integer, got {action!r}")
            i = int(a.reshape(-1)[0])
            if not 0 <= i < self.n_samples:
                raise ValueError(f"index action {i} outside 0 … {self.n_samples - 1}")
            assert self._samples is not None
            return self._samples[i]
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (9,) or not np.all(np.isfinite(a)):
            raise ValueError(f"pose action must be 9 finite numbers (ψ), got {np.asarray(action)!r}")
        return psi_inverse(a)

    def _observation(self) -> dict:
        obs = self._loop.obs
        depth = np.nan_to_num(np.asarray(obs.depth, dtype=np.float32), nan=0.0, posinf=0.0)
        out = {"rgb": np.ascontiguousarray(obs.rgb, dtype=np.uint8), "depth": np.clip(depth, 0.0, 1000.0),
               "intent": self._loop.intents.intent(self._ctx, self._k + 1)}
        if self.action_type == "index":
            # the policy's samples for this view, drawn from the episode's generator
            prop = self._inner.propose(obs, out["intent"], self.n_samples, self._ctx.rng)
            self._samples = np.asarray(prop.T_cam_target)
            out["samples"] = np.clip(np.stack([psi(T) for T in self._samples]), -1e3, 1e3).astype(np.float32)
        return out

    def _info(self) -> dict:
        return {"step": self._k, "target": self._cfg.target, "T_world_cam": self._loop.obs.T_world_cam.copy()}

    def _close_episode(self) -> None:
        from lime_sim.tasks.episode import teardown

        if self._ctx is not None:
            teardown(self._ctx)
        self._ctx = self._loop = None
