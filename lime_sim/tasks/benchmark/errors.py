"""Error budget of a benchmark evaluation: for every failed episode, the stage that failed (project issue 29).

An offline diagnostic, run after the episodes: it reads an evaluate run folder (``config.yaml``,
``benchmark.json``, ``episodes.jsonl``, every episode's ``steps.jsonl``), the benchmark file the run
was made on (hash-checked) and the ground truth of its scenes (built from the examples' scene seeds,
as the judges build them). Ground truth may be read here because nothing flows back into an
episode. Verdicts come from the run's own records where they hold them (the judge's ``success``,
``stage1``, ``distance_m``, ``visible_px`` per frame, ``eligible``, ``stopped_by``) and from the
judges' functions (:mod:`lime_sim.tasks.benchmark.judges`) where they do not; two kinds of frame are
rendered again (the renderer is deterministic): the start view (for the pointer check) and the best
"arrived" frame (for why the target was not recognisable there).

Frames: ``k = 0`` is the start view, ``k = 1 … n`` the view after step ``k``; *eligible* frames are
the steps' frames within the motion budget (the only success candidates).

Per frame, two family-specific quantities (the judge without its view conditions):

* **goal** — the camera is where the family's judge wants it, ignoring whether the target is seen:
  target-approaching: stage 1 (distance to the target's AABB below the example's threshold, as
  recorded by the judge); perspective-shift: the example's predicate
  (:func:`~lime_sim.tasks.benchmark.judges.perspective_ok`) with an ideal visibility and no
  segmentation or depth (for ``under`` that keeps "below the top, the region under it in view", for
  ``above`` the pitch); exploration: the camera is inside the target's room and the target's centre
  projects into the image (:func:`~lime_sim.tasks.benchmark.judges.in_view`).
* **gap** — how far the camera is from the goal: target-approaching: metres beyond the stage-1
  threshold, ``max(0, distance − threshold)``; exploration and perspective-shift: the motion cost
  (:func:`~lime_sim.geometry.se3.motion_cost`, budget units: 0.1 m or 10° each) from the frame's
  pose to the example's reference pose, which satisfies the judge.
  **Progress** ``p = (gap₀ − min gap over eligible frames) / gap₀`` (1 when ``gap₀`` is 0).

Stages, checked in this fixed order; an episode gets the **first** that matches, so they are
mutually exclusive. Episodes that got furthest are checked first (once the camera arrived, pointer,
direction and extent demonstrably worked); among those that never arrived, the earliest broken
stage of the loop (perception, then direction, then extent) is charged:

1. ``error`` — the episode errored (it counts as a failure in the report too).
2. ``past_budget`` — the judge's verdict was success only at a frame past the motion budget (one
   more step's worth of budget would have made it a success).
3. ``arrived_*`` — *arrived, not recognisable*: ``goal`` held at an eligible frame, yet no eligible
   frame satisfied the judge. The reason is read at the arrived eligible frame with the most target
   pixels (the earliest on ties), re-rendered, first failing condition in this order:
   ``arrived_out_of_view`` (no target pixel and its centre outside the image: looking away),
   ``arrived_cut_off`` (less than ``MIN_IN_IMAGE`` of its camera-facing surface inside the image),
   ``arrived_occluded`` (no target pixel although its centre is in the image, or less than
   ``MIN_UNOCCLUDED`` of its surface in the image unoccluded; ``under``: the line of sight to the
   region under the object is blocked), ``arrived_too_small`` (fewer than ``MIN_VISIBLE_FRAC`` of
   the image's pixels). ``behind`` needs only pixels, so it is never ``cut_off`` or ``occluded``
   beyond "no pixel". ``arrived_not_reproduced``: the re-rendered frame satisfies what the record
   says it did not (a different renderer; listed only when it happens).
4. ``pointer_*`` — (LIME with a target pointer only) at the start view the pointer disagrees with
   the ground truth: ``pointer_absent`` (the target has pixels in the start view, the pointer says
   "not in view", ``not_in_view ≥ POINTER_ABSENT``), ``pointer_elsewhere`` (it says "in view" but
   its expected position lies farther than ``POINTER_TOL_PATCHES`` patch widths from every target
   pixel), ``pointer_phantom`` (the target has no pixel, the pointer says it is in view). The
   pointer's (u, v) is the expectation over the model's patch grid, patch centres at ±1. Step
   records do not keep the pointer (a proposal's ``info`` is not recorded); it is derived again:
   the pointer depends only on the image and the intent, so the start view is rendered again and
   the run's checkpoint predicts on it (one gain token, one sample: the rest is not needed).
5. ``overshoot`` — right direction, too far: an eligible step's straight segment (the camera centre
   interpolated at ``SEGMENT_SAMPLES`` points, the step's final orientation) passed through a goal
   pose that its end frame missed.
6. ``wrong_direction`` — progress ``p < PROGRESS_MIN`` (never got a quarter of the way closer,
   moved away included).
7. ``out_of_budget`` — right direction, budget or step limit spent while closing in: the episode
   stopped on ``budget`` or ``max_steps`` and its smallest gap was reached at one of its last
   ``CLOSING_LAST`` eligible frames.
8. ``stalled`` — right direction, too short: real progress, but the approach stalled, dithered or
   turned back before the end (or the policy stopped).

Exploration is reported twice: target in the start view's room (``exploration (this room)``) and
target elsewhere (``exploration (elsewhere)``); perspective-shift is also split by predicate. Beside
the stages, the report gives the pointer's start-view accuracy among successes and failures (a
pointer row read against the pointer's error rate where the episode succeeded anyway) and by the
target's start-view area in patches of the model's grid.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lime_sim.tasks.benchmark.generate import load_benchmark

if TYPE_CHECKING:
    from lime_sim.geometry.camera import Intrinsics
    from lime_sim.observation import Observation
    from lime_sim.tasks.components import EpisodeContext
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.runs import RunConfig
    from lime_sim.tasks.worker import Worker
    from lime_sim.world.scene import Instance, Scene
from lime_sim.tasks.benchmark.judges import (
    MIN_IN_IMAGE,
    MIN_UNOCCLUDED,
    MIN_VISIBLE_FRAC,
    Visibility,
    aabb_distance,
    in_view,
    perspective_ok,
    visibility,
)

#: progress (fraction of the start's gap closed) below which the motion went the wrong way
PROGRESS_MIN = 0.25
#: ``out_of_budget``: the smallest gap was among this many last eligible frames
CLOSING_LAST = 3
#: pointer: "not in view" at or above this probability
POINTER_ABSENT = 0.5
#: pointer: farther than this many patch widths from every target pixel is wrong
POINTER_TOL_PATCHES = 1.0
#: points at which a step's straight segment is checked for a goal pose (ends excluded)
SEGMENT_SAMPLES = 19

#: (key, row label); the classification order
STAGES: tuple[tuple[str, str], ...] = (
    ("error", "episode error"),
    ("past_budget", "success only past the budget"),
    ("arrived_out_of_view", "arrived, not recognisable: target out of view"),
    ("arrived_cut_off", "arrived, not recognisable: cut off by the border"),
    ("arrived_occluded", "arrived, not recognisable: occluded"),
    ("arrived_too_small", "arrived, not recognisable: too few pixels"),
    ("arrived_not_reproduced", "arrived, not recognisable: not reproduced by the re-render"),
    ("pointer_absent", "not arrived: pointer says absent, target in the start view"),
    ("pointer_elsewhere", "not arrived: pointer points elsewhere in the start view"),
    ("pointer_phantom", "not arrived: pointer sees a target the start view lacks"),
    ("overshoot", "not arrived: right direction, too far (overshoot)"),
    ("wrong_direction", "not arrived: wrong direction (progress < 25 %)"),
    ("out_of_budget", "not arrived: closing in when budget / step limit ran out"),
    ("stalled", "not arrived: right direction, too short (stalled)"),
)
STAGE_KEYS = tuple(k for k, _ in STAGES)
#: rows listed only when some column has them
OPTIONAL_STAGES = ("arrived_not_reproduced",)
#: report columns: the families, exploration split by where the target is, and all
COLUMNS: tuple[tuple[str, str], ...] = (
    ("target_approaching", "TA"),
    ("exploration_here", "EX this room"),
    ("exploration_elsewhere", "EX elsewhere"),
    ("perspective_shift", "PS"),
    ("all", "all"),
)
#: target area bins (patches of the model's grid) of the pointer-by-size table
SIZE_BINS = ((0.0, 1 / 3, "< 1/3 patch"), (1 / 3, 1.0, "1/3 – 1 patch"), (1.0, 3.0, "1 – 3 patches"),
             (3.0, float("inf"), "≥ 3 patches"))
#: perspective-shift predicates in report order
PS_KINDS = ("under", "above", "behind", "other_side", "closer")
_IDEAL = Visibility(visible_px=1, visible_frac=1.0, in_image=1.0, unoccluded=1.0)


class ErrorBudgetError(ValueError):
    """A bad request (not an evaluate run folder, wrong benchmark file, unknown method, ...): a usage error."""


# ------------------------------------------------------------------------------------------------ classification
@dataclass
class Frame:
    """What the classification needs of one frame (k = 0 the start view)."""

    eligible: bool
    success: bool  # the judge's raw verdict (eligible or not)
    goal: bool
    gap: float
    visible_px: int = 0


@dataclass
class EpisodeFacts:
    """One episode, reduced to what :func:`classify` reads (hand-made in tests, :func:`episode_facts` otherwise)."""

    status: str
    family: str
    kind: str
    stopped_by: str
    frames: list[Frame]
    #: per step k = 1 … n: its straight segment passed through a goal pose (``overshoot``)
    crossed: list[bool] = field(default_factory=list)
    #: how the start-view pointer is wrong: "absent", "elsewhere", "phantom" (None: right, or no pointer to check)
    pointer_error: str | None = None
    #: arrival reason of frame k (an ``arrived_*`` key), computed on demand (it renders)
    arrival_reason: Callable[[int], str] | None = None


def progress(frames: list[Frame]) -> float:
    """Fraction of the start's gap closed at the best eligible frame (1 when the start's gap is 0)."""
    g0 = frames[0].gap
    el = [f.gap for f in frames[1:] if f.eligible]
    if g0 <= 1e-9:
        return 1.0
    if not el:
        return 0.0
    return float((g0 - min(el)) / g0)


def classify(ep: EpisodeFacts) -> tuple[str, dict]:
    """The stage of a failed episode (see the module docstring) and the numbers behind it."""
    if ep.status != "ok":
        return "error", {}
    frames = ep.frames
    steps = frames[1:]
    if any(f.success and not f.eligible for f in steps):
        return "past_budget", {}
    arrived = [k for k, f in enumerate(frames) if k >= 1 and f.eligible and f.goal]
    if arrived:
        best = max(arrived, key=lambda k: (frames[k].visible_px, -k))
        reason = ep.arrival_reason(best) if ep.arrival_reason is not None else "arrived_not_reproduced"
        if reason not in STAGE_KEYS or not reason.startswith("arrived_"):
            raise ValueError(f"arrival reason {reason!r} is not one of the arrived_* stages")
        return reason, {"frame": best}
    p = progress(frames)
    info = {"progress": round(p, 4)}
    if ep.pointer_error:
        key = f"pointer_{ep.pointer_error}"
        if key not in STAGE_KEYS:
            raise ValueError(f"pointer error {ep.pointer_error!r} is not one of absent, elsewhere, phantom")
        return key, info
    if any(c and k < len(steps) and steps[k].eligible for k, c in enumerate(ep.crossed)):
        return "overshoot", info
    if p < PROGRESS_MIN:
        return "wrong_direction", info
    el = [k for k, f in enumerate(steps) if f.eligible]
    if ep.stopped_by in ("budget", "max_steps") and el:
        gaps = [steps[k].gap for k in el]
        if int(np.argmin(gaps)) >= len(el) - CLOSING_LAST:
            return "out_of_budget", info
    return "stalled", info


# ------------------------------------------------------------------------------------------------ ground truth
def goal_pose(family: str, kind: str, inst: Instance, scene: Scene, intr: Intrinsics, threshold: float, T_start: np.ndarray) -> Callable[[np.ndarray], bool]:
    """The family's *goal* test of a camera pose (the judge without its view conditions; module docstring)."""
    if family == "target_approaching":
        return lambda T: aabb_distance(T[:3, 3], inst.aabb) < threshold
    if family == "perspective_shift":
        return lambda T: bool(perspective_ok(kind, inst, T, T_start, _IDEAL, intr))

    def explore(T: np.ndarray) -> bool:
        room = scene.room_of(T[:3, 3])
        return bool(room is not None and room.name == inst.room and in_view(inst.center, intr, T))

    return explore


