"""Fetch (mani-skill's assets) as a second embodiment, on PyBullet and on SAPIEN."""

import importlib.util
import warnings

import numpy as np
import pytest
from sapien_guard import requires_sapien

from lime_sim.embodiment import ROBOTS, make_robot
from lime_sim.geometry import Intrinsics, look_at
from lime_sim.geometry.se3 import camera_pose
from lime_sim.world import make_backend

HAVE_MANISKILL = importlib.util.find_spec("mani_skill") is not None
if not HAVE_MANISKILL:
    warnings.warn("Fetch tests skipped: mani-skill (the Fetch assets) is not installed; scripts/setup.sh installs it",
                  UserWarning, stacklevel=1)
pytestmark = pytest.mark.skipif(not HAVE_MANISKILL, reason="mani-skill (the Fetch URDF and meshes) is not installed")

BACKENDS = ["pybullet", pytest.param("sapien", marks=requires_sapien)]


@pytest.fixture(scope="module")
def worlds(studio_scene):
    """One backend of each kind for the module, the studio loaded (robots are added and removed per test)."""
    made: dict = {}

    def get(name):
        if name not in made:
            made[name] = make_backend(name)
            made[name].load_scene(studio_scene)
        return made[name]

    yield get
    for be in made.values():
        be.close()


@pytest.fixture(params=BACKENDS)
def fetch(request, worlds, studio_scene):
    be = worlds(request.param)
    r = make_robot("fetch", be, studio_scene, 1.5, 2.0, 0.3)
    yield r
    be.remove_robot(r.handle)


def test_assets_come_from_the_installed_wheel():
    from lime_sim.embodiment.fetch import fetch_urdf_path

    p = fetch_urdf_path()
    assert "site-packages" in p and p.endswith("mani_skill/assets/robots/fetch/fetch.urdf")
    assert "fetch" in ROBOTS


def test_fk_matches_backend_and_head_view_is_clear(fetch):
    be = fetch.backend
    assert np.abs(fetch.camera_pose() - be.link_pose(fetch.handle, "head_camera_rgb_optical_frame")).max() < 1e-4
    s = fetch.state
    s.torso, s.pan, s.tilt = 0.3, 0.5, 0.4
    fetch.set_state(s)
    assert np.abs(fetch.camera_pose() - be.link_pose(fetch.handle, "head_camera_rgb_optical_frame")).max() < 1e-4
    assert not fetch.in_collision()
    obs = fetch.observe()
    assert obs.rgb.shape == (360, 640, 3)
    assert (obs.seg == fetch.instance_id).mean() < 0.01  # the tucked arm stays out of the head camera's view


def test_solve_exact_unreachable_and_collision_free(fetch):
    T = camera_pose([2.5, 2.0, 1.3], yaw=0.5, pitch=-0.3)
    sol = fetch.solve(T)
    assert sol.reachable and sol.collision_free
    assert np.allclose(fetch.camera_pose(sol.state), T, atol=1e-6)
    fetch.set_state(sol.state)
    assert np.abs(fetch.backend.link_pose(fetch.handle, "head_camera_rgb_optical_frame") - T).max() < 1e-4
    # a rolled view: the head cannot roll — nearest pose, residual = the roll
    rolled = fetch.solve(camera_pose([2.0, 2.5, 1.2], yaw=-2.0, pitch=0.1, roll=0.2))
    assert not rolled.reachable and rolled.residual_rot == pytest.approx(0.2, abs=1e-3) and rolled.residual_t < 1e-6
    # too high for the torso: nearest pose is at the top of the lift
    high = fetch.solve(camera_pose([2.5, 2.0, 1.9], yaw=0.5))
    assert not high.reachable and high.residual_t > 0.3
    assert high.state.torso == pytest.approx(fetch.torso_range[1])
    with pytest.raises(ValueError):
        fetch.solve(np.full((4, 4), np.nan))


@requires_sapien
def test_fetch_renders_alike_on_both(worlds, studio_scene):
    """The same Fetch pose seen from outside: its pixels agree between the backends."""
    rs = []
    for name in ("pybullet", "sapien"):
        be = worlds(name)
        r = make_robot("fetch", be, studio_scene, 2.0, 2.0, 0.3)
        f = be.render(Intrinsics.from_focal(320, 240, 200.0), look_at([3.8, 1.2, 1.4], [2.0, 2.0, 0.7]))
        rs.append(f.seg == r.instance_id)
        be.remove_robot(r.handle)
    a, b = rs
    assert a.sum() > 2000
    assert (a & b).sum() / (a | b).sum() > 0.9


def test_drive_to_a_solved_view(fetch):
    """Solve a view across the room, plan the drive (OMPL base path, head interpolated), execute it."""
    import lime_sim.planning.fetch_motion  # noqa: F401  (registers MOTION_PLANNERS["fetch"])
    from lime_sim.planning.motion import plan_motion

    T = camera_pose([2.4, 1.2, 1.2], yaw=1.2, pitch=-0.4)
    sol = fetch.solve(T)
    assert sol.reachable
    mp = plan_motion(fetch, fetch.state, sol.state, seed=0)
    assert mp.ok and len(mp.states) > 5 and len(mp.base_path) >= 2
    for st in mp.states[::3]:
        assert not fetch.in_collision(st)
    fetch.set_state(mp.states[-1])
    assert np.allclose(fetch.camera_pose(), T, atol=1e-6)
