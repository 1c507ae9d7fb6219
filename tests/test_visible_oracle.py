"""The ``visible_oracle`` baseline: it reads only the current frame (the target's pixels and depth)."""

import numpy as np
import pytest

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose, yaw_pitch_of
from lime_sim.language.intents import HELDOUT_TEMPLATES
from lime_sim.observation import Observation
from lime_sim.policy import POLICIES, make_policy
from lime_sim.policy.baselines import visible_intent_kind
from lime_sim.tasks.benchmark.generate import ABOVE_TEMPLATES

H, W, F = 72, 128, 60.0
TID = 7
EYE = np.array([0.0, 0.0, 1.5])
T0 = camera_pose(EYE, yaw=0.0, pitch=0.0)  # looking along world +x; image left = world +y


def frame(blob: tuple[slice, slice] | None = None, depth: float = 3.0, tid: int = TID, extras: dict | None = None,
          T: np.ndarray = T0) -> Observation:
    """A wall 6 m ahead (instance 1) with, optionally, the target (``tid``) as a blob at ``depth``."""
    seg = np.ones((H, W), np.int32)
    dep = np.full((H, W), 6.0, np.float32)
    if blob is not None:
        seg[blob] = tid
        dep[blob] = depth
    return Observation(rgb=np.zeros((H, W, 3), np.uint8), depth=dep, seg=seg, intrinsics=Intrinsics.from_focal(W, H, F),
                       T_world_cam=T, extras={"target": {"id": TID}} if extras is None else extras)


def goal(obs: Observation, intent: str, n: int = 1, seed: int = 0, **cfg):
    p = make_policy("visible_oracle", **cfg).propose(obs, intent, n, np.random.default_rng(seed))
    return p, obs.T_world_cam @ p.T_cam_target  # world goal poses


def target_points(obs: Observation) -> np.ndarray:
    from lime_sim.geometry.camera import backproject

    d = np.where(obs.seg == TID, obs.depth, 0.0)
    return backproject(d, obs.K, obs.T_world_cam)


LEFT_BLOB = (slice(30, 45), slice(15, 35))  # left of the image centre, at mid height


def test_registered_and_privileged_like_the_oracle():
    assert "visible_oracle" in POLICIES.names()
    assert POLICIES.get("visible_oracle").privileged and POLICIES.get("oracle").privileged
    assert not getattr(POLICIES.get("random"), "privileged", False)
    from lime_sim.tasks.benchmark.evaluate import is_privileged, validate_policies

    assert is_privileged({"name": "visible_oracle"}) and is_privileged({"name": "oracle", "params": {}})
    assert not is_privileged({"name": "explorer"}) and not is_privileged({"name": "no-such-policy"})
    validate_policies(["random", "explorer", "visible_oracle", "oracle"])  # `evaluate --policies` accepts it


def test_target_left_of_centre_turns_left_and_gets_closer():
    obs = frame(LEFT_BLOB)
    p, G = goal(obs, "take me to the red chair")
    assert p.info["move"] == "approach" and p.info["target_px"] == 15 * 20
    yaw, _ = yaw_pitch_of(G[0])
    bearing = np.arctan2(-(np.mean([15, 34]) - (W - 1) / 2), F)  # the blob's bearing: left = positive world yaw
    assert yaw > np.deg2rad(5) and abs(yaw - bearing) < np.deg2rad(4)
    # the optical axis of the goal points at the target; the camera is much closer than before
    pts = target_points(obs)
    before = np.linalg.norm(pts - EYE, axis=1).min()
    after = np.linalg.norm(pts - G[0, :3, 3], axis=1).min()
    assert before > 2.9 and 0.3 < after < 1.2
    ray = pts.mean(axis=0) - G[0, :3, 3]
    assert np.degrees(np.arccos(ray @ G[0, :3, 2] / np.linalg.norm(ray))) < 15
    assert abs(G[0, 2, 0]) < 1e-9  # gravity-aligned: the camera's x axis stays horizontal (no roll)