def crossed_goal(T_before: np.ndarray, T_after: np.ndarray, goal: Callable[[np.ndarray], bool]) -> bool:
    """A step's straight segment (centre interpolated, the final orientation) passes through a goal pose."""
    for s in np.linspace(0.0, 1.0, SEGMENT_SAMPLES + 2)[1:-1]:
        T = T_after.copy()
        T[:3, 3] = (1 - s) * T_before[:3, 3] + s * T_after[:3, 3]
        if goal(T):
            return True
    return False


def arrival_reason(family: str, kind: str, inst: Instance, obs: Observation) -> str:
    """Why an arrived frame is not recognisable: the first failing view condition (module docstring, stage 3)."""
    if family == "perspective_shift" and kind == "under":
        return "arrived_occluded"  # position and aim held: only the line of sight to the region can have failed
    vis = visibility(inst, obs.seg, obs.depth, obs.intrinsics, obs.T_world_cam)
    if vis.visible_px == 0:
        return "arrived_occluded" if in_view(inst.center, obs.intrinsics, obs.T_world_cam) else "arrived_out_of_view"
    if family == "perspective_shift" and kind == "behind":
        return "arrived_too_small" if vis.visible_frac < MIN_VISIBLE_FRAC else "arrived_not_reproduced"
    if vis.in_image < MIN_IN_IMAGE:
        return "arrived_cut_off"
    if vis.unoccluded < MIN_UNOCCLUDED:
        return "arrived_occluded"
    if vis.visible_frac < MIN_VISIBLE_FRAC:
        return "arrived_too_small"
    return "arrived_not_reproduced"


