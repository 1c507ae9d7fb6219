"""Classical, non-learned scanning baselines behind the policy interface (anchors for `compare`).

* ``orbit``: evenly spaced views on a circle around the target at a fixed distance and height;
  each proposal is the next view on the circle (then its neighbours as alternatives).
* ``nbv``: volumetric information gain (Isler et al. 2016 style): among candidate views on a view
  sphere around the target, propose those that would observe the most unknown voxels of the current
  visibility volume (``observation.extras["scan_volume"]``, a :class:`~lime_sim.recon.volume.VisibilityVolume`
  kept by the scanning task; without one, everything around the target counts as unknown), best first. The
  sphere's radius is ``radius_factor`` × the target's size, at least ``min_radius_m`` and at most ``max_radius_m``:
  for furniture (a 0.9 m chair) 2.2 × the size put the views 2 m out, outside a 2 m hallway and behind a
  bedroom's furniture, where no stance reaches them; objects up to 0.55 m keep 2.2 × their size.

* ``nbv_own``: the same volumetric gain on the same volume, but **not privileged**: it never reads
  ``observation.extras["target"]``. Its candidate sphere is centred on the occupied voxels of the robot's
  own volume (the surface it has seen so far) with a radius from the volume's extent (the scan region
  the task gives every method: the box it fuses and evaluates).

``orbit`` and ``nbv`` are privileged (they read the target's true centre and size from
``observation.extras["target"]``), like the oracle; their configs say so (``privileged = True``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from lime_sim.geometry.se3 import inv, look_at
from lime_sim.observation import Observation
from lime_sim.policy.base import POLICIES, PolicyConfig, Proposal, check_request


def _target_center(obs: Observation) -> tuple[np.ndarray, float]:
    tgt = obs.extras.get("target") if isinstance(obs.extras, dict) else None
    if not isinstance(tgt, dict) or "center" not in tgt:
        raise ValueError("scanning baselines need observation.extras['target'] = {'center': xyz, 'size': max side}")
    return np.asarray(tgt["center"], dtype=np.float64), float(tgt.get("size", 0.3))


def _ring_pose(center: np.ndarray, azimuth: float, radius: float, height: float) -> np.ndarray:
    eye = center + np.array([radius * np.cos(azimuth), radius * np.sin(azimuth), height])
    return look_at(eye, center)


@POLICIES.register("orbit")
@dataclass
class OrbitPolicyConfig(PolicyConfig):
    """Views every ``360/views`` degrees on a circle at ``radius_factor`` × the object size (≥ ``min_radius_m``)."""

    views: int = 12
    radius_factor: float = 2.2
    min_radius_m: float = 0.6
    elevation_deg: float = 35.0
    privileged: ClassVar[bool] = True  # reads the target's true centre and size

    def build(self) -> OrbitPolicy:
        if self.views < 3:
            raise ValueError("orbit needs at least 3 views")
        return OrbitPolicy(self)


class OrbitPolicy:
    name = "orbit"

    def __init__(self, config: OrbitPolicyConfig) -> None:
        self.config = config

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        check_request(observation, intent, n_samples, rng)
        t0 = time.perf_counter()
        c, size = _target_center(observation)
        cfg = self.config
        T = np.asarray(observation.T_world_cam)
        r = max(cfg.min_radius_m, cfg.radius_factor * size)
        h = r * np.tan(np.deg2rad(cfg.elevation_deg))
        a_now = float(np.arctan2(T[1, 3] - c[1], T[0, 3] - c[0]))
        step = 2 * np.pi / cfg.views
        # next view on the circle, then alternatives further along and the other way round
        offsets = [step * k for k in (1, 2, -1, 3, -2, 4, -3, 5)]
        goals = [_ring_pose(c, a_now + offsets[i % len(offsets)], r, h) for i in range(n_samples)]
        return Proposal(np.stack([inv(T) @ G for G in goals]), ms_total=(time.perf_counter() - t0) * 1e3)


@POLICIES.register("nbv")
@dataclass
class NBVPolicyConfig(PolicyConfig):
    """Candidates: ``azimuths`` × ``elevations`` views at ``radius_factor`` × size (clipped to ``min_radius_m`` …
    ``max_radius_m``); ranked by unknown voxels seen."""

    azimuths: int = 12
    elevations_deg: tuple[float, ...] = (15.0, 40.0, 65.0)
    radius_factor: float = 2.2
    min_radius_m: float = 0.6
    #: binds for targets larger than max_radius_m / radius_factor (0.55 m): furniture, not the study's small objects
    max_radius_m: float = 1.2
    privileged: ClassVar[bool] = True  # reads the target's true centre and size

    def radius(self, size: float) -> float:
        """The view sphere's radius for a target whose largest side is ``size`` metres."""
        return min(self.max_radius_m, max(self.min_radius_m, self.radius_factor * size))

    def build(self) -> NBVPolicy:
        if not 0 < self.min_radius_m <= self.max_radius_m:
            raise ValueError(f"nbv needs 0 < min_radius_m <= max_radius_m, got {self.min_radius_m} and {self.max_radius_m}")
        return NBVPolicy(self)


