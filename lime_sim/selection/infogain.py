"""``infogain``: LIME proposes, the volume chooses.

The policy's samples are ranked by the new surface each would show, predicted from the robot's own
fused volume: the :class:`~lime_sim.recon.volume.VisibilityVolume` (unknown / free / occupied voxels)
that the scanning task builds from the robot's depth frames so far and publishes as
``SelectionContext.extras["scan_volume"]``. For each sample, rays of the camera (the intrinsics of the
frames the volume fused) are cast through the volume from the sample's pose:

* ``gain="frontier"`` (default): the distinct unknown voxels at which rays first leave observed free
  space — where unseen surface can appear (rays stop at the first unknown or occupied voxel);
* ``gain="unknown"``: every unknown voxel a ray crosses before its first occupied voxel (the NBV
  count of Isler et al. 2016, the ``nbv`` baseline's score).

With ``path_weight`` λ > 0 the score is discounted by the distance to go, gain · exp(−λ · ‖Δt‖) with
Δt the straight-line camera displacement (the utility of Bircher et al. 2016); ``infogain_near``
is this strategy with λ = 0.5 per metre. Ties (and the case of no volume, e.g. outside the scanning task) fall back to the paper's novelty
order. It reads nothing the robot has not observed itself: no target centre, size, mesh or
segmentation — only the sample poses, the visited views and the volume fused from its own frames.
The volume's bounds are the scan region: with the scan task's ``region="own"`` (the default for every
non-privileged method) the robot's own region (:mod:`lime_sim.recon.region`: seeded from its start
view's depth, grown from the surface it fused); with ``region="given"`` the target's ground-truth box
grown by a margin, which tells the strategy where the object is and how big it is (kept for comparison
and for the privileged anchors).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from lime_sim.selection.strategies import STRATEGIES, Choice, SelectionContext, novelty_scores

if TYPE_CHECKING:
    from lime_sim.recon.volume import VisibilityVolume

GAINS = ("frontier", "unknown")
#: a candidate within this of a view already taken (position, viewing direction) is that view again: what it would
#: show has been fused, so with ``skip_taken`` it scores nothing. Without this a view's leftover gain (unknown voxels
#: its rays reach that its own frame could not resolve) kept ``infogain_sphere`` at the view it stood in: 8 of 11
#: moves of a crowded-room scan.
VISITED_M, VISITED_DEG = 0.05, 5.0


def already_taken(T_world_cands: np.ndarray, visited: list[np.ndarray]) -> np.ndarray:
    """Per candidate: within :data:`VISITED_M` and :data:`VISITED_DEG` (optical axes) of a visited view."""
    T = np.asarray(T_world_cands, dtype=np.float64)
    out = np.zeros(len(T), dtype=bool)
    cos_max = np.cos(np.deg2rad(VISITED_DEG))
    for V in visited:
        V = np.asarray(V, dtype=np.float64)
        near = np.linalg.norm(T[:, :3, 3] - V[:3, 3], axis=1) < VISITED_M
        same_dir = np.einsum("ij,j->i", T[:, :3, 2], V[:3, 2]) > cos_max
        out |= near & same_dir
    return out


@STRATEGIES.register("infogain")
@dataclass
class InfoGain:
    """The sample whose view would reveal the most unknown space of the robot's own volume (novelty breaks ties)."""

    #: the ``SelectionContext.extras`` it reads (only the scanning task publishes them; the benchmark's ablation
    #: of "every other strategy" leaves out strategies that need what its episodes do not publish)
    needs: ClassVar[tuple[str, ...]] = ("scan_volume",)
    name: str = "infogain"
    gain: str = "frontier"
    rays: tuple[int, int] = (64, 36)
    max_range_m: float = 4.0
    volume_key: str = "scan_volume"
    s_t: float = 0.5
    s_theta: float = float(np.pi / 4)
    path_weight: float = 0.0  # λ per metre of camera displacement (0: gain alone)
    #: a candidate at a view already taken (:func:`already_taken`) scores 0. On for ``infogain_sphere`` (studio val
    #: scans 0.948 against 0.922, 12 of 20 better, 1 worse; val rooms 0.798 against 0.782); off for ``infogain`` and
    #: ``infogain_near``, for which val said otherwise (``infogain_near``: studio 0.808 against 0.862, 5 better,
    #: 9 worse; val rooms 0.587 against 0.604)
    skip_taken: bool = False

    def __post_init__(self) -> None:
        if self.gain not in GAINS:
            raise ValueError(f"infogain: unknown gain {self.gain!r} (known: {', '.join(GAINS)})")
        self.rays = (int(self.rays[0]), int(self.rays[1]))
        if min(self.rays) < 1:
            raise ValueError(f"infogain: rays must be positive, got {self.rays}")
        if not (np.isfinite(self.path_weight) and self.path_weight >= 0):
            raise ValueError(f"infogain: path_weight must be ≥ 0, got {self.path_weight}")

    def gains(self, T_world_samples: np.ndarray, vol: VisibilityVolume) -> np.ndarray:
        """Predicted new-surface score of each sample (voxels)."""
        if vol.camera is None:
            raise ValueError("infogain: the volume has fused no frame yet (no camera to cast the rays of)")
        K, (W, H) = vol.camera
        fn = vol.frontier_gain if self.gain == "frontier" else vol.view_gain
        return np.array([fn(T, K, W, H, rays=self.rays, max_range=self.max_range_m) for T in T_world_samples], dtype=np.float64)

    def utility(self, T_world_cands: np.ndarray, g: np.ndarray, ctx: SelectionContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(camera displacement m, already taken, utility) of each candidate with gains ``g``: gain · exp(−λ · d), 0 for
        a view already taken when ``skip_taken``."""
        d = np.linalg.norm(np.asarray(T_world_cands)[:, :3, 3] - np.asarray(ctx.T_world_cam)[:3, 3], axis=1)
        taken = already_taken(T_world_cands, ctx.visited) if self.skip_taken else np.zeros(len(g), dtype=bool)
        return d, taken, np.where(taken, 0.0, g * np.exp(-self.path_weight * d))

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        nov = novelty_scores(T_world_samples, ctx.visited, self.s_t, self.s_theta)
        vol = ctx.extras.get(self.volume_key)
        if vol is None or getattr(vol, "camera", None) is None:
            order = sorted(range(len(T_world_samples)), key=lambda i: -nov[i])
            return [Choice(T_world_samples[i].copy(), i, f"no volume: novelty {nov[i]:.2f}" + ("" if k == 0 else f" (fallback #{k})"),
                           float(nov[i])) for k, i in enumerate(order)]
        g = self.gains(T_world_samples, vol)
        d, taken, u = self.utility(T_world_samples, g, ctx)
        # stable lexicographic order: utility first, then novelty, then sample order
        order = sorted(range(len(T_world_samples)), key=lambda i: (-u[i], -nov[i], i))
        return [Choice(T_world_samples[i].copy(), i, f"{self.gain} gain {int(g[i])} voxels at {d[i]:.2f} m, novelty {nov[i]:.2f}"
                       + (", a view already taken" if taken[i] else "") + ("" if k == 0 else f" (fallback #{k})"), float(u[i]))
                for k, i in enumerate(order)]


@STRATEGIES.register("infogain_near")
@dataclass
class InfoGainNear(InfoGain):
    """``infogain`` discounted by the distance to go (λ = 0.5 per metre of camera displacement)."""

    name: str = "infogain_near"
    path_weight: float = 0.5


@STRATEGIES.register("infogain_sphere")
@dataclass
class InfoGainSphere(InfoGainNear):
    """``infogain_near`` over LIME's samples **and** a view sphere round the surface the robot has seen.

    The sphere is ``nbv_own``'s: centred on the occupied voxels of the robot's own volume (the middle of the scan
    region before any), radius ``radius_factor`` × the region's largest side within [``min_radius_m``,
    ``max_radius_m``], ``azimuths`` × ``elevations_deg`` views looking at the centre (16 × 4). Every candidate, sample or
    sphere view, gets the same utility (gain · exp(−λ · distance)), so the volume chooses between what LIME proposes
    and what a classical next-best-view planner would try; LIME's samples win ties. In a crowded room LIME's few
    samples may all be out of reach, and the sphere gives the feasibility filter more to try. Reads what
    ``infogain`` reads: the sample poses, the visited views and the robot's own volume."""

    name: str = "infogain_sphere"
    skip_taken: bool = True
    #: 16 × 4 views, chosen on the val rooms and the studio val scans (``docs/results/scan-study-rooms-v12.md``)
    #: over 12 × (15°, 40°, 65°): the low ring sees under tables and the sides of chairs that the 15° ring sees from
    #: above, and more poses give the feasibility filter more to reach in a crowded room
    azimuths: int = 16
    elevations_deg: tuple[float, ...] = (5.0, 25.0, 45.0, 65.0)
    radius_factor: float = 1.6
    min_radius_m: float = 0.6
    max_radius_m: float = 1.2

    def sphere(self, vol: VisibilityVolume) -> np.ndarray:
        """(azimuths · elevations, 4, 4) camera poses round the seen surface, looking at its centre."""
        from lime_sim.geometry.se3 import look_at
        from lime_sim.recon.volume import OCCUPIED

        occ = np.argwhere(vol.state == OCCUPIED)
        lo, hi = np.asarray(vol.lo, dtype=np.float64), np.asarray(vol.hi, dtype=np.float64)
        c = lo + (occ.mean(axis=0) + 0.5) * vol.voxel if len(occ) else (lo + hi) / 2
        r = float(np.clip(self.radius_factor * float((hi - lo).max()), self.min_radius_m, self.max_radius_m))
        out = []
        for el in np.deg2rad(self.elevations_deg):
            for k in range(self.azimuths):
                a = 2 * np.pi * k / self.azimuths
                eye = c + np.array([r * np.cos(el) * np.cos(a), r * np.cos(el) * np.sin(a), r * np.sin(el)])
                out.append(look_at(eye, c))
        return np.stack(out)

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        vol = ctx.extras.get(self.volume_key)
        if vol is None or getattr(vol, "camera", None) is None:
            return super().rank(T_world_samples, ctx)
        S = np.asarray(T_world_samples, dtype=np.float64)
        V = self.sphere(vol)
        allT = np.concatenate([S, V])
        g = self.gains(allT, vol)
        d, taken, u = self.utility(allT, g, ctx)
        nov = np.concatenate([novelty_scores(S, ctx.visited, self.s_t, self.s_theta), np.zeros(len(V))])
        n = len(S)
        order = sorted(range(len(allT)), key=lambda i: (-u[i], i >= n, -nov[i], i))
        out = []
        for k, i in enumerate(order):
            what = f"sample {i}" if i < n else f"view-sphere pose {i - n}"
            out.append(Choice(allT[i].copy(), i if i < n else None, f"{what}: {self.gain} gain {int(g[i])} voxels at "
                              f"{d[i]:.2f} m" + (", a view already taken" if taken[i] else "")
                              + ("" if k == 0 else f" (fallback #{k})"), float(u[i])))
        return out