def pointer_pixel(pointer: dict, grid: tuple[int, int], width: int, height: int) -> tuple[float, float]:
    """The pointer's (u, v) in [−1, 1] (patch centres of a ``grid`` = (rows, cols) map to ±1) as image pixels."""
    rows, cols = grid
    i = (float(pointer["u"]) + 1.0) * (cols - 1) / 2.0
    j = (float(pointer["v"]) + 1.0) * (rows - 1) / 2.0
    return (i + 0.5) * width / cols - 0.5, (j + 0.5) * height / rows - 0.5


def pointer_check(pointer: dict, mask: np.ndarray, grid: tuple[int, int]) -> dict:
    """Whether a start-view pointer is wrong against the target's pixel ``mask`` (module docstring, stage 4)."""
    H, W = mask.shape
    absent = float(pointer["not_in_view"])
    out: dict[str, Any] = {"not_in_view": round(absent, 4), "target_px": int(mask.sum()),
                           "target_patches": round(float(mask.sum()) * grid[0] * grid[1] / (H * W), 3)}
    if not mask.any():
        out["error"] = "phantom" if absent < POINTER_ABSENT else None
        out["wrong"] = out["error"] is not None
        return out
    x, y = pointer_pixel(pointer, grid, W, H)
    vs, us = np.nonzero(mask)
    dist = float(np.sqrt(((us - x) ** 2 + (vs - y) ** 2).min()))
    tol = POINTER_TOL_PATCHES * W / grid[1]
    err = "absent" if absent >= POINTER_ABSENT else "elsewhere" if dist > tol else None
    out.update(pixel=[round(x, 1), round(y, 1)], distance_px=round(dist, 1), error=err, wrong=err is not None)
    return out


# ------------------------------------------------------------------------------------------------ a run folder
@dataclass
class EpisodeVerdict:
    episode_id: int
    example: str
    family: str
    column: str  # a COLUMNS key other than "all"
    kind: str
    success: bool
    stage: str | None  # None for a success
    detail: dict = field(default_factory=dict)
    pointer: dict | None = None  # the start-view pointer check (pointer methods only)


