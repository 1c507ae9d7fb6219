"""The SAPIEN backend: camera conventions, metric depth, instance ids, robots, collision queries, rays."""

import numpy as np
import pytest
from sapien_guard import requires_sapien

from lime_sim.geometry import Intrinsics, look_at, project
from lime_sim.world import build_scene, make_backend, parse_scene
from lime_sim.world.scene import ROBOT_ID_BASE

pytestmark = requires_sapien

ROOM = {"name": "r", "type": "living_room", "footprint": [0, 0, 5, 4], "height": 2.6}


@pytest.fixture(scope="module")
def sapien_studio(studio_scene):
    be = make_backend("sapien")
    be.load_scene(studio_scene)
    yield be
    be.close()


def test_registered_and_satisfies_protocol(sapien_studio):
    from lime_sim.world.backend import BACKENDS, Backend

    assert "sapien" in BACKENDS
    assert isinstance(sapien_studio, Backend)
    with pytest.raises(ValueError, match="shader"):
        make_backend("sapien", shader="fancy")


@pytest.mark.parametrize("shader", ["minimal", "default"])
def test_rendered_object_lands_on_opencv_pixel(shader):
    """A small sphere at a known world point appears where the OpenCV projection predicts (both shaders)."""
    objs = [{"name": "ball", "category": "apple", "color": "red", "position": [3.2, 2.4]}]
    scene = build_scene(parse_scene({"name": "t", "rooms": [ROOM], "objects": objs}))
    be = make_backend("sapien", shader=shader)
    be.load_scene(scene)
    ball = scene.by_name("ball")
    center = ball.center
    intr = Intrinsics(640, 360, 310.0, 305.0, 290.0, 200.0)  # off-centre principal point on purpose
    for eye in ([1.2, 1.0, 1.5], [4.5, 1.0, 0.9]):
        T = look_at(eye, center + np.array([0.25, -0.1, 0.05]))
        f = be.render(intr, T)
        ys, xs = np.nonzero(f.seg == ball.id)
        assert len(xs) > 30
        uv, z = project(center[None], intr.K, T)
        assert np.hypot(xs.mean() - uv[0, 0], ys.mean() - uv[0, 1]) < 0.5
        assert f.depth[ys, xs].min() == pytest.approx(z[0] - 0.04, abs=0.02)
        assert f.rgb.shape == (360, 640, 3) and f.rgb.dtype == np.uint8
        assert f.depth.dtype == np.float32 and f.seg.dtype == np.int32
        assert f.rgb[ys, xs].mean(axis=0)[0] > 100  # red
    be.close()


def test_depth_matches_ray_plane_intersection():
    """Every floor pixel's depth equals the analytic OpenCV ray–floor intersection."""
    scene = build_scene(parse_scene({"name": "t", "rooms": [{"name": "r", "footprint": [0, 0, 20, 20], "height": 3}]}))
    intr = Intrinsics.from_focal(224, 128, 105.0)
    T = look_at([10, 3, 1.6], [10, 8, 0.6])
    v, u = np.mgrid[0:128, 0:224].astype(float)
    K = intr.K
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1) @ T[:3, :3].T
    with np.errstate(divide="ignore"):
        z = -T[2, 3] / rays[..., 2]
    be = make_backend("sapien")
    be.load_scene(scene)
    f = be.render(intr, T)
    be.close()
    floor = np.isin(f.seg, [i.id for i in scene.instances if i.category == "floor"]) & (z > 0) & (z < 6)
    assert floor.sum() > 5000
    err = np.abs(f.depth - z)[floor]
    assert np.median(err) < 0.003
    assert np.percentile(err, 99) < 0.01
    assert (f.depth[f.seg < 0] == 0).all()


def test_reload_replaces_scene(studio_scene):
    be = make_backend("sapien")
    be.load_scene(studio_scene)
    be.load_scene(studio_scene)
    T = look_at([3.0, 1.0, 1.6], [3.0, 3.5, 0.6])
    f = be.render(Intrinsics.from_focal(160, 90, 75.0), T)
    assert set(np.unique(f.seg)) <= {i.id for i in studio_scene.instances}
    assert len(be._actors) == len(studio_scene.instances)
    be.close()


