"""Non-learned policies behind the same interface: ``random`` (chance), ``explorer`` (depth heuristic),
``oracle`` (privileged ceiling) and ``visible_oracle`` (privileged grounded ceiling: the target's pixels in
the current frame only). numpy only; no torch.

Moves are built *gravity-aligned*: from the current camera pose, translate in the world horizontal
plane (forward = the optical axis projected onto it), change world yaw/pitch, keep roll at zero; the
result is returned as ``T_cam_target = inv(T_world_cam) @ T_world_target``.
"""

from __future__ import annotations

import re
import time
import warnings
from dataclasses import dataclass
from typing import ClassVar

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

    privileged: ClassVar[bool] = True  # reads privileged episode data; benchmark reports list it as a ceiling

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

    Its privileged stop: with ``"stop_at_goal": {"m": metres, "deg": degrees}`` in the target (navigation's
    own-stop episodes put it there) and a ``"T_world_goal"``, ``Proposal.stop`` is True when the camera is within
    that distance and rotation of the goal. Navigation's goal is the verified stand-off from which the judge's
    own test (with margins) finds the target, so "at the goal" means "within the threshold and recognisable".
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
        return _timed(t0, np.stack(goals), stop=self.at_goal(T_wc, tgt))

    @staticmethod
    def at_goal(T_world_cam: np.ndarray, tgt: dict) -> bool:
        """The privileged stop: ``tgt["stop_at_goal"]`` asked for and the camera within its tolerance of the goal."""
        tol = tgt.get("stop_at_goal")
        if not isinstance(tol, dict) or "T_world_goal" not in tgt:
            return False
        G = np.asarray(tgt["T_world_goal"], dtype=np.float64)
        d = float(np.linalg.norm(G[:3, 3] - T_world_cam[:3, 3]))
        c = (np.trace(G[:3, :3].T @ T_world_cam[:3, :3]) - 1.0) / 2.0
        ang = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
        return d <= float(tol.get("m", 0.15)) and ang <= float(tol.get("deg", 10.0))


def _jitter(T: np.ndarray, rng: np.random.Generator, sigma_t: float, sigma_r: float) -> np.ndarray:
    from lime_sim.geometry.se3 import rotvec_to_R

    out = T.copy()
    out[:3, 3] += rng.normal(0.0, sigma_t, size=3) if sigma_t > 0 else 0.0
    if sigma_r > 0:
        out[:3, :3] = T[:3, :3] @ rotvec_to_R(rng.normal(0.0, sigma_r, size=3))
    return out


# --------------------------------------------------------------------------------- visible oracle
#: Intent kinds the visible oracle tells apart, with the words that select them (first match wins).
VISIBLE_KINDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("under", ("under", "beneath", "below", "underside")),
    ("above", ("above", "overhead", "bird's-eye", "birds-eye", "bird's eye", "from the top", "top-down", "top down",
               "look down on", "look down at the top")),
    ("behind", ("behind", "back of", "rear of")),
    ("other_side", ("other side", "another side", "opposite side", "far side", "another viewpoint", "other viewpoint",
                    "different angle", "another angle", "new angle", "different side", "circle around", "walk around")),
    ("closer", ("closer", "up close", "close up", "close-up", "better view", "more closely", "inspect", "examine", "zoom")),
    ("find", ("find", "spot", "where is", "where's", "search", "locate", "look for", "track down", "need to see", "show me")),
)


def visible_intent_kind(intent: str) -> str:
    """The intent kind the visible oracle acts on: under, above, behind, other_side, closer, find or approach."""
    text = " " + re.sub(r"\s+", " ", intent.lower()) + " "
    for kind, words in VISIBLE_KINDS:
        if any(w in text for w in words):
            return kind
    return "approach"  # go to / head over to / take me to / bring the camera to ...


@dataclass
class VisibleTarget:
    """What one frame shows of the target: its pixels back-projected with their depth (world frame)."""

    pixels: int  # target pixels with a depth return
    centroid_uv: np.ndarray  # (2,) pixel centroid
    points: np.ndarray  # (N, 3) world points
    cut: tuple[bool, bool, bool, bool]  # the target touches the image's left, top, right, bottom border
    occluded: float  # fraction of the target's outline where a nearer surface borders it (something in front)
    instance_id: int = -1