@dataclass
class ErrorBudget:
    run_dir: str
    method: str
    policy: dict
    benchmark: dict  # version, sha256, subset, n_examples of the run
    verdicts: list[EpisodeVerdict]
    missing: int = 0  # episodes of the method without a result
    warnings: list[str] = field(default_factory=list)
    has_pointer: bool = False
    checkpoint: dict | None = None  # the LIME checkpoint as the run recorded it (benchmark.json)

    @property
    def label(self) -> str:
        return os.path.basename(os.path.normpath(self.run_dir))

    def counts(self, column: Callable[[EpisodeVerdict], str | None] | None = None) -> dict[str, dict[str, int]]:
        """Per column (default the report's :data:`COLUMNS`; ``column`` maps an episode to its own, None to none):
        episodes, failures and every stage's count; "all" sums the episodes that have a column."""
        col = column or (lambda v: v.column)
        names = [c for c, _ in COLUMNS] if column is None else []
        out: dict[str, dict[str, int]] = {}
        for v in self.verdicts:
            c = col(v)
            if c is None:
                continue
            for name in (c, "all"):
                row = out.setdefault(name, {"episodes": 0, "failures": 0, **dict.fromkeys(STAGE_KEYS, 0)})
                row["episodes"] += 1
                if not v.success:
                    row["failures"] += 1
                    row[v.stage or "stalled"] += 1
        empty = {"episodes": 0, "failures": 0, **dict.fromkeys(STAGE_KEYS, 0)}
        return {**{n: dict(empty) for n in names}, **out} if names else out

    @classmethod
    def from_dict(cls, d: dict) -> ErrorBudget:
        """The inverse of :meth:`to_dict` (the counts are derived again from the episodes)."""
        return cls(d["run_dir"], d["method"], d["policy"], d["benchmark"], [EpisodeVerdict(**v) for v in d["episodes"]],
                   missing=d.get("missing", 0), warnings=list(d.get("warnings", [])), has_pointer=bool(d.get("has_pointer")),
                   checkpoint=d.get("checkpoint"))

    def to_dict(self) -> dict:
        return {"run_dir": self.run_dir, "method": self.method, "policy": self.policy, "benchmark": self.benchmark,
                "missing": self.missing, "warnings": self.warnings, "has_pointer": self.has_pointer, "checkpoint": self.checkpoint,
                "counts": self.counts(), "episodes": [asdict(v) for v in self.verdicts]}


def _read_json(path: str, what: str) -> Any:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise ErrorBudgetError(f"{path}: cannot read the {what} ({type(e).__name__}: {str(e)[:200]})") from None


def load_run(run_dir: str) -> tuple[RunConfig, dict, dict[int, dict]]:
    """(RunConfig, benchmark meta, records by episode id) of an evaluate run folder, or :class:`ErrorBudgetError`."""
    from lime_sim.tasks.runs import RunConfigError, load_run_config, read_episodes

    if not os.path.exists(run_dir):
        raise ErrorBudgetError(f"{run_dir}: no such folder")
    if not os.path.isdir(run_dir):
        raise ErrorBudgetError(f"{run_dir}: not a folder (give an evaluate run folder, `lime-sim evaluate --out DIR`)")
    try:
        rc = load_run_config(run_dir)
    except RunConfigError as e:
        raise ErrorBudgetError(f"{e} (give an evaluate run folder, `lime-sim evaluate --out DIR`)") from None
    if rc.task != "evaluate":
        raise ErrorBudgetError(f"{run_dir}: a {rc.task!r} run, not an evaluate run (the error budget reads benchmark episodes)")
    meta_path = os.path.join(run_dir, "benchmark.json")
    if not os.path.isfile(meta_path):
        raise ErrorBudgetError(f"{run_dir}: not an evaluate run folder (it has no benchmark.json)")
    meta = _read_json(meta_path, "run's benchmark.json")
    if not isinstance(meta, dict) or not meta.get("sha256"):
        raise ErrorBudgetError(f"{meta_path}: no benchmark sha256 in it (not written by `lime-sim evaluate`)")
    if not rc.overrides:
        raise ErrorBudgetError(f"{run_dir}: its config.yaml has no benchmark episodes (no overrides)")
    records = read_episodes(os.path.join(run_dir, "episodes.jsonl"))
    if not records:
        raise ErrorBudgetError(f"{run_dir}: no finished episodes yet (episodes.jsonl is missing or empty)")
    return rc, meta, {int(r["episode_id"]): r for r in records}


def _labels(ov: dict) -> dict:
    from lime_sim.tasks.benchmark.evaluate import labels_of

    lab = labels_of(ov)
    for k in ("example", "family", "method"):
        if k not in lab:
            raise ErrorBudgetError(f"an episode of the run config has no {k!r} label (not a benchmark evaluation)")
    return lab


def methods_of(rc: RunConfig) -> list[str]:
    return list(dict.fromkeys(_labels(ov)["method"] for ov in rc.overrides))


def pick_method(rc: RunConfig, method: str | None, run_dir: str) -> str:
    """``method``, or the first main LIME method of the run (else its first method)."""
    names = methods_of(rc)
    if method is not None:
        if method not in names:
            raise ErrorBudgetError(f"{run_dir}: no method {method!r} (methods: {', '.join(names)})")
        return method
    for ov in rc.overrides:
        lab = _labels(ov)
        if (ov.get("policy") or {}).get("name") == "lime" and lab.get("group", "main") == "main":
            return str(lab["method"])
    return names[0]


def check_benchmark(meta: dict, path: str | None, run_dir: str) -> dict:
    """The benchmark file the run was made on (hash-checked against the run's benchmark.json)."""
    try:
        body = load_benchmark(path, None)
    except (FileNotFoundError, ValueError) as e:
        raise ErrorBudgetError(f"--benchmark {path or '(default)'}: {e}") from None
    if body["sha256"] != meta["sha256"]:
        raise ErrorBudgetError(
            f"{run_dir} was evaluated on {meta.get('version', '?')} (sha256 {meta['sha256'][:16]}…), but "
            f"{path or 'the shipped benchmark'} is {body.get('version', '?')} (sha256 {body['sha256'][:16]}…); "
            "pass --benchmark the file the run was made with")
    return {e["id"]: e for e in body["examples"]}


