"""The benchmark statistics table (like the paper's): pairs, examples, start→reference motion."""

from __future__ import annotations

import numpy as np

from lime_sim.geometry.se3 import geodesic_angle
from lime_sim.tasks.benchmark.generate import FAMILIES


def benchmark_stats(body: dict) -> list[dict]:
    rows = []
    for fam in (*FAMILIES, "all"):
        ex = [e for e in body["examples"] if fam == "all" or e["family"] == fam]
        if not ex:
            continue
        pairs: dict = {}
        for e in ex:
            pairs.setdefault(e["pair_id"], e)
        dt, dr = [], []
        for e in pairs.values():
            T0 = np.array(e["start"]["T_world_cam"])
            T1 = np.array(e["reference"]["T_world_cam"])
            dt.append(float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])))
            dr.append(float(np.rad2deg(geodesic_angle(T0[:3, :3], T1[:3, :3]))))
        rows.append({
            "family": fam, "pairs": len(pairs), "examples": len(ex),
            "scenes": len({e["scene"]["seed"] for e in ex}),
            "trans_median_m": float(np.median(dt)), "trans_p90_m": float(np.percentile(dt, 90)),
            "rot_median_deg": float(np.median(dr)), "rot_p90_deg": float(np.percentile(dr, 90)),
        })
    return rows


def stats_markdown(body: dict) -> str:
    rows = benchmark_stats(body)
    head = "| family | scenes | pairs | examples | Δt median (m) | Δt p90 (m) | Δθ median (°) | Δθ p90 (°) |\n|---|---|---|---|---|---|---|---|\n"
    lines = [
        f"| {r['family']} | {r['scenes']} | {r['pairs']} | {r['examples']} | {r['trans_median_m']:.2f} | {r['trans_p90_m']:.2f} | "
        f"{r['rot_median_deg']:.1f} | {r['rot_p90_deg']:.1f} |"
        for r in rows
    ]
    return head + "\n".join(lines) + f"\n\nbenchmark {body['version']}, sha256 {body['sha256'][:16]}…\n"
