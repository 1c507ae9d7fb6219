"""Comparing sample-selection strategies on the scanning task (plus the orbit and NBV anchors).

The headline table compares every method at equal views (coverage at 2 cm after 6 and after the
scan's last view) and at equal path (coverage when the camera, or the base, had travelled the
shortest mean path any method needed for its whole scan), with the path each spent, how many of its
moves kept the stance (arm or body only), whether the method reads privileged ground truth, and a
paired test (Wilcoxon signed-rank over the same object × seed starts) against a reference method.
"""

from __future__ import annotations

import json
import os
from typing import TYPE_CHECKING

import numpy as np

from lime_sim.tasks.benchmark.evaluate import labels_of
from lime_sim.tasks.scan import coverage_png, scan_episode_config

if TYPE_CHECKING:
    from lime_sim.tasks.runs import RunConfig

#: Classical anchors: (row name, policy, strategy). ``orbit`` and ``nbv`` are privileged (they read the target's
#: true centre and size, and keep the given scan region); ``nbv_own`` runs the same volumetric gain on the robot's own
#: volume alone (over the region the comparison's ``region`` says).
ANCHORS = {"orbit": ("orbit", "first"), "nbv": ("nbv", "first"), "nbv_own": ("nbv_own", "first")}
#: views at which the headline table reads coverage (besides the scan's last view)
AT_VIEWS = (6,)
#: ``region`` of a comparison: the non-privileged methods' scan region, ``own`` (the robot's), ``given`` (the
#: target's box) or ``both`` (a row for each: ``<method>`` with its own region, ``<method> (given)`` beside it)
COMPARE_REGIONS = ("own", "given", "both")


def compare_run_config(strategies: list[str], objects: list[str], seeds: list[int], scene: str | list[str] = "studio",
                       scene_seed: int = 0, policy: str = "lime", views: int = 12, samples: int = 8,
                       anchors: tuple[str, ...] = ("orbit", "nbv"), gif: bool = False, backend: str = "pybullet",
                       embodiment: str = "legged_arm", max_path_m: float | None = None, path_of: str = "camera",
                       region: str = "own") -> RunConfig:
    """One RunConfig whose episodes are every (method, scene, object, seed) scan (each with the scan's own budget:
    ``views`` and, when given, ``max_path_m`` of ``path_of`` path). ``scene``: one scene, or several (each must hold
    every object; the paired test then pairs the same scene × object × seed starts). ``region``
    (:data:`COMPARE_REGIONS`): the scan region of the non-privileged methods; privileged ones keep the given box."""
    from lime_sim.tasks.runs import RunConfig
    from lime_sim.tasks.scan import policy_privileged

    if region not in COMPARE_REGIONS:
        raise ValueError(f"region must be one of {', '.join(COMPARE_REGIONS)}, got {region!r}")
    scenes = [scene] if isinstance(scene, str) else list(scene)
    rows = [(s, policy, s) for s in strategies] + [(a, *ANCHORS[a]) for a in anchors]
    methods = []
    for name, pol, strat in rows:
        if policy_privileged(pol):
            methods.append((name, pol, strat, "given"))
        elif region == "both":
            methods += [(name, pol, strat, "own"), (f"{name} (given)", pol, strat, "given")]
        else:
            methods.append((name, pol, strat, region))
    base = None
    overrides = []
    keys = ["start", "start_look_at", "policy", "strategy", "target", "target_standoff_m", "judge", "run_seed", "labels"]
    if len(scenes) > 1:
        keys.append("scene")
    for name, pol, strat, reg in methods:
        for sc in scenes:
            for obj in objects:
                for sd in seeds:
                    # an object without a free stance is a recorded failure of its episodes, not an abort
                    cfg = scan_episode_config(sc, scene_seed, obj, pol, None, strat, views, samples, seed=sd, gif=gif,
                                              backend=backend, embodiment=embodiment, no_stance="record",
                                              max_path_m=max_path_m, path_of=path_of, region=reg)
                    d = cfg.model_dump(mode="json")
                    d["labels"] = {"method": name, **({"scene": sc} if len(scenes) > 1 else {})}
                    if base is None:
                        base = cfg
                    overrides.append({k: d[k] for k in keys})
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


def coverage_at_view(curve: list[dict], view: int, key: str = "coverage@2cm") -> float:
    """Coverage after ``view`` views (a scan that stopped earlier keeps its last value)."""
    return float(curve[min(view, len(curve)) - 1][key])