class _Pointer:
    """The start-view target pointer of a LIME method (None when its model has none)."""

    def __init__(self, policy: Any) -> None:
        model = getattr(policy, "model", None)
        cfg = getattr(getattr(model, "backbone", None), "config", None)
        self.policy = policy
        self.model = model if getattr(cfg, "pointer", False) else None
        self.grid = tuple(cfg.grid) if self.model is not None and cfg is not None else (1, 1)

    def __call__(self, obs: Observation, intent: str) -> dict | None:
        if self.model is None:
            return None
        # the policy's own pointer on the whole view, its close-ups included when the run's policy has them
        return self.policy.pointer(obs, intent)


def _pose(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=np.float64).reshape(4, 4)


def episode_facts(cfg: EpisodeConfig, rec: dict, steps: list[dict], example: dict, ctx: EpisodeContext,
                  pointer: _Pointer | None) -> tuple[EpisodeFacts, dict | None, str]:
    """Facts of one finished episode (its scene set up in ``ctx``); also its pointer check and report column."""
    from lime_sim.geometry.camera import Intrinsics
    from lime_sim.geometry.se3 import motion_cost

    jp = cfg.judge.params
    family, kind = example["family"], example.get("kind", jp.get("kind", ""))
    threshold = float(jp.get("threshold", example["predicate"].get("threshold", 1.0)))
    inst, scene = ctx.target, ctx.scene
    if inst is None:
        raise ErrorBudgetError(f"episode {rec.get('episode_id')}: its config names no target (not a benchmark episode)")
    intr = Intrinsics.from_focal(cfg.camera.width, cfg.camera.height, cfg.camera.f)
    T0 = _pose(cfg.start_T_world_cam if cfg.start_T_world_cam is not None else example["start"]["T_world_cam"])
    T_ref = _pose(example["reference"]["T_world_cam"])
    goal = goal_pose(family, kind, inst, scene, intr, threshold, T0)
    column = _column(example, scene, inst)

    def gap(T: np.ndarray, judge: dict) -> float:
        if family == "target_approaching":
            d = judge.get("distance_m")
            d = aabb_distance(T[:3, 3], inst.aabb) if d is None else float(d)
            return max(0.0, d - threshold)
        return float(motion_cost(T, T_ref))

    def is_goal(T: np.ndarray, judge: dict) -> bool:
        if family == "target_approaching" and "stage1" in judge:
            return bool(judge["stage1"])
        return goal(T)

    def frame_of(T: np.ndarray, judge: dict, eligible: bool) -> Frame:
        return Frame(eligible=eligible, success=bool(judge.get("success", False)), goal=is_goal(T, judge),
                     gap=gap(T, judge), visible_px=int(judge.get("visible_px", 0) or 0))

    start_judge = (rec.get("judge") or {}).get("start") or {}
    frames = [frame_of(T0, start_judge, False)]
    crossed = []
    poses = [T0]
    for s in steps:
        T = _pose(s["T_world_cam"])
        poses.append(T)
        frames.append(frame_of(T, s.get("judge") or {}, bool(s.get("eligible", True))))
        crossed.append(crossed_goal(_pose(s["T_world_cam_before"]), T, goal))

    def render(T: np.ndarray) -> Observation:
        ctx.robot.set_state(T)
        return ctx.robot.observe({})

    ptr_out = None
    if pointer is not None and pointer.model is not None:
        obs0 = render(T0)
        p = pointer(obs0, cfg.intent.params.get("text", example["intent"]))
        if p is not None:
            ptr_out = pointer_check(p, obs0.seg == inst.id, pointer.grid)  # type: ignore[arg-type]

    def reason(k: int) -> str:
        return arrival_reason(family, kind, inst, render(poses[k]))

    facts = EpisodeFacts(status=str(rec.get("status", "ok")), family=family, kind=kind,
                         stopped_by=str(rec.get("stopped_by", "")), frames=frames, crossed=crossed,
                         pointer_error=None if ptr_out is None else ptr_out["error"], arrival_reason=reason)
    return facts, ptr_out, column


def _column(example: dict, scene: Scene, inst: Instance) -> str:
    """The report column of an example: its family, exploration split by the target's room vs the start's."""
    if example["family"] != "exploration":
        return str(example["family"])
    room = scene.room_of(np.asarray(example["start"]["T_world_cam"], dtype=np.float64)[:3, 3])
    return "exploration_here" if room is not None and room.name == inst.room else "exploration_elsewhere"


def _read_steps(run_dir: str, i: int) -> list[dict]:
    path = os.path.join(run_dir, "episodes", f"ep_{i:05d}", "steps.jsonl")
    if not os.path.isfile(path):
        raise ErrorBudgetError(f"{path}: missing (the error budget needs the steps recorder's step records)")
    out = []
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if line.strip():
                try:
                    out.append(json.loads(line))
                except ValueError:
                    raise ErrorBudgetError(f"{path}:{n}: not a JSON step record") from None
    return out


def _weights_sha(path: str) -> str | None:
    try:
        with open(os.path.join(path, "config.json"), encoding="utf-8") as f:
            return json.load(f).get("weights_sha256")
    except (OSError, ValueError, AttributeError):
        return None


