import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lime_sim import geometry as G

angles = st.floats(-np.pi, np.pi, allow_nan=False)
coords = st.floats(-5, 5, allow_nan=False)


def random_T(ax, ay, az, ang, tx, ty, tz):
    axis = np.array([ax, ay, az])
    if np.linalg.norm(axis) < 1e-3:
        axis = np.array([0.0, 0.0, 1.0])
    return G.make_T(G.axis_angle_to_R(axis, ang), [tx, ty, tz])


pose = st.builds(random_T, coords, coords, coords, angles, coords, coords, coords)


@given(pose)
@settings(max_examples=200, deadline=None)
def test_psi_round_trip(T):
    p = G.psi(T)
    assert p.shape == (9,)
    np.testing.assert_allclose(G.psi_inverse(p), T, atol=1e-9)


@given(pose, st.floats(0.1, 3.0), st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6))
@settings(max_examples=100, deadline=None)
def test_psi_inverse_orthonormal_on_noisy_input(T, scale, noise):
    p = G.psi(T)
    p[3:] = p[3:] * scale + np.array(noise)
    R = G.psi_inverse(p)[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # Gram-Schmidt keeps the direction of the first column
    np.testing.assert_allclose(R[:, 0], p[3:6] / np.linalg.norm(p[3:6]), atol=1e-9)


@given(pose, pose)
@settings(max_examples=100, deadline=None)
def test_relative_composes(Ta, Tb):
    np.testing.assert_allclose(Ta @ G.relative(Ta, Tb), Tb, atol=1e-9)
    np.testing.assert_allclose(G.inv(Ta) @ Ta, np.eye(4), atol=1e-9)


@given(pose)
@settings(max_examples=100, deadline=None)
def test_rotvec_round_trip(T):
    R = T[:3, :3]
    np.testing.assert_allclose(G.rotvec_to_R(G.R_to_rotvec(R)), R, atol=1e-6)


def test_geodesic_angle_hand_values():
    assert G.geodesic_angle(np.eye(3), G.rot_z(0.3)) == pytest.approx(0.3)
    assert G.geodesic_angle(G.rot_x(1.0), G.rot_x(-1.0)) == pytest.approx(2.0)
    assert G.geodesic_angle(np.eye(3), G.rot_y(np.pi)) == pytest.approx(np.pi)


def test_motion_cost_hand_values():
    eye = np.eye(4)
    assert G.motion_cost(eye, G.make_T(t=[0.3, 0.4, 0.0])) == pytest.approx(5.0)  # 0.5 m
    assert G.motion_cost(eye, G.make_T(G.rot_z(np.deg2rad(45)))) == pytest.approx(4.5)
    # mixed: the max of the two terms
    assert G.motion_cost(eye, G.make_T(G.rot_z(np.deg2rad(20)), [1.0, 0, 0])) == pytest.approx(10.0)
    assert G.MOTION_BUDGET == 60.0


def test_chordal_mean_of_opposite_yaws_is_a_rotation():
    R = G.chordal_mean_rotation([G.rot_z(np.pi / 2), G.rot_z(-np.pi / 2)])
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)
    R2 = G.chordal_mean_rotation([G.rot_z(0.2), G.rot_z(0.4)])
    np.testing.assert_allclose(R2, G.rot_z(0.3), atol=1e-9)


def test_look_at_is_opencv():
    T = G.look_at([0, 0, 1], [1, 0, 1])
    np.testing.assert_allclose(T[:3, 2], [1, 0, 0], atol=1e-12)  # z forward
    np.testing.assert_allclose(T[:3, 0], [0, -1, 0], atol=1e-12)  # x right
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)  # y down
    T2 = G.camera_pose([0, 0, 1], yaw=np.pi / 2, pitch=0.2)
    yaw, pitch = G.yaw_pitch_of(T2)
    assert yaw == pytest.approx(np.pi / 2) and pitch == pytest.approx(0.2)


