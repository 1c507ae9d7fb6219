"""Gymnasium environments over the loop (the optional ``[gym]`` extra).

Importing this package registers one environment per registered task with a Gym episode
(:func:`lime_sim.tasks.task.gym_tasks`):

* ``LimeSim/CameraMotion-v0`` – "take a closer look at the <object>" in the studio (target-approaching judge);
* ``LimeSim/Scan-v0`` – scan the teddy bear (reward: gain in team-free coverage@2cm per view);
* ``LimeSim/Navigate-v0`` – go to an object 3–10 m away on held-out apartments (target-approaching judge).

Each takes ``action_type="pose"`` (ψ ∈ R⁹ of a relative camera pose, OpenCV camera frame) or
``"index"`` (which of the ``n_samples`` policy samples, shown in the observation, to execute).
``gymnasium.make("LimeSim/Navigate-v0", width=160, height=90)`` for a small camera.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as e:  # pragma: no cover - depends on the extra
    raise ImportError("lime_sim.gym needs the optional dependency: pip install 'lime_sim[gym]'") from e

from lime_sim.gym.envs import LimeSimEnv
from lime_sim.tasks.task import gym_env_id, gym_tasks

#: one environment per task with a Gym episode registered at import (``camera_motion`` → ``LimeSim/CameraMotion-v0``)
ENV_IDS = tuple(gym_env_id(t) for t in gym_tasks())


def register_envs() -> tuple[str, ...]:
    """Register the environments of every registered task with a Gym episode, those registered since this package was
    imported included (idempotent); returns their ids."""
    ids = []
    for task in gym_tasks():
        env_id = gym_env_id(task)
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="lime_sim.gym.envs:LimeSimEnv", kwargs={"task": task})
        ids.append(env_id)
    return tuple(ids)


register_envs()

__all__ = ["ENV_IDS", "LimeSimEnv", "register_envs"]
