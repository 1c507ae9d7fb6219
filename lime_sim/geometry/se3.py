"""SE(3) helpers, the 9-D pose parameter ψ and the motion cost.

Poses are 4×4 homogeneous float64 numpy matrices. ``T_a_b`` maps points in frame b to frame a,
so ``T_world_target = T_world_cam @ T_cam_target`` and the relative motion the policies output is
``T_cam_target = inv(T_world_cam) @ T_world_target``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Motion-cost normalisers of the paper's budget: 0.1 m or 10° cost one unit.
COST_TRANSLATION_M = 0.1
COST_ROTATION_RAD = np.deg2rad(10.0)
#: Cumulative cost an episode may spend (6 m or 600°).
MOTION_BUDGET = 60.0


def make_T(R: ArrayLike | None = None, t: ArrayLike | None = None) -> Array:
    """Homogeneous matrix from a rotation (3×3) and a translation (3,)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=np.float64)
    if t is not None:
        T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def inv(T: ArrayLike) -> Array:
    """Inverse of a rigid transform (uses Rᵀ, not a general matrix inverse). Works on (..., 4, 4)."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def relative(T_world_a: ArrayLike, T_world_b: ArrayLike) -> Array:
    """``T_a_b``: pose of b expressed in frame a."""
    return inv(T_world_a) @ np.asarray(T_world_b, dtype=np.float64)


def transform_points(T: ArrayLike, points: ArrayLike) -> Array:
    """Apply T to (N, 3) points."""
    T = np.asarray(T, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p @ T[:3, :3].T + T[:3, 3]


def rot_x(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_z(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def axis_angle_to_R(axis: ArrayLike, angle: float) -> Array:
    """Rodrigues' formula; ``axis`` need not be unit length (a zero axis gives I)."""
    a = np.asarray(axis, dtype=np.float64).reshape(3)
    n = np.linalg.norm(a)
    if n < 1e-12:
        return np.eye(3)
    k = a / n
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def rotvec_to_R(rotvec: ArrayLike) -> Array:
    v = np.asarray(rotvec, dtype=np.float64).reshape(3)
    return axis_angle_to_R(v, float(np.linalg.norm(v)))


def R_to_rotvec(R: ArrayLike) -> Array:
    """Rotation vector (axis × angle) of a rotation matrix, stable near 0 and π."""
    R = np.asarray(R, dtype=np.float64)
    angle = rotation_angle(R)
    if angle < 1e-8:
        return np.zeros(3)
    if np.pi - angle < 1e-4:
        # near π: axis from the symmetric part
        B = (R + np.eye(3)) / 2.0
        i = int(np.argmax(np.diag(B)))
        axis = B[:, i] / np.sqrt(max(B[i, i], 1e-12))
        return axis / np.linalg.norm(axis) * angle
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2 * np.sin(angle))
    return w * angle


