"""Non-learned policies behind the same interface: ``random`` (chance), ``explorer`` (depth heuristic),
``oracle`` (privileged ceiling). numpy only; no torch.

Moves are built *gravity-aligned*: from the current camera pose, translate in the world horizontal
plane (forward = the optical axis projected onto it), change world yaw/pitch, keep roll at zero; the
result is returned as ``T_cam_target = inv(T_world_cam) @ T_world_target``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from lime_sim.geometry.se3 import camera_pose, inv, look_at, yaw_pitch_of
from lime_sim.observation import Observation
from lime_sim.policy.base import POLICIES, PolicyConfig, Proposal, check_request

_MAX_PITCH = np.deg2rad(80.0)  # keep clear of look_at's straight-up/down degeneracy


def gravity_aligned_move(
    T_world_cam: np.ndarray, forward: float, left: float, up: float, dyaw: float, dpitch: float
) -> np.ndarray:
    """T_cam_target for a move of (forward, left, up) metres in the heading frame and a yaw/pitch change."""
    T = np.asarray(T_world_cam, dtype=np.float64)
    yaw, pitch = yaw_pitch_of(T)
    f = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    lft = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    eye = T[:3, 3] + forward * f + left * lft + np.array([0.0, 0.0, up])
    new_pitch = float(np.clip(pitch + dpitch, -_MAX_PITCH, _MAX_PITCH))
    return inv(T) @ camera_pose(eye, yaw + dyaw, new_pitch)


def _timed(t0: float, T: np.ndarray, **kw: object) -> Proposal:
    return Proposal(T_cam_target=T, ms_total=(time.perf_counter() - t0) * 1e3, **kw)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------------------- random
@POLICIES.register("random")
@dataclass
class RandomPolicyConfig(PolicyConfig):
    """Chance level: horizontal translation uniform in a disc, vertical, yaw and pitch uniform."""

    max_translation_m: float = 3.0
    max_vertical_m: float = 0.5
    max_yaw_deg: float = 180.0
    max_pitch_deg: float = 45.0

    def __post_init__(self) -> None:
        if min(self.max_translation_m, self.max_vertical_m, self.max_yaw_deg, self.max_pitch_deg) < 0:
            raise ValueError(f"RandomPolicyConfig ranges must be ≥ 0: {self}")

    def build(self) -> RandomPolicy:
        return RandomPolicy(self)


class RandomPolicy:
    name = "random"

    def __init__(self, config: RandomPolicyConfig) -> None:
        self.config = config

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        check_request(observation, intent, n_samples, rng)
        t0 = time.perf_counter()
        c = self.config
        r = c.max_translation_m * np.sqrt(rng.uniform(size=n_samples))  # uniform over the disc's area
        a = rng.uniform(-np.pi, np.pi, size=n_samples)
        up = rng.uniform(-c.max_vertical_m, c.max_vertical_m, size=n_samples)
        dyaw = np.deg2rad(rng.uniform(-c.max_yaw_deg, c.max_yaw_deg, size=n_samples))
        dpitch = np.deg2rad(rng.uniform(-c.max_pitch_deg, c.max_pitch_deg, size=n_samples))
        T = np.stack(
            [
                gravity_aligned_move(observation.T_world_cam, r[i] * np.cos(a[i]), r[i] * np.sin(a[i]), up[i], dyaw[i], dpitch[i])
                for i in range(n_samples)
            ]
        )
        return _timed(t0, T)


# --------------------------------------------------------------------------------------- explorer
@POLICIES.register("explorer")
@dataclass
class ExplorerPolicyConfig(PolicyConfig):
    """Discrete moves toward free space read from the depth image; the intent's words are ignored."""

    step_m: float = 0.25
    turn_deg: float = 30.0
    look_deg: float = 20.0
    clearance_m: float = 0.6  # free depth needed ahead beyond the step to move forward
    max_pitch_deg: float = 40.0  # do not look further up/down than this
    far_m: float = 10.0  # a pixel without depth return (0) counts as this far
    percentile: float = 20.0  # a region's free space = this percentile of its depths (robust to gaps)

    def __post_init__(self) -> None:
        if self.step_m <= 0 or self.turn_deg <= 0 or self.look_deg <= 0 or not 0 <= self.percentile <= 100:
            raise ValueError(f"invalid ExplorerPolicyConfig: {self}")

    def build(self) -> ExplorerPolicy:
        return ExplorerPolicy(self)