def resolve_checkpoint(policy: dict, recorded: dict | None, explicit: str | None = None) -> tuple[str | None, str | None]:
    """The folder holding the weights a LIME run used, and a note when it is not the path the run names.

    The run's ``benchmark.json`` records the checkpoint's weights sha256: ``explicit`` must hold those weights;
    otherwise the path the run names is used when it still does, else the shipped checkpoints' folder is searched
    for them (a checkpoint that was renamed, or a shipped default that was replaced). Without a recorded hash the
    named path is taken as it is. :class:`ErrorBudgetError` when the weights are nowhere to be found.
    """
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    named = (policy.get("params") or {}).get("checkpoint") or str(DEFAULT_CHECKPOINT)
    want = (recorded or {}).get("weights_sha256")
    if explicit is not None:
        have = _weights_sha(explicit)
        if want and have != want:
            raise ErrorBudgetError(f"--checkpoint {explicit}: its weights (sha256 {str(have)[:12]}…) are not the ones the run "
                                   f"used ({want[:12]}…)")
        return explicit, f"checkpoint {named} given as {explicit}" if os.path.normpath(explicit) != os.path.normpath(named) else None
    if not want or _weights_sha(named) == want:
        return named, None
    root = DEFAULT_CHECKPOINT.parent
    for d in sorted(os.listdir(root)) if root.is_dir() else []:
        if _weights_sha(str(root / d)) == want:
            return str(root / d), (f"the run's checkpoint {named} no longer holds its weights (sha256 {want[:12]}…); "
                                   f"used {root.name}/{d}, which does")
    raise ErrorBudgetError(f"the run's LIME checkpoint {named} no longer holds the weights it used (sha256 {want[:12]}…) "
                           "and no shipped checkpoint does; pass --checkpoint DIR with those weights (the pointer check "
                           "runs the model)")


def _example_of(run_dir: str, i: int, lab: dict, cfg: EpisodeConfig, examples: dict) -> dict:
    """The benchmark example episode ``i`` ran; it must match the episode's scene seed, target and family."""
    ex = examples.get(lab["example"])
    if ex is None:
        raise ErrorBudgetError(f"{run_dir}: episode {i} names example {lab['example']!r}, which the benchmark file lacks")
    if ex["scene"]["seed"] != cfg.scene_seed or ex["target"]["name"] != cfg.target or ex["family"] != lab["family"]:
        raise ErrorBudgetError(f"{run_dir}: episode {i} does not match benchmark example {ex['id']} "
                               "(scene seed, target or family differ)")
    return ex


def _load_pointer(run_dir: str, worker: Worker, cfg: EpisodeConfig, policy_spec: dict, out: ErrorBudget, checkpoint: str | None) -> _Pointer:
    """The run's LIME checkpoint (where its weights are now) for the pointer check."""
    path, note = resolve_checkpoint(policy_spec, out.checkpoint, checkpoint)
    if note:
        out.warnings.append(note)
    try:
        pointer = _Pointer(worker.policy(cfg.policy.model_copy(update={"params": {**cfg.policy.params, "checkpoint": path}})))
    except (OSError, ValueError) as e:  # a moved or damaged checkpoint (CheckpointError is a ValueError)
        raise ErrorBudgetError(f"{run_dir}: cannot load the run's LIME checkpoint "
                               f"{path} for the pointer "
                               f"check: {e}") from None
    out.has_pointer = pointer.model is not None
    return pointer


def _episode_verdict(run_dir: str, i: int, cfg: EpisodeConfig, rec: dict, ex: dict, worker: Worker, out: ErrorBudget,
                     pointer: _Pointer | None) -> EpisodeVerdict:
    """One finished episode's verdict: an error, a success without a pointer to check, or its facts classified."""
    from lime_sim.tasks.episode import setup_episode, teardown

    ok = rec.get("status") == "ok"
    success = bool(ok and rec.get("success"))
    if not ok or (success and not out.has_pointer):  # nothing to set up: only the report column needs the scene
        if cfg.target is None:
            raise ErrorBudgetError(f"{run_dir}: episode {i} names no target (not a benchmark episode)")
        scene = worker.scene(cfg.scene, cfg.scene_seed)
        return EpisodeVerdict(i, ex["id"], ex["family"], _column(ex, scene, scene.by_name(cfg.target)),
                              ex.get("kind", ""), success, None if ok else "error", {})
    steps = _read_steps(run_dir, i)
    if not steps:
        raise ErrorBudgetError(f"{run_dir}: episode {i} finished without step records")
    ctx = setup_episode(cfg, worker)
    try:
        facts, ptr, column = episode_facts(cfg, rec, steps, ex, ctx, pointer)
        stage, detail = (None, {}) if success else classify(facts)
    finally:
        teardown(ctx)
    return EpisodeVerdict(i, ex["id"], ex["family"], column, facts.kind, success, stage, detail, ptr)


def error_budget(run_dir: str, benchmark: str | None = None, method: str | None = None, progress_bar: bool = False,
                 checkpoint: str | None = None) -> ErrorBudget:
    """Classify every failed episode of ``method`` in an evaluate run folder (module docstring).

    ``checkpoint``: where the weights of the run's LIME checkpoint are now (default: found by their recorded hash,
    :func:`resolve_checkpoint`)."""
    from lime_sim.tasks.worker import Worker

    rc, meta, recs = load_run(run_dir)
    m = pick_method(rc, method, run_dir)
    examples = check_benchmark(meta, benchmark, run_dir)
    cfgs = rc.episode_configs(run_dir)
    ids = [i for i, ov in enumerate(rc.overrides) if _labels(ov)["method"] == m]
    done = [i for i in ids if i in recs]
    if not done:
        raise ErrorBudgetError(f"{run_dir}: no finished episodes of method {m!r} yet")
    policy_spec = rc.overrides[ids[0]].get("policy") or {}
    out = ErrorBudget(run_dir, m, policy_spec, {k: meta.get(k) for k in ("version", "sha256", "subset", "n_examples")}, [],
                      missing=len(ids) - len(done), checkpoint=(meta.get("checkpoints") or {}).get(m))
    if out.missing:
        out.warnings.append(f"{out.missing} of {len(ids)} episodes of {m} have no result (left out; finish the run with --resume)")
    worker = Worker()
    bar = None
    if progress_bar:
        from tqdm import tqdm

        bar = tqdm(total=len(done), desc=f"error budget {out.label}", unit="ep", leave=False)
    try:
        pointer = None
        not_reproduced = 0
        for i in done:
            cfg, rec = cfgs[i], recs[i]
            ex = _example_of(run_dir, i, _labels(rc.overrides[i]), cfg, examples)
            if pointer is None and policy_spec.get("name") == "lime":
                pointer = _load_pointer(run_dir, worker, cfg, policy_spec, out, checkpoint)
            v = _episode_verdict(run_dir, i, cfg, rec, ex, worker, out, pointer)
            not_reproduced += v.stage == "arrived_not_reproduced"
            out.verdicts.append(v)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        worker.close()
    if not_reproduced:
        out.warnings.append(f"{not_reproduced} arrived frames were recognisable when rendered again (another renderer "
                            "than the run's?); their rows say 'not reproduced'")
    return out


