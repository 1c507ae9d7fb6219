"""Reconstruction metrics against a ground-truth mesh: coverage, accuracy, F-score at τ, Chamfer-L1."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree


def sample_surface(mesh, n: int = 30000, seed: int = 0, min_z: float | None = None) -> np.ndarray:
    """Area-uniform points on a trimesh surface (seeded); faces entirely below ``min_z`` are dropped
    (the bottom of an object standing on a support can never be seen)."""
    tri = np.asarray(mesh.triangles)
    areas = np.asarray(mesh.area_faces, dtype=np.float64)
    if min_z is not None:
        areas = np.where(tri[:, :, 2].max(axis=1) > min_z, areas, 0.0)
    if areas.sum() <= 0:
        raise ValueError("sample_surface: mesh has no area")
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(tri), size=n, p=areas / areas.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    a, b, c = tri[idx, 0], tri[idx, 1], tri[idx, 2]
    pts = a * (1 - s)[:, None] + b * (s * (1 - r2))[:, None] + c * (s * r2)[:, None]
    if min_z is not None:
        pts = pts[pts[:, 2] > min_z]
    return pts


@dataclass
class ReconMetrics:
    """Metrics at each τ (metres): coverage = completeness (GT points within τ of the reconstruction),
    accuracy = precision (reconstructed points within τ of GT), F-score; Chamfer-L1 in metres."""

    taus: list[float]
    coverage: list[float]
    accuracy: list[float]
    fscore: list[float]
    chamfer_l1: float
    n_points: int

    def to_dict(self) -> dict:
        d = asdict(self)
        for k, t in enumerate(self.taus):
            tag = f"{round(t * 100, 2):g}cm"
            d[f"coverage@{tag}"] = self.coverage[k]
            d[f"accuracy@{tag}"] = self.accuracy[k]
            d[f"fscore@{tag}"] = self.fscore[k]
        return d


def recon_metrics(rec_points: np.ndarray, gt_points: np.ndarray, taus: tuple[float, ...] = (0.01, 0.02)) -> ReconMetrics:
    """Compare reconstructed points with points sampled on the ground-truth surface."""
    gt = np.asarray(gt_points, dtype=np.float64).reshape(-1, 3)
    rec = np.asarray(rec_points, dtype=np.float64).reshape(-1, 3)
    if len(gt) == 0:
        raise ValueError("recon_metrics: no ground-truth points")
    if len(rec) == 0:
        return ReconMetrics(list(taus), [0.0] * len(taus), [0.0] * len(taus), [0.0] * len(taus), float("inf"), 0)
    d_gt, _ = cKDTree(rec).query(gt)  # completeness distances
    d_rec, _ = cKDTree(gt).query(rec)  # accuracy distances
    cov = [float((d_gt < t).mean()) for t in taus]
    acc = [float((d_rec < t).mean()) for t in taus]
    f = [2 * a * c / (a + c) if a + c > 0 else 0.0 for a, c in zip(acc, cov, strict=True)]
    return ReconMetrics(list(taus), cov, acc, f, float((d_gt.mean() + d_rec.mean()) / 2), len(rec))


def coverage_of(rec_points: np.ndarray, gt_points: np.ndarray, tau: float = 0.01) -> float:
    if len(rec_points) == 0:
        return 0.0
    d, _ = cKDTree(np.asarray(rec_points).reshape(-1, 3)).query(gt_points)
    return float((d < tau).mean())


def _convex_equations(vertices: np.ndarray) -> np.ndarray | None:
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(vertices).equations  # (F, 4): n·x + d ≤ 0 inside
    except (QhullError, ValueError):
        return None


def exterior_surface_points(meshes: list, n: int = 30000, seed: int = 0, min_z: float | None = None,
                            contact_tol: float = 0.002) -> np.ndarray:
    """Points on the *outer* surface of a union of meshes (an instance's parts).

    Assets are unions of overlapping parts (a sofa's boxes, the teddy's convex decomposition);
    faces buried inside another part can never be observed, so they are removed: a sample on
    component i is dropped when it lies inside a convex component j ≠ i or on its surface (within
    ``contact_tol``: parts of a convex decomposition touch along shared cut planes). Components that
    are not convex (volume differs from their hull's by > 2 %) are never used as containers.
    """
    import trimesh

    comps: list = []
    for m in meshes:
        parts = m.split(only_watertight=False) if len(m.faces) > 0 else []
        comps.extend(parts if len(parts) else [m])
    areas = np.array([c.area for c in comps])
    if areas.sum() <= 0:
        raise ValueError("exterior_surface_points: no surface")
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(int(n * 1.6), areas / areas.sum())
    hulls = []
    for c in comps:
        eq = None
        if c.is_watertight and c.volume > 0:
            hull = trimesh.convex.convex_hull(c)
            if abs(hull.volume - c.volume) <= 0.02 * hull.volume:
                eq = _convex_equations(np.asarray(c.vertices))
        hulls.append(eq)
    out = []
    for i, (c, k) in enumerate(zip(comps, counts, strict=True)):
        if k == 0:
            continue
        pts = sample_surface(c, int(k), seed=seed + i)
        keep = np.ones(len(pts), dtype=bool)
        for j, eq in enumerate(hulls):
            if j == i or eq is None:
                continue
            inside = np.all(pts @ eq[:, :3].T + eq[:, 3] < contact_tol, axis=1)
            keep &= ~inside
        out.append(pts[keep])
    P = np.concatenate(out) if out else np.zeros((0, 3))
    if min_z is not None:
        P = P[P[:, 2] > min_z]
    if len(P) > n:
        P = P[rng.choice(len(P), n, replace=False)]
    return P


def instance_gt_points(instance, n: int = 30000, seed: int = 0, floor_cut: float = 0.004) -> np.ndarray:
    """Observable ground-truth surface of a scene instance (parts' outer surface above its support)."""
    from lime_sim.world.scene import part_mesh

    meshes = []
    for p, T in instance.parts:
        m = part_mesh(p)
        m.apply_transform(T)
        meshes.append(m)
    return exterior_surface_points(meshes, n, seed, min_z=float(instance.aabb[0][2]) + floor_cut)