def test_mirrored_blob_mirrors_the_move():
    left = goal(frame(LEFT_BLOB), "head over to the chair")[1][0]
    right = goal(frame((LEFT_BLOB[0], slice(W - 35, W - 15))), "head over to the chair")[1][0]
    assert np.isclose(yaw_pitch_of(left)[0], -yaw_pitch_of(right)[0], atol=1e-6)
    assert np.isclose(left[1, 3], -right[1, 3], atol=1e-6) and left[1, 3] > 0.2


@pytest.mark.parametrize("extras", [None, {"target": {"id": 99}}])
def test_target_not_in_view_is_a_pure_rotation(extras):
    obs = frame(None if extras is None else LEFT_BLOB, extras=extras)  # id 99: another object's pixels only
    p, G = goal(obs, "can you spot the mug?", n=3)
    assert p.info["move"] == "search" and p.info["target_px"] == 0
    np.testing.assert_allclose(p.T_cam_target[0, :3, 3], 0.0, atol=1e-9)
    yaw, pitch = yaw_pitch_of(G[0])
    assert np.isclose(yaw, np.deg2rad(75.0)) and np.isclose(pitch, np.deg2rad(-25.0))
    # the same frame twice gives the same turn (deterministic); samples 1 … n−1 are small jitter around it
    np.testing.assert_array_equal(p.T_cam_target, goal(obs, "can you spot the mug?", n=3)[0].T_cam_target)
    assert 0 < np.abs(p.T_cam_target[1:] - p.T_cam_target[0]).max() < 0.3


def test_samples_after_the_first_are_small_jitter():
    p, G = goal(frame(LEFT_BLOB), "bring the camera to the chair", n=6)
    assert p.n == 6
    d = np.linalg.norm(G[1:, :3, 3] - G[0, :3, 3], axis=1)
    assert np.all(d > 0) and np.all(d < 0.2)


def test_perspective_moves():
    table = (slice(45, 66), slice(44, 84))  # below the centre: the front of a low table 2.5 m ahead (z 0.3–1.1 m)
    obs = frame(table, depth=2.5)
    pts = target_points(obs)
    top, centre = pts[:, 2].max(), pts.mean(axis=0)
    _, under = goal(obs, "peek under the low table")
    assert under[0, 2, 3] < top - 0.08 and under[0, 0, 3] < pts[:, 0].min()  # below the top, still in front of it
    _, above = goal(obs, "view the table from overhead")
    assert above[0, 2, 3] > top + 0.4 and yaw_pitch_of(above[0])[1] < -np.deg2rad(45)
    assert np.linalg.norm(above[0, :2, 3] - centre[:2]) < 1.0
    _, other = goal(obs, "show me the table from another viewpoint")
    s, r = EYE[:2] - centre[:2], other[0, :2, 3] - centre[:2]
    assert s @ r < 0  # on the far side of the target from the start
    look = centre - other[0, :3, 3]
    assert look @ other[0, :3, 2] > 0.9 * np.linalg.norm(look)  # and looking back at it
    _, closer = goal(obs, "i want to look at the table up close")
    assert np.linalg.norm(pts - closer[0, :3, 3], axis=1).min() < 0.5 * np.linalg.norm(pts - EYE, axis=1).min()


def test_behind_orbits_the_other_way_when_the_frame_shows_that_side_blocked():
    target = (slice(28, 44), slice(56, 72))  # a narrow object 2.5 m ahead, in the middle of the view
    free = frame(target, depth=2.5)
    _, g = goal(free, "peek behind the lamp")
    assert g[0, 1, 3] < -0.3  # the default way round: to the right (world −y)
    walled = frame(target, depth=2.5)
    walled.seg[:, 80:], walled.depth[:, 80:] = 2, 1.5  # something 1.5 m away fills the right of the view
    _, g = goal(walled, "peek behind the lamp")
    assert g[0, 1, 3] > 0.3  # so it goes round the left


