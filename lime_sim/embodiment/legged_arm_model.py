"""Kinematic model of the legged robot with a 6-DoF arm: parameters, URDF writer, FK and IK.

One set of parameters (:class:`LeggedArmParams`) generates the URDF in ``robots/legged_arm/`` and
drives the numpy forward/inverse kinematics used by the whole-body solver, so the two cannot
drift apart (``tests/test_embodiment.py`` checks FK against PyBullet's link poses).

Frames: the body frame sits at the body centre (x forward, y left, z up). The arm is
yaw (sh0, z) – pitch (sh1, y) – pitch (el0, y) – roll (el1, x) – pitch (wr0, y) – roll (wr1, x),
Spot-like; the last three axes meet at the wrist centre, so IK is closed-form. The hand camera
looks along the hand's x axis; its frame is OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from lime_sim.geometry.se3 import make_T, rot_x, rot_y, rot_z

ARM_JOINTS = ("arm_sh0", "arm_sh1", "arm_el0", "arm_el1", "arm_wr0", "arm_wr1")
LEGS = ("fl", "fr", "hl", "hr")
#: Camera (OpenCV) axes written in the hand frame (x forward, y left, z up).
R_HAND_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class LeggedArmParams:
    body_size: tuple[float, float, float] = (1.1, 0.5, 0.18)
    hip_offset: tuple[float, float, float] = (0.40, 0.17, -0.04)  # |x|, |y|, z of the hip_x joints
    hip_len: float = 0.05  # lateral offset hip_x → hip_y
    thigh: float = 0.34
    shin: float = 0.34
    foot_radius: float = 0.035
    arm_mount: tuple[float, float, float] = (0.30, 0.0, 0.09)
    turret: float = 0.09
    upper_arm: float = 0.50
    forearm: float = 0.50
    hand: float = 0.16  # wrist centre → camera
    height_range: tuple[float, float] = (0.30, 0.66)  # body-centre height (crouch … tall stance)
    stand_height: float = 0.55
    pitch_limit: float = 0.25
    arm_limits: tuple[tuple[float, float], ...] = (
        (-2.6, 2.6), (-3.1, 0.45), (-0.05, 3.1), (-np.pi, np.pi), (-1.9, 1.9), (-np.pi, np.pi),
    )

    @property
    def body_length(self) -> float:
        return self.body_size[0]

    @property
    def reach(self) -> float:
        return self.upper_arm + self.forearm


P = LeggedArmParams()


# ------------------------------------------------------------------------------------------------
# forward kinematics
# ------------------------------------------------------------------------------------------------

def T_world_body(x: float, y: float, yaw: float, height: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """Body pose; positive ``pitch`` lifts the nose (a rotation of −pitch about the body y axis)."""
    return make_T(rot_z(yaw) @ rot_y(-pitch) @ rot_x(roll), [x, y, height])


def arm_chain(q: np.ndarray, p: LeggedArmParams = P) -> list[np.ndarray]:
    """Body-frame poses of the frames after each arm joint, then the hand camera (7 matrices)."""
    m = p.arm_mount
    T = make_T(t=m) @ make_T(rot_z(q[0]))
    out = [T]
    T = T @ make_T(t=[0, 0, p.turret]) @ make_T(rot_y(q[1]))
    out.append(T)
    T = T @ make_T(t=[p.upper_arm, 0, 0]) @ make_T(rot_y(q[2]))
    out.append(T)
    T = T @ make_T(rot_x(q[3]))
    out.append(T)
    T = T @ make_T(t=[p.forearm, 0, 0]) @ make_T(rot_y(q[4]))
    out.append(T)
    T = T @ make_T(rot_x(q[5]))
    out.append(T)
    out.append(T @ make_T(R_HAND_CAM, [p.hand, 0, 0]))
    return out


def body_T_cam(q: np.ndarray, p: LeggedArmParams = P) -> np.ndarray:
    """Hand-camera pose in the body frame for arm joints ``q`` (6,)."""
    return arm_chain(q, p)[-1]


# ------------------------------------------------------------------------------------------------
# inverse kinematics (closed form)
# ------------------------------------------------------------------------------------------------

def _xyx_euler(M: np.ndarray) -> list[tuple[float, float, float]]:
    """Both solutions (a, b, c) of M = Rx(a) Ry(b) Rx(c)."""
    cb = float(np.clip(M[0, 0], -1.0, 1.0))
    b = float(np.arccos(cb))
    if np.sin(b) < 1e-6:
        c = float(np.arctan2(M[2, 1], M[1, 1])) if cb > 0 else float(np.arctan2(-M[2, 1], M[1, 1]))
        return [(0.0, b, c)]
    a = float(np.arctan2(M[1, 0], -M[2, 0]))
    c = float(np.arctan2(M[0, 1], M[0, 2]))
    wrap = lambda v: (v + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
    return [(a, b, c), (wrap(a + np.pi), -b, wrap(c + np.pi))]


def arm_ik(T_body_cam: np.ndarray, p: LeggedArmParams = P, q_ref: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """Closed-form IK: arm joints reaching ``T_body_cam`` (camera pose in the body frame).

    Returns ``(q, exact)``. When the target is out of reach or outside the joint limits, ``q`` is
    the nearest feasible configuration found by clamping (reach first, then limits) and
    ``exact`` is False; the caller measures the residual with :func:`body_T_cam`.
    """
    R_bc = T_body_cam[:3, :3]
    R_bh = R_bc @ R_HAND_CAM.T
    w = T_body_cam[:3, 3] - p.hand * R_bh[:, 0]
    m = np.asarray(p.arm_mount)
    exact = True
    dx, dy = w[0] - m[0], w[1] - m[1]
    q1 = float(np.arctan2(dy, dx))
    r = float(np.hypot(dx, dy))
    s = float(w[2] - (m[2] + p.turret))
    L1, L2 = p.upper_arm, p.forearm
    dist = np.hypot(r, s)
    if dist > L1 + L2 - 1e-6 or dist < abs(L1 - L2) + 0.05:
        exact = False
        dist = float(np.clip(dist, abs(L1 - L2) + 0.05, L1 + L2 - 1e-6))
        ang = np.arctan2(s, r)
        r, s = dist * np.cos(ang), dist * np.sin(ang)
    D = (r * r + s * s - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    a2 = -float(np.arccos(np.clip(D, -1.0, 1.0)))  # elbow up
    a1 = float(np.arctan2(s, r) - np.arctan2(L2 * np.sin(a2), L1 + L2 * np.cos(a2)))
    q2, q3 = -a1, -a2
    R_b3 = rot_z(q1) @ rot_y(q2 + q3)
    sols = _xyx_euler(R_b3.T @ R_bh)
    lims = p.arm_limits
    best, best_cost = None, np.inf
    for a, b, c in sols:
        q = np.array([q1, q2, q3, a, b, c])
        viol = sum(max(0.0, lo - v) + max(0.0, v - hi) for v, (lo, hi) in zip(q, lims, strict=True))
        cost = viol * 100 + (np.abs(q[3:] - q_ref[3:]).sum() if q_ref is not None else abs(a) + abs(c))
        if cost < best_cost:
            best, best_cost = q, cost
    assert best is not None
    clipped = np.array([np.clip(v, lo, hi) for v, (lo, hi) in zip(best, lims, strict=True)])
    if np.abs(clipped - best).max() > 1e-9:
        exact = False
    return clipped, exact


# ------------------------------------------------------------------------------------------------
# legs: planar two-link IK and a trot gait
# ------------------------------------------------------------------------------------------------

def hip_position(leg: str, p: LeggedArmParams = P) -> np.ndarray:
    sx = 1.0 if leg[0] == "f" else -1.0
    sy = 1.0 if leg[1] == "l" else -1.0
    return np.array([sx * p.hip_offset[0], sy * p.hip_offset[1], p.hip_offset[2]])


def leg_ik(foot_in_hip: np.ndarray, p: LeggedArmParams = P) -> tuple[float, float, float]:
    """Joint angles (hip_x, hip_y, knee) putting the foot centre at ``foot_in_hip`` (body axes, hip_x origin)."""
    fx, fy, fz = foot_in_hip
    q_hx = float(np.arctan2(fy, -fz)) if abs(fz) > 1e-6 else 0.0
    fz_p = -float(np.hypot(fy, fz))  # length in the rotated leg plane
    L = float(np.clip(np.hypot(fx, fz_p), 0.08, p.thigh + p.shin - 1e-4))
    D = (L * L - p.thigh**2 - p.shin**2) / (2 * p.thigh * p.shin)
    q_k = -float(np.arccos(np.clip(D, -1.0, 1.0)))  # knee behind the hip, like Spot
    phi = float(np.arctan2(-fx, -fz_p))
    q_hy = phi - float(np.arctan2(p.shin * np.sin(q_k), p.thigh + p.shin * np.cos(q_k)))
    return q_hx, q_hy, q_k


def leg_joints(T_wb: np.ndarray, phase: float, stride: float, direction: float, p: LeggedArmParams = P) -> dict[str, float]:
    """All 12 leg joints for body pose ``T_wb``: trot with diagonal pairs, feet on the floor.

    ``phase`` ∈ [0, 1) is the gait cycle, ``stride`` the step length (0 = standing still) and
    ``direction`` the walking direction in the body frame (radians). Stance feet slide back
    relative to the body; swing feet lift by up to 8 cm.
    """
    out: dict[str, float] = {}
    Tinv = np.linalg.inv(T_wb)
    for leg in LEGS:
        hip_b = hip_position(leg, p)
        hip_w = T_wb[:3, :3] @ hip_b + T_wb[:3, 3]
        offset = 0.5 if leg in ("fr", "hl") else 0.0
        u = (phase + offset) % 1.0
        if stride > 0:
            if u < 0.5:  # stance: +stride/2 → −stride/2
                s_along, lift = stride / 2 * (1 - 4 * u), 0.0
            else:  # swing: −stride/2 → +stride/2, lifted
                v = (u - 0.5) * 2
                s_along, lift = stride / 2 * (2 * v - 1), 0.08 * np.sin(np.pi * v)
        else:
            s_along, lift = 0.0, 0.0
        d_w = T_wb[:3, :3] @ np.array([np.cos(direction), np.sin(direction), 0.0])
        d_w[2] = 0
        n = np.linalg.norm(d_w)
        d_w = d_w / n if n > 1e-9 else d_w
        lateral = 0.05 if leg[1] == "l" else -0.05
        lat_w = T_wb[:3, :3] @ np.array([0.0, lateral, 0.0])
        foot_w = np.array([hip_w[0] + lat_w[0], hip_w[1] + lat_w[1], p.foot_radius + lift]) + d_w * s_along
        foot_b = Tinv[:3, :3] @ foot_w + Tinv[:3, 3]
        q = leg_ik(foot_b - hip_b - np.array([0.0, np.sign(hip_b[1]) * p.hip_len, 0.0]), p)
        out[f"{leg}_hip_x"], out[f"{leg}_hip_y"], out[f"{leg}_knee"] = q
    return out


# ------------------------------------------------------------------------------------------------
# URDF writer
# ------------------------------------------------------------------------------------------------

def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r))."""
    pitch = float(np.arcsin(-np.clip(R[2, 0], -1, 1)))
    if abs(np.cos(pitch)) < 1e-9:
        return float(np.arctan2(-R[1, 2], R[1, 1])), pitch, 0.0
    return float(np.arctan2(R[2, 1], R[2, 2])), pitch, float(np.arctan2(R[1, 0], R[0, 0]))