def coverage_at_path(curve: list[dict], length: float, path: str = "camera_path_m", key: str = "coverage@2cm") -> float:
    """Coverage of the last view reached within ``length`` metres of path (a view whose move crossed it does not count)."""
    got = [p[key] for p in curve if p.get(path, 0.0) <= length + 1e-9]
    return float(got[-1]) if got else float(curve[0][key])


def _privileged(policy: str) -> bool:
    from lime_sim.tasks.scan import policy_privileged

    return policy_privileged(policy)


def paired_test(a: dict, b: dict) -> tuple[float | None, int, float | None]:
    """Wilcoxon signed-rank test of paired values ``a[k]`` vs ``b[k]`` over common keys: (mean a − b, pairs, p)."""
    keys = sorted(set(a) & set(b))
    if not keys:
        return None, 0, None
    d = np.array([a[k] - b[k] for k in keys], dtype=np.float64)
    p = None
    if len(d) >= 2 and np.any(np.abs(d) > 1e-12):
        from scipy.stats import wilcoxon

        p = float(wilcoxon(d, zero_method="zsplit").pvalue)
    return float(d.mean()), len(d), p


def _mstd(v: list[float]) -> str:
    return f"{np.mean(v):.3f} ± {np.std(v):.3f}" if v else "–"


def headline(methods: list[str], groups: dict, privileged: dict[str, bool], views: int, reference: str | None = None) -> dict:
    """The comparison at equal views and at equal camera / base path (module docstring); rows and markdown."""
    runs = {m: [(key, rec) for key, _, rec in groups.get(m, []) if rec.get("curve")] for m in methods}
    final = {m: [r["curve"][-1] for _, r in rs] for m, rs in runs.items()}
    lc = min((np.mean([p.get("camera_path_m", 0.0) for p in f]) for f in final.values() if f), default=0.0)
    lb = min((np.mean([p.get("base_path_m", 0.0) for p in f]) for f in final.values() if f), default=0.0)
    at = [v for v in AT_VIEWS if v < views] + [views]
    ref = reference if reference is not None and runs.get(reference) else None
    rows = []
    for m in methods:
        rs = runs[m]
        cov = {v: {k: coverage_at_view(r["curve"], v) for k, r in rs} for v in at}
        moves = [p.get("move") for _, r in rs for p in r["curve"][1:]]
        row = {"method": m, "privileged": privileged.get(m, False), "episodes": len(rs),
               **{f"cov@{v}v": _mstd(list(cov[v].values())) for v in at},
               "cov@cam/2": _mstd([coverage_at_path(r["curve"], lc / 2) for _, r in rs]),
               "cov@cam": _mstd([coverage_at_path(r["curve"], lc) for _, r in rs]),
               "cov@base/2": _mstd([coverage_at_path(r["curve"], lb / 2, "base_path_m") for _, r in rs]),
               "cov@base": _mstd([coverage_at_path(r["curve"], lb, "base_path_m") for _, r in rs]),
               "camera_m": _mstd([r["curve"][-1].get("camera_path_m", 0.0) for _, r in rs]),
               "base_m": _mstd([r["curve"][-1].get("base_path_m", 0.0) for _, r in rs]),
               "in_place": f"{sum(x in ('arm', 'body') for x in moves)}/{len(moves)}"}
        if ref is not None and m != ref:
            refcov = {k: coverage_at_view(r["curve"], views) for k, r in runs[ref]}
            dm, n, pv = paired_test(cov[views], refcov)
            row["vs_ref"] = "–" if dm is None else f"{dm:+.3f} (n={n}, p={'–' if pv is None else f'{pv:.3f}'})"
        else:
            row["vs_ref"] = "reference" if m == ref else "–"
        row["_cov"] = {v: cov[v] for v in at}
        rows.append(row)
    cols = ["method", "privileged", "episodes", *[f"cov@{v}v" for v in at], "cov@cam/2", "cov@cam", "cov@base/2", "cov@base",
            "camera_m", "base_m", "in_place", "vs_ref"]
    heads = ["method", "privileged", "n", *[f"{v} views" for v in at], f"camera ≤ {lc / 2:.1f} m", f"camera ≤ {lc:.1f} m",
             f"base ≤ {lb / 2:.1f} m", f"base ≤ {lb:.1f} m", "camera path m", "base path m", "in-place moves",
             f"Δ cov@{views} vs {ref or '–'} (paired)"]
    md = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    md += ["| " + " | ".join("yes" if (c == "privileged" and r[c]) else ("no" if c == "privileged" else str(r[c])) for c in cols)
           + " |" for r in rows]
    return {"rows": rows, "markdown": "\n".join(md), "equal_camera_path_m": float(lc), "equal_base_path_m": float(lb)}


