"""Running the benchmark: every (policy, run, example) is one episode of the loop.

The protocol is the paper's renderer-only one: the free camera starts at the example's pose with its
intrinsics; each step the policy sees the current view and the intent, proposes ``n_samples`` motions,
the selection strategy (``mean`` by default, as in the paper) picks one, the renderer applies it
(``motion="teleport"``), and the loop repeats until the shared budget (cost ≤ 60) is spent, the step
cap is reached or the policy signals stop. An example succeeds if any eligible frame satisfies the
judge; CA-SR additionally needs every camera centre of the prefix up to the first success to keep
0.15 m from the scene point cloud.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from lime_sim.observation import Observation
from lime_sim.tasks.benchmark.generate import FAMILIES, load_benchmark
from lime_sim.tasks.benchmark.judges import (
    THRESHOLD_SWEEP,
    aabb_distance,
    adaptive_threshold,
    perspective_ok,
    visibility,
)
from lime_sim.tasks.components import JUDGES, EpisodeContext
from lime_sim.tasks.recorders import RECORDERS


@JUDGES.register("benchmark")
@dataclass
class BenchmarkJudge:
    """Ground-truth verdict of one benchmark example (see :mod:`lime_sim.tasks.benchmark.judges`)."""

    family: str = "target_approaching"
    kind: str = "approach"
    threshold: float = 1.0
    max_side: float = 0.5
    p10: float = 0.2
    p90: float = 2.0
    _sweep: list[bool] = field(default_factory=list)

    def _verdict(self, ctx: EpisodeContext, obs: Observation) -> dict:
        inst = ctx.target
        vis = visibility(inst, obs.seg, obs.depth, obs.intrinsics, obs.T_world_cam)
        d = aabb_distance(obs.T_world_cam[:3, 3], inst.aabb)
        out = {"visible_px": vis.visible_px, "recognisable": vis.recognisable, "distance_m": d}
        if self.family == "target_approaching":
            out["stage1"] = d < self.threshold
            out["success"] = bool(out["stage1"] and vis.recognisable)
        elif self.family == "exploration":
            out["success"] = bool(vis.recognisable)
        else:
            out["success"] = bool(perspective_ok(self.kind, inst, obs.T_world_cam, ctx.visited[0], vis, obs.intrinsics,
                                                 obs.seg, obs.depth))
        return out

    def reset(self, ctx: EpisodeContext, obs: Observation) -> dict:
        if ctx.target is None:
            raise ValueError("the benchmark judge needs the example's target (config.target)")
        self._sweep = [False] * len(THRESHOLD_SWEEP)
        return self._verdict(ctx, obs)

    def update(self, ctx: EpisodeContext, obs: Observation, step) -> dict:
        out = self._verdict(ctx, obs)
        if self.family == "target_approaching" and step.eligible:
            for i, (lo, hi) in enumerate(THRESHOLD_SWEEP):
                if out["distance_m"] < adaptive_threshold(self.max_side, self.p10, self.p90, lo, hi):
                    self._sweep[i] = True
        out["sweep_stage1"] = list(self._sweep)
        return out


@RECORDERS.register("bench_frames")
@dataclass
class BenchFrames:
    """Saves the start view and the first successful (or the final) view, for the qualitative figure."""

    width: int = 320

    def reset(self, ctx) -> None:
        import imageio.v2 as imageio

        os.makedirs(ctx.out_dir, exist_ok=True)
        self._saved = False
        imageio.imwrite(os.path.join(ctx.out_dir, "start.png"), _small(ctx.start_rgb, self.width))

    def on_step(self, ctx, step, obs, path_frames) -> None:
        import imageio.v2 as imageio

        if not self._saved:
            imageio.imwrite(os.path.join(ctx.out_dir, "final.png"), _small(obs.rgb, self.width))
            if step.success:
                self._saved = True

    def finish(self, ctx, result) -> dict:
        return {"start_png": os.path.join(ctx.out_dir, "start.png"), "final_png": os.path.join(ctx.out_dir, "final.png")}


def _small(rgb: np.ndarray, width: int) -> np.ndarray:
    w = rgb.shape[1]
    s = max(1, w // width)
    return np.ascontiguousarray(rgb[::s, ::s])


def policy_component(name: str, ckpt: str | None = None) -> dict:
    """A policy spec; ``lime@PATH`` selects a checkpoint, ``lime`` the shipped one."""
    if "@" in name:
        name, ckpt = name.split("@", 1)
    params = {"checkpoint": ckpt} if (name == "lime" and ckpt) else {}
    return {"name": name, "params": params}


def evaluate_run_config(policies: list[str], runs: int = 3, subset: str | None = "quick", path: str | None = None,
                        n_samples: int = 5, strategy: str = "mean", max_steps: int = 24, frames: bool = True,
                        variants: list[dict] | None = None, backend: str = "pybullet"):
    """The RunConfig of a benchmark evaluation: one episode per (method, run, example)."""
    from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig, StrategyConfig
    from lime_sim.tasks.runs import RunConfig

    body = load_benchmark(path, subset)
    p10, p90 = body["size_percentiles"]["p10"], body["size_percentiles"]["p90"]
    methods = [{"method": p, "policy": policy_component(p), "n_samples": n_samples, "strategy": strategy} for p in policies]
    methods += variants or []
    base = EpisodeConfig(
        task="evaluate", embodiment="free_camera", motion="teleport", scene="apartment", backend=backend,
        stop=StopConfig(max_steps=max_steps, budget=60.0, stop_on_success=False),
        strategy=StrategyConfig(name=strategy, feasibility=False, max_attempts=1),
        metrics=[Component(name="path"), Component(name="clearance")],
        recorders=[Component(name="steps")] + ([Component(name="bench_frames")] if frames else []),
        render_stride=0,
    )
    overrides = []
    for ex in body["examples"]:  # example-major: consecutive episodes share a scene (cached)
        K = ex["start"]["intrinsics"]
        for m in methods:
            for r in range(runs):
                overrides.append({
                    "scene_seed": ex["scene"]["seed"], "start_T_world_cam": ex["start"]["T_world_cam"],
                    "camera": {"width": K["width"], "height": K["height"], "f": K["fx"], "preview_width": 192},
                    "policy": m["policy"], "n_samples": m["n_samples"],
                    "strategy": {"name": m["strategy"], "feasibility": False, "max_attempts": 1},
                    "intent": {"name": "fixed", "params": {"text": ex["intent"]}},
                    "target": ex["target"]["name"],
                    "judge": {"name": "benchmark", "params": {
                        "family": ex["family"], "kind": ex["kind"], "threshold": ex["predicate"].get("threshold", 1.0),
                        "max_side": ex["target"]["max_side"], "p10": p10, "p90": p90}},
                    "extras": {"target": {"T_world_goal": ex["reference"]["T_world_cam"]}, "example": ex["id"],
                               "family": ex["family"], "method": m["method"], "run": r},
                    "run_seed": 1000 * r + 17,
                })
    return RunConfig(task="evaluate", seed=0, episode=base, overrides=overrides), body


# ------------------------------------------------------------------------------------------------ report
def _mean_std(xs: list[float]) -> str:
    if not xs:
        return "–"
    return f"{100 * np.mean(xs):.1f} ± {100 * np.std(xs):.1f}"


def evaluate_report(run_dir: str, ckpt_note: str = "") -> dict:
    """Tables (main, threshold sweep, efficiency, ablations), the qualitative figure, report.md."""
    import yaml

    from lime_sim.tasks.runs import RunConfig, read_episodes

    with open(os.path.join(run_dir, "config.yaml")) as f:
        data = yaml.safe_load(f)
    data.pop("type", None)
    rc = RunConfig.model_validate(data)
    recs = {r["episode_id"]: r for r in read_episodes(os.path.join(run_dir, "episodes.jsonl"))}
    with open(os.path.join(run_dir, "benchmark.json")) as f:
        meta = json.load(f)
    rows: dict[tuple[str, int], list[dict]] = {}
    for i, ov in enumerate(rc.overrides):
        r = recs.get(i)
        if r is None:
            continue
        ex = ov["extras"]
        rows.setdefault((ex["method"], ex["run"]), []).append({**r, "family": ex["family"], "example": ex["example"], "ep": i})
    methods = list(dict.fromkeys(m for m, _ in rows))
    fams = [*FAMILIES, "all"]
    table = {}
    for m in methods:
        runs = sorted(r for mm, r in rows if mm == m)
        per = {f: {"sr": [], "ca": []} for f in fams}
        eff = {f: [] for f in fams}
        ms_inf: list[float] = []
        sweep = []
        errors = 0
        for r in runs:
            eps = rows[(m, r)]
            errors += sum(e["status"] != "ok" for e in eps)
            for f in fams:
                sel = [e for e in eps if f == "all" or e["family"] == f]
                if not sel:
                    continue
                per[f]["sr"].append(np.mean([bool(e["success"]) for e in sel]))
                per[f]["ca"].append(np.mean([bool(e["ca_success"]) for e in sel]))
                eff[f] += [e["success_step"] for e in sel if e["success"] and e["success_step"]]
            ms_inf += [e["timing"].get("mean_policy_ms", 0.0) for e in eps if e["status"] == "ok"]
            ta = [e for e in eps if e["family"] == "target_approaching" and e["status"] == "ok"]
            if ta:
                sw = np.array([e["judge"]["final"].get("sweep_stage1", [False] * len(THRESHOLD_SWEEP)) for e in ta], dtype=float)
                sweep.append(sw.mean(axis=0))
        table[m] = {"runs": len(runs), "errors": errors,
                    **{f"SR_{f}": _mean_std(per[f]["sr"]) for f in fams}, **{f"CASR_{f}": _mean_std(per[f]["ca"]) for f in fams},
                    **{f"steps_{f}": (f"{np.mean(eff[f]):.2f}" if eff[f] else "–") for f in fams},
                    "ms_per_inference": float(np.median(ms_inf)) if ms_inf else None,
                    "sweep": (np.mean(sweep, axis=0).tolist() if sweep else None),
                    "_sr": {f: per[f]["sr"] for f in fams}, "_ca": {f: per[f]["ca"] for f in fams}}
    # ---- markdown
    L = [f"# Benchmark evaluation\n\nbenchmark **{meta['version']}** ({meta['subset']}, {meta['n_examples']} examples), "
         f"sha256 `{meta['sha256']}`. {ckpt_note}\n\nSR / CA-SR in %, mean ± std over runs. CA-SR: every camera centre "
         "up to the first success keeps 0.15 m from the scene point cloud.\n"]
    L.append("## Main table\n\n| method | runs | " + " | ".join(f"SR {f}" for f in fams) + " | " +
             " | ".join(f"CA-SR {f}" for f in fams) + " |\n|" + "---|" * (2 + 2 * len(fams)))
    for m, t in table.items():
        L.append(f"| {m} | {t['runs']} | " + " | ".join(t[f"SR_{f}"] for f in fams) + " | " + " | ".join(t[f"CASR_{f}"] for f in fams) + " |")
    L.append("\n## Efficiency\n\n| method | " + " | ".join(f"steps to success ({f})" for f in fams) + " | ms / inference |\n|" + "---|" * (2 + len(fams)))
    for m, t in table.items():
        ms = f"{t['ms_per_inference']:.1f}" if t["ms_per_inference"] is not None else "–"
        L.append(f"| {m} | " + " | ".join(t[f"steps_{f}"] for f in fams) + f" | {ms} |")
    pics = {}
    sweep_png = _sweep_png(os.path.join(run_dir, "threshold_sweep.png"), table)
    if sweep_png:
        pics["threshold sweep (stage-1 SR, target-approaching)"] = sweep_png
    qual = _qualitative_png(os.path.join(run_dir, "qualitative.png"), rc, recs, run_dir)
    if qual:
        pics["qualitative: start view and each method's first successful (or final) frame"] = qual
    for k, v in pics.items():
        L.append(f"\n## {k}\n\n![{k}]({os.path.basename(v)})\n")
    text = "\n".join(L) + "\n"
    with open(os.path.join(run_dir, "evaluate.md"), "w") as f:
        f.write(text)
    clean = {m: {k: v for k, v in t.items() if not k.startswith("_")} for m, t in table.items()}
    with open(os.path.join(run_dir, "evaluate.json"), "w") as f:
        json.dump(clean, f, indent=1)
    return {"table": table, "markdown": text}


def _sweep_png(path: str, table: dict) -> str | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    have = {m: t["sweep"] for m, t in table.items() if t.get("sweep")}
    if not have:
        return None
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=110)
    labels = [f"{a}/{b}" for a, b in THRESHOLD_SWEEP]
    for m, s in have.items():
        ax.plot(labels, 100 * np.array(s), marker="o", label=m)
    ax.set_xlabel("threshold at p10 / p90 target size [m]")
    ax.set_ylabel("stage-1 SR [%]")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _qualitative_png(path: str, rc, recs: dict, run_dir: str) -> str | None:
    import imageio.v2 as imageio
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(ov["extras"]["method"] for ov in rc.overrides))
    picks = []
    for fam in FAMILIES:
        for i, ov in enumerate(rc.overrides):
            ex = ov["extras"]
            if ex["family"] == fam and ex["run"] == 0 and i in recs:
                picks.append((fam, ex["example"], ov["intent"]["params"]["text"]))
                break
    if not picks:
        return None
    fig, axes = plt.subplots(len(picks), 1 + len(methods), figsize=(2.6 * (1 + len(methods)), 1.8 * len(picks)), dpi=110, squeeze=False)
    for row, (fam, exid, text) in enumerate(picks):
        for col in range(1 + len(methods)):
            axes[row, col].axis("off")
        for i, ov in enumerate(rc.overrides):
            ex = ov["extras"]
            if ex["example"] != exid or ex["run"] != 0:
                continue
            epd = os.path.join(run_dir, "episodes", f"ep_{i:05d}")
            if row is not None and os.path.exists(os.path.join(epd, "start.png")) and axes[row, 0].images == []:
                axes[row, 0].imshow(imageio.imread(os.path.join(epd, "start.png")))
                axes[row, 0].set_title(f"{fam}\n\"{text}\"", fontsize=6)
            col = 1 + methods.index(ex["method"])
            fp = os.path.join(epd, "final.png")
            if os.path.exists(fp):
                axes[row, col].imshow(imageio.imread(fp))
                ok = recs.get(i, {}).get("success")
                axes[row, col].set_title(f"{ex['method']}: {'success' if ok else 'fail'}", fontsize=7, color="green" if ok else "red")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
