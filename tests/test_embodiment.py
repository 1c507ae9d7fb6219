import numpy as np
import pytest

from lime_sim.embodiment import make_robot
from lime_sim.embodiment.legged_arm import URDF_PATH, LeggedArmState
from lime_sim.embodiment.legged_arm_model import (
    ARM_JOINTS,
    LEGS,
    P,
    arm_ik,
    body_T_cam,
    leg_joints,
    write_urdf,
)
from lime_sim.geometry import camera_pose, geodesic_angle, look_at
from lime_sim.perf.world import sample_reachable_targets


@pytest.fixture(scope="module")
def robot(studio_backend, studio_scene):
    r = make_robot("legged_arm", studio_backend, studio_scene, 3.0, 1.2, np.pi / 2, index=3)
    yield r
    studio_backend.remove_robot(r.handle)


def test_committed_urdf_matches_parameters(tmp_path):
    text = write_urdf(str(tmp_path / "r.urdf"))
    with open(URDF_PATH) as f:
        committed = f.read()
    assert committed == text, "robots/legged_arm/legged_arm.urdf is stale: regenerate it with write_urdf"


def test_fk_matches_pybullet(robot, studio_backend):
    rng = np.random.default_rng(0)
    for _ in range(5):
        st = LeggedArmState(3.0, 1.2, rng.uniform(-3, 3), rng.uniform(*P.height_range), rng.uniform(-0.2, 0.2), 0.0,
                            np.array([rng.uniform(lo, hi) for lo, hi in P.arm_limits]), phase=rng.random(), stride=0.3)
        robot.set_state(st)
        T_pb = studio_backend.link_pose(robot.handle, "hand_camera")
        np.testing.assert_allclose(T_pb, robot.camera_pose(st), atol=1e-4)


def test_feet_on_floor_while_walking(robot, studio_backend):
    for phase in np.linspace(0, 1, 9):
        st = LeggedArmState(3.0, 1.2, 1.0, 0.5, 0.05, 0.0, phase=phase, stride=0.3)
        robot.set_state(st)
        zs = {leg: studio_backend.link_pose(robot.handle, f"{leg}_foot")[2, 3] for leg in LEGS}
        down = [z for z in zs.values() if z < P.foot_radius + 0.01]
        assert len(down) >= 2  # a trot always has a diagonal pair on the ground
        assert min(zs.values()) == pytest.approx(P.foot_radius, abs=0.006)
        assert max(zs.values()) < P.foot_radius + 0.09


def test_arm_ik_round_trip():
    rng = np.random.default_rng(1)
    n_exact = 0
    for _ in range(200):
        q = np.array([rng.uniform(-2, 2), rng.uniform(-2.5, 0.2), rng.uniform(0.2, 2.8), rng.uniform(-3, 3), rng.uniform(-1.8, 1.8), rng.uniform(-3, 3)])
        T = body_T_cam(q)
        q2, exact = arm_ik(T)
        if exact:
            n_exact += 1
            T2 = body_T_cam(q2)
            assert np.linalg.norm(T2[:3, 3] - T[:3, 3]) < 1e-9
            assert geodesic_angle(T2[:3, :3], T[:3, :3]) < 1e-6
    assert n_exact > 150


def test_leg_joints_named_like_urdf():
    j = leg_joints(np.eye(4) @ np.diag([1, 1, 1, 1.0]), 0.0, 0.0, 0.0)
    assert set(j) == {f"{leg}_{n}" for leg in LEGS for n in ("hip_x", "hip_y", "knee")}
    with open(URDF_PATH) as f:
        assert set(ARM_JOINTS) <= set(f.read().split('"'))


def test_solver_reaches_reachable_targets(robot):
    rng = np.random.default_rng(2)
    robot.set_state(LeggedArmState(3.0, 1.2, np.pi / 2))
    targets = sample_reachable_targets(robot, rng, 15)
    assert len(targets) == 15
    for T in targets:
        sol = robot.solve(T)
        assert sol.reachable, sol.reason
        assert sol.residual_t <= 0.01 and sol.residual_rot <= np.deg2rad(1.0)
        assert not robot.in_collision(sol.state)
        np.testing.assert_allclose(robot.camera_pose(sol.state), sol.T_world_cam, atol=1e-9)


