"""Running the benchmark: every (policy, run, example) is one episode of the loop.

The protocol is the paper's renderer-only one: the free camera starts at the example's pose with its
intrinsics; each step the policy sees the current view and the intent, proposes ``n_samples`` motions,
the selection strategy picks one (the paper's ``mean`` for every policy but ``lime``, which by default looks around
before it searches, :data:`BENCH_LIME_STRATEGY`), the renderer applies it
(``motion="teleport"``), and the loop repeats until the shared budget (cost ≤ 60) is spent, the step
cap is reached or the policy signals stop. An example succeeds if any eligible frame satisfies the
judge; CA-SR additionally needs every camera centre of the prefix up to the first success to keep
0.15 m from the scene point cloud.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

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
from lime_sim.tasks.recorders import RECORDERS, out_dir_of

if TYPE_CHECKING:
    from collections.abc import Callable

    from lime_sim.tasks.records import EpisodeResult, StepRecord
    from lime_sim.tasks.runs import RunConfig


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
        if inst is None:
            raise ValueError("the benchmark judge needs the example's target (config.target)")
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

    def update(self, ctx: EpisodeContext, obs: Observation, step: StepRecord) -> dict:
        out = self._verdict(ctx, obs)
        if self.family == "target_approaching" and step.eligible:
            for i, (lo, hi) in enumerate(THRESHOLD_SWEEP):
                if out["distance_m"] < adaptive_threshold(self.max_side, self.p10, self.p90, lo, hi):
                    self._sweep[i] = True
        out["sweep_stage1"] = list(self._sweep)
        return out


@JUDGES.register("benchmark_vlm")
@dataclass
class BenchmarkVLMJudge(BenchmarkJudge):
    """The ground-truth benchmark judge plus the optional VLM judge (:mod:`lime_sim.tasks.benchmark.vlm_judge`).

    ``success`` stays the ground truth. Every eligible frame is also sent to the VLM until its first
    ``success`` verdict (an example succeeds if any eligible frame does, so later frames cannot change
    it); the running VLM result is under ``vlm``: ``success`` (any frame so far), ``first_step``,
    ``calls``, ``undecided`` (frames without a valid verdict: never a success) and the last verdict.
    The API key comes from ``OPENAI_API_KEY`` (never stored in the run's config).
    """

    base_url: str = "http://localhost:8000/v1"
    model: str = "qwen3-vl"
    retries: int = 2
    timeout_s: float = 60.0
    temperature: float = 0.0
    backoff_s: float = 0.5
    send_start: bool = True  # also send the start view (exploration, perspective-shift)
    _vlm: dict = field(default_factory=dict)

    def reset(self, ctx: EpisodeContext, obs: Observation) -> dict:
        from lime_sim.language.vlm import VLMConfig
        from lime_sim.tasks.benchmark.vlm_judge import VLMJudge

        self._client = VLMJudge(VLMConfig(base_url=self.base_url, model=self.model, retries=self.retries,
                                          timeout_s=self.timeout_s, temperature=self.temperature,
                                          backoff_s=self.backoff_s))
        self._vlm = {"success": False, "first_step": None, "calls": 0, "undecided": 0, "verdict": None, "reason": ""}
        return super().reset(ctx, obs)

    def update(self, ctx: EpisodeContext, obs: Observation, step: StepRecord) -> dict:
        out = super().update(ctx, obs, step)
        v = self._vlm
        if step.eligible and not v["success"]:
            start = ctx.start_rgb if (self.send_start and self.family != "target_approaching") else None
            verdict = self._client.judge(obs.rgb, step.intent, self.family, start)
            v["calls"] += 1
            v["undecided"] += verdict.status == "undecided"
            v["verdict"], v["reason"] = verdict.status, verdict.reason
            if verdict.success:
                v["success"], v["first_step"] = True, int(step.step)
        out["vlm"] = dict(v)
        return out


@RECORDERS.register("bench_frames")
@dataclass
class BenchFrames:
    """Saves the start view and the first successful (or the final) view, for the qualitative figure."""

    width: int = 320

    def reset(self, ctx: EpisodeContext) -> None:
        import imageio.v2 as imageio

        out_dir = out_dir_of(ctx)
        os.makedirs(out_dir, exist_ok=True)
        self._saved = False
        assert ctx.start_rgb is not None, "the start view is observed before the recorders are reset"
        imageio.imwrite(os.path.join(out_dir, "start.png"), _small(ctx.start_rgb, self.width))

    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None:
        import imageio.v2 as imageio

        if not self._saved:
            imageio.imwrite(os.path.join(out_dir_of(ctx), "final.png"), _small(obs.rgb, self.width))
            if step.success:
                self._saved = True

    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]:
        out_dir = out_dir_of(ctx)
        return {"start_png": os.path.join(out_dir, "start.png"), "final_png": os.path.join(out_dir, "final.png")}


def _small(rgb: np.ndarray, width: int) -> np.ndarray:
    w = rgb.shape[1]
    s = max(1, w // width)
    return np.ascontiguousarray(rgb[::s, ::s])


class EvaluateError(ValueError):
    """A bad evaluation request (unknown policy, unloadable checkpoint, unknown subset, ...): a usage error."""


SUBSETS = ("quick", "full")
ABLATION_SAMPLES = (1, 5, 10)
#: Folder name of the "w/o gain" checkpoint next to the shipped one (``lime-sim train --no-gain --out ...``).
NOGAIN_DIRNAME = "lime-small-nogain"


def default_nogain_checkpoint() -> str:
    """Where ``--ablations`` looks for the w/o-gain checkpoint when ``--nogain-ckpt`` is not given."""
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    return str(DEFAULT_CHECKPOINT.parent / NOGAIN_DIRNAME)


def policy_component(name: str, ckpt: str | None = None) -> dict:
    """A policy spec; ``lime@PATH`` selects a checkpoint, ``lime`` the shipped one; ``remote@HOST:PORT`` a served policy."""
    from lime_sim.policy.base import parse_policy_spec

    name, params = parse_policy_spec(name)
    if name == "lime" and ckpt and "checkpoint" not in params:
        params = {"checkpoint": ckpt}
    return {"name": name, "params": params}


def check_checkpoint(path: str | None, what: str = "lime") -> dict:
    """Load the checkpoint (``None``: the shipped one) as the policy would and check its weights are finite; its
    config.json, or :class:`EvaluateError`."""
    from lime_sim.policy.checkpoint import CheckpointError, verify_checkpoint
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    d = path or str(DEFAULT_CHECKPOINT)
    if path is None and not (DEFAULT_CHECKPOINT / "config.json").is_file():
        raise EvaluateError(f"{what}: no shipped checkpoint at {d}; train one (`lime-sim train`) and pass lime@DIR")
    try:
        return verify_checkpoint(d)  # loads as the policy would, and every weight finite
    except (CheckpointError, OSError) as e:
        raise EvaluateError(f"{what}: {d} is not a loadable LIME checkpoint folder: {e}") from None


def validate_policies(policies: list[str]) -> None:
    """Every name registered (with did-you-mean), no duplicates, every ``lime`` checkpoint loadable."""
    from lime_sim.policy.base import POLICIES
    from lime_sim.registry import RegistryError

    if not policies:
        raise EvaluateError("--policies is empty")
    dup = sorted({p for p in policies if policies.count(p) > 1})
    if dup:
        raise EvaluateError(f"--policies lists {', '.join(dup)} more than once")
    for p in policies:
        name, _, ckpt = p.partition("@")
        try:
            POLICIES.get(p)  # the name, and an @ARG only where the policy takes one (lime, remote)
        except RegistryError as e:
            raise EvaluateError(f"--policies {p}: {e}") from None
        if name == "lime":
            check_checkpoint(ckpt or None, f"--policies {p}")


def check_subset(subset: str | None) -> None:
    if subset not in (None, *SUBSETS):
        raise EvaluateError(f"unknown subset {subset!r} (known: {', '.join(SUBSETS)})")


#: the selection strategy of ``lime`` on the benchmark unless ``--strategy`` names one (chosen on lime-bench-v2-val,
#: ``docs/results/leave-the-room-v12.md``): look around before searching, then walk out toward the frontier of what
#: the camera's own depth has shown; every other policy gets the paper's ``mean``
BENCH_LIME_STRATEGY = "sweep_then_frontier"
BENCH_STRATEGY = "mean"


def default_strategy(policy: str) -> str:
    """The benchmark's strategy for a ``--policies`` entry when ``--strategy`` is not given."""
    return BENCH_LIME_STRATEGY if policy.partition("@")[0] == "lime" else BENCH_STRATEGY


def check_strategy(strategy: str) -> None:
    from lime_sim.registry import RegistryError
    from lime_sim.selection.strategies import STRATEGIES

    try:
        STRATEGIES.get(strategy)
    except RegistryError as e:
        raise EvaluateError(f"--strategy: {e}") from None


def ablation_variants(policies: list[str], samples: int, strategy: str | None, nogain: str | None = None,
                      nogain_only: bool = False) -> list[dict]:
    """The ablation methods of the first ``lime`` entry: flow samples 1 / 5 / 10 (other than ``samples``), every
    other selection strategy, and the w/o-gain checkpoint ``nogain`` when given (only that with ``nogain_only``)."""
    from lime_sim.selection.strategies import STRATEGIES

    lime = next((p for p in policies if p.partition("@")[0] == "lime"), None)
    strategy = strategy or default_strategy(lime or "lime")
    out: list[dict] = []
    if lime is not None and not nogain_only:
        for n in ABLATION_SAMPLES:
            if n != samples:
                out.append({"method": f"{lime} (n={n})", "policy": policy_component(lime), "n_samples": n,
                            "strategy": strategy, "group": "ablation", "setting": f"flow samples {n}"})
        for s in STRATEGIES.names():
            # strategies that read what a task publishes (``needs``, e.g. the scan's volume) have nothing to read here
            if s != strategy and not getattr(STRATEGIES.get(s), "needs", ()):
                out.append({"method": f"{lime} ({s})", "policy": policy_component(lime), "n_samples": samples,
                            "strategy": s, "group": "ablation", "setting": f"selection {s}"})
    if nogain:
        out.append({"method": "lime w/o gain", "policy": policy_component("lime", nogain), "n_samples": samples,
                    "strategy": strategy, "group": "ablation", "setting": "trained without the gain loss"})
    return out


def is_privileged(policy: dict) -> bool:
    """Whether a policy spec names a policy that reads privileged episode data (``oracle``, ``visible_oracle``)."""
    from lime_sim.policy.base import POLICIES
    from lime_sim.registry import RegistryError

    try:
        return bool(getattr(POLICIES.get(policy.get("name", "")), "privileged", False))
    except RegistryError:
        return False


def checkpoint_info(policy: dict) -> dict | None:
    """Path, recorded weights sha256 and provenance of a ``lime`` policy spec's checkpoint; None for other policies."""
    if policy.get("name") != "lime":
        return None
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    path = (policy.get("params") or {}).get("checkpoint") or str(DEFAULT_CHECKPOINT)
    default = not (policy.get("params") or {}).get("checkpoint")
    # the shipped default is named by its place in the package, not by this machine's install path
    info: dict = {"path": "lime_sim/checkpoints/" + DEFAULT_CHECKPOINT.name if default else str(path), "default": default}
    try:
        with open(os.path.join(path, "config.json")) as f:
            meta = json.load(f)
    except (OSError, ValueError) as e:
        return {**info, "error": f"{type(e).__name__}: {e}"}
    prov = meta.get("provenance") or {}
    info.update(weights_sha256=meta.get("weights_sha256"),
                use_gain=(meta.get("architecture") or {}).get("model", {}).get("use_gain"),
                steps=prov.get("steps"), commit=prov.get("commit"), data=prov.get("data"))
    return info


def evaluate_run_config(policies: list[str], runs: int = 3, subset: str | None = "quick", path: str | None = None,
                        n_samples: int = 5, strategy: str | None = None, max_steps: int = 24, frames: bool = True,
                        variants: list[dict] | None = None, backend: str = "pybullet", judge: dict | None = None,
                        device: str = "cpu") -> tuple[RunConfig, dict]:
    """The RunConfig of a benchmark evaluation: one episode per (method, run, example).

    ``device``: where every ``lime`` method's model runs (cpu, cuda, cuda:N, auto; recorded only when not cpu).

    ``variants``: extra methods (see :func:`ablation_variants`); ``judge``: parameters of the VLM judge
    (``base_url``, ``model``, ...) to run it alongside the ground truth (``benchmark_vlm``).
    """
    from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig, StrategyConfig
    from lime_sim.tasks.runs import RunConfig

    check_subset(subset)
    body = load_benchmark(path, subset)
    p10, p90 = body["size_percentiles"]["p10"], body["size_percentiles"]["p90"]
    methods: list[dict[str, Any]] = [{"method": p, "policy": policy_component(p), "n_samples": n_samples,
                                      "strategy": strategy or default_strategy(p),
                "group": "main", "setting": ""} for p in policies]
    methods += variants or []
    if device != "cpu":
        for m in methods:
            if m["policy"]["name"] == "lime":
                m["policy"] = {**m["policy"], "params": {**m["policy"]["params"], "device": device}}
    names = [m["method"] for m in methods]
    if len(set(names)) != len(names):
        raise EvaluateError(f"method names must be unique, got {names}")
    base = EpisodeConfig(
        task="evaluate", embodiment="free_camera", motion="teleport", scene="apartment", backend=backend,
        stop=StopConfig(max_steps=max_steps, budget=60.0, stop_on_success=False),
        strategy=StrategyConfig(name=strategy or BENCH_STRATEGY, feasibility=False, max_attempts=1),
        metrics=[Component(name="path"), Component(name="clearance")],
        recorders=[Component(name="steps")] + ([Component(name="bench_frames")] if frames else []),
        render_stride=0,
    )
    overrides = []
    for ex in body["examples"]:  # example-major: consecutive episodes share a scene (cached)
        K = ex["start"]["intrinsics"]
        jparams = {"family": ex["family"], "kind": ex["kind"], "threshold": ex["predicate"].get("threshold", 1.0),
                   "max_side": ex["target"]["max_side"], "p10": p10, "p90": p90}
        jcomp = ({"name": "benchmark_vlm", "params": {**jparams, **judge}} if judge
                 else {"name": "benchmark", "params": jparams})
        for m in methods:
            for r in range(runs):
                overrides.append({
                    "scene_seed": ex["scene"]["seed"], "start_T_world_cam": ex["start"]["T_world_cam"],
                    "camera": {"width": K["width"], "height": K["height"], "f": K["fx"], "preview_width": 192},
                    "policy": m["policy"], "n_samples": m["n_samples"],
                    "strategy": {"name": m["strategy"], "feasibility": False, "max_attempts": 1},
                    "intent": {"name": "fixed", "params": {"text": ex["intent"]}},
                    "target": ex["target"]["name"],
                    "judge": jcomp,
                    "extras": {"target": {"T_world_goal": ex["reference"]["T_world_cam"]}},
                    "labels": {"example": ex["id"], "family": ex["family"], "method": m["method"], "run": r,
                               "group": m.get("group", "main"), "setting": m.get("setting", "")},
                    "run_seed": 1000 * r + 17,
                })
    return RunConfig(task="evaluate", seed=0, episode=base, overrides=overrides), body


def benchmark_meta(body: dict, subset: str | None, rc: RunConfig | None = None) -> dict:
    """What ``benchmark.json`` in the run folder holds: the benchmark's version and hash and, from the run config
    ``rc``, every LIME method's checkpoint as it was when the evaluation started."""
    meta = {"version": body["version"], "sha256": body["sha256"], "subset": subset or "full",
            "n_examples": len(body["examples"])}
    if rc is not None:
        infos = {m: checkpoint_info(i["policy"]) for m, i in _methods_of(rc).items()}
        meta["checkpoints"] = {m: c for m, c in infos.items() if c is not None}
    return meta


# ------------------------------------------------------------------------------------------------ report
def _mean_std(xs: list[float]) -> str:
    if not xs:
        return "–"
    return f"{100 * np.mean(xs):.1f} ± {100 * np.std(xs):.1f}"


def _last_line(err: str | None) -> str:
    lines = [x for x in (err or "").strip().splitlines() if x.strip()]
    return lines[-1].strip()[:200] if lines else "unknown error"


def labels_of(ov: dict) -> dict:
    """An episode override's bookkeeping labels (run folders from before ``labels`` kept them in ``extras``)."""
    return ov.get("labels") or ov.get("extras") or {}


def _methods_of(rc: RunConfig) -> dict[str, dict]:
    """Per method (in run order): group, setting, samples, strategy and policy spec, from the overrides."""
    out: dict[str, dict] = {}
    for ov in rc.overrides:
        ex = labels_of(ov)
        if ex["method"] not in out:
            out[ex["method"]] = {"group": ex.get("group", "main"), "setting": ex.get("setting", ""),
                                 "n_samples": ov.get("n_samples"), "strategy": (ov.get("strategy") or {}).get("name"),
                                 "policy": ov.get("policy") or {}}
    return out


def _write_episode_listing(run_dir: str, rc: RunConfig, records: list[dict]) -> str:
    """The generic run report (per-episode listing) as ``episodes.md``; ``report.md`` becomes the benchmark's."""
    from lime_sim.tasks.runs import write_summary

    write_summary(run_dir, rc, records)  # writes report.md (generic) and summary.json, deterministically
    src, dst = os.path.join(run_dir, "report.md"), os.path.join(run_dir, "episodes.md")
    with open(src) as f:
        generic = f.read()
    note = ("> Generic per-episode listing of this run folder. Its pooled numbers and heading mix every method "
            "of the evaluation; the benchmark tables are in [report.md](report.md).\n\n")
    with open(dst, "w") as f:
        f.write(note + generic)
    os.remove(src)
    return dst


def _rows_by_method_run(rc: RunConfig, recs: dict) -> dict[tuple[str, int], list[dict]]:
    """The finished episodes of each (method, run), labelled with their family, example and episode index."""
    rows: dict[tuple[str, int], list[dict]] = {}
    for i, ov in enumerate(rc.overrides):
        rec = recs.get(i)
        if rec is None:
            continue
        ex = labels_of(ov)
        rows.setdefault((ex["method"], ex["run"]), []).append({**rec, "family": ex["family"], "example": ex["example"], "ep": i})
    return rows


def _count_vlm(vlm: dict, eps: list[dict]) -> None:
    """Add one run's VLM-judge verdicts (against the ground truth) to ``vlm``."""
    ok = [e for e in eps if e["status"] == "ok"]
    vs = []
    for e in ok:
        v = (e.get("judge", {}).get("final") or {}).get("vlm") or {}
        g, s = bool(e["success"]), bool(v.get("success", False))
        vs.append(s)
        vlm["n"] += 1
        vlm["agree"] += g == s
        vlm["both" if g and s else "gt_only" if g else "vlm_only" if s else "neither"] += 1
        vlm["undecided"] += int(v.get("undecided", 0))
        vlm["calls"] += int(v.get("calls", 0))
    if ok:
        vlm["sr"].append(float(np.mean(vs)))


def _method_row(m: str, rows: dict[tuple[str, int], list[dict]], rc: RunConfig, minfo: dict, fams: list[str],
                warnings: list[str]) -> dict:
    """One method's row of the table: SR / CA-SR per family over its runs, efficiency, sweep, VLM agreement."""
    runs = sorted(r for mm, r in rows if mm == m)
    per: dict[str, dict[str, list[float]]] = {f: {"sr": [], "ca": []} for f in fams}
    eff: dict[str, list[int]] = {f: [] for f in fams}
    ms_inf: list[float] = []
    sweep = []
    errors = 0
    n_eps = 0
    first_error = None
    vlm: dict[str, Any] = {"sr": [], "agree": 0, "n": 0, "both": 0, "gt_only": 0, "vlm_only": 0, "neither": 0, "undecided": 0, "calls": 0}
    have_vlm = False
    for r in runs:
        eps = rows[(m, r)]
        n_eps += len(eps)
        bad = [e for e in eps if e["status"] != "ok"]
        errors += len(bad)
        if bad and first_error is None:
            first_error = _last_line(bad[0].get("error"))
        for f in fams:
            sel = [e for e in eps if f == "all" or e["family"] == f]
            if not sel:
                continue
            per[f]["sr"].append(float(np.mean([bool(e["success"]) for e in sel])))
            per[f]["ca"].append(float(np.mean([bool(e["ca_success"]) for e in sel])))
            eff[f] += [e["success_step"] for e in sel if e["success"] and e["success_step"]]
        ms_inf += [e["timing"].get("mean_policy_ms", 0.0) for e in eps if e["status"] == "ok"]
        ta = [e for e in eps if e["family"] == "target_approaching" and e["status"] == "ok"]
        if ta:
            sw = np.array([e["judge"]["final"].get("sweep_stage1", [False] * len(THRESHOLD_SWEEP)) for e in ta], dtype=float)
            sweep.append(sw.mean(axis=0))
        if rc.overrides[eps[0]["ep"]]["judge"]["name"] == "benchmark_vlm":
            have_vlm = True
            _count_vlm(vlm, eps)
    if errors:
        warnings.append(f"{m}: {errors} of {n_eps} episodes errored (counted as failures); first: {first_error}")
    return {"runs": len(runs), "episodes": n_eps, "errors": errors, "first_error": first_error,
            "privileged": is_privileged(minfo[m]["policy"]),
            "group": minfo[m]["group"], "setting": minfo[m]["setting"], "n_samples": minfo[m]["n_samples"],
            "strategy": minfo[m]["strategy"],
            **{f"SR_{f}": _mean_std(per[f]["sr"]) for f in fams}, **{f"CASR_{f}": _mean_std(per[f]["ca"]) for f in fams},
            **{f"steps_{f}": (f"{np.mean(eff[f]):.2f}" if eff[f] else "–") for f in fams},
            "ms_per_inference": float(np.median(ms_inf)) if ms_inf else None,
            "sweep": (np.mean(sweep, axis=0).tolist() if sweep else None),
            **({"vlm": {**{k: v for k, v in vlm.items() if k != "sr"}, "SR_all": _mean_std(vlm["sr"]),
                        "agreement": (vlm["agree"] / vlm["n"]) if vlm["n"] else None}} if have_vlm else {}),
            "_sr": {f: per[f]["sr"] for f in fams}, "_ca": {f: per[f]["ca"] for f in fams}}


def _checkpoints_md(ckpts: dict) -> list[str]:
    """The report's "Checkpoints evaluated" section: one row per checkpoint, naming every method row that used it."""
    if not ckpts:
        return []
    L = ["## Checkpoints evaluated\n\n| methods | checkpoint | weights sha256 | use_gain | training steps | commit |\n"
         "|---|---|---|---|---|---|"]
    groups: dict[str, list[str]] = {}
    for m, c in ckpts.items():
        groups.setdefault(json.dumps(c, sort_keys=True), []).append(m)
    for key, ms in groups.items():
        c = json.loads(key)
        if c.get("error"):
            L.append(f"| {', '.join(ms)} | `{c['path']}` | unreadable: {c['error']} | – | – | – |")
            continue
        L.append(f"| {', '.join(ms)} | `{c['path']}`{' (shipped default)' if c.get('default') else ''} | "
                 f"`{c.get('weights_sha256') or 'not recorded'}` | {c.get('use_gain')} | {c.get('steps') or '–'} | "
                 f"{(c.get('commit') or '–')[:12]} |")
    L.append("")
    return L


def _sr_table(table: dict, fams: list[str], ms: list[str], extra_cols: list[str],
              extra: Callable[[str], list[Any]]) -> list[str]:
    """A markdown table of SR and CA-SR per family, ``extra_cols`` (filled by ``extra(method)``) after the name."""
    out = ["| method | " + "".join(f"{c} | " for c in extra_cols) + "runs | errored episodes | " +
           " | ".join(f"SR {f}" for f in fams) + " | " + " | ".join(f"CA-SR {f}" for f in fams) +
           " |\n|" + "---|" * (3 + len(extra_cols) + 2 * len(fams))]
    for m in ms:
        t = table[m]
        out.append(f"| {m} | " + "".join(f"{x} | " for x in extra(m)) + f"{t['runs']} | {t['errors']} / {t['episodes']} | " +
                   " | ".join(t[f"SR_{f}"] for f in fams) + " | " + " | ".join(t[f"CASR_{f}"] for f in fams) + " |")
    return out


def _main_and_ablations_md(table: dict, fams: list[str], minfo: dict, main: list[str], abl: list[str]) -> list[str]:
    L = ["## Main table\n"]
    L += _sr_table(table, fams, main, [], lambda m: [])
    priv = [m for m in main if table[m]["privileged"]]
    if priv:  # ceilings, not competitors (the rows keep their plain names: scripts match on them)
        L.append(f"\nPrivileged (a ceiling, not a competitor: reads episode data a deployed policy does not have): "
                 f"{', '.join(f'**{m}**' for m in priv)}. `oracle` reads the reference pose; `visible_oracle` only the "
                 "target's pixels and their depth in the current frame.")
    if abl:
        ref = next((m for m in main if minfo[m]["policy"].get("name") == "lime"), None)
        L.append("\n## Ablations\n\nThe reference row is the main table's LIME entry; each other row changes one thing.\n")
        L += _sr_table(table, fams, ([ref] if ref else []) + abl, ["setting", "samples", "selection"],
                       lambda m: [table[m]["setting"] or "reference", table[m]["n_samples"], table[m]["strategy"]])
    elif any(minfo[m]["policy"].get("name") == "lime" for m in main):
        L.append("\n## Ablations\n\nNot run (pass `--ablations`: flow samples 1 / 5 / 10, the other selection "
                 "strategies, and the w/o-gain checkpoint when present).")
    return L


def _efficiency_and_vlm_md(table: dict, fams: list[str], ms: list[str]) -> list[str]:
    L = ["\n## Efficiency\n\n| method | " + " | ".join(f"steps to success ({f})" for f in fams) + " | ms / inference |\n|"
         + "---|" * (2 + len(fams))]
    for m in ms:
        t = table[m]
        ms_txt = f"{t['ms_per_inference']:.1f}" if t["ms_per_inference"] is not None else "–"
        L.append(f"| {m} | " + " | ".join(t[f"steps_{f}"] for f in fams) + f" | {ms_txt} |")
    if any("vlm" in t for t in table.values()):
        L.append("\n## VLM judge vs ground truth\n\nThe tables above use the ground-truth judges. The VLM judge saw "
                 "every eligible frame until its first positive verdict; a frame without a valid verdict after the "
                 "retries is *undecided* and never a success. Agreement: same per-episode verdict as the ground truth.\n")
        L.append("| method | episodes | GT SR all | VLM SR all | agreement | both succeed | GT only | VLM only | neither | "
                 "VLM calls | undecided frames |\n|" + "---|" * 11)
        for m in ms:
            v = table[m].get("vlm")
            if not v:
                continue
            ag = f"{100 * v['agreement']:.1f} %" if v["agreement"] is not None else "–"
            L.append(f"| {m} | {v['n']} | {table[m]['SR_all']} | {v['SR_all']} | {ag} | {v['both']} | {v['gt_only']} | "
                     f"{v['vlm_only']} | {v['neither']} | {v['calls']} | {v['undecided']} |")
    return L


def _figures_md(run_dir: str, table: dict, rc: RunConfig, recs: dict, main: list[str]) -> list[str]:
    """The threshold sweep and the qualitative figure (each written next to the report when there is data for it)."""
    pics = {}
    sweep_png = _sweep_png(os.path.join(run_dir, "threshold_sweep.png"), {m: table[m] for m in main})
    if sweep_png:
        pics["threshold sweep (stage-1 SR, target-approaching)"] = sweep_png
    qual = _qualitative_png(os.path.join(run_dir, "qualitative.png"), rc, recs, run_dir, methods=main)
    if qual:
        pics["qualitative: start view and each method's first successful (or final) frame"] = qual
    return [f"\n## {k}\n\n![{k}]({os.path.basename(v)})\n" for k, v in pics.items()]


def evaluate_report(run_dir: str, ckpt_note: str = "") -> dict:
    """The benchmark's ``report.md``: checkpoints, main table, ablations, efficiency, (VLM judge), figures.

    Also ``evaluate.json`` (the numbers) and ``episodes.md`` (the generic per-episode listing).
    Returns ``{"table", "markdown", "warnings", "checkpoints"}``.
    """
    from lime_sim.tasks.runs import load_run_config, read_episodes

    rc = load_run_config(run_dir)
    records = read_episodes(os.path.join(run_dir, "episodes.jsonl"))
    recs = {rec["episode_id"]: rec for rec in records}
    with open(os.path.join(run_dir, "benchmark.json")) as fh:
        meta = json.load(fh)
    minfo = _methods_of(rc)
    rows = _rows_by_method_run(rc, recs)
    methods = [m for m in minfo if any(mm == m for mm, _ in rows)]
    fams = [*FAMILIES, "all"]
    warnings = []
    missing = len(rc.overrides) - len(recs)
    if missing:
        warnings.append(f"{missing} of {len(rc.overrides)} episodes have no result (interrupted? finish with --resume)")
    table = {m: _method_row(m, rows, rc, minfo, fams, warnings) for m in methods}
    # ---- checkpoints actually used (per LIME method row); nothing when no LIME method ran
    stored = meta.get("checkpoints") or {}
    ckpts = {m: (stored.get(m) or checkpoint_info(minfo[m]["policy"])) for m in methods if minfo[m]["policy"].get("name") == "lime"}
    # ---- markdown
    main = [m for m in methods if table[m]["group"] == "main"]
    abl = [m for m in methods if table[m]["group"] != "main"]
    L = [f"# Benchmark evaluation\n\nbenchmark **{meta['version']}** ({meta['subset']}, {meta['n_examples']} examples), "
         f"sha256 `{meta['sha256']}`." + (f" {ckpt_note}" if ckpt_note else "") +
         "\n\nSR / CA-SR in %, mean ± std over runs. CA-SR: every camera centre up to the first success keeps "
         "0.15 m from the scene point cloud. Errored episodes count as failures.\n"]
    L += _checkpoints_md(ckpts)
    L += _main_and_ablations_md(table, fams, minfo, main, abl)
    L += _efficiency_and_vlm_md(table, fams, main + abl)
    if warnings:
        L.append("\n## Warnings\n\n" + "\n".join(f"- {w}" for w in warnings))
    L += _figures_md(run_dir, table, rc, recs, main)
    L.append("\nPer-episode listing: [episodes.md](episodes.md).")
    text = "\n".join(L) + "\n"
    _write_episode_listing(run_dir, rc, records)
    with open(os.path.join(run_dir, "report.md"), "w") as fh:
        fh.write(text)
    clean = {m: {k: v for k, v in t.items() if not k.startswith("_")} for m, t in table.items()}
    with open(os.path.join(run_dir, "evaluate.json"), "w") as fh:
        json.dump({"methods": clean, "checkpoints": ckpts, "benchmark": {k: meta[k] for k in ("version", "sha256", "subset", "n_examples")},
                   "warnings": warnings}, fh, indent=1)
    return {"table": table, "markdown": text, "warnings": warnings, "checkpoints": ckpts}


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


def _qualitative_png(path: str, rc: RunConfig, recs: dict, run_dir: str, methods: list[str] | None = None) -> str | None:
    import imageio.v2 as imageio
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = methods or list(dict.fromkeys(labels_of(ov)["method"] for ov in rc.overrides))
    picks = []
    for fam in FAMILIES:
        for i, ov in enumerate(rc.overrides):
            ex = labels_of(ov)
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
            ex = labels_of(ov)
            if ex["example"] != exid or ex["run"] != 0 or ex["method"] not in methods:
                continue
            epd = os.path.join(run_dir, "episodes", f"ep_{i:05d}")
            if os.path.exists(os.path.join(epd, "start.png")) and not len(axes[row, 0].images):
                axes[row, 0].imshow(imageio.imread(os.path.join(epd, "start.png")))
                axes[row, 0].set_title(f"{fam}\n\"{text}\"", fontsize=6)
            col = 1 + methods.index(ex["method"])
            fp = os.path.join(epd, "final.png")
            if os.path.exists(fp):
                axes[row, col].imshow(imageio.imread(fp))
                ok = recs.get(i, {}).get("success")
                axes[row, col].set_title(f"{ex['method']}: {'success' if ok else 'fail'}", fontsize=7, color="green" if ok else "red")
            elif recs.get(i, {}).get("status") == "error":
                axes[row, col].set_title(f"{ex['method']}: episode error", fontsize=7, color="red")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------------------------ the task
from lime_sim.tasks.task import TASKS, Outcome, Task  # noqa: E402


@TASKS.register("evaluate")
@dataclass
class BenchmarkTask(Task):
    """The paper's budgeted benchmark (lime-bench-v2): one episode per (method, run, example), free camera, teleport
    motion, the shared budget of 60; success from the ground-truth judge, CA-SR from the prefix's clearance."""

    name = "evaluate"

    def run_config(self, **options: Any) -> RunConfig:
        return evaluate_run_config(**options)[0]

    def outcome(self, record: dict) -> Outcome:
        ok = record.get("status") == "ok"
        s = bool(ok and record.get("success"))
        return Outcome(s, float(s), {"ca_success": float(bool(ok and record.get("ca_success"))),
                                     **({"success_step": float(record["success_step"])} if s and record.get("success_step") else {})})

    def table(self, records: list[dict]) -> dict:
        base = super().table(records)
        outs = [self.outcome(r) for r in records if r.get("status") == "ok"]
        if outs:
            base["CA-SR"] = float(np.mean([o.metrics["ca_success"] for o in outs]))
        return base

    def report(self, run_dir: str) -> str:
        evaluate_report(run_dir)
        return os.path.join(run_dir, "report.md")
