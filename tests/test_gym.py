"""Gymnasium environments: registered, pass the env checker, seeded resets, NaN actions raise."""

import warnings

import numpy as np
import pytest

try:
    import gymnasium as gym
except ImportError as e:  # skip with the reason printed (a warning: the default summary shows it), never silently
    _why = f"Gymnasium env tests skipped: gymnasium is not installed ({e}); scripts/setup.sh installs the [gym] extra"
    warnings.warn(_why, UserWarning, stacklevel=1)
    pytest.skip(_why, allow_module_level=True)

import lime_sim.gym  # noqa: F401  (registers the environments)

KW = {"width": 64, "height": 36, "n_samples": 3, "max_steps": 3, "plan_time_s": 0.3}


# the Scan environment's check takes about 10 s (a fused scan per step): -m slow
@pytest.mark.parametrize("env_id,action_type", [("LimeSim/CameraMotion-v0", "pose"),
                                                pytest.param("LimeSim/Scan-v0", "index", marks=pytest.mark.slow),
                                                ("LimeSim/Navigate-v0", "index")])
def test_env_checker_passes(env_id, action_type):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, action_type=action_type, **KW)
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_seeded_reset_and_step_are_deterministic_and_nan_raises():
    env = gym.make("LimeSim/CameraMotion-v0", **KW).unwrapped
    try:
        a = np.array([0.0, 0.0, 0.3, 1, 0, 0, 0, 1, 0], dtype=np.float32)  # 0.3 m forward, same orientation
        o1, _ = env.reset(seed=5)
        s1 = env.step(a)
        o2, _ = env.reset(seed=5)
        s2 = env.step(a)
        assert np.array_equal(o1["rgb"], o2["rgb"]) and o1["intent"] == o2["intent"]
        assert np.array_equal(s1[0]["rgb"], s2[0]["rgb"]) and s1[1:4] == s2[1:4]
        with pytest.raises(ValueError):
            env.step(np.full(9, np.nan, dtype=np.float32))
        assert env.observation_space.contains(s1[0])
    finally:
        env.close()


def test_environments_are_registered_from_the_tasks_with_a_gym_episode(monkeypatch):
    """The Gym ids come from the task registry: every registered task whose class makes a Gym episode has one, a
    task without one has none, and a newly registered task is picked up without editing the Gym package."""
    from dataclasses import dataclass

    import lime_sim.gym as G
    from lime_sim.tasks.task import TASKS, Task, gym_env_id, gym_tasks

    assert set(gym_tasks()) == {"camera_motion", "navigate", "scan"}  # evaluate has no Gym episode
    assert tuple(gym_env_id(t) for t in gym_tasks()) == G.ENV_IDS
    assert gym_env_id("camera_motion") == "LimeSim/CameraMotion-v0" and gym_env_id("scan") == "LimeSim/Scan-v0"
    assert all(e in gym.registry for e in G.ENV_IDS)

    @dataclass
    class ReachTask(Task):
        name: str = "reach_object"

        def gym_episode(self, seed, rng):
            return TASKS.get("camera_motion")().gym_episode(seed, rng)

    monkeypatch.setitem(TASKS._items, "reach_object", ReachTask)
    assert "reach_object" in gym_tasks() and gym_env_id("reach_object") == "LimeSim/ReachObject-v0"
