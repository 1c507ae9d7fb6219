"""Comparing sample-selection strategies on the scanning task (plus the orbit and NBV anchors)."""

from __future__ import annotations

import json
import os

import numpy as np

from lime_sim.tasks.scan import coverage_png, scan_episode_config

#: Classical anchors: (row name, policy, strategy).
ANCHORS = {"orbit": ("orbit", "first"), "nbv": ("nbv", "first")}


def compare_run_config(strategies: list[str], objects: list[str], seeds: list[int], scene: str = "studio",
                       scene_seed: int = 0, policy: str = "lime", views: int = 12, samples: int = 8,
                       anchors: tuple[str, ...] = ("orbit", "nbv"), gif: bool = False, backend: str = "pybullet",
                       embodiment: str = "legged_arm"):
    """One RunConfig whose episodes are every (method, object, seed) scan."""
    from lime_sim.tasks.runs import RunConfig

    methods = [(s, policy, s) for s in strategies] + [(a, *ANCHORS[a]) for a in anchors]
    base = None
    overrides = []
    for name, pol, strat in methods:
        for obj in objects:
            for sd in seeds:
                cfg = scan_episode_config(scene, scene_seed, obj, pol, None, strat, views, samples, seed=sd, gif=gif,
                                          backend=backend, embodiment=embodiment)
                d = cfg.model_dump(mode="json")
                d["extras"] = {"method": name}
                if base is None:
                    base = cfg
                overrides.append({k: d[k] for k in ("start", "start_look_at", "policy", "strategy", "target",
                                                    "target_standoff_m", "run_seed", "extras")})
    if base is None:
        raise ValueError("compare needs at least one method, object and seed")
    return RunConfig(task="compare-scan", seed=0, episode=base, overrides=overrides)


def _ms(xs: list[float | None]) -> str:
    v = [x for x in xs if x is not None]
    if not v:
        return "–"
    return f"{np.mean(v):.2f} ± {np.std(v):.2f}" + (f" ({len(v)}/{len(xs)})" if len(v) < len(xs) else "")


def compare_report(run_dir: str) -> dict:
    """Table and plots of a finished comparison run folder; returns the rows."""
    import yaml

    from lime_sim.tasks.runs import RunConfig, read_episodes

    with open(os.path.join(run_dir, "config.yaml")) as f:
        data = yaml.safe_load(f)
    data.pop("type", None)
    rc = RunConfig.model_validate(data)
    recs = {r["episode_id"]: r for r in read_episodes(os.path.join(run_dir, "episodes.jsonl"))}
    groups: dict[str, list[dict]] = {}
    curves: dict[str, list[list[dict]]] = {}
    for i, ov in enumerate(rc.overrides):
        method = ov["extras"]["method"]
        r = recs.get(i)
        if r is None or r.get("status") != "ok":
            continue
        groups.setdefault(method, []).append(r)
        mp = os.path.join(run_dir, "episodes", f"ep_{i:05d}", "recon", "metrics.json")
        if os.path.exists(mp):
            with open(mp) as f:
                curves.setdefault(method, []).append(json.load(f)["curve"])
    rows = []
    for method, rs in groups.items():
        m = [r["metrics"] for r in rs]
        rows.append({
            "method": method, "episodes": len(rs),
            "coverage@2cm": _ms([x.get("coverage@2cm") for x in m]), "coverage@1cm": _ms([x.get("coverage@1cm") for x in m]),
            "fscore@2cm": _ms([x.get("fscore@2cm") for x in m]), "chamfer_mm": _ms([(x.get("chamfer_l1_m") or np.nan) * 1000 for x in m]),
            "views_to_80": _ms([x.get("views_to_80") for x in m]), "views_to_90": _ms([x.get("views_to_90") for x in m]),
            "path_to_80_m": _ms([x.get("path_to_80_m") for x in m]), "path_to_90_m": _ms([x.get("path_to_90_m") for x in m]),
            "camera_path_m": _ms([x.get("camera_path_m") for x in m]),
            "plan_failures": int(sum(x.get("plan_failures", 0) for x in m)),
        })
    pics = {}
    if curves:
        pics["coverage_vs_views"] = coverage_png(os.path.join(run_dir, "coverage_vs_views.png"), curves, "view")
        pics["coverage_vs_path"] = coverage_png(os.path.join(run_dir, "coverage_vs_path.png"), curves, "camera_path_m")
    cols = ["method", "episodes", "coverage@2cm", "coverage@1cm", "fscore@2cm", "chamfer_mm", "views_to_80", "views_to_90",
            "path_to_80_m", "path_to_90_m", "plan_failures"]
    md = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    md += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    text = "# Strategy comparison (scanning)\n\n" + "\n".join(md) + "\n\nmean ± std over objects × seeds; `views_to_80` counts views " \
        "(the start view is view 1) until coverage at 2 cm reaches 80 %; (k/n) = only k of n episodes got there.\n\n"
    text += "".join(f"![{k}]({os.path.basename(v)})\n\n" for k, v in pics.items())
    with open(os.path.join(run_dir, "compare.md"), "w") as f:
        f.write(text)
    with open(os.path.join(run_dir, "compare.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return {"rows": rows, "markdown": text, "pictures": pics}
