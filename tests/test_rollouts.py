"""Navigation rollouts mined into training pairs (DAgger): walk_from continues the route from a state the policy
visited (turning on the spot first, by the left when the way is behind), rollout pairs start at that state, and only
train-split rollouts become data."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from lime_sim.data.mining import MineConfig
from lime_sim.data.rollouts import EXPERTS, ROLLOUT_MAX_GAP, mine_rollouts, read_rollouts, rollout_pairs
from lime_sim.data.trajectories import (
    WALK_FROM_TURN_DEG,
    WALK_TO_STEP,
    Trajectory,
    TrajectoryConfig,
    _Nav,
    walk_from,
)
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose, wrap_angle

SEED = 1801  # a train-split apartment


@pytest.fixture(scope="module")
def flat():
    from lime_sim.world.catalog import load_scene

    return load_scene("apartment", SEED)


def _far_case(scene):
    """(nav, object, start xy, the way's first heading) for an object at least 2 m of walking away."""
    nav = _Nav(scene)
    rng = np.random.default_rng(3)
    for inst in [o for o in scene.objects if o.parent is None]:
        p = nav.random_free(rng, min_clear=0.5)
        T = camera_pose([p[0], p[1], 1.5], 0.0, 0.0)
        Ts = walk_from(nav, inst, np.random.default_rng(0), TrajectoryConfig(), T)
        if Ts is None or len(Ts) < 8:
            continue
        xy = Ts[:, :2, 3]
        moved = np.flatnonzero(np.linalg.norm(xy - xy[0], axis=1) > 0.3)
        if not len(moved):
            continue
        d = xy[moved[0] + 1] - xy[moved[0]] if moved[0] + 1 < len(xy) else xy[moved[0]] - xy[0]
        return nav, inst, p, float(np.arctan2(d[1], d[0]))
    pytest.skip("no far object in the scene")


def _yaw(T) -> float:
    f = np.asarray(T)[:3, 2]
    return float(np.arctan2(f[1], f[0]))


def test_walk_from_keeps_the_visited_pose_and_walks_when_the_way_is_ahead(flat):
    nav, inst, p, way = _far_case(flat)
    T0 = camera_pose([p[0], p[1], 1.3], way + 0.2, np.deg2rad(-35))  # gaze sunk, roughly along the way
    Ts = walk_from(nav, inst, np.random.default_rng(1), TrajectoryConfig(), T0)
    assert np.array_equal(Ts[0], T0)  # frame 0 is the policy's state exactly
    step1 = np.linalg.norm(Ts[1, :2, 3] - Ts[0, :2, 3])
    assert 0.2 < step1 < WALK_TO_STEP + 0.1  # no turn on the spot: it walks at once
    pitch = [float(np.degrees(np.arcsin(T[2, 2]))) for T in Ts]
    assert pitch[0] < -30 and pitch[3] > -15  # the sunk gaze is raised to the way within the blend frames
    lo_h, hi_h = TrajectoryConfig().eye_height
    assert lo_h <= Ts[3, 2, 3] <= hi_h  # and the camera from the visited 1.3 m to a walker's eye height
    lo, hi = inst.aabb
    end = Ts[-1, :2, 3]
    gap = np.linalg.norm(np.maximum(0, np.maximum(lo[:2] - end, end - hi[:2])))
    if len(Ts) < 28:  # an uncut walk ends at the object, looking at it
        assert gap < 1.5
        to_obj = np.arctan2(*(inst.center[:2] - end)[::-1])
        assert abs(wrap_angle(_yaw(Ts[-1]) - to_obj)) < np.deg2rad(30)


def test_walk_from_turns_on_the_spot_by_the_left_when_the_way_is_behind(flat):
    nav, inst, p, way = _far_case(flat)
    step = WALK_FROM_TURN_DEG[1]
    for off_deg, left in ((170.0, True), (-170.0, True), (100.0, False), (-100.0, True)):
        # the way lies off_deg from the gaze (positive: the way is to the gaze's right, so a right turn is shorter)
        yaw0 = way + np.deg2rad(off_deg)
        T0 = camera_pose([p[0], p[1], 1.5], yaw0, 0.0)
        Ts = walk_from(nav, inst, np.random.default_rng(2), TrajectoryConfig(), T0)
        xy = Ts[:, :2, 3]
        assert np.linalg.norm(xy[1] - xy[0]) < 1e-6  # the first frame after the state turns on the spot
        d1 = np.degrees(wrap_angle(_yaw(Ts[1]) - yaw0))
        assert abs(abs(d1) - step) < 1.0
        turned_left = d1 > 0
        # 170° either way: behind, always by the left; 100° to the right (off +100): the shorter way, right; −100: left
        assert turned_left == left, (off_deg, d1)
        # once it walks, it walks along the way
        k = int(np.flatnonzero(np.linalg.norm(xy - xy[0], axis=1) > 0.3)[0])
        assert abs(np.degrees(wrap_angle(_yaw(Ts[k]) - way))) < 50


def test_rollout_pairs_start_at_the_visited_state():
    Ts = np.stack([camera_pose([0.35 * i, 0, 1.5], 0.0, 0.0) for i in range(10)])
    traj = Trajectory("rollout", "walk_to", Ts, Intrinsics.from_focal(192, 108, 90.0))
    valid = np.ones(10, bool)
    pairs = rollout_pairs(traj, valid, 2, np.random.default_rng(0))
    assert len(pairs) == 2 and all(i == 0 and 2 <= j <= ROLLOUT_MAX_GAP for i, j in pairs)
    assert rollout_pairs(traj, np.r_[False, np.ones(9, bool)], 2, np.random.default_rng(0)) == []
    valid[2:] = False  # only the first step is usable: (0, 1) rather than nothing
    assert rollout_pairs(traj, valid, 2, np.random.default_rng(0)) == [(0, 1)]


def test_rollout_pairs_reach_as_far_as_the_gap_asks():
    Ts = np.stack([camera_pose([0.35 * i, 0, 1.5], 0.0, 0.0) for i in range(12)])
    traj = Trajectory("rollout", "walk_to", Ts, Intrinsics.from_focal(192, 108, 90.0))
    valid = np.ones(12, bool)
    ends = {j for s in range(20) for _, j in rollout_pairs(traj, valid, 2, np.random.default_rng(s), gap=(4, 7))}
    assert ends == {4, 5, 6, 7}
    # a walk that arrives sooner ends at its arrival: frames 0-2 of a 3-frame walk
    short = Trajectory("rollout", "walk_to", Ts[:3], Intrinsics.from_focal(192, 108, 90.0))
    assert rollout_pairs(short, np.ones(3, bool), 2, np.random.default_rng(0), gap=(4, 7)) == [(0, 2)]
    for bad in ((0, 3), (5, 4), (2, 21)):
        with pytest.raises(ValueError, match="rollout gap"):
            rollout_pairs(traj, valid, 2, np.random.default_rng(0), gap=bad)


def _fake_rollout(tmp_path, scene, split_seed: int | None = None):
    """A navigate run folder as `lime-sim navigate --split train` writes it, with two visited states."""
    from lime_sim.tasks.navigation import draw_episode, nav_episode_config
    from lime_sim.tasks.runs import RunConfig

    d = draw_episode(scene, np.random.default_rng(0), 2.0, 12.0, verify_view=False)
    assert d is not None
    cfg = nav_episode_config("apartment", split_seed or SEED, d, policy="random", pictures=False)
    run = tmp_path / "roll" / "lime"
    (run / "episodes" / "ep_00000").mkdir(parents=True)
    with open(run / "config.yaml", "w") as f:
        yaml.safe_dump({"type": "lime_sim.tasks.runs.RunConfig",
                        **RunConfig(task="navigate", episode=cfg).model_dump(mode="json")}, f, sort_keys=False)
    (run / "episodes.jsonl").write_text(json.dumps({"episode_id": 0, "status": "ok", "success": False}) + "\n")
    x, y, yaw = d["start"]
    T1 = camera_pose([x + 0.3 * np.cos(np.radians(yaw)), y + 0.3 * np.sin(np.radians(yaw)), 1.5], np.radians(yaw), -0.3)
    T2 = camera_pose([x, y, 1.4], np.radians(yaw) + 2.0, -0.6)
    steps = [{"step": 0, "T_world_cam_before": T1.tolist(), "T_world_cam": T2.tolist(), "base_xy_yaw": [x, y, 0.0]}]
    (run / "episodes" / "ep_00000" / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    return tmp_path / "roll", d


def test_mine_rollouts_labels_the_visited_states_with_the_episodes_target(tmp_path, flat):
    root, d = _fake_rollout(tmp_path, flat)
    eps = read_rollouts([str(root)])
    assert len(eps) == 1 and eps[0]["target"] == d["target"] and eps[0]["scene_seed"] == SEED
    assert len(eps[0]["states"]) == 2  # the step's state, and where the failed episode's last step left it
    out = tmp_path / "data"
    stats = mine_rollouts([str(root)], out, MineConfig(split="train", workers=1), progress=False)
    assert stats["pairs"] > 0
    from lime_sim.data.dataset import LimeDataset

    recs = list(LimeDataset(out).iter_records())
    for r in recs:
        assert r["source"] == "rollout" and r["start"].endswith("/000")  # every pair starts at the visited state
        assert r["rollout"]["episode_id"] == 0
        nav = [i for i in r["label"]["intentions"] if i["kind"] == "navigate"]
        assert nav and all(i["anchor"] == f"the {d['target']}" for i in nav)  # "go to <the episode's target>"
    # mining again resumes (nothing new), and other rollouts into the same folder are refused
    again = mine_rollouts([str(root)], out, MineConfig(split="train", workers=1), progress=False)
    assert again["pairs"] == stats["pairs"] and again["mining"]["shards_mined"] == 0
    with pytest.raises(ValueError, match="other rollouts"):
        mine_rollouts([str(root), str(root / "lime")], out, MineConfig(split="train", workers=1), progress=False)
    with pytest.raises(ValueError, match="rollout gap 2:5, not 2:7"):  # nor the same rollouts with longer pairs
        mine_rollouts([str(root)], out, MineConfig(split="train", workers=1), progress=False, gap=(2, 7))
    assert json.loads((out / "dataset.json").read_text())["gap"] == [2, 5]


def test_rollouts_of_val_or_test_scenes_are_refused(tmp_path, flat):
    root, _ = _fake_rollout(tmp_path, flat, split_seed=5700)  # a val seed: its scenes choose checkpoints
    with pytest.raises(ValueError, match="'val' split"):
        read_rollouts([str(root)])
    with pytest.raises(ValueError, match="split must be 'train'"):
        mine_rollouts([str(root)], tmp_path / "x", MineConfig(split="val", workers=1), progress=False)
    with pytest.raises(FileNotFoundError, match="not a navigate run"):
        read_rollouts([str(tmp_path)])


def _fake_bench_rollout(tmp_path, scene):
    """A benchmark run folder as `lime-sim evaluate --benchmark B` writes it (B from `evaluate generate --split
    train`): a target-approaching, an exploration and a perspective-shift episode of 3 steps each, the first passed
    by the judge after step 1."""
    from lime_sim.tasks.config import EpisodeConfig, StopConfig
    from lime_sim.tasks.runs import RunConfig

    nav = _Nav(scene)
    rng = np.random.default_rng(5)
    objs = [o for o in scene.objects if o.parent is None]
    inst = objs[0]
    poses = []
    for _ in range(3):
        p = nav.random_free(rng, min_clear=0.5)
        poses.append(camera_pose([p[0], p[1], 1.5], float(rng.uniform(-np.pi, np.pi)), -0.2))
    c = inst.center
    goal = camera_pose([c[0] - 1.5, c[1], 1.6], 0.0, -0.4)  # a view of the object from 1.5 m, looking down at it
    base = EpisodeConfig(task="evaluate", embodiment="free_camera", motion="teleport", scene="apartment",
                         stop=StopConfig(max_steps=24, budget=60.0, stop_on_success=False))
    overrides = [{"scene_seed": SEED, "start_T_world_cam": poses[0].tolist(), "target": inst.name,
                  "extras": {"target": {"T_world_goal": goal.tolist()}},
                  "labels": {"example": f"x{k}", "family": fam, "method": "lime", "run": 0}}
                 for k, fam in enumerate(("target_approaching", "exploration", "perspective_shift"))]
    run = tmp_path / "bench"
    for k in range(3):
        (run / "episodes" / f"ep_{k:05d}").mkdir(parents=True)
        steps = [{"step": i + 1, "T_world_cam_before": poses[i].tolist(), "T_world_cam": poses[(i + 1) % 3].tolist()}
                 for i in range(3)]
        (run / "episodes" / f"ep_{k:05d}" / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    with open(run / "config.yaml", "w") as f:
        yaml.safe_dump({"type": "lime_sim.tasks.runs.RunConfig",
                        **RunConfig(task="evaluate", episode=base, overrides=overrides).model_dump(mode="json")}, f,
                       sort_keys=False)
    recs = [{"episode_id": 0, "status": "ok", "success": True, "success_step": 1},
            {"episode_id": 1, "status": "ok", "success": False}, {"episode_id": 2, "status": "ok", "success": False}]
    (run / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    return run, inst, poses, goal


def test_benchmark_rollouts_are_relabelled_by_each_familys_expert(tmp_path, flat):
    """DAgger on the benchmark's families: target-approaching states ask "go to <the target>" along the way,
    exploration states "find <it>" along the same way, perspective-shift states move to the example's goal view;
    a passed episode gives its states up to the step the judge passed."""
    run, inst, _poses, goal = _fake_bench_rollout(tmp_path, flat)
    eps = read_rollouts([str(run)])
    assert [e["family"] for e in eps] == ["target_approaching", "exploration", "perspective_shift"]
    assert len(eps[0]["states"]) == 1  # passed after step 1: only the state before it
    assert len(eps[1]["states"]) == 4  # failed: every step's state and where the last step left it
    assert np.allclose(eps[2]["goal"], goal) and eps[0]["target"] == inst.name
    assert set(EXPERTS) == {"navigate", "target_approaching", "exploration", "perspective_shift"}
    out = tmp_path / "data"
    stats = mine_rollouts([str(run)], out, MineConfig(split="train", workers=1), progress=False)
    assert stats["pairs"] > 0
    from lime_sim.data.dataset import LimeDataset

    by = {}
    for r in LimeDataset(out).iter_records():
        by.setdefault(r["rollout"]["family"], []).append(r)
        assert r["start"].endswith("/000")
    assert set(by) <= {"target_approaching", "exploration", "perspective_shift"} and "exploration" in by
    for r in by.get("target_approaching", []):
        assert r["activity"] == "walk_to" and r["rollout"]["episode_id"] == 0
        assert [i for i in r["label"]["intentions"] if i["kind"] == "navigate"]
        assert all(m["target"]["id"] == inst.id for m in r["intent_meta"] if m["kind"] == "navigate")
    for r in by["exploration"]:
        assert r["activity"] == "search_to"
        assert all(m["target"]["id"] == inst.id for m in r["intent_meta"] if m["kind"] == "navigate")
        assert any(m["kind"] == "find" and m["target"]["id"] == inst.id for m in r["intent_meta"])
    for r in by.get("perspective_shift", []):
        assert r["activity"] == "goal_view" and r["goal"].endswith("/001")
        assert np.allclose(r["T_world_goal"], goal, atol=1e-5)  # one move to the example's goal view


def test_thin_states_keeps_the_start_and_spreads_the_rest():
    from lime_sim.data.rollouts import thin_states

    states = [{"step": i} for i in range(10)]
    assert [s["step"] for s in thin_states(states, 4)] == [0, 1, 5, 9]
    assert [s["step"] for s in thin_states(states, 1)] == [0]
    assert thin_states(states, None) == states and thin_states(states, 10) == states
    assert [s["step"] for s in thin_states(states[:3], 2)] == [0, 1]
    with pytest.raises(ValueError, match="≥ 1"):
        thin_states(states, 0)


def test_false_sightings_are_the_states_whose_view_the_pointer_called_in_view_while_the_target_was_not(tmp_path, flat):
    """Each step's look (the own stop's pointer reading) describes the view the step ended in: the *next* state.
    Only a state whose look said "in view" (not-in-view below the shipped 0.2) while the judge saw no target pixel
    is a false sighting; a true sighting, a correct "absent" and a state without a look are not."""
    from lime_sim.data.rollouts import select_states, step_look

    root, d = _fake_rollout(tmp_path, flat)
    run = root / "lime"
    x, y, yaw = d["start"]
    looks = [(0.05, 0), (0.1, 900), (0.9, 0), (0.19, 0)]  # (not-in-view, visible px) after steps 0..3
    steps = []
    for k, (p, px) in enumerate(looks):
        T = camera_pose([x + 0.2 * k, y, 1.5], np.radians(yaw) + 0.3 * k, -0.3)
        steps.append({"step": k, "T_world_cam_before": T.tolist(), "T_world_cam": T.tolist(), "base_xy_yaw": [x, y, 0.0],
                      "stop_look": {"not_in_view": p, "u": 0.0, "v": 0.0, "depth_m": 1.0},
                      "judge": {"visible_px": px, "success": False}})
    (run / "episodes" / "ep_00000" / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    states = read_rollouts([str(root)])[0]["states"]
    assert [s["step"] for s in states] == [0, 1, 2, 3, 4]
    assert states[0]["look"] is None  # the start: no look before it
    assert states[1]["look"] == {"said_in_view": True, "visible": False}
    assert [s["step"] for s in select_states(states, "false_sightings")] == [1, 4]  # 0.05 and 0.19 with 0 px
    assert select_states(states, "all") == states
    assert step_look({"stop_look": {"not_in_view": 0.2}, "judge": {"visible_px": 0}}) == {"said_in_view": False,
                                                                                         "visible": False}
    assert step_look({"judge": {"visible_px": 3}}) is None  # a --stop judge run records no look
    with pytest.raises(ValueError, match="unknown state selection 'wrong'"):
        select_states(states, "wrong")
    out = tmp_path / "data"
    stats = mine_rollouts([str(root)], out, MineConfig(split="train", workers=1), progress=False,
                          states="false_sightings")
    from lime_sim.data.dataset import LimeDataset

    steps_mined = {r["rollout"]["step"] for r in LimeDataset(out).iter_records()}
    assert stats["pairs"] > 0 and steps_mined <= {1, 4}
    assert json.loads((out / "dataset.json").read_text())["state_selection"] == "false_sightings"
    with pytest.raises(ValueError, match="'false_sightings' states, not 'all'"):
        mine_rollouts([str(root)], out, MineConfig(split="train", workers=1), progress=False)


def test_false_sightings_of_rollouts_that_recorded_no_look_are_a_clear_error(tmp_path, flat):
    root, _ = _fake_rollout(tmp_path, flat)  # its step has no stop_look
    with pytest.raises(ValueError, match="navigate --stop look"):
        mine_rollouts([str(root)], tmp_path / "x", MineConfig(split="train", workers=1), progress=False,
                      states="false_sightings")