class ExplorerPolicy:
    """Ranks the five moves (forward, turn left/right, look up/down) by free space; returns the top n.

    Forward ranks first when the centre of the view is clear by ``step_m + clearance_m``; otherwise
    the turn toward the side with more free space; looking up/down ranks last, and toward level first
    when the camera is already tilted. Ties are broken with ``rng``. n > 5 cycles through the ranking.
    """

    name = "explorer"
    MOVES = ("forward", "turn_left", "turn_right", "look_up", "look_down")

    def __init__(self, config: ExplorerPolicyConfig) -> None:
        self.config = config

    def free_space(self, depth: np.ndarray) -> dict[str, float]:
        """Free distance (m) of the centre, left, right, top and bottom regions of a depth image."""
        c = self.config
        d = np.asarray(depth, dtype=np.float64)
        d = np.where(np.isfinite(d) & (d > 0), d, c.far_m)
        H, W = d.shape
        h3, w3 = max(H // 3, 1), max(W // 3, 1)

        def q(region: np.ndarray) -> float:
            return float(np.percentile(region, c.percentile)) if region.size else c.far_m

        return {
            "centre": q(d[h3 : H - h3, w3 : W - w3]),
            "left": q(d[:, :w3]),
            "right": q(d[:, W - w3 :]),
            "top": q(d[:h3, :]),
            "bottom": q(d[H - h3 :, :]),
        }

    def scores(self, observation: Observation) -> dict[str, float]:
        c = self.config
        fs = self.free_space(observation.depth)
        _, pitch = yaw_pitch_of(observation.T_world_cam)
        lim = np.deg2rad(c.max_pitch_deg)
        look = np.deg2rad(c.look_deg)
        s = {
            "forward": 2.0 * c.far_m if fs["centre"] > c.step_m + c.clearance_m else 0.0,
            "turn_left": fs["left"],
            "turn_right": fs["right"],
            "look_up": 0.2 * fs["top"] if pitch + look <= lim + 1e-9 else -1.0,
            "look_down": 0.2 * fs["bottom"] if pitch - look >= -lim - 1e-9 else -1.0,
        }
        if pitch < -look / 2 and s["look_up"] >= 0:  # tilted down: levelling first
            s["look_up"] += c.far_m
        if pitch > look / 2 and s["look_down"] >= 0:
            s["look_down"] += c.far_m
        return s

    def move(self, T_world_cam: np.ndarray, name: str) -> np.ndarray:
        c = self.config
        turn, look = np.deg2rad(c.turn_deg), np.deg2rad(c.look_deg)
        args = {
            "forward": (c.step_m, 0.0, 0.0, 0.0, 0.0),
            "turn_left": (0.0, 0.0, 0.0, turn, 0.0),  # world yaw increases counter-clockwise (z up)
            "turn_right": (0.0, 0.0, 0.0, -turn, 0.0),
            "look_up": (0.0, 0.0, 0.0, 0.0, look),
            "look_down": (0.0, 0.0, 0.0, 0.0, -look),
        }[name]
        return gravity_aligned_move(T_world_cam, *args)

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        check_request(observation, intent, n_samples, rng)
        t0 = time.perf_counter()
        s = self.scores(observation)
        jitter = rng.uniform(0.0, 1e-6, size=len(self.MOVES))
        order = sorted(range(len(self.MOVES)), key=lambda i: -(s[self.MOVES[i]] + jitter[i]))
        names = [self.MOVES[order[k % len(order)]] for k in range(n_samples)]
        T = np.stack([self.move(observation.T_world_cam, m) for m in names])
        return _timed(t0, T, info={"moves": names, "scores": s})


# ----------------------------------------------------------------------------------------- oracle
@POLICIES.register("oracle")
@dataclass
class OraclePolicyConfig(PolicyConfig):
    """Privileged ceiling: reads ``observation.extras["target"]`` (schema in :class:`OraclePolicy`)."""

    standoff_m: float = 1.0  # distance kept to a ``center`` target
    translation_noise_m: float = 0.05  # jitter of samples 1 … n−1 (sample 0 is exact)
    rotation_noise_deg: float = 3.0
    spread_deg: float = 15.0  # azimuth spread of samples around a ``center`` target

    def __post_init__(self) -> None:
        if self.standoff_m < 0 or self.translation_noise_m < 0 or self.rotation_noise_deg < 0 or self.spread_deg < 0:
            raise ValueError(f"OraclePolicyConfig values must be ≥ 0: {self}")

    def build(self) -> OraclePolicy:
        return OraclePolicy(self)


class OraclePolicy:
    """Proposes poses that satisfy the episode's privileged target. For evaluation only.

    ``observation.extras["target"]`` is a dict with one of

    * ``"T_world_goal"``: 4×4 goal camera pose (OpenCV) → T_cam_target = inv(T_world_cam) @ goal;
    * ``"center"``: world point (3,) to approach and look at, with optional ``"standoff_m"``: the
      camera moves along the horizontal line from the point toward its current position to the
      standoff distance (not farther than it is now), at its current height, and looks at the point.

    Sample 0 is exact; the others are jittered by the config's noise (and azimuth spread).
    """

    name = "oracle"

    def __init__(self, config: OraclePolicyConfig) -> None:
        self.config = config

    @staticmethod
    def target_of(observation: Observation) -> dict:
        tgt = observation.extras.get("target") if isinstance(observation.extras, dict) else None
        if not isinstance(tgt, dict) or not ({"T_world_goal", "center"} & set(tgt)):
            raise ValueError(
                "the oracle policy needs observation.extras['target'] = {'T_world_goal': 4×4} or "
                f"{{'center': [x, y, z], 'standoff_m': float}}; extras has keys {sorted(observation.extras)}"
                + (f" and target has keys {sorted(tgt)}" if isinstance(tgt, dict) else "")
            )
        return tgt

    def _goal_from_center(self, T_world_cam: np.ndarray, center: np.ndarray, standoff: float, dazim: float) -> np.ndarray:
        eye = T_world_cam[:3, 3]
        d = eye[:2] - center[:2]
        dist = float(np.linalg.norm(d))
        base = np.arctan2(d[1], d[0]) if dist > 1e-6 else yaw_pitch_of(T_world_cam)[0] + np.pi
        a = base + dazim
        r = min(standoff, dist) if dist > 1e-6 else standoff
        new_eye = np.array([center[0] + r * np.cos(a), center[1] + r * np.sin(a), eye[2]])
        if np.linalg.norm(center - new_eye) < 1e-6:
            return T_world_cam.copy()
        return look_at(new_eye, center)

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        check_request(observation, intent, n_samples, rng)
        t0 = time.perf_counter()
        c = self.config
        tgt = self.target_of(observation)
        T_wc = np.asarray(observation.T_world_cam, dtype=np.float64)
        goals = []
        for i in range(n_samples):
            if "T_world_goal" in tgt:
                G = np.asarray(tgt["T_world_goal"], dtype=np.float64)
                if G.shape != (4, 4):
                    raise ValueError(f"extras['target']['T_world_goal'] must be 4×4, got {G.shape}")
            else:
                center = np.asarray(tgt["center"], dtype=np.float64).reshape(3)
                dazim = 0.0 if i == 0 else np.deg2rad(rng.uniform(-c.spread_deg, c.spread_deg))
                G = self._goal_from_center(T_wc, center, float(tgt.get("standoff_m", c.standoff_m)), dazim)
            if i > 0:
                G = _jitter(G, rng, c.translation_noise_m, np.deg2rad(c.rotation_noise_deg))
            goals.append(inv(T_wc) @ G)
        return _timed(t0, np.stack(goals))


def _jitter(T: np.ndarray, rng: np.random.Generator, sigma_t: float, sigma_r: float) -> np.ndarray:
    from lime_sim.geometry.se3 import rotvec_to_R

    out = T.copy()
    out[:3, 3] += rng.normal(0.0, sigma_t, size=3) if sigma_t > 0 else 0.0
    if sigma_r > 0:
        out[:3, :3] = T[:3, :3] @ rotvec_to_R(rng.normal(0.0, sigma_r, size=3))
    return out