# ------------------------------------------------------------------------------------------------ the report
def _cell(n: int, of: int) -> str:
    return f"{n} ({100.0 * n / of:.0f} %)" if of else "–"


def _pointer_rate(b: ErrorBudget, col: str, success: bool) -> str:
    vs = [v for v in b.verdicts if (col == "all" or v.column == col) and v.success == success and v.pointer is not None]
    if not vs:
        return "–"
    return f"{sum(bool(v.pointer and v.pointer['wrong']) for v in vs)} / {len(vs)}"


def _stage_table(budgets: list[ErrorBudget], counts: list[dict[str, dict[str, int]]], cols: list[tuple[str, str, int]],
                 head: Callable[[str, str, int], str], skip_empty: bool = False) -> list[str]:
    """Rows: episodes, successes, failures, then every stage (``n (% of the column's failures)``)."""
    empty = {"episodes": 0, "failures": 0, **dict.fromkeys(STAGE_KEYS, 0)}

    def get(k: int, c: str) -> dict[str, int]:
        return counts[k].get(c, empty)

    L = ["| | " + " | ".join(head(*c) for c in cols) + " |", "|---|" + "---|" * len(cols)]
    L.append("| episodes | " + " | ".join(str(get(k, c)["episodes"]) for c, _, k in cols) + " |")
    L.append("| successes | " + " | ".join(
        f"{get(k, c)['episodes'] - get(k, c)['failures']} ({100.0 * (1 - get(k, c)['failures'] / get(k, c)['episodes']):.0f} %)"
        if get(k, c)["episodes"] else "–" for c, _, k in cols) + " |")
    L.append("| **failures** | " + " | ".join(f"**{get(k, c)['failures']}**" for c, _, k in cols) + " |")
    for key, label in STAGES:
        n_any = any(get(k, c)[key] for c, _, k in cols)
        if not n_any and (key in OPTIONAL_STAGES or skip_empty):
            continue
        cells = []
        for c, _, k in cols:
            if key.startswith("pointer_") and not budgets[k].has_pointer:
                cells.append("n/a")
            else:
                cells.append(_cell(get(k, c)[key], get(k, c)["failures"]))
        L.append(f"| {label} | " + " | ".join(cells) + " |")
    return L


def budget_markdown(budgets: list[ErrorBudget], command: str | None = None) -> str:
    """The error-budget tables of one run, or of several side by side."""
    if not budgets:
        raise ValueError("budget_markdown needs at least one error budget")
    counts = [b.counts() for b in budgets]
    many = len(budgets) > 1
    labels = [b.label for b in budgets]
    if many and len(set(labels)) < len(labels):
        labels = [f"{lab} ({k + 1})" for k, lab in enumerate(labels)]
    cols = [(c, name, k) for c, name in COLUMNS for k in range(len(budgets))]

    def head(c: str, name: str, k: int) -> str:
        return f"{name} · {labels[k]}" if many else name

    L = ["# Error budget" + (f": {' vs '.join(labels)}" if many else f": {labels[0]}"), ""]
    if command:
        L += ["Regenerate with", "", "```", command, "```", ""]
    for k, b in enumerate(budgets):
        ck = (b.policy.get("params") or {}).get("checkpoint")
        spec = b.policy.get("name", "?") + (f"@{ck}" if ck else "")
        sha = (b.checkpoint or {}).get("weights_sha256")
        L.append(f"- **{labels[k]}**: `{b.run_dir}`, method `{b.method}` (`{spec}`"
                 + (f", weights sha256 `{sha[:12]}…`" if sha else "") + f"), benchmark {b.benchmark.get('version')} "
                 f"({b.benchmark.get('subset')}, sha256 `{str(b.benchmark.get('sha256'))[:16]}…`)"
                 + (f", {b.missing} episodes without a result" if b.missing else ""))
    L += ["", "Columns: TA target-approaching, EX exploration split by whether the target is in the start view's room, "
          "PS perspective-shift. Each failure counts in the first stage that matches, in the order of the rows "
          "(definitions below); % of the column's failures.", ""]
    L += _stage_table(budgets, counts, cols, head)
    kinds = [k for k in PS_KINDS if any(v.family == "perspective_shift" and v.kind == k for b in budgets for v in b.verdicts)]
    if kinds:
        def ps_kind(v: EpisodeVerdict) -> str | None:
            return v.kind if v.family == "perspective_shift" else None

        ps_counts = [b.counts(ps_kind) for b in budgets]
        ps_cols = [(kd, kd, k) for kd in kinds for k in range(len(budgets))]
        L += ["", "## Perspective-shift by predicate", "", "Same rows, the perspective-shift column split by the "
              "example's predicate (rows empty in every column left out).", ""]
        L += _stage_table(budgets, ps_counts, ps_cols, head, skip_empty=True)
    if any(b.has_pointer for b in budgets):
        L += ["", "## Start-view pointer, wrong / checked", "",
              "Read against the pointer row: how often the pointer was wrong where the episode succeeded anyway.", ""]
        L.append("| | " + " | ".join(head(*c) for c in cols) + " |")
        L.append("|---|" + "---|" * len(cols))
        for success, name in ((True, "successes"), (False, "failures")):
            L.append(f"| {name} | " + " | ".join(_pointer_rate(budgets[k], c, success) if budgets[k].has_pointer else "n/a"
                                                 for c, _, k in cols) + " |")
    if any(b.has_pointer for b in budgets):
        L += ["", "## Start-view pointer by target size", "",
              "Target-approaching and perspective-shift episodes (the target is in the start view), by the target's "
              "start-view area in patches of the model's grid: episodes, SR, pointer wrong, pointer says absent.", ""]
        L.append("| target area | " + " | ".join(f"{name}{f' · {labels[k]}' if many else ''}" for k in range(len(budgets))
                                                 for name in ("episodes", "SR", "pointer wrong", "says absent")) + " |")
        L.append("|---|" + "---|" * (4 * len(budgets)))
        for lo, hi, name in SIZE_BINS:
            cells = []
            for b in budgets:
                vs = [v for v in b.verdicts if v.family != "exploration" and v.pointer is not None
                      and lo <= v.pointer.get("target_patches", 0.0) < hi]
                n = len(vs)
                cells += [str(n)] + ([f"{100.0 * sum(f(v) for v in vs) / n:.0f} %" for f in (
                    lambda v: v.success, lambda v: bool(v.pointer["wrong"]), lambda v: v.pointer.get("error") == "absent")]
                    if n else ["–"] * 3)
            L.append(f"| {name} | " + " | ".join(cells) + " |")
    L += ["", "## Stage definitions (checked in this order; the first match counts)", "", *_definitions()]
    warn = [f"{labels[k]}: {w}" for k, b in enumerate(budgets) for w in b.warnings]
    if warn:
        L += ["", "## Warnings", "", *[f"- {w}" for w in warn]]
    return "\n".join(L) + "\n"