def test_projection_hand_computed():
    intr = G.Intrinsics.from_focal(640, 360, 300.0)
    T = G.look_at([0, 0, 1], [1, 0, 1])
    # a point 2 m ahead, 0.5 m to the left (world +y) and 0.2 m up
    uv, z = G.project([[2.0, 0.5, 1.2]], intr.K, T)
    assert z[0] == pytest.approx(2.0)
    assert uv[0, 0] == pytest.approx(319.5 - 300 * 0.25)
    assert uv[0, 1] == pytest.approx(179.5 - 300 * 0.1)
    depth = np.zeros((360, 640), np.float32)
    depth[round(uv[0, 1]), round(uv[0, 0])] = 2.0


def test_backproject_inverts_project():
    intr = G.Intrinsics.from_focal(64, 48, 50.0)
    T = G.camera_pose([1, 2, 1.5], yaw=0.4, pitch=-0.3)
    depth = np.full((48, 64), 3.0, np.float32)
    pts = G.backproject(depth, intr.K, T)
    uv, z = G.project(pts, intr.K, T)
    np.testing.assert_allclose(z, 3.0, atol=1e-9)
    v, u = np.mgrid[0:48, 0:64]
    np.testing.assert_allclose(uv[:, 0], u.ravel(), atol=1e-9)
    np.testing.assert_allclose(uv[:, 1], v.ravel(), atol=1e-9)


@given(pose)
@settings(max_examples=50, deadline=None)
def test_frame_conversions_round_trip(T):
    np.testing.assert_allclose(G.gl_to_cv_pose(G.cv_to_gl_pose(T)), T, atol=1e-12)
    np.testing.assert_allclose(G.sapien_to_cv_pose(G.cv_to_sapien_pose(T)), T, atol=1e-12)
    # SAPIEN's forward axis is OpenCV's z, its up axis is OpenCV's -y
    Ts = G.cv_to_sapien_pose(T)
    np.testing.assert_allclose(Ts[:3, 0], T[:3, 2], atol=1e-12)
    np.testing.assert_allclose(Ts[:3, 2], -T[:3, 1], atol=1e-12)


def test_gl_projection_matches_opencv():
    intr = G.Intrinsics(320, 200, 250.0, 240.0, 150.3, 101.7)
    near, far = 0.05, 20.0
    P = np.array(G.gl_projection_matrix(intr, near, far)).reshape(4, 4, order="F")
    T = G.camera_pose([0, 0, 1], yaw=0.3, pitch=0.1)
    pts = np.array([[3.0, 1.0, 1.5], [2.0, 0.2, 0.3], [4.0, 1.8, 2.0]])
    view = np.array(G.gl_view_matrix(T)).reshape(4, 4, order="F")
    clip = (P @ view @ np.c_[pts, np.ones(3)].T).T
    ndc = clip[:, :3] / clip[:, 3:]
    u_gl = (ndc[:, 0] + 1) / 2 * intr.width - 0.5
    v_gl = (1 - ndc[:, 1]) / 2 * intr.height - 0.5
    uv, z = G.project(pts, intr.K, T)
    np.testing.assert_allclose(np.c_[u_gl, v_gl], uv, atol=1e-9)
    zbuf = (ndc[:, 2] + 1) / 2
    np.testing.assert_allclose(G.linearize_gl_depth(zbuf, near, far), z, rtol=1e-5)


def test_intrinsics_validation_and_fov():
    with pytest.raises(ValueError, match="focal"):
        G.Intrinsics(10, 10, -1, 1, 5, 5)
    intr = G.Intrinsics.from_focal(640, 360, 350.0)
    assert np.rad2deg(intr.vfov) == pytest.approx(54.46, abs=0.05)
    intr = G.Intrinsics.from_focal(640, 360, 260.0)
    assert np.rad2deg(intr.vfov) == pytest.approx(69.4, abs=0.05)


def test_psi_inverse_rejects_bad_shapes():
    with pytest.raises(ValueError, match="9"):
        G.psi_inverse(np.zeros(8))
    with pytest.raises(ValueError, match="parallel"):
        G.psi_inverse(np.array([0, 0, 0, 1, 0, 0, 2, 0, 0.0]))