def test_benchmark_phrasings_map_to_their_kind():
    obj = "the red chair"
    expect = {("explore", "under"): "under", ("explore", "behind"): "behind", ("inspect", "side"): "other_side",
              ("inspect", "closer"): "closer", ("find", "object"): "find", ("navigate", "object"): "approach"}
    for (kind, situation), want in expect.items():
        for t in HELDOUT_TEMPLATES[kind][situation]:
            assert visible_intent_kind(t.format(obj=obj)) == want, t
    for t in ABOVE_TEMPLATES:
        assert visible_intent_kind(t.format(obj=obj)) == "above", t
    assert visible_intent_kind("GO   to the Sofa") == "approach"


def test_bad_input_gives_clear_errors():
    pol = make_policy("visible_oracle")
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"extras\['target'\].*instance_id"):
        pol.propose(frame(LEFT_BLOB, extras={}), "go to the chair", 2, rng)
    with pytest.raises(ValueError, match="must be an integer"):
        pol.propose(frame(LEFT_BLOB, extras={"target": {"instance_id": "chair"}}), "go to the chair", 2, rng)
    obs = frame(LEFT_BLOB)
    obs.seg = obs.seg.astype(np.float32)
    with pytest.raises(ValueError, match="integer instance ids"):
        pol.propose(obs, "go to the chair", 2, rng)
    with pytest.warns(UserWarning, match="no 'instance_id'"):  # a target without an id can only be searched for
        p = pol.propose(frame(LEFT_BLOB, extras={"target": {"center": [3.0, 0.0, 1.0]}}), "go to the chair", 2, rng)
    assert p.info["move"] == "search"
    with pytest.raises(ValueError, match="VisibleOraclePolicyConfig"):
        make_policy("visible_oracle", fill=0.0)


def test_reads_neither_the_goal_pose_nor_the_centre():
    obs = frame(LEFT_BLOB, extras={"target": {"id": TID}})
    leaky = frame(LEFT_BLOB, extras={"target": {"id": TID, "center": [9.0, -9.0, 0.0], "T_world_goal": np.eye(4).tolist()}})
    np.testing.assert_array_equal(goal(obs, "go to the chair", n=3)[0].T_cam_target,
                                  goal(leaky, "go to the chair", n=3)[0].T_cam_target)


def test_runs_in_the_benchmark_loop_and_is_reported_as_privileged(tmp_path):
    """End to end on one quick-subset approach example: the episode runner hands the policy the target's id, it
    succeeds within 3 steps, and the report lists it (and the oracle) as privileged while random is not."""
    import json
    import os

    from lime_sim.tasks.benchmark.evaluate import benchmark_meta, evaluate_report, evaluate_run_config
    from lime_sim.tasks.runs import RunConfig, read_episodes, run

    rc, body = evaluate_run_config(["visible_oracle", "oracle", "random"], runs=1, subset="quick", max_steps=3, frames=False)
    first = next(ov["labels"]["example"] for ov in rc.overrides if ov["labels"]["family"] == "target_approaching")
    ovs = [ov for ov in rc.overrides if ov["labels"]["example"] == first]
    rc = RunConfig.model_validate({**rc.model_dump(mode="json"), "overrides": ovs})
    d = run(rc, out=str(tmp_path / "run"), quiet=True)
    with open(os.path.join(d, "benchmark.json"), "w") as f:
        json.dump({**benchmark_meta(body, "quick", rc), "n_examples": 1}, f)
    recs = {r["episode_id"]: r for r in read_episodes(os.path.join(d, "episodes.jsonl"))}
    vo = next(recs[i] for i, ov in enumerate(ovs) if ov["labels"]["method"] == "visible_oracle")
    assert vo["status"] == "ok" and vo["success"], vo.get("error") or vo["judge"]
    rep = evaluate_report(d)
    assert rep["table"]["visible_oracle"]["privileged"] and rep["table"]["oracle"]["privileged"]
    assert not rep["table"]["random"]["privileged"]
    main = rep["markdown"].split("## Main table")[1].split("## Efficiency")[0]
    assert "| visible_oracle |" in main and "Privileged" in main
    note = next(line for line in main.splitlines() if line.startswith("Privileged"))
    assert "**visible_oracle**" in note and "**oracle**" in note and "random" not in note
