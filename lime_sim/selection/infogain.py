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

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        nov = novelty_scores(T_world_samples, ctx.visited, self.s_t, self.s_theta)
        vol = ctx.extras.get(self.volume_key)
        if vol is None or getattr(vol, "camera", None) is None:
            order = sorted(range(len(T_world_samples)), key=lambda i: -nov[i])
            return [Choice(T_world_samples[i].copy(), i, f"no volume: novelty {nov[i]:.2f}" + ("" if k == 0 else f" (fallback #{k})"),
                           float(nov[i])) for k, i in enumerate(order)]
        g = self.gains(T_world_samples, vol)
        d = np.linalg.norm(T_world_samples[:, :3, 3] - np.asarray(ctx.T_world_cam)[:3, 3], axis=1)
        u = g * np.exp(-self.path_weight * d)
        # stable lexicographic order: utility first, then novelty, then sample order
        order = sorted(range(len(T_world_samples)), key=lambda i: (-u[i], -nov[i], i))
        return [Choice(T_world_samples[i].copy(), i, f"{self.gain} gain {int(g[i])} voxels at {d[i]:.2f} m, novelty {nov[i]:.2f}"
                       + ("" if k == 0 else f" (fallback #{k})"), float(u[i])) for k, i in enumerate(order)]


@STRATEGIES.register("infogain_near")
@dataclass
class InfoGainNear(InfoGain):
    """``infogain`` discounted by the distance to go (λ = 0.5 per metre of camera displacement)."""

    name: str = "infogain_near"
    path_weight: float = 0.5