class NBVPolicy:
    name = "nbv"

    def __init__(self, config: NBVPolicyConfig) -> None:
        self.config = config

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        check_request(observation, intent, n_samples, rng)
        t0 = time.perf_counter()
        c, size = _target_center(observation)
        vol = observation.extras.get("scan_volume")
        if vol is None:
            # nothing observed yet (outside the scanning task): every voxel around the target is unknown
            from lime_sim.recon.volume import VisibilityVolume

            half = np.full(3, max(size, 0.1) / 2 + 0.05)
            vol = VisibilityVolume(c - half, c + half, voxel=max(0.01, size / 25))
        cfg = self.config
        r = cfg.radius(size)
        return _best_views(observation, vol, c, r, cfg.azimuths, cfg.elevations_deg, n_samples, rng, t0)


def _best_views(observation: Observation, vol: _ViewGains, c: np.ndarray, r: float, azimuths: int, elevations_deg: tuple[float, ...],
                n_samples: int, rng: np.random.Generator, t0: float) -> Proposal:
    """Candidates on a view sphere (radius ``r`` around ``c``), best volumetric gain first (nearest breaks ties)."""
    T = np.asarray(observation.T_world_cam)
    K = observation.intrinsics.K
    W, H = observation.intrinsics.width, observation.intrinsics.height
    cands = []
    for el in elevations_deg:
        for k in range(azimuths):
            a = 2 * np.pi * k / azimuths + float(rng.uniform(-0.05, 0.05))
            G = _ring_pose(c, a, r * np.cos(np.deg2rad(el)), r * np.sin(np.deg2rad(el)))
            gain = vol.view_gain(G, K, W, H)
            cands.append((gain, -float(np.linalg.norm(G[:3, 3] - T[:3, 3])), G))
    cands.sort(key=lambda x: (x[0], x[1]), reverse=True)
    goals = [g for _, _, g in cands[:n_samples]]
    while len(goals) < n_samples:
        goals.append(goals[-1])
    return Proposal(np.stack([inv(T) @ G for G in goals]), ms_total=(time.perf_counter() - t0) * 1e3,
                    info={"gains": [int(g) for g, _, _ in cands[:n_samples]]})


class _ViewGains(Protocol):
    """What :func:`_best_views` asks of a volume: the unknown voxels a camera at a pose would see."""

    def view_gain(self, T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int, /) -> int: ...


class _NoVolume:
    """Stands in for a volume before the robot has one: every view gains nothing, so the nearest come first."""

    def view_gain(self, *_: object) -> int:
        return 0


def _looked_at(observation: Observation) -> np.ndarray:
    """The world point on the optical axis at the median valid depth of the image centre (1 m without depth)."""
    T = np.asarray(observation.T_world_cam, dtype=np.float64)
    d = 1.0
    depth = observation.depth
    if depth is not None:
        h, w = depth.shape[:2]
        c = np.asarray(depth[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3], dtype=np.float64)
        c = c[np.isfinite(c) & (c > 0.05)]
        if c.size:
            d = float(np.clip(np.median(c), 0.3, 5.0))
    return T[:3, 3] + d * T[:3, 2]


@POLICIES.register("nbv_own")
@dataclass
class OwnNBVPolicyConfig(PolicyConfig):
    """``nbv`` without the privileged target: the view sphere is centred on the surface the robot has seen
    (occupied voxels of its own volume), radius ``radius_factor`` × the scan region's largest side."""

    azimuths: int = 12
    elevations_deg: tuple[float, ...] = (15.0, 40.0, 65.0)
    radius_factor: float = 1.6
    min_radius_m: float = 0.6

    def build(self) -> OwnNBVPolicy:
        return OwnNBVPolicy(self)


class OwnNBVPolicy:
    name = "nbv_own"

    def __init__(self, config: OwnNBVPolicyConfig) -> None:
        self.config = config

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        from lime_sim.recon.volume import OCCUPIED

        check_request(observation, intent, n_samples, rng)
        t0 = time.perf_counter()
        vol = observation.extras.get("scan_volume") if isinstance(observation.extras, dict) else None
        cfg = self.config
        if vol is None:  # nothing fused yet (or outside the scan task): circle what the camera looks at
            return _best_views(observation, _NoVolume(), _looked_at(observation), cfg.min_radius_m, cfg.azimuths,
                               cfg.elevations_deg, n_samples, rng, t0)
        occ = np.argwhere(vol.state == OCCUPIED)
        # the seen surface's centroid; before anything is seen, the middle of the scan region
        c = vol.lo + (occ.mean(axis=0) + 0.5) * vol.voxel if len(occ) else (vol.lo + vol.hi) / 2
        r = max(cfg.min_radius_m, cfg.radius_factor * float((vol.hi - vol.lo).max()))
        return _best_views(observation, vol, c, r, cfg.azimuths, cfg.elevations_deg, n_samples, rng, t0)