def test_solver_flags_unreachable_targets(robot, studio_scene):
    robot.set_state(LeggedArmState(3.0, 1.2, np.pi / 2))
    for T in (camera_pose([3.0, 2.0, 2.45], yaw=0.0), look_at([3.0, -0.3, 1.2], [3.0, 2.0, 1.2])):  # at the ceiling; inside/behind a wall
        sol = robot.solve(T)
        assert not sol.reachable
        assert sol.residual_t > 0.05
        assert sol.collision_free and not robot.in_collision(sol.state)
        assert sol.reason


def test_solver_looks_at_teddy_and_sees_it(robot, studio_scene):
    teddy = studio_scene.by_name("teddy bear")
    sol = robot.solve(look_at(teddy.center + np.array([0.0, -0.7, 0.45]), teddy.center))
    assert sol.reachable
    robot.set_state(sol.state)
    obs = robot.observe()
    assert (obs.seg == teddy.id).sum() > 2000
    assert obs.depth[obs.seg == teddy.id].min() > 0.5


def test_bad_target_raises(robot):
    T = np.eye(4)
    T[0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        robot.solve(T)


def test_free_camera(studio_backend, studio_scene):
    cam = make_robot("free_camera", studio_backend, studio_scene, 3.0, 1.2, np.pi / 2)
    ok = cam.solve(look_at([2.0, 1.5, 1.6], [3, 3, 0.5]))
    assert ok.reachable and ok.residual_t == 0
    bad = cam.solve(look_at([3.0, -0.5, 1.6], [3, 3, 0.5]))  # behind the south wall
    assert not bad.reachable and bad.residual_t > 0.5
    assert studio_scene.clearance(bad.T_world_cam[None, :3, 3])[0] >= 0.15
    cam.set_state(ok.state)
    obs = cam.observe()
    assert obs.rgb.shape == (360, 640, 3)


# ------------------------------------------------------------------ embodiments describe themselves (issue 17)
def test_every_robot_declares_a_body_that_matches_what_it_can_do():
    import inspect

    from lime_sim.embodiment import ROBOTS, BodySpec, body_of
    from lime_sim.embodiment.base import load_builtin_robots
    from lime_sim.embodiment.legged_arm_model import LeggedArmParams

    load_builtin_robots()
    assert set(ROBOTS.names()) >= {"legged_arm", "fetch", "free_camera"}
    for name in ROBOTS.names():
        cls = ROBOTS.get(name)
        spec = body_of(name)
        assert isinstance(spec, BodySpec) and body_of(cls) is spec
        members = dict(inspect.getmembers(cls))
        # a declared capability is backed by the methods the loop calls, and an undeclared one is not needed
        assert spec.has("base") == ("base_free" in members and "footprint" in members), name
        assert spec.has("contact") == ("in_collision" in members), name
        assert not (spec.has("base") and spec.camera_path), name
    assert body_of("free_camera").camera_path and not body_of("free_camera").capabilities
    assert body_of("legged_arm").has("gait") and not body_of("fetch").has("gait")
    bx, by, _ = LeggedArmParams().body_size  # LeggedArm.footprint at the default parameters
    assert body_of("legged_arm").footprint == pytest.approx((bx + 0.1, by + 0.12))


def test_body_spec_rejects_bad_declarations_and_names():
    from lime_sim.embodiment import BodySpec, body_of
    from lime_sim.registry import RegistryError

    with pytest.raises(ValueError, match="fly"):
        BodySpec((1.0, 0.5), 0.5, 0.3, (1.0, 1.5), frozenset({"base", "fly"}))
    with pytest.raises(ValueError, match="footprint"):
        BodySpec((1.0, 0.0), 0.5, 0.3, (1.0, 1.5))
    with pytest.raises(ValueError, match="wheels"):
        body_of("legged_arm").has("wheels")
    with pytest.raises(RegistryError, match="did you mean 'legged_arm'"):
        body_of("leged_arm")


def test_no_capability_tests_outside_embodiment():
    """Tasks and planners ask a robot's BODY, never hasattr (the one hasattr left probes an OMPL planner's API)."""
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[1] / "lime_sim"
    found = []
    for sub in ("tasks", "planning"):
        for p in sorted((root / sub).rglob("*.py")):
            for i, line in enumerate(p.read_text().splitlines(), 1):
                if re.search(r"\bhasattr\(", line):
                    found.append(f"{p.relative_to(root)}:{i}: {line.strip()}")
    assert all('hasattr(planner, "setRange")' in f for f in found), found
    nav = (root / "tasks" / "navigation.py").read_text()
    assert "NAV_BODIES" not in nav and "LEGGED_FOOTPRINT" not in nav