def breakdown(methods: list[str], keyed: dict, views: int) -> str:
    """Coverage@2cm after ``views`` views by scene and by object (mean over the other factors; empty for one scene and
    one object)."""
    parts = []
    for idx, what in ((0, "scene"), (1, "object")):
        levels = sorted({k[idx] for m in methods for k, _, rec in keyed.get(m, []) if rec.get("curve")}, key=str)
        if len(levels) < 2:
            continue
        lines = [f"| method | {' | '.join(str(v) for v in levels)} |", "|---|" + "---|" * len(levels)]
        for m in methods:
            cells = []
            for v in levels:
                xs = [coverage_at_view(rec["curve"], views) for k, _, rec in keyed.get(m, []) if rec.get("curve") and k[idx] == v]
                cells.append(f"{np.mean(xs):.3f} (n={len(xs)})" if xs else "–")
            lines.append(f"| {m} | {' | '.join(cells)} |")
        parts.append(f"Coverage@2cm after {views} views by {what}:\n\n" + "\n".join(lines))
    return "\n\n".join(parts)


COLUMNS = ["method", "episodes", "errors", "coverage@2cm", "coverage@1cm", "fscore@2cm", "chamfer_mm", "views_to_80",
           "views_to_90", "path_to_80_m", "path_to_90_m", "cost_to_80", "cost_to_90", "plan_failures"]


def _collect_episodes(rc: RunConfig, recs: dict, run_dir: str) -> tuple[
        list[str], dict[str, list[tuple[dict, dict]]], dict[str, list[tuple[int, str]]], dict[str, list[list[dict]]],
        dict[str, list], dict[str, str]]:
    """Per method (in run order): the finished (record, recon metrics) pairs, the errors, the coverage curves, the
    pairs keyed by start (scene, target, seed) and the policy name."""
    methods: list[str] = []
    groups: dict[str, list[tuple[dict, dict]]] = {}
    errors: dict[str, list[tuple[int, str]]] = {}
    curves: dict[str, list[list[dict]]] = {}
    keyed: dict[str, list] = {}
    policy_of: dict[str, str] = {}
    for i, ov in enumerate(rc.overrides):
        method = labels_of(ov)["method"]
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
        keyed.setdefault(method, []).append(((ov.get("scene"), ov.get("target"), ov.get("run_seed")), r, recon))
        policy_of[method] = (ov.get("policy") or {}).get("name", "")
    return methods, groups, errors, curves, keyed, policy_of


def _details_row(method: str, rs: list[tuple[dict, dict]], region: str, errors: dict[str, list[tuple[int, str]]]) -> dict:
    """One method's row of the details table (mean ± std over its finished episodes)."""
    m = [r["metrics"] for r, _ in rs]

    def cost(level: int, rs: list[tuple[dict, dict]] = rs) -> list:  # the metric (newer runs) or the recon summary's cumulative cost
        return [r["metrics"].get(f"cost_to_{level}", (rec.get(f"to_{level}") or {}).get("cum_cost")) for r, rec in rs]

    chamfer = [x.get("chamfer_l1_m") for x in m]
    return {
        "method": method, "region": region, "episodes": len(rs),
        "errors": len(errors.get(method, [])),
        "coverage@2cm": _ms([x.get("coverage@2cm") for x in m]), "coverage@1cm": _ms([x.get("coverage@1cm") for x in m]),
        "fscore@2cm": _ms([x.get("fscore@2cm") for x in m]),
        "chamfer_mm": _ms([None if c is None else c * 1000 for c in chamfer]),
        "views_to_80": _ms([x.get("views_to_80") for x in m]), "views_to_90": _ms([x.get("views_to_90") for x in m]),
        "path_to_80_m": _ms([x.get("path_to_80_m") for x in m]), "path_to_90_m": _ms([x.get("path_to_90_m") for x in m]),
        "cost_to_80": _ms(cost(80)), "cost_to_90": _ms(cost(90)),
        "camera_path_m": _ms([x.get("camera_path_m") for x in m]),
        "plan_failures": int(sum(x.get("plan_failures", 0) for x in m)),
        "first_error": errors[method][0][1] if method in errors else None,
    }