def _definitions() -> list[str]:
    return [
        "Frames: 0 is the start view, k the view after step k; eligible frames are within the motion budget. *Goal*: "
        "the camera is where the judge wants it, view conditions aside (TA: stage 1, distance to the target's AABB "
        "below the threshold; PS: the predicate with ideal visibility; EX: inside the target's room with its centre "
        "in the image). *Gap*: TA metres beyond the threshold, EX / PS motion cost (0.1 m or 10° per unit) to the "
        "example's reference pose. *Progress*: share of the start's gap closed at the best eligible frame.",
        "",
        "1. **episode error**: the episode errored.",
        "2. **success only past the budget**: the judge said success only at the frame that crossed the budget.",
        "3. **arrived, not recognisable**: the goal held at an eligible frame but no eligible frame passed the judge; "
        "reason at the arrived frame with the most target pixels, rendered again, first of: *target out of view* (no "
        f"pixel, centre outside the image), *cut off by the border* (< {MIN_IN_IMAGE:.0%} of its camera-facing surface "
        f"in the image), *occluded* (no pixel with its centre in the image, or < {MIN_UNOCCLUDED:.0%} unoccluded; PS "
        f"under: the line of sight to the region is blocked), *too few pixels* (< {MIN_VISIBLE_FRAC:.1%} of the image).",
        f"4. **pointer** (LIME with a target pointer), at the start view: *says absent* (the target has pixels there, "
        f"p(not in view) ≥ {POINTER_ABSENT}), *points elsewhere* (its expected position over the patch grid is more than "
        f"{POINTER_TOL_PATCHES:g} patch width from every target pixel), *sees a target the start view lacks* (no target "
        f"pixel, p(not in view) < {POINTER_ABSENT}).",
        "5. **overshoot**: an eligible step's straight segment passed through a goal pose its end frame missed.",
        f"6. **wrong direction**: progress below {PROGRESS_MIN:.0%}.",
        f"7. **closing in when budget / step limit ran out**: stopped on budget or step limit with the smallest gap "
        f"at one of the last {CLOSING_LAST} eligible frames.",
        "8. **too short (stalled)**: everything else: real progress, but the approach stalled, dithered or turned back.",
    ]


def budgets_markdown(run_dirs: Iterable[str], benchmark: str | None = None, method: str | None = None,
                     command: str | None = None, progress_bar: bool = False,
                     checkpoints: list[str] | None = None) -> tuple[str, list[ErrorBudget]]:
    """Error budgets of the run folders and their markdown (side by side when several); ``checkpoints[k]`` is the
    k-th run's ``checkpoint`` (:func:`error_budget`)."""
    dirs = list(run_dirs)
    cks: list[str | None] = list(checkpoints or [])
    if len(cks) > len(dirs):
        raise ErrorBudgetError(f"{len(cks)} --checkpoint for {len(dirs)} run folders (give at most one per folder, in order)")
    cks += [None] * (len(dirs) - len(cks))
    budgets = [error_budget(d, benchmark, method, progress_bar, ck or None) for d, ck in zip(dirs, cks, strict=True)]
    return budget_markdown(budgets, command), budgets


__all__ = ["COLUMNS", "STAGES", "EpisodeFacts", "ErrorBudget", "ErrorBudgetError", "Frame", "arrival_reason",
           "budget_markdown", "budgets_markdown", "classify", "error_budget", "pointer_check", "progress"]
