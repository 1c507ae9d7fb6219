"""Every registered policy behind the CameraMotionPolicy interface, the baselines and the CLI group."""

import json

import numpy as np
import pytest

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose, geodesic_angle, inv, look_at, make_T, rot_z
from lime_sim.observation import Observation
from lime_sim.policy import POLICIES, CameraMotionPolicy, Proposal, make_policy, policy_names
from lime_sim.registry import RegistryError

H, W = 72, 128
TINY_LIME = {
    "allow_random_init": True,
    "max_gain_tokens": 4,
    "random_init": {
        "backbone": {"image_width": 64, "image_height": 32, "stem_channels": [8, 16], "width": 32, "depth": 1, "heads": 2},
        "head": {"hidden": 32, "depth": 1, "heads": 2, "time_dim": 32},
    },
}
CONFIGS = {"lime": TINY_LIME}
T_WORLD_CAM = camera_pose([0.5, -0.2, 1.5], np.deg2rad(30.0))


def observation(depth: np.ndarray | None = None, extras: dict | None = None, T=T_WORLD_CAM) -> Observation:
    rng = np.random.default_rng(0)
    return Observation(
        rgb=rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8),
        depth=np.full((H, W), 3.0, np.float32) if depth is None else depth,
        seg=np.zeros((H, W), np.int32),
        intrinsics=Intrinsics.from_focal(W, H, 60.0),
        T_world_cam=T,
        extras={"target": {"center": [3.0, 1.0, 0.8]}} if extras is None else extras,
    )


def assert_rigid(T: np.ndarray) -> None:
    R = T[:, :3, :3]
    np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    np.testing.assert_array_equal(T[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (len(T), 4)))


def test_builtin_policies_are_registered():
    assert {"lime", "random", "explorer", "oracle"} <= set(policy_names())


@pytest.mark.parametrize("name", policy_names())
def test_every_policy_proposes_n_rigid_poses_deterministically(name):
    policy = make_policy(name, **CONFIGS.get(name, {}))
    assert isinstance(policy, CameraMotionPolicy) and policy.name == name
    obs = observation()
    for n in (1, 3, 7):
        a = policy.propose(obs, "look under the table", n, np.random.default_rng(42))
        b = policy.propose(obs, "look under the table", n, np.random.default_rng(42))
        assert isinstance(a, Proposal) and a.n == n
        assert a.T_cam_target.shape == (n, 4, 4) and a.T_cam_target.dtype == np.float64
        assert_rigid(a.T_cam_target)
        np.testing.assert_array_equal(a.T_cam_target, b.T_cam_target)
        assert a.gain_text == b.gain_text
        assert a.ms_total >= 0 and a.stop is False
    if name == "lime":
        assert isinstance(a.gain_text, str) and a.ms_head > 0
    else:
        assert a.gain_text is None


@pytest.mark.parametrize("name", policy_names())
def test_every_policy_rejects_bad_requests(name):
    policy = make_policy(name, **CONFIGS.get(name, {}))
    obs, rng = observation(), np.random.default_rng(0)
    with pytest.raises(ValueError, match="empty"):
        policy.propose(obs, "", 3, rng)
    with pytest.raises(ValueError, match="n_samples"):
        policy.propose(obs, "go", -1, rng)
    with pytest.raises(TypeError, match="Generator"):
        policy.propose(obs, "go", 2, 0)
    with pytest.raises(TypeError, match="Observation"):
        policy.propose(obs.rgb, "go", 2, rng)
    with pytest.warns(UserWarning, match="truncated"):
        policy.propose(obs, "look " * 200, 2, rng)


def test_registry_errors_and_config_validation():
    with pytest.raises(RegistryError, match="did you mean 'oracle'"):
        make_policy("oracel")
    with pytest.raises(TypeError, match=r"bad config for policy .random..*fields"):
        make_policy("random", max_translation=3.0)
    with pytest.raises(ValueError):
        make_policy("random", max_translation_m=-1.0)
    assert POLICIES.get("random")().max_translation_m == 3.0


