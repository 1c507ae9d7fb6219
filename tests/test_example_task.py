"""examples/reach_task.py, a task in one file, runs end to end by importing it alone: `lime-sim run reach --config F`
writes its run folder and its own table, and the Gym environment steps it; the oracle reaches, random motion does not."""

from __future__ import annotations

import importlib.util
import json
import os
import sys

import pytest
from typer.testing import CliRunner

from lime_sim.cli.main import app
from lime_sim.tasks.task import TASKS, gym_tasks, task_of

EXAMPLE = os.path.join(os.path.dirname(__file__), "..", "examples", "reach_task.py")


@pytest.fixture(scope="module")
def reach():
    spec = importlib.util.spec_from_file_location("reach_task", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["reach_task"] = mod
    spec.loader.exec_module(mod)
    yield mod
    TASKS._items.pop("reach", None)  # the rest of the session sees the built-in tasks only
    sys.modules.pop("reach_task", None)


def _run(tmp_path, name: str, text: str) -> dict:
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(text)
    out = tmp_path / name
    r = CliRunner().invoke(app, ["run", "reach", "--config", str(cfg), "--out", str(out), "--quiet"])
    assert r.exit_code == 0, (r.output, r.exception)
    assert "reach: " in r.output  # the task's table is printed
    with open(out / "table.json") as f:
        return json.load(f)


def test_the_example_task_runs_through_the_cli_with_its_own_judge_and_table(reach, tmp_path):
    two = "targets: [teddy bear, red mug]\n"
    oracle = _run(tmp_path, "oracle", "policy: oracle\n" + two)
    rand = _run(tmp_path, "random", "policy: random\n" + two)
    assert oracle["episodes"] == rand["episodes"] == 2 and oracle["errors"] == rand["errors"] == 0
    assert oracle["SR"] == 1.0 and rand["SR"] == 0.0
    assert oracle["mean_final_distance_m"] <= 1.5 < rand["mean_final_distance_m"]
    # the records carry the task's judge's verdicts, the task's outcome reads them
    with open(tmp_path / "oracle" / "episodes.jsonl") as f:
        recs = [json.loads(line) for line in f]
    assert all(r["judge"]["final"]["distance_m"] <= 1.5 < r["judge"]["start"]["distance_m"] for r in recs)
    assert [task_of("reach").outcome(r).success for r in recs] == [True, True]


def test_bad_options_of_the_example_task_are_usage_errors(reach, tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("no_such_option: 1\n")
    r = CliRunner().invoke(app, ["run", "reach", "--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"])
    assert r.exit_code == 2 and "no_such_option" in r.output
    r = CliRunner().invoke(app, ["run", "reach_typo", "--quiet"])
    assert r.exit_code == 2 and "reach" in r.output  # did you mean


def test_the_example_task_is_a_gym_environment(reach):
    pytest.importorskip("gymnasium")
    import numpy as np

    from lime_sim.gym import register_envs
    from lime_sim.gym.envs import LimeSimEnv
    from lime_sim.tasks.task import gym_env_id

    assert "reach" in gym_tasks() and gym_env_id("reach") in register_envs()
    env = LimeSimEnv(task="reach", width=64, height=36, n_samples=3, action_type="index", policy="oracle",
                     renderer="tiny")
    try:
        obs, info = env.reset(seed=0)
        assert info["target"] == "teddy bear" and obs["intent"] == "go to the teddy bear"
        total, done, k = 0.0, False, 0
        while not done:
            obs, reward, terminated, truncated, info = env.step(0)
            total, done, k = total + reward, terminated or truncated, k + 1
        assert terminated and info["success"] and k <= 4
        assert total == pytest.approx(1.0 - info["cum_cost"] / 60.0)  # +1 at the first success, minus cost/budget
        assert np.linalg.norm(info["T_world_cam"][:3, 3] - env._ctx.target.center) <= 1.5
    finally:
        env.close()
