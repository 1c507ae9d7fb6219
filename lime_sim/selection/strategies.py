"""Selection strategies (``mean``, ``mode_mean``, ``first``, ``random``, ``novelty``, ``medoid``) and the feasibility filter.

View distance (used by ``novelty``, ``medoid`` and the ``mean`` fallback order). Two camera poses
a, b are compared on *position and viewing direction together*::

    d(a, b) = sqrt( (‖t_a − t_b‖ / s_t)² + (∠(z_a, z_b) / s_θ)² )

with t the camera centre, z the optical axis (OpenCV +z; roll about it does not change what is
seen, so it is ignored), s_t = 0.5 m and s_θ = 45° by default: half a metre of displacement counts
as much as a 45° turn of the view. The ``novelty`` of a sample is its distance to the *nearest*
previously visited view (min over the history, the start view included); the paper's scanning rule
executes the sample with the largest novelty.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from lime_sim.geometry.se3 import mean_pose
from lime_sim.registry import Registry

if TYPE_CHECKING:
    from lime_sim.embodiment.base import Solution


@dataclass
class Choice:
    """One candidate target: the world pose, the sample it came from (None when synthesised, e.g. the mean) and why."""

    T_world_target: np.ndarray
    index: int | None
    reason: str
    score: float = 0.0
    solution: Any = None  # an embodiment Solution when the feasibility filter already solved it

    def to_dict(self) -> dict:
        return {"index": self.index, "reason": self.reason, "score": float(self.score)}


@dataclass
class SelectionContext:
    """What a strategy may look at besides the samples."""

    T_world_cam: np.ndarray
    visited: list[np.ndarray] = field(default_factory=list)  # world camera poses already seen (start included)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    #: what the episode's plug-ins published from the robot's own frames (``EpisodeContext.obs_extras``, e.g. the
    #: scan's ``scan_volume``); never the privileged target, which only policies' observation extras carry
    extras: dict = field(default_factory=dict)
    #: what the policy said about its own proposal (``Proposal.info``, e.g. LIME's target ``pointer``: where it
    #: believes the named target is in the current image, with its ``not_in_view`` probability)
    policy_info: dict = field(default_factory=dict)
    #: the robot's own depth image of the current view (metres along the optical axis, 0 = no return) and its
    #: camera intrinsics: what a strategy may turn into 3D (e.g. where LIME's pointer points); never segmentation
    depth: np.ndarray | None = None
    intrinsics: Any = None


class SelectionStrategy(Protocol):
    """Ranks a policy's samples (world poses) into the candidates the runner tries in order; a registered strategy is
    a class whose keyword fields are its parameters (``make_strategy(name, **params)``)."""

    name: str

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        """All candidates, best first."""
        ...


#: name → strategy class (:class:`SelectionStrategy`).
STRATEGIES: Registry[type[SelectionStrategy]] = Registry("selection strategy")


def view_distance(A: np.ndarray, B: np.ndarray, s_t: float = 0.5, s_theta: float = np.pi / 4) -> np.ndarray:
    """Pairwise view distance (module docstring) between poses A (n, 4, 4) and B (m, 4, 4) → (n, m)."""
    A = np.asarray(A, dtype=np.float64).reshape(-1, 4, 4)
    B = np.asarray(B, dtype=np.float64).reshape(-1, 4, 4)
    dt = np.linalg.norm(A[:, None, :3, 3] - B[None, :, :3, 3], axis=-1)
    cos = np.clip(np.einsum("ni,mi->nm", A[:, :3, 2], B[:, :3, 2]), -1.0, 1.0)
    return np.sqrt((dt / s_t) ** 2 + (np.arccos(cos) / s_theta) ** 2)


def novelty_scores(T_world_samples: np.ndarray, visited: list[np.ndarray], s_t: float = 0.5, s_theta: float = np.pi / 4) -> np.ndarray:
    """Distance of each sample to its nearest visited view (∞ when nothing was visited)."""
    if not visited:
        return np.full(len(T_world_samples), np.inf)
    return view_distance(T_world_samples, np.stack(visited), s_t, s_theta).min(axis=1)


def _order(scores: np.ndarray, descending: bool) -> list[int]:
    # stable: ties keep sample order
    key = -scores if descending else scores
    return [int(i) for i in np.argsort(key, kind="stable")]


@STRATEGIES.register("first")
@dataclass
class First:
    """Samples in the order the policy returned them."""

    name: str = "first"

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        return [Choice(T_world_samples[i].copy(), i, "first" if i == 0 else f"fallback #{i}", float(-i)) for i in range(len(T_world_samples))]


@STRATEGIES.register("random")
@dataclass
class RandomChoice:
    """A uniformly random order (from the episode's generator)."""

    name: str = "random"

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        perm = ctx.rng.permutation(len(T_world_samples))
        return [Choice(T_world_samples[i].copy(), int(i), "random" if k == 0 else f"random fallback #{k}", float(-k))
                for k, i in enumerate(perm)]


@STRATEGIES.register("mean")
@dataclass
class Mean:
    """The paper's benchmark default: mean translation with the chordal mean rotation (projected to SO(3)).

    Then, as fallbacks, the samples by increasing view distance to the mean. Opposite rotations
    average to a degenerate matrix; :func:`~lime_sim.geometry.se3.chordal_mean_rotation` still
    returns a valid rotation (deterministically), so the mean is always defined.
    """

    name: str = "mean"
    s_t: float = 0.5
    s_theta: float = float(np.pi / 4)

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        M = mean_pose(T_world_samples)
        d = view_distance(T_world_samples, M[None], self.s_t, self.s_theta)[:, 0]
        out = [Choice(M, None, f"mean of {len(T_world_samples)} samples", 0.0)]
        out += [Choice(T_world_samples[i].copy(), i, "fallback: sample nearest the mean", float(-d[i])) for i in _order(d, False)]
        return out


@STRATEGIES.register("medoid")
@dataclass
class Medoid:
    """The sample with the smallest summed view distance to the others (a mean that is a real sample)."""

    name: str = "medoid"
    s_t: float = 0.5
    s_theta: float = float(np.pi / 4)

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        s = view_distance(T_world_samples, T_world_samples, self.s_t, self.s_theta).sum(axis=1)
        return [Choice(T_world_samples[i].copy(), i, "medoid" if k == 0 else f"fallback #{k} by summed distance", float(-s[i]))
                for k, i in enumerate(_order(s, False))]


@STRATEGIES.register("mode_mean")
@dataclass
class ModeMean:
    """The mean of the largest group of samples that agree: the paper's ``mean`` when every sample lies within
    ``radius`` (view distance) of one of them, otherwise the mean of the densest sample's neighbourhood.

    Averaging a split proposal (some samples turning left, some right; some going round an object one way, some
    the other) gives a pose between the modes that none of them meant; this commits to the mode most samples
    share and still averages the flow noise within it. The densest sample has the most neighbours within
    ``radius`` (ties: the smaller summed distance to them, then the earlier sample). Fallbacks: the samples by
    increasing view distance to that mean.
    """

    name: str = "mode_mean"
    radius: float = 1.0  # view distance: 0.5 m of displacement or a 45° turn at the default scales
    s_t: float = 0.5
    s_theta: float = float(np.pi / 4)

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        dist = view_distance(T_world_samples, T_world_samples, self.s_t, self.s_theta)
        near = dist <= self.radius
        count = near.sum(axis=1)
        spread = np.where(near, dist, 0.0).sum(axis=1)
        best = min(range(len(dist)), key=lambda i: (-int(count[i]), float(spread[i]), i))
        group = np.flatnonzero(near[best])
        M = mean_pose(T_world_samples[group])
        d = view_distance(T_world_samples, M[None], self.s_t, self.s_theta)[:, 0]
        out = [Choice(M, None, f"mean of the {len(group)} of {len(T_world_samples)} samples that agree", float(len(group)))]
        out += [Choice(T_world_samples[i].copy(), i, "fallback: sample nearest the mode's mean", float(-d[i]))
                for i in _order(d, False)]
        return out


@STRATEGIES.register("novelty")
@dataclass
class Novelty:
    """The paper's scanning rule: the sample farthest (view distance) from every visited view."""

    name: str = "novelty"
    s_t: float = 0.5
    s_theta: float = float(np.pi / 4)

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        nov = novelty_scores(T_world_samples, ctx.visited, self.s_t, self.s_theta)
        return [Choice(T_world_samples[i].copy(), i, f"novelty {nov[i]:.2f}" + ("" if k == 0 else f" (fallback #{k})"), float(nov[i]))
                for k, i in enumerate(_order(nov, True))]


class Feasible:
    """Drops candidates the embodiment cannot reach or that collide, before the inner order is used.

    ``solve(T_world_target) -> Solution`` (the embodiment's whole-body solver). Survivors keep the
    inner strategy's order and carry their solution. When none survives, the ``fallback`` decides:
    ``'nearest'`` (default) keeps the inner order with the solver's nearest reachable, collision-free
    poses (the runner records them as clipped); ``'stay'`` returns no candidate (the robot stays).
    ``'then_nearest'``: the survivors, then those nearest reachable poses as further candidates — when every
    feasible sample fails to plan (a base goal behind another robot), the robot still tries to move instead of
    staying (scans use it).

    ``limit``: stop solving once this many candidates are feasible (the runner tries at most its
    ``max_attempts`` of them; the solver is deterministic, so the candidates tried are the same as with
    every sample solved, at a fraction of the solves).
    """

    def __init__(self, inner: SelectionStrategy, solve: Callable[[np.ndarray], Solution], fallback: str = "nearest",
                 limit: int | None = None) -> None:
        if fallback not in ("nearest", "stay", "then_nearest"):
            raise ValueError(f"unknown feasibility fallback {fallback!r} (known: 'nearest', 'stay', 'then_nearest')")
        if limit is not None and limit < 1:
            raise ValueError(f"Feasible: limit must be ≥ 1 or None, got {limit}")
        self.limit = limit
        self.inner, self.solve, self.fallback = inner, solve, fallback
        self.name = f"feasible({inner.name})"
        self.last_solve_ms = 0.0  # wall time of the solves of the last ``rank``

    def iter_rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> Iterator[Choice]:
        """The candidates in the inner order, solved one at a time as they are asked for: a runner that plans the
        first feasible candidate and stops pays for the solves up to it, not for ``limit`` feasible ones
        (``last_solve_ms`` grows as the iteration goes on). :meth:`rank` is this iteration run to its end."""
        import time

        ranked = self.inner.rank(T_world_samples, ctx)
        n_ok, clipped = 0, []
        self.last_solve_ms = 0.0
        for c in ranked:
            t0 = time.perf_counter()
            c.solution = self.solve(c.T_world_target)
            self.last_solve_ms += (time.perf_counter() - t0) * 1e3
            if c.solution.reachable and c.solution.collision_free:
                c.reason += " [feasible]"
                n_ok += 1
                yield c
                if self.limit is not None and n_ok >= self.limit:
                    return
            elif c.solution.collision_free:
                clipped.append(c)
        if self.fallback == "stay" or (n_ok and self.fallback == "nearest"):
            return
        for c in clipped:
            c.reason += " [feasible samples failed: nearest reachable pose]" if n_ok else \
                " [no feasible sample: nearest reachable pose]"
            yield c

    def rank(self, T_world_samples: np.ndarray, ctx: SelectionContext) -> list[Choice]:
        """Every candidate :meth:`iter_rank` gives, solved up front."""
        return list(self.iter_rank(T_world_samples, ctx))


def make_strategy(name: str, feasibility: bool = False, solve: Callable[[np.ndarray], Solution] | None = None, fallback: str = "nearest",
                  limit: int | None = None, **params: Any) -> SelectionStrategy:
    """Build a registered strategy; with ``feasibility`` wrap it in :class:`Feasible` (needs ``solve``; ``limit``: the
    feasible candidates wanted, see :class:`Feasible`)."""
    strat = STRATEGIES.get(name)(**params)
    if feasibility:
        if solve is None:
            raise ValueError("make_strategy(feasibility=True) needs the embodiment's solve function")
        return Feasible(strat, solve, fallback, limit)
    return strat