def test_proposal_rejects_non_finite_and_non_rigid_poses():
    T = np.stack([np.eye(4), np.eye(4)])
    T[1, 0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        Proposal(T_cam_target=T)
    S = np.eye(4)[None].copy()
    S[0, 0, 0] = 2.0
    with pytest.raises(ValueError, match="non-rigid"):
        Proposal(T_cam_target=S)
    with pytest.raises(ValueError, match="n ≥ 1"):
        Proposal(T_cam_target=np.eye(4))


# ----------------------------------------------------------------------------------------- random
def test_random_covers_a_broad_local_distribution():
    p = make_policy("random").propose(observation(), "go", 400, np.random.default_rng(0))
    t = p.T_cam_target[:, :3, 3]
    horiz = np.linalg.norm(t[:, [0, 2]], axis=1)  # camera level: x, z are horizontal
    assert horiz.max() <= 3.0 + 1e-9 and horiz.max() > 2.5 and np.abs(t[:, 1]).max() <= 0.5 + 1e-9
    angles = np.rad2deg([geodesic_angle(np.eye(3), R) for R in p.T_cam_target[:, :3, :3]])
    assert angles.max() > 120 and np.median(angles) > 30


# --------------------------------------------------------------------------------------- explorer
def test_explorer_moves_forward_in_free_space_and_turns_away_from_walls():
    pol = make_policy("explorer")
    level = camera_pose([0.0, 0.0, 1.5], 0.0)
    free = pol.propose(observation(T=level), "ignored words", 5, np.random.default_rng(0))
    assert free.info["moves"][0] == "forward"
    np.testing.assert_allclose(free.T_cam_target[0][:3, 3], [0.0, 0.0, 0.25], atol=1e-9)  # 0.25 m along z
    assert sorted(free.info["moves"]) == sorted(pol.MOVES)

    wall = np.full((H, W), 0.4, np.float32)  # a wall ahead, open on the left (small u)
    wall[:, : W // 3] = 5.0
    p = pol.propose(observation(depth=wall, T=level), "go", 2, np.random.default_rng(0))
    assert p.info["moves"][0] == "turn_left"
    R = p.T_cam_target[0][:3, :3]
    assert np.isclose(np.rad2deg(geodesic_angle(np.eye(3), R)), 30.0)
    assert R[0, 2] < 0  # new optical axis points to the camera's left (−x in OpenCV)
    # the intent's words change nothing
    q = pol.propose(observation(depth=wall, T=level), "turn right now!", 2, np.random.default_rng(0))
    assert q.info["moves"] == p.info["moves"]

    wall[:, : W // 3] = 0.4
    wall[:, -W // 3 :] = 6.0
    assert pol.propose(observation(depth=wall, T=level), "go", 1, np.random.default_rng(0)).info["moves"] == [
        "turn_right"
    ]


def test_explorer_looks_level_again_and_respects_the_pitch_limit():
    pol = make_policy("explorer")
    down = camera_pose([0.0, 0.0, 1.5], 0.0, pitch=np.deg2rad(-40.0))
    wall = np.full((H, W), 0.3, np.float32)
    p = pol.propose(observation(depth=wall, T=down), "go", 5, np.random.default_rng(0))
    assert p.info["moves"][0] == "look_up" and p.info["moves"][-1] == "look_down"
    # look_down past the limit is clamped at 80°, never beyond
    T_world_new = down @ p.T_cam_target[-1]
    assert T_world_new[2, 2] > -np.sin(np.deg2rad(80.0)) - 1e-9


# ----------------------------------------------------------------------------------------- oracle
def test_oracle_reaches_a_goal_pose_exactly():
    goal = make_T(rot_z(0.7) @ look_at([0, 0, 0], [1, 0, 0])[:3, :3], [2.0, 1.0, 1.2])
    pol = make_policy("oracle")
    p = pol.propose(observation(extras={"target": {"T_world_goal": goal}}), "go", 4, np.random.default_rng(0))
    np.testing.assert_allclose(T_WORLD_CAM @ p.T_cam_target[0], goal, atol=1e-9)
    for T in p.T_cam_target[1:]:  # jittered samples stay close
        assert np.linalg.norm((T_WORLD_CAM @ T)[:3, 3] - goal[:3, 3]) < 0.3


def test_oracle_approaches_and_looks_at_a_target_center():
    center = np.array([3.0, 1.0, 0.8])
    p = make_policy("oracle", standoff_m=1.0).propose(observation(), "go", 5, np.random.default_rng(0))
    for i, T in enumerate(T_WORLD_CAM @ p.T_cam_target):
        to_target = center - T[:3, 3]
        cos = to_target @ T[:3, 2] / np.linalg.norm(to_target)
        assert cos > (1 - 1e-9 if i == 0 else np.cos(np.deg2rad(12.0)))  # optical axis through the target
        horiz = np.linalg.norm(to_target[:2])
        assert abs(horiz - 1.0) < (1e-9 if i == 0 else 0.3)
    assert np.isclose((T_WORLD_CAM @ p.T_cam_target[0])[2, 3], T_WORLD_CAM[2, 3])
    # the relative pose really is relative: applying it to the camera gives the world pose
    np.testing.assert_allclose(inv(T_WORLD_CAM) @ (T_WORLD_CAM @ p.T_cam_target[0]), p.T_cam_target[0], atol=1e-9)


def test_oracle_without_a_target_says_what_it_needs():
    with pytest.raises(ValueError, match=r"extras\['target'\]"):
        make_policy("oracle").propose(observation(extras={}), "go", 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match="target has keys"):
        make_policy("oracle").propose(observation(extras={"target": {"id": 3}}), "go", 2, np.random.default_rng(0))


# -------------------------------------------------------------------------------------------- CLI
def test_cli_policy_list_and_info(tmp_path):
    from typer.testing import CliRunner

    from lime_sim.cli.policy import app
    from lime_sim.policy.checkpoint import save_checkpoint

    runner = CliRunner()
    r = runner.invoke(app, ["list"])
    assert r.exit_code == 0 and "explorer: step_m=0.25" in r.output and "lime:" in r.output

    policy = make_policy("lime", **TINY_LIME)
    d = save_checkpoint(policy.model, tmp_path / "ck", provenance={"data": "none", "steps": 0})
    r = runner.invoke(app, ["info", str(d), "--load"])
    assert r.exit_code == 0, r.output
    info = json.loads(r.output)
    assert info["backbone"]["type"] == "small" and info["tokenizer"]["vocab_size"] > 4
    assert info["params"] == sum(p.numel() for p in policy.model.parameters()) and info["weights_verified"]
    r = runner.invoke(app, ["info", str(tmp_path / "missing")])
    assert r.exit_code == 1 and "does not exist" in r.output


def test_readme_policy_example_registers_and_proposes():
    """The README's "adding a policy" snippet is real code: it registers, builds and proposes."""
    import pathlib
    import re

    import numpy as np

    from lime_sim.observation import Observation
    from lime_sim.policy.base import POLICIES, make_policy

    text = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = re.search(r"\*\*A policy\*\*.*?```python\n(.*?)```", text, re.S).group(1)
    assert "forward" not in POLICIES
    exec(compile(block, "README.md", "exec"), {})
    try:
        pol = make_policy("forward", step_m=0.25)
    finally:
        POLICIES._items.pop("forward")  # the other tests sweep every registered policy
    from lime_sim.geometry.camera import Intrinsics

    obs = Observation(np.zeros((36, 64, 3), np.uint8), np.ones((36, 64), np.float32), np.zeros((36, 64), np.int32),
                      Intrinsics.from_focal(64, 36, 30.0), np.eye(4), {})
    prop = pol.propose(obs, "go ahead", 3, np.random.default_rng(0))
    assert prop.T_cam_target.shape == (3, 4, 4) and np.allclose(prop.T_cam_target[:, 2, 3], 0.25)
