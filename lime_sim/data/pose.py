"""Relative-pose summaries in words and the motion type, both in the start camera's OpenCV frame.

OpenCV camera: x right, y down, z forward. For ``T_s_g`` (goal in start frame), the translation
``t = (x, y, z)`` is described as right/left, down/up, forward/backward; the rotation by the goal's
optical axis in the start frame: yaw (right > 0) and pitch (up > 0), plus the geodesic angle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lime_sim.geometry.se3 import rotation_angle


@dataclass(frozen=True)
class RelativeMotion:
    """Decomposition of ``T_s_g``: translation (m), yaw/pitch of the goal axis, geodesic angle (rad)."""

    t: np.ndarray
    distance: float
    yaw: float  # + = turned right
    pitch: float  # + = tilted up
    angle: float

    @classmethod
    def of(cls, T_s_g: np.ndarray) -> RelativeMotion:
        T = np.asarray(T_s_g, dtype=np.float64)
        z = T[:3, 2]
        yaw = float(np.arctan2(z[0], z[2]))
        pitch = float(np.arctan2(-z[1], np.hypot(z[0], z[2])))
        t = T[:3, 3].copy()
        return cls(t, float(np.linalg.norm(t)), yaw, pitch, float(rotation_angle(T[:3, :3])))


@dataclass(frozen=True)
class DisplacementFilter:
    """Keep a pair when its motion is local and not static (defaults: the paper's benchmark range)."""

    max_translation: float = 5.0
    max_rotation_deg: float = 150.0
    min_translation: float = 0.15
    min_rotation_deg: float = 10.0  # a pair must move at least min_translation OR turn min_rotation

    def __post_init__(self) -> None:
        if not (0 <= self.min_translation < self.max_translation) or not (0 <= self.min_rotation_deg < self.max_rotation_deg):
            raise ValueError(f"invalid DisplacementFilter: {self}")

    def accepts(self, T_s_g: np.ndarray) -> bool:
        m = RelativeMotion.of(T_s_g)
        a = np.rad2deg(m.angle)
        if m.distance > self.max_translation or a > self.max_rotation_deg:
            return False
        return m.distance >= self.min_translation or a >= self.min_rotation_deg


def _dir_words(t: np.ndarray) -> str:
    parts = []
    for v, pos, neg in ((t[2], "forward", "backward"), (t[0], "right", "left"), (-t[1], "up", "down")):
        if abs(v) >= 0.05:
            parts.append(f"{abs(v):.2f} m {pos if v > 0 else neg}")
    return ", ".join(parts) if parts else "no translation"


def pose_summary(T_s_g: np.ndarray) -> str:
    """The pose summary in words that a hindsight labeller receives (OpenCV convention)."""
    m = RelativeMotion.of(T_s_g)
    yaw, pitch = np.rad2deg(m.yaw), np.rad2deg(m.pitch)
    turn = f"turns {abs(yaw):.0f}° {'right' if yaw > 0 else 'left'}" if abs(yaw) >= 2 else "keeps its heading"
    tilt = f"tilts {abs(pitch):.0f}° {'up' if pitch > 0 else 'down'}" if abs(pitch) >= 2 else "keeps its tilt"
    return (
        f"Camera frame: OpenCV (x right, y down, z forward), relative to the first image. "
        f"The camera moves {m.distance:.2f} m ({_dir_words(m.t)}), {turn} and {tilt}; "
        f"total rotation {np.rad2deg(m.angle):.0f}°."
    )


def motion_type(T_s_g: np.ndarray, still_t: float = 0.15, still_deg: float = 8.0) -> str:
    """One of :data:`~lime_sim.data.schema.MOTION_TYPES`, from the dominant component of the motion."""
    m = RelativeMotion.of(T_s_g)
    x, y, z = m.t
    yaw, pitch = np.rad2deg(m.yaw), np.rad2deg(m.pitch)
    if m.distance < still_t and np.rad2deg(m.angle) < still_deg:
        return "stay"
    lateral = abs(x) > 0.4 and abs(x) > 0.6 * abs(z) and abs(yaw) > 20
    if lateral and np.sign(x) != np.sign(yaw):  # moving sideways while turning back toward the middle
        return "orbit_left" if x > 0 else "orbit_right"
    # compare in motion-cost units (0.1 m ~ 10°)
    comps = {
        "move_forward": z / 0.1, "move_backward": -z / 0.1, "strafe_right": x / 0.1, "strafe_left": -x / 0.1,
        "move_down": y / 0.1, "move_up": -y / 0.1, "turn_right": yaw / 10, "turn_left": -yaw / 10,
        "tilt_up": pitch / 10, "tilt_down": -pitch / 10,
    }
    ranked = sorted(comps.items(), key=lambda kv: -kv[1])
    (k1, v1), (_, v2) = ranked[0], ranked[1]
    if v2 > 0.8 * v1 and v2 > 3:
        return "compound"
    return k1


def translation_bin(d: float, edges: tuple[float, ...] = (0.25, 0.75, 1.5, 3.0)) -> str:
    """Translation-magnitude bin name, e.g. ``"0.75-1.5m"``."""
    lo = 0.0
    for e in edges:
        if d < e:
            return f"{lo:g}-{e:g}m"
        lo = e
    return f">{lo:g}m"


def rotation_bin(angle: float, edges_deg: tuple[float, ...] = (10, 30, 60, 100)) -> str:
    a = float(np.rad2deg(angle))
    lo = 0.0
    for e in edges_deg:
        if a < e:
            return f"{lo:g}-{e:g}deg"
        lo = e
    return f">{lo:g}deg"
