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
                # an object without a free stance is a recorded failure of its episodes, not an abort
                cfg = scan_episode_config(scene, scene_seed, obj, pol, None, strat, views, samples, seed=sd, gif=gif,
                                          backend=backend, embodiment=embodiment, no_stance="record")
                d = cfg.model_dump(mode="json")
                d["extras"] = {"method": name}
                if base is None:
                    base = cfg
                overrides.append({k: d[k] for k in ("start", "start_look_at", "policy", "strategy", "target",
                                                    "target_standoff_m", "judge", "run_seed", "extras")})
    if base is None:
        raise ValueError("compare needs at least one method, object and seed")
    return RunConfig(task="compare-scan", seed=0, episode=base, overrides=overrides)


def _ms(xs: list[float | None]) -> str:
    v = [x for x in xs if x is not None and np.isfinite(x)]
    if not v:
        return "–"
    return f"{np.mean(v):.2f} ± {np.std(v):.2f}" + (f" ({len(v)}/{len(xs)})" if len(v) < len(xs) else "")


def _first_line(err: str | None) -> str:
    """The error's message line (records keep ``Type: message`` followed by a short traceback)."""
    lines = (err or "").strip().splitlines()
    return lines[0] if lines else "unknown error"


COLUMNS = ["method", "episodes", "errors", "coverage@2cm", "coverage@1cm", "fscore@2cm", "chamfer_mm", "views_to_80",
           "views_to_90", "path_to_80_m", "path_to_90_m", "cost_to_80", "cost_to_90", "plan_failures"]


def compare_report(run_dir: str) -> dict:
    """Table and plots of a finished comparison run folder; returns the rows.

    ``episodes`` counts the finished episodes of a method that ran to the end, ``errors`` those that
    failed (their first error is listed under the table); the numbers are over the former only.
    """
    import yaml

    from lime_sim.tasks.runs import RunConfig, read_episodes

    with open(os.path.join(run_dir, "config.yaml")) as f:
        data = yaml.safe_load(f)
    data.pop("type", None)
    rc = RunConfig.model_validate(data)
    recs = {r["episode_id"]: r for r in read_episodes(os.path.join(run_dir, "episodes.jsonl"))}
    methods: list[str] = []
    groups: dict[str, list[tuple[dict, dict]]] = {}
    errors: dict[str, list[tuple[int, str]]] = {}
    curves: dict[str, list[list[dict]]] = {}
    for i, ov in enumerate(rc.overrides):
        method = ov["extras"]["method"]
        if method not in methods:
            methods.append(method)
        r = recs.get(i)
        if r is None:  # not finished (an interrupted run): neither a result nor an error
            continue
        if r.get("status") != "ok":
            errors.setdefault(method, []).append((i, _first_line(r.get("error"))))
            continue
        mp = os.path.join(run_dir, "episodes", f"ep_{i:05d}", "recon", "metrics.json")
        recon = {}
        if os.path.exists(mp):
            with open(mp) as f:
                recon = json.load(f)
            curves.setdefault(method, []).append(recon["curve"])
        groups.setdefault(method, []).append((r, recon))
    rows = []
    for method in methods:
        rs = groups.get(method, [])
        m = [r["metrics"] for r, _ in rs]

        def cost(level: int, rs=rs) -> list:  # the metric (newer runs) or the recon summary's cumulative cost
            return [r["metrics"].get(f"cost_to_{level}", (rec.get(f"to_{level}") or {}).get("cum_cost")) for r, rec in rs]

        chamfer = [x.get("chamfer_l1_m") for x in m]
        rows.append({
            "method": method, "episodes": len(rs), "errors": len(errors.get(method, [])),
            "coverage@2cm": _ms([x.get("coverage@2cm") for x in m]), "coverage@1cm": _ms([x.get("coverage@1cm") for x in m]),
            "fscore@2cm": _ms([x.get("fscore@2cm") for x in m]),
            "chamfer_mm": _ms([None if c is None else c * 1000 for c in chamfer]),
            "views_to_80": _ms([x.get("views_to_80") for x in m]), "views_to_90": _ms([x.get("views_to_90") for x in m]),
            "path_to_80_m": _ms([x.get("path_to_80_m") for x in m]), "path_to_90_m": _ms([x.get("path_to_90_m") for x in m]),
            "cost_to_80": _ms(cost(80)), "cost_to_90": _ms(cost(90)),
            "camera_path_m": _ms([x.get("camera_path_m") for x in m]),
            "plan_failures": int(sum(x.get("plan_failures", 0) for x in m)),
            "first_error": errors[method][0][1] if method in errors else None,
        })
    pics = {}
    if curves:
        pics["coverage_vs_views"] = coverage_png(os.path.join(run_dir, "coverage_vs_views.png"), curves, "view")
        pics["coverage_vs_path"] = coverage_png(os.path.join(run_dir, "coverage_vs_path.png"), curves, "camera_path_m")
    md = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    md += ["| " + " | ".join(str(r[c]) for c in COLUMNS) + " |" for r in rows]
    text = "# Strategy comparison (scanning)\n\n" + "\n".join(md) + "\n\nmean ± std over objects × seeds of the episodes " \
        "that finished (`errors`: episodes that failed, not counted); `views_to_80` counts views (the start view is view 1) " \
        "until coverage at 2 cm reaches 80 %, `path_to_80_m` the camera path and `cost_to_80` the motion cost " \
        "(max(Δt/0.1 m, Δθ/10°) per move, budget 60) spent by then; (k/n) = only k of n episodes got there.\n\n"
    if errors:
        text += "Errors (first per method):\n\n" + "".join(
            f"- {m}: {len(errors[m])} failed; episode {errors[m][0][0]}: {errors[m][0][1]}\n" for m in methods if m in errors) + "\n"
    text += "".join(f"![{k}]({os.path.basename(v)})\n\n" for k, v in pics.items())
    with open(os.path.join(run_dir, "compare.md"), "w") as f:
        f.write(text)
    with open(os.path.join(run_dir, "compare.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return {"rows": rows, "markdown": text, "pictures": pics, "errors": sum(len(v) for v in errors.values()),
            "finished": sum(len(v) for v in groups.values())}