def _f(v: Iterable[float]) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def write_urdf(path: str, p: LeggedArmParams = P) -> str:
    """Write the robot's URDF (primitive geometry) and return its text."""
    mats = {"yellow": "0.95 0.75 0.1 1", "black": "0.12 0.12 0.12 1", "grey": "0.45 0.45 0.48 1", "lens": "0.05 0.05 0.3 1"}
    L: list[str] = ['<?xml version="1.0"?>', '<robot name="legged_arm">']
    L += [f'  <material name="{k}"><color rgba="{v}"/></material>' for k, v in mats.items()]

    def link(name: str, geom: str | None = None, xyz: Iterable[float] = (0, 0, 0), rpy: Iterable[float] = (0, 0, 0),
             mat: str = "black", mass: float = 1.0) -> None:
        s = [f'  <link name="{name}">', f'    <inertial><mass value="{mass}"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>']
        if geom:
            for tag in ("visual", "collision"):
                mat_s = f'<material name="{mat}"/>' if tag == "visual" else ""
                s.append(f'    <{tag}><origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/><geometry>{geom}</geometry>{mat_s}</{tag}>')
        s.append("  </link>")
        L.extend(s)

    def joint(name: str, parent: str, child: str, xyz: Iterable[float] = (0, 0, 0), rpy: Iterable[float] = (0, 0, 0),
              axis: Iterable[float] | None = None, lim: tuple[float, float] | None = None, jtype: str = "revolute") -> None:
        s = f'  <joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/><origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>'
        if axis is not None:
            s += f'<axis xyz="{_f(axis)}"/>'
        if lim is not None:
            s += f'<limit lower="{lim[0]:.6g}" upper="{lim[1]:.6g}" effort="100" velocity="3"/>'
        L.append(s + "</joint>")

    bx, by, _bz = p.body_size
    link("base_link", f'<box size="{_f(p.body_size)}"/>', mat="yellow", mass=30)
    link("body_stripe", f'<box size="{_f((bx * 0.6, by + 0.01, 0.04))}"/>', mat="black", mass=0.1)
    joint("body_stripe_fixed", "base_link", "body_stripe", xyz=(-0.1, 0, 0.02), jtype="fixed")
    for leg in LEGS:
        hip = hip_position(leg, p)
        side = np.sign(hip[1])
        link(f"{leg}_hip", '<cylinder radius="0.05" length="0.1"/>', rpy=(0, np.pi / 2, 0), mat="black")
        joint(f"{leg}_hip_x", "base_link", f"{leg}_hip", xyz=hip, axis=(1, 0, 0), lim=(-0.6, 0.6))
        link(f"{leg}_thigh", f'<box size="0.07 0.06 {p.thigh}"/>', xyz=(0, 0, -p.thigh / 2), mat="yellow")
        joint(f"{leg}_hip_y", f"{leg}_hip", f"{leg}_thigh", xyz=(0, side * p.hip_len, 0), axis=(0, 1, 0), lim=(-1.6, 2.6))
        link(f"{leg}_shin", f'<box size="0.045 0.045 {p.shin}"/>', xyz=(0, 0, -p.shin / 2), mat="black")
        joint(f"{leg}_knee", f"{leg}_thigh", f"{leg}_shin", xyz=(0, 0, -p.thigh), axis=(0, 1, 0), lim=(-2.8, 0.1))
        link(f"{leg}_foot", f'<sphere radius="{p.foot_radius}"/>', mat="grey", mass=0.1)
        joint(f"{leg}_foot_fixed", f"{leg}_shin", f"{leg}_foot", xyz=(0, 0, -p.shin), jtype="fixed")
    lim = p.arm_limits
    link("arm_turret", f'<cylinder radius="0.055" length="{p.turret}"/>', xyz=(0, 0, p.turret / 2), mat="black")
    joint("arm_sh0", "base_link", "arm_turret", xyz=p.arm_mount, axis=(0, 0, 1), lim=lim[0])
    link("arm_upper", f'<box size="{p.upper_arm - 0.08} 0.08 0.08"/>', xyz=(p.upper_arm / 2, 0, 0), mat="yellow")
    joint("arm_sh1", "arm_turret", "arm_upper", xyz=(0, 0, p.turret), axis=(0, 1, 0), lim=lim[1])
    link("arm_elbow", '<sphere radius="0.045"/>', mat="black")
    joint("arm_el0", "arm_upper", "arm_elbow", xyz=(p.upper_arm, 0, 0), axis=(0, 1, 0), lim=lim[2])
    link("arm_lower", f'<box size="{p.forearm - 0.09} 0.06 0.06"/>', xyz=(p.forearm / 2, 0, 0), mat="yellow")
    joint("arm_el1", "arm_elbow", "arm_lower", axis=(1, 0, 0), lim=lim[3])
    link("arm_wrist", '<sphere radius="0.04"/>', mat="black")
    joint("arm_wr0", "arm_lower", "arm_wrist", xyz=(p.forearm, 0, 0), axis=(0, 1, 0), lim=lim[4])
    link("arm_hand", f'<box size="{p.hand - 0.03} 0.07 0.07"/>', xyz=(p.hand / 2 - 0.005, 0, 0), mat="black")
    joint("arm_wr1", "arm_wrist", "arm_hand", axis=(1, 0, 0), lim=lim[5])
    link("hand_camera", '<cylinder radius="0.018" length="0.01"/>', mat="lens", mass=0.01)
    joint("hand_camera_fixed", "arm_hand", "hand_camera", xyz=(p.hand, 0, 0), rpy=_rpy(R_HAND_CAM), jtype="fixed")
    L.append("</robot>")
    text = "\n".join(L) + "\n"
    with open(path, "w") as f:
        f.write(text)
    return text