def rotation_angle(R: ArrayLike) -> float:
    """Angle of a rotation matrix in [0, π] (the geodesic distance to I)."""
    R = np.asarray(R, dtype=np.float64)
    c = (np.trace(R) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def geodesic_angle(R_a: ArrayLike, R_b: ArrayLike) -> float:
    """Geodesic angle (radians, in [0, π]) between two rotations."""
    Ra = np.asarray(R_a, dtype=np.float64)
    Rb = np.asarray(R_b, dtype=np.float64)
    return rotation_angle(Ra.T @ Rb)


def gram_schmidt(a1: ArrayLike, a2: ArrayLike) -> Array:
    """Rotation from two 3-vectors by Gram-Schmidt (Zhou et al. 2019), columns b1, b2, b1×b2.

    Works batched on (..., 3). Raises ``ValueError`` on degenerate (parallel or zero) inputs.
    """
    a1 = np.asarray(a1, dtype=np.float64)
    a2 = np.asarray(a2, dtype=np.float64)
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    if np.any(n1 < 1e-9):
        raise ValueError("gram_schmidt: first column has zero length")
    b1 = a1 / n1
    u2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(u2, axis=-1, keepdims=True)
    if np.any(n2 < 1e-9):
        raise ValueError("gram_schmidt: columns are parallel")
    b2 = u2 / n2
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def psi(T: ArrayLike) -> Array:
    """ψ(T) ∈ R⁹: translation (3) then the first two rotation columns (6). Works on (..., 4, 4)."""
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([T[..., :3, 3], T[..., :3, 0], T[..., :3, 1]], axis=-1)


def psi_inverse(p: ArrayLike) -> Array:
    """Inverse of :func:`psi`: rotation columns re-orthonormalised by Gram-Schmidt. (..., 9) → (..., 4, 4)."""
    p = np.asarray(p, dtype=np.float64)
    if p.shape[-1] != 9:
        raise ValueError(f"psi_inverse expects a last dimension of 9, got shape {p.shape}")
    R = gram_schmidt(p[..., 3:6], p[..., 6:9])
    T = np.zeros((*p.shape[:-1], 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p[..., :3]
    T[..., 3, 3] = 1.0
    return T


def motion_cost(T_a: ArrayLike, T_b: ArrayLike) -> float:
    """Cost of one transition: ``max(Δt / 0.1 m, Δθ / 10°)``, Δθ the geodesic angle."""
    Ta = np.asarray(T_a, dtype=np.float64)
    Tb = np.asarray(T_b, dtype=np.float64)
    dt = float(np.linalg.norm(Tb[:3, 3] - Ta[:3, 3]))
    dth = geodesic_angle(Ta[:3, :3], Tb[:3, :3])
    return max(dt / COST_TRANSLATION_M, dth / COST_ROTATION_RAD)


def relative_motion_cost(T_a_b: ArrayLike) -> float:
    """Cost of a relative motion ``T_a_b`` (same as ``motion_cost(I, T_a_b)``)."""
    return motion_cost(np.eye(4), T_a_b)


def project_to_SO3(M: ArrayLike) -> Array:
    """Nearest rotation (Frobenius) to a 3×3 matrix, via SVD with det fixed to +1."""
    U, _, Vt = np.linalg.svd(np.asarray(M, dtype=np.float64))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    return U @ D @ Vt


def chordal_mean_rotation(Rs: ArrayLike, weights: ArrayLike | None = None) -> Array:
    """Chordal L2 mean of rotations: the arithmetic mean projected back to SO(3).

    When the mean matrix is degenerate (e.g. two opposite yaws), the SVD projection still returns a
    valid rotation; it is then one of the equally distant rotations, deterministically chosen.
    """
    Rs = np.asarray(Rs, dtype=np.float64).reshape(-1, 3, 3)
    w = np.ones(len(Rs)) if weights is None else np.asarray(weights, dtype=np.float64)
    M = np.einsum("n,nij->ij", w / w.sum(), Rs)
    if np.linalg.norm(M) < 1e-9:
        return Rs[0].copy()
    return project_to_SO3(M)


def mean_pose(Ts: ArrayLike) -> Array:
    """Mean translation with chordal mean rotation (the paper's benchmark selection)."""
    Ts = np.asarray(Ts, dtype=np.float64).reshape(-1, 4, 4)
    return make_T(chordal_mean_rotation(Ts[:, :3, :3]), Ts[:, :3, 3].mean(axis=0))


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> Array:
    """``T_world_cam`` of an OpenCV camera (x right, y down, z forward) at ``eye`` looking at ``target``."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    n = np.linalg.norm(f)
    if n < 1e-9:
        raise ValueError("look_at: eye and target coincide")
    z = f / n
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-6:  # looking straight up/down: pick any right vector
        x = np.cross(z, np.array([1.0, 0.0, 0.0]))
        if np.linalg.norm(x) < 1e-6:
            x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_T(np.stack([x, y, z], axis=1), eye)


def camera_pose(eye: ArrayLike, yaw: float, pitch: float = 0.0, roll: float = 0.0) -> Array:
    """OpenCV camera at ``eye`` whose optical axis has world yaw (about z, from +x) and pitch (up > 0)."""
    d = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
    up = np.array([-np.sin(pitch) * np.cos(yaw), -np.sin(pitch) * np.sin(yaw), np.cos(pitch)])
    T = look_at(eye, np.asarray(eye, dtype=np.float64) + d, up=up)
    if roll:
        T[:3, :3] = T[:3, :3] @ rot_z(roll)
    return T


def yaw_pitch_of(T_world_cam: ArrayLike) -> tuple[float, float]:
    """World yaw and pitch (radians) of an OpenCV camera's optical axis."""
    z = np.asarray(T_world_cam, dtype=np.float64)[:3, 2]
    return float(np.arctan2(z[1], z[0])), float(np.arcsin(np.clip(z[2], -1, 1)))


def se2_to_T(x: float, y: float, yaw: float, z: float = 0.0) -> Array:
    return make_T(rot_z(yaw), [x, y, z])


def wrap_angle(a: float | Array) -> float | Array:
    """Wrap to (-π, π]."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def interpolate_pose(T_a: ArrayLike, T_b: ArrayLike, s: float) -> Array:
    """Geodesic interpolation: linear in translation, slerp (via rotation vector) in rotation."""
    Ta = np.asarray(T_a, dtype=np.float64)
    Tb = np.asarray(T_b, dtype=np.float64)
    dR = Ta[:3, :3].T @ Tb[:3, :3]
    R = Ta[:3, :3] @ rotvec_to_R(R_to_rotvec(dR) * s)
    return make_T(R, (1 - s) * Ta[:3, 3] + s * Tb[:3, 3])