def _compare_markdown(head: dict, by: str, views: int, methods: list[str], region_of: dict, rows: list[dict],
                      errors: dict[str, list[tuple[int, str]]], pics: dict) -> str:
    """compare.md: the headline, the breakdown, what the numbers mean, the details table, errors and plots."""
    md = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    md += ["| " + " | ".join(str(r[c]) for c in COLUMNS) + " |" for r in rows]
    text = "# Strategy comparison (scanning)\n\n" + head["markdown"] + "\n\n" + (by + "\n\n" if by else "") + \
        f"The scan's own budget: {views} views (the start view is view 1), no motion-cost limit. Coverage at 2 cm, " \
        "mean ± std over objects × seeds, after the given number of views and within the given camera / base path " \
        "(equal path = the shortest mean whole-scan path of any method, and half of it; the coverage of the last " \
        "view reached within it). In-place moves: views reached with the stance held (arm or body " \
        "only). Privileged: reads the target's true centre and size (`orbit`, `nbv`). Scan region (what a method " \
        "fuses, is measured inside, and whose unknown voxels `infogain` / `nbv_own` count): " + \
        ", ".join(f"`{m}` {region_of.get(m, 'given')}" for m in methods) + \
        " (own: the robot's own, seeded from its start view and grown from what it fused; given: the target's box " \
        "grown by a margin). The paired test is a " \
        "Wilcoxon signed-rank test over the same object × seed starts.\n\n## Details\n\n" + "\n".join(md) + \
        "\n\nmean ± std over objects × seeds of the episodes " \
        "that finished (`errors`: episodes that failed, not counted); `views_to_80` counts views (the start view is view 1) " \
        "until coverage at 2 cm reaches 80 %, `path_to_80_m` the camera path and `cost_to_80` the motion cost " \
        "(max(Δt/0.1 m, Δθ/10°) per move; recorded, not a limit of the scan) spent by then; (k/n) = only k of n " \
        "episodes got there.\n\n"
    if errors:
        text += "Errors (first per method):\n\n" + "".join(
            f"- {m}: {len(errors[m])} failed; episode {errors[m][0][0]}: {errors[m][0][1]}\n" for m in methods if m in errors) + "\n"
    text += "".join(f"![{k}]({os.path.basename(v)})\n\n" for k, v in pics.items())
    return text


def compare_report(run_dir: str) -> dict:
    """Table and plots of a finished comparison run folder; returns the rows.

    ``episodes`` counts the finished episodes of a method that ran to the end, ``errors`` those that
    failed (their first error is listed under the table); the numbers are over the former only.
    """
    from lime_sim.tasks.runs import load_run_config, read_episodes

    rc = load_run_config(run_dir)
    recs = {r["episode_id"]: r for r in read_episodes(os.path.join(run_dir, "episodes.jsonl"))}
    methods, groups, errors, curves, keyed, policy_of = _collect_episodes(rc, recs, run_dir)
    region_of = {labels_of(ov)["method"]: ((ov.get("judge") or {}).get("params") or {}).get("region", "given")
                 for ov in rc.overrides}
    rows = [_details_row(method, groups.get(method, []), region_of.get(method, "given"), errors) for method in methods]
    pics = {}
    if curves:
        pics["coverage_vs_views"] = coverage_png(os.path.join(run_dir, "coverage_vs_views.png"), curves, "view")
        pics["coverage_vs_path"] = coverage_png(os.path.join(run_dir, "coverage_vs_path.png"), curves, "camera_path_m")
        pics["coverage_vs_base_path"] = coverage_png(os.path.join(run_dir, "coverage_vs_base_path.png"), curves, "base_path_m")
    for ov in rc.overrides:
        policy_of.setdefault(labels_of(ov)["method"], (ov.get("policy") or {}).get("name", ""))
    views = int(rc.episode.stop.max_steps) + 1
    ref = next((m for m in ("novelty", *methods) if m in keyed), None)
    head = headline(methods, keyed, {m: _privileged(p) for m, p in policy_of.items()}, views, ref)
    for r, h in zip(rows, head["rows"], strict=True):
        r["privileged"] = h["privileged"]
        r["headline"] = {k: v for k, v in h.items() if not k.startswith("_")}
    by = breakdown(methods, keyed, views)
    text = _compare_markdown(head, by, views, methods, region_of, rows, errors, pics)
    with open(os.path.join(run_dir, "compare.md"), "w") as f:
        f.write(text)
    with open(os.path.join(run_dir, "compare.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return {"rows": rows, "markdown": text, "pictures": pics, "headline": head, "errors": sum(len(v) for v in errors.values()),
            "finished": sum(len(v) for v in groups.values())}