@POLICIES.register("visible_oracle")
@dataclass
class VisibleOraclePolicyConfig(PolicyConfig):
    """Privileged grounded ceiling (privileged like ``oracle``, for evaluation only) that reads only the *current*
    frame: the pixels of the target instance in ``observation.seg`` (its id from ``observation.extras["target"]``)
    and their depth. No map, no goal pose, no target centre, no memory (behaviour in :class:`VisibleOraclePolicy`).
    Its benchmark row tells how much of a policy's gap is grounding (this policy has it perfectly) and how much
    is search (it only turns on the spot when the target is out of view)."""

    privileged: ClassVar[bool] = True  # reads privileged episode data; benchmark reports list it as a ceiling

    min_pixels: int = 4  # fewer target pixels with depth than this: not in view → search
    approach_m: float = 0.7  # camera to the nearest visible target point after an approach
    max_standoff_m: float = 1.05  # never farther than this horizontally when fitting a large target into view
    fill: float = 0.75  # a target's visible extent may take this fraction of the field of view
    orbit_radius_m: float = 1.0  # "other side" / "behind": distance kept from the target's estimated edge
    other_side_deg: float = 135.0  # "other side": go this far around the target (past its far side's edge)
    orbit_deg: float = 120.0  # "behind": step around the target by this much (always the same way)
    under_m: float = 0.8  # "under": horizontal distance kept to the target's near edge
    above_m: float = 0.9  # "above": height over the target's visible top
    max_height_m: float = 2.2  # never raise the camera above this (ceilings are ~2.5 m)
    find_standoff_m: float = 2.0  # "find": may stay this far when a large target needs it to fit into view
    find_fraction: float = 0.006  # "find": move toward a seen target until it would fill this much of the image
    occluded_frac: float = 0.25  # "find": a target whose outline is more occluded than this is approached fully
    find_min_step_m: float = 0.5  # ... but at least this far per step (until the approach stand-off)
    search_turn_deg: float = 75.0  # target not in view: yaw step (positive: to the left)
    search_pitch_deg: float = -25.0  # ... at this pitch (most objects lie below a 1.4–1.8 m camera)
    translation_noise_m: float = 0.03  # jitter of samples 1 … n−1 (sample 0 is exact)
    rotation_noise_deg: float = 2.0

    def __post_init__(self) -> None:
        vals = (self.approach_m, self.max_standoff_m, self.orbit_radius_m, self.under_m, self.above_m,
                self.max_height_m, self.find_standoff_m, self.find_fraction, self.occluded_frac, self.find_min_step_m,
                self.translation_noise_m, self.rotation_noise_deg)
        if self.min_pixels < 1 or min(vals) < 0 or not 0 < self.fill <= 1 or self.search_turn_deg == 0:
            raise ValueError(f"invalid VisibleOraclePolicyConfig: {self}")

    def build(self) -> VisibleOraclePolicy:
        return VisibleOraclePolicy(self)