def test_ray_cast_hits_wall(sapien_studio, studio_scene):
    frac, ids = sapien_studio.ray_cast(np.array([[3.0, 2.0, 1.5], [3.0, 2.0, 1.5]]), np.array([[3.0, -2.0, 1.5], [3.0, 2.0, 1.6]]))
    assert ids[0] > 0 and studio_scene.by_id(int(ids[0])).category == "wall"
    assert frac[0] * 4.0 == pytest.approx(2.0 - 0.05, abs=0.01)
    assert ids[1] == -1 and frac[1] == 1.0


def test_legged_robot_kinematics_seg_and_contacts(studio_scene):
    """URDF robot: link poses follow the numpy FK, it is drawn with its instance id, contacts are found."""
    from lime_sim.embodiment import make_robot
    from lime_sim.embodiment.legged_arm_model import body_T_cam

    be = make_backend("sapien")
    be.load_scene(studio_scene)
    r = make_robot("legged_arm", be, studio_scene, 1.5, 2.0, 0.3)
    st = r.state
    T_fk = st.T_world_body() @ body_T_cam(np.asarray(st.arm))
    assert np.allclose(be.link_pose(r.handle, "hand_camera")[:3, 3], T_fk[:3, 3], atol=1e-4)
    assert set(be.robot_joint_names(r.handle)) >= {"arm_sh0", "fl_knee"}
    # the robot seen from outside carries its instance id
    f = be.render(Intrinsics.from_focal(320, 180, 150.0), look_at([4.0, 0.8, 1.6], [1.5, 2.0, 0.5]))
    assert (f.seg == ROBOT_ID_BASE).sum() > 200
    # standing free: no contacts (legs touch the floor, which is excluded)
    assert not r.in_collision()
    # pushed into the wall at y = 0: the body hits it, within the margin the contact is reported
    s2 = st.copy()
    s2.x, s2.y, s2.yaw = 1.5, 0.2, 0.0
    hits = r.contacts(s2)
    walls = {i.id for i in studio_scene.instances if i.category == "wall"}
    assert any(c.other_id in walls and c.distance < 0 for c in hits)
    # the temporary state was undone
    assert np.allclose(be.link_pose(r.handle, "base_link")[:3, 3], st.T_world_body()[:3, 3], atol=1e-5)
    be.close()


def test_margin_contacts_and_self_contacts():
    """Distances within the margin are reported with their separation; self pairs too."""
    from lime_sim.embodiment.legged_arm import URDF_PATH

    scene = build_scene(parse_scene({"name": "t", "rooms": [ROOM], "objects": []}))
    be = make_backend("sapien")
    be.load_scene(scene)
    h = be.add_robot(URDF_PATH, ROBOT_ID_BASE)
    walls = {i.id for i in scene.instances if i.category == "wall"}
    from lime_sim.geometry.se3 import make_T

    # body box 1.1 × 0.5 × 0.18 at 1.6 m height (legs hang far above the floor); wall face at y = 0.05
    for gap in (0.03, 0.01):
        be.set_robot_state(h, make_T(t=[2.5, 0.05 + 0.25 + gap, 1.6]), {})
        hits = [c for c in be.robot_contacts(h, 0.04, ["base_link"]) if c.other_id in walls]
        assert hits and hits[0].distance == pytest.approx(gap, abs=0.004)
        assert not [c for c in be.robot_contacts(h, 0.0, ["base_link"]) if c.other_id in walls]
    # fold the arm into the body: arm_lower hits base_link
    be.set_robot_state(h, make_T(t=[2.5, 2.0, 1.6]), {"arm_sh1": 0.4, "arm_el0": 3.0})
    assert be.self_contacts(h, [("arm_lower", "base_link"), ("arm_hand", "base_link")], 0.0)
    be.set_robot_state(h, make_T(t=[2.5, 2.0, 1.6]), {"arm_sh1": -1.2, "arm_el0": 1.0})
    assert not be.self_contacts(h, [("arm_lower", "base_link"), ("arm_hand", "base_link")], 0.0)
    be.remove_robot(h)
    f = be.render(Intrinsics.from_focal(160, 90, 75.0), look_at([0.5, 2.0, 1.6], [2.5, 2.0, 1.6]))
    assert not (f.seg == ROBOT_ID_BASE).any()
    be.close()
