import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from lime_sim.tasks import Component, EpisodeConfig, RunConfig, StopConfig, run, run_episode
from lime_sim.tasks.records import strip_timing
from lime_sim.tasks.runs import comparable, read_episodes

SMALL = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}


def small_run(episodes=3, steps=2):
    ep = EpisodeConfig(renderer="tiny", camera=SMALL, stop=StopConfig(max_steps=steps), n_samples=3,
                       recorders=[Component(name="steps")])
    return RunConfig(task="test", seed=7, episodes=episodes, episode=ep)


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("runs") / "serial")
    run(small_run(), out=d, quiet=True)
    return d


def test_run_folder_layout(serial_run):
    for f in ("config.yaml", "episodes.jsonl", "summary.json", "report.md"):
        assert os.path.exists(os.path.join(serial_run, f)), f
    recs = read_episodes(os.path.join(serial_run, "episodes.jsonl"))
    assert [r["episode_id"] for r in recs] == [0, 1, 2]
    assert all(r["status"] == "ok" for r in recs), [r["error"] for r in recs]
    steps = [json.loads(x) for x in Path(serial_run, "episodes", "ep_00000", "steps.jsonl").read_text().splitlines()]
    s = steps[0]
    for key in ("T_world_cam", "T_cam_rel", "T_world_samples", "chosen_index", "chosen_reason", "cost", "cum_cost",
                "eligible", "planner_status", "clipped", "clearance_m", "attempts", "timing", "gain_text"):
        assert key in s, key
    assert len(s["T_world_samples"]) == 3
    assert s["cum_cost"] == pytest.approx(s["cost"])


def test_resume_after_a_simulated_kill(serial_run, tmp_path):
    d = str(tmp_path / "killed")
    shutil.copytree(serial_run, d)
    p = os.path.join(d, "episodes.jsonl")
    lines = Path(p).read_text().splitlines()
    with open(p, "w") as f:  # episode 0 finished, episode 1 torn mid-write, 2 never started
        f.write(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])
    shutil.rmtree(os.path.join(d, "episodes", "ep_00002"))
    run(resume=d, quiet=True)
    recs = read_episodes(p)
    assert [r["episode_id"] for r in recs] == [0, 1, 2]
    assert len(Path(p).read_text().splitlines()) == 3
    assert comparable(recs) == comparable(read_episodes(os.path.join(serial_run, "episodes.jsonl")))
    run(resume=d, quiet=True)  # nothing left: no duplicates
    assert len(Path(p).read_text().splitlines()) == 3


def test_workers_equal_serial(serial_run, tmp_path):
    d = str(tmp_path / "par")
    run(small_run(), out=d, workers=2, quiet=True)
    a = comparable(read_episodes(os.path.join(serial_run, "episodes.jsonl")))
    b = comparable(read_episodes(os.path.join(d, "episodes.jsonl")))
    assert a == b
    sa = [strip_timing(json.loads(x)) for x in Path(serial_run, "episodes", "ep_00001", "steps.jsonl").read_text().splitlines()]
    sb = [strip_timing(json.loads(x)) for x in Path(d, "episodes", "ep_00001", "steps.jsonl").read_text().splitlines()]
    assert sa == sb


def test_oracle_reaches_target_with_pictures(tmp_path):
    from lime_sim.world.catalog import load_scene

    sc = load_scene("apartment", 0)
    tgt = min(sc.objects, key=lambda o: np.linalg.norm(o.center[:2] - np.array(sc.spec.robots[0].pose[:2]))
              if o.parent is None and o.category not in ("rug",) else 1e9)
    cfg = EpisodeConfig(renderer="tiny", camera=SMALL, policy=Component(name="oracle"), target=tgt.name, n_samples=3,
                        judge=Component(name="near_target", params={"distance_m": 1.5, "min_pixels": 20}),
                        intent=Component(name="fixed", params={"text": "go to the {target}"}),
                        stop=StopConfig(max_steps=2, stop_on_success=True), out_dir=str(tmp_path / "ep"))
    r = run_episode(cfg)
    assert r.status == "ok", r.error
    assert r.success and r.success_step == 1 and r.stopped_by == "success"
    assert r.ca_success <= r.success
    assert r.intent == f"go to the {tgt.name.replace('_', ' ')}"
    for a in ("camera.gif", "topdown.png", "steps.jsonl"):
        assert os.path.exists(tmp_path / "ep" / a)


def test_planning_failure_is_recorded_not_raised():
    # a planner with no time cannot plan anything: every step stays, nothing crashes
    cfg = EpisodeConfig(renderer="tiny", camera=SMALL, n_samples=2, stop=StopConfig(max_steps=1),
                        planning={"base_time_s": 1e-6, "arm_time_s": 1e-6})
    r = run_episode(cfg)
    assert r.status == "ok", r.error
    assert r.metrics["plan_attempts"] >= 1


def test_free_camera_episode():
    cfg = EpisodeConfig(renderer="tiny", camera=SMALL, embodiment="free_camera", n_samples=3, stop=StopConfig(max_steps=2),
                        strategy={"name": "novelty"})
    r = run_episode(cfg)
    assert r.status == "ok", r.error
    assert r.metrics["collisions"] == 0