class VisibleOraclePolicy:
    """Moves for the intent kind from what the current frame shows of the target. For evaluation only.

    The target's instance id comes from ``observation.extras["target"]["instance_id"]`` (or ``["id"]``, as the
    episode runner publishes it); nothing else of the target is read. Its pixels in ``seg`` with a depth return are
    back-projected to world points; the intent kind comes from the intent's words (:func:`visible_intent_kind`):

    * approach / closer: turn toward the target and move along the horizontal viewing ray to a stand-off
      (``approach_m`` from the nearest visible point, farther — up to ``max_standoff_m`` — when the visible extent
      would not fit in ``fill`` of the field of view; "closer" also at most about half the current distance), at
      a height a little above the target's visible top, looking at the centre of its visible extent (shifted
      toward an image border that cuts it off, since it continues there);
    * find: the same, but only as close as needed for the target to fill ``find_fraction`` of the image (at least
      ``find_min_step_m`` per step), and up to ``find_standoff_m`` away for a large target, unless more than
      ``occluded_frac`` of its outline borders something nearer (then it is approached like "approach");
    * under: down to about half the target's height, ``under_m`` from its near edge, looking at the region below
      its top; above: over the visible centre, ``above_m`` above its top, looking down (keeping the heading once
      over it);
    * other side: ``other_side_deg`` around the target's estimated centre; behind: ``orbit_deg`` around it (the
      same way every step, so repeated steps circle the target); both ``orbit_radius_m`` from its edge, and the
      other way round when the frame shows a surface (not the target) in front of the first spot;
    * target not in view (fewer than ``min_pixels`` pixels with depth): turn on the spot by ``search_turn_deg``
      at pitch ``search_pitch_deg`` (a memoryless policy cannot tell where it has looked, so it keeps turning the
      same way; stepping into free space while turning measured no better on lime-bench-v2).

    Moves are gravity-aligned (zero roll). Sample 0 is exact; the others are jittered by the config's noise.
    """

    name = "visible_oracle"

    def __init__(self, config: VisibleOraclePolicyConfig) -> None:
        self.config = config

    # ------------------------------------------------------------------------------ reading the frame
    @staticmethod
    def target_id(observation: Observation) -> int | None:
        """The target's instance id; ``None`` (with a warning) when the target dict names none."""
        tgt = observation.extras.get("target") if isinstance(observation.extras, dict) else None
        if not isinstance(tgt, dict):
            keys = sorted(observation.extras) if isinstance(observation.extras, dict) else "(extras is not a dict)"
            raise ValueError(
                "the visible_oracle policy needs observation.extras['target'] = {'instance_id': int} (the target's id "
                f"in observation.seg); extras has keys {keys}"
            )
        tid = tgt.get("instance_id", tgt.get("id"))
        if tid is None:
            warnings.warn("visible_oracle: extras['target'] has no 'instance_id' (or 'id'); the target can never be "
                          f"seen, so the policy only searches (target keys: {sorted(tgt)})", stacklevel=3)
            return None
        if isinstance(tid, bool) or not isinstance(tid, int | np.integer):
            raise ValueError(f"visible_oracle: extras['target']['instance_id'] must be an integer, got {tid!r}")
        return int(tid)

    @staticmethod
    def visible_target(observation: Observation, tid: int | None) -> VisibleTarget | None:
        """The target as the frame shows it, or None when no target pixel has depth."""
        seg = np.asarray(observation.seg)
        if not np.issubdtype(seg.dtype, np.integer):
            raise ValueError(f"visible_oracle: observation.seg must hold integer instance ids, got {seg.dtype}")
        if tid is None:
            return None
        depth = np.asarray(observation.depth, dtype=np.float64)
        mask = (seg == tid) & np.isfinite(depth) & (depth > 0)
        v, u = np.nonzero(mask)
        if len(u) == 0:
            return None
        K = observation.K
        z = depth[v, u]
        pc = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=1)
        T = np.asarray(observation.T_world_cam, dtype=np.float64)
        pw = pc @ T[:3, :3].T + T[:3, 3]
        H, W = seg.shape
        cut = (bool(u.min() == 0), bool(v.min() == 0), bool(u.max() == W - 1), bool(v.max() == H - 1))
        edges = occluders = 0
        shifts = ((np.s_[:, 1:], np.s_[:, :-1]), (np.s_[:, :-1], np.s_[:, 1:]), (np.s_[1:, :], np.s_[:-1, :]),
                  (np.s_[:-1, :], np.s_[1:, :]))
        for a, b in shifts:  # the 4-neighbours of every pixel
            e = mask[a] & ~mask[b]  # a target pixel whose neighbour is not the target
            edges += int(e.sum())
            nb = depth[b][e]
            occluders += int(((nb > 0) & np.isfinite(nb) & (nb < depth[a][e] - 0.05)).sum())
        return VisibleTarget(len(u), np.array([u.mean(), v.mean()]), pw, cut, occluders / max(edges, 1), tid)

    # ------------------------------------------------------------------------------------- moves
    @staticmethod
    def _look(eye: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Gravity-aligned pose at ``eye`` looking toward ``point`` (pitch clipped to ±80°)."""
        d = np.asarray(point, float) - eye
        yaw = float(np.arctan2(d[1], d[0]))
        pitch = float(np.clip(np.arctan2(d[2], np.hypot(d[0], d[1])), -_MAX_PITCH, _MAX_PITCH))
        return camera_pose(eye, yaw, pitch)

    def _fov_tan(self, observation: Observation) -> tuple[float, float]:
        i = observation.intrinsics
        K = observation.K
        return float(i.width / 2 / K[0, 0]), float(i.height / 2 / K[1, 1])

    def goal(self, observation: Observation, kind: str, tgt: VisibleTarget | None) -> tuple[np.ndarray, str]:
        """World goal pose (sample 0) and the move's name."""
        c = self.config
        T = np.asarray(observation.T_world_cam, dtype=np.float64)
        eye = T[:3, 3]
        if tgt is None or tgt.pixels < c.min_pixels:
            return self._search(observation), "search"
        P = tgt.points
        cen = np.median(P, axis=0)
        ztop, zlow = float(np.percentile(P[:, 2], 98)), float(np.percentile(P[:, 2], 2))
        ray = cen[:2] - eye[:2]
        dist_c = float(np.linalg.norm(ray))
        u = ray / dist_c if dist_c > 1e-6 else np.array([np.cos(yaw_pitch_of(T)[0]), np.sin(yaw_pitch_of(T)[0])])
        perp = np.array([-u[1], u[0]])
        rel = P[:, :2] - eye[:2]
        along, across = rel @ u, rel @ perp
        d_near = float(np.percentile(along, 3))
        width = float(np.percentile(across, 98) - np.percentile(across, 2))
        height = ztop - zlow
        # where to look: the visible centroid, moved toward a border that cuts the target (it extends beyond)
        lo_a, hi_a = float(np.percentile(across, 2)), float(np.percentile(across, 98))

        def toward(lo: float, hi: float, cut_lo: bool, cut_hi: bool) -> float:  # 3/4 of the way to a cut side
            return lo + (hi - lo) * (0.5 + 0.25 * (int(cut_hi) - int(cut_lo)))

        a_side = toward(lo_a, hi_a, tgt.cut[2], tgt.cut[0])  # image left = +perp
        aim = np.array([*(eye[:2] + u * float(np.median(along)) + perp * a_side), toward(zlow, ztop, tgt.cut[3], tgt.cut[1])])
        # the footprint's centre: behind the visible surface by about half its width (a square-ish footprint)
        half = min(0.5 * width, 0.8)
        centre_xy = eye[:2] + u * max(float(np.median(along)), d_near + half)
        tan_w, tan_h = self._fov_tan(observation)
        seg_px = float(np.asarray(observation.seg).size)
        if kind in ("approach", "find", "closer"):
            z = float(np.clip(ztop + 0.45, 0.8, 1.7))
            gap = max(0.0, z - ztop)
            s = float(np.sqrt(max(c.approach_m**2 - gap**2, 0.3**2)))
            fit = max(0.5 * width / (c.fill * tan_w), 0.5 * height / (c.fill * tan_h) - gap)
            far = c.find_standoff_m if kind == "find" and tgt.occluded < c.occluded_frac else c.max_standoff_m
            s = max(s, min(fit, far))
            if kind == "closer":  # end up at most ~half as far (3-D) from the target as now
                now = 0.45 * float(np.min(np.linalg.norm(P - eye, axis=1)))
                s = min(s, float(np.sqrt(max(now**2 - gap**2, 0.35**2))))
            fwd = d_near - s
            if kind == "find" and fwd > 0:  # seeing it is the goal: only as close as needed to see it well
                near = max(d_near, 1e-3)
                keep = near * min(1.0, np.sqrt(tgt.pixels / (c.find_fraction * seg_px)))
                keep = min(keep, near - c.find_min_step_m)  # never stall: what is seen may be occluded
                f_ = float(np.clip(near - keep, 0.0, fwd))
                z = float(eye[2] + (z - eye[2]) * f_ / fwd)
                fwd = f_
            new_eye = np.array([*(eye[:2] + u * fwd), z])
            return self._look(new_eye, aim), kind
        if kind == "under":
            z = float(np.clip(0.5 * ztop, 0.25, max(0.25, ztop - 0.2)))
            region = np.array([*centre_xy, zlow + 0.5 * (ztop - zlow)])
            new_eye = np.array([*(eye[:2] + u * (d_near - c.under_m)), z])
            return self._look(new_eye, region), kind
        if kind == "above":
            z = min(ztop + c.above_m, c.max_height_m)
            yaw_now = yaw_pitch_of(T)[0]
            # already over it: keep the heading (the bearing of a point straight below is ill-defined)
            h = u if np.linalg.norm(centre_xy - eye[:2]) > 0.6 else np.array([np.cos(yaw_now), np.sin(yaw_now)])
            new_eye = np.array([*(centre_xy - h * 0.3), z])
            return self._look(new_eye, np.array([*centre_xy, ztop])), kind
        # other side / behind: around the estimated centre, orbit_radius_m from its edge, at a viewing height
        r = half + c.orbit_radius_m
        back = (eye[:2] - centre_xy) / max(float(np.linalg.norm(eye[:2] - centre_xy)), 1e-6)
        a = np.deg2rad(c.other_side_deg if kind == "other_side" else c.orbit_deg)
        z = float(np.clip(eye[2], 1.2, 1.7))
        spots = []
        for sign in (1.0, -1.0):  # this way round first; the other way when the frame shows this spot blocked
            rot = np.array([[np.cos(sign * a), -np.sin(sign * a)], [np.sin(sign * a), np.cos(sign * a)]])
            spots.append(np.array([*(centre_xy + r * (rot @ back)), z]))
        new_eye = next((p for p in spots if not self._blocked(observation, p, tgt)), spots[0])
        return self._look(new_eye, np.array([*centre_xy, zlow + 0.5 * height])), kind

    @staticmethod
    def _blocked(observation: Observation, point: np.ndarray, tgt: VisibleTarget) -> bool:
        """The current frame shows a surface other than the target in front of ``point`` (a wall, furniture)."""
        from lime_sim.geometry.camera import project

        uv, zc = project(point[None], observation.K, observation.T_world_cam)
        H, W = observation.depth.shape
        if zc[0] <= 0 or not np.all(np.isfinite(uv)):
            return False  # behind the camera: nothing known
        u, v = int(np.rint(uv[0, 0])), int(np.rint(uv[0, 1]))
        if not (0 <= u < W and 0 <= v < H) or observation.seg[v, u] == tgt.instance_id:
            return False  # out of view, or hidden by the target itself: nothing known
        d = float(observation.depth[v, u])
        return bool(np.isfinite(d) and 0 < d < zc[0] + 0.3)

    def _search(self, observation: Observation) -> np.ndarray:
        c = self.config
        T = np.asarray(observation.T_world_cam, dtype=np.float64)
        _, pitch = yaw_pitch_of(T)
        dpitch = np.deg2rad(c.search_pitch_deg) - pitch
        return T @ gravity_aligned_move(T, 0.0, 0.0, 0.0, np.deg2rad(c.search_turn_deg), dpitch)

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        intent = check_request(observation, intent, n_samples, rng)
        t0 = time.perf_counter()
        c = self.config
        kind = visible_intent_kind(intent)
        tgt = self.visible_target(observation, self.target_id(observation))
        T_wc = np.asarray(observation.T_world_cam, dtype=np.float64)
        G, move = self.goal(observation, kind, tgt)
        goals = [G] + [_jitter(G, rng, c.translation_noise_m, np.deg2rad(c.rotation_noise_deg)) for _ in range(n_samples - 1)]
        T = np.stack([inv(T_wc) @ g for g in goals])
        return _timed(t0, T, info={"kind": kind, "move": move, "target_px": tgt.pixels if tgt else 0,
                                   "target_uv": tgt.centroid_uv.tolist() if tgt else None})
