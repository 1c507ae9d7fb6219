"""The benchmark's error budget (``lime-sim evaluate errors``): stage classification and bad input.

Hand-made episodes whose failure stage is known: pure facts for every stage of the fixed order, and a
hand-written run folder on one scene of the shipped benchmark (the ``random`` policy, so no model is
loaded and no pointer checked) whose poses put each episode in a known stage.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from lime_sim.tasks.benchmark import errors as EB
from lime_sim.tasks.benchmark.errors import EpisodeFacts, ErrorBudgetError, Frame, classify

SCENE = 9043  # the quick subset's scene with a target-approaching and an exploration example
TA_ID, EX_ID = "s9043-p109-0", "s9043-p108-0"


# ------------------------------------------------------------------------------------------------ pure facts
def _f(gap: float, goal: bool = False, eligible: bool = True, success: bool = False, px: int = 0) -> Frame:
    return Frame(eligible=eligible, success=success, goal=goal, gap=gap, visible_px=px)


def _facts(frames, stopped_by="max_steps", crossed=None, pointer_error=None, reason=None, status="ok") -> EpisodeFacts:
    return EpisodeFacts(status=status, family="target_approaching", kind="approach", stopped_by=stopped_by,
                        frames=[_f(frames[0], eligible=False)] + [f if isinstance(f, Frame) else _f(f) for f in frames[1:]],
                        crossed=crossed or [False] * (len(frames) - 1), pointer_error=pointer_error, arrival_reason=reason)


def test_every_stage_from_hand_made_facts():
    assert classify(_facts([2.0, 2.0], status="error"))[0] == "error"
    # the judge said success only at the frame past the budget
    assert classify(_facts([2.0, 1.0, _f(0.0, goal=True, success=True, eligible=False)], stopped_by="budget"))[0] == "past_budget"
    # arrived twice; the reason is asked for the frame with the most target pixels
    asked = []
    st, info = classify(_facts([2.0, _f(0.0, goal=True, px=10), _f(0.0, goal=True, px=500), 0.5],
                               reason=lambda k: asked.append(k) or "arrived_cut_off"))
    assert (st, info["frame"], asked) == ("arrived_cut_off", 2, [2])
    # an arrival at an ineligible frame is not an arrival
    assert classify(_facts([2.0, 1.0, _f(0.0, goal=True, eligible=False)], stopped_by="budget"))[0] == "out_of_budget"
    # a pointer error outranks every motion stage, not an arrival
    assert classify(_facts([2.0, 2.5], pointer_error="elsewhere"))[0] == "pointer_elsewhere"
    assert classify(_facts([2.0, 1.0], pointer_error="absent"))[0] == "pointer_absent"
    assert classify(_facts([2.0, 1.0], pointer_error="phantom"))[0] == "pointer_phantom"
    with pytest.raises(ValueError, match="pointer error"):
        classify(_facts([2.0, 1.0], pointer_error="wrong"))
    assert classify(_facts([2.0, _f(0.0, goal=True)], pointer_error="absent", reason=lambda k: "arrived_occluded"))[0] == "arrived_occluded"
    # a step that passed through the goal and landed beyond it (even farther than the start)
    assert classify(_facts([2.0, 3.0, 3.0], crossed=[True, False], pointer_error=None))[0] == "overshoot"
    st, info = classify(_facts([2.0, 2.2, 1.7, 2.5]))
    assert st == "wrong_direction" and info["progress"] == pytest.approx(0.15)
    # closing in at the end (smallest gap in the last 3 eligible frames), by budget or step limit
    assert classify(_facts([2.0, 1.8, 1.5, 1.2, 1.0, 0.9], stopped_by="budget"))[0] == "out_of_budget"
    assert classify(_facts([2.0, 1.8, 1.5, 1.2, 1.0, 0.9], stopped_by="max_steps"))[0] == "out_of_budget"
    # the same approach stopped by the policy, or one that peaked early and went back: stalled
    assert classify(_facts([2.0, 1.8, 1.5, 1.2, 1.0, 0.9], stopped_by="policy_stop"))[0] == "stalled"
    assert classify(_facts([2.0, 1.0, 1.2, 1.4, 1.5, 1.5]))[0] == "stalled"


def test_progress_and_order():
    assert EB.progress([_f(0.0)]) == 1.0
    assert EB.progress([_f(2.0), _f(1.0, eligible=False)]) == 0.0  # no eligible frame
    assert EB.progress([_f(2.0), _f(1.5), _f(0.5)]) == pytest.approx(0.75)
    keys = [k for k, _ in EB.STAGES]
    assert len(set(keys)) == len(keys)
    assert keys.index("past_budget") < keys.index("arrived_cut_off") < keys.index("pointer_absent") \
        < keys.index("overshoot") < keys.index("wrong_direction") < keys.index("out_of_budget") < keys.index("stalled")
    with pytest.raises(ValueError, match="arrived_"):
        classify(_facts([2.0, _f(0.0, goal=True)], reason=lambda k: "stalled"))


def test_pointer_check():
    grid = (9, 16)
    # patch centres map to ±1: u = -1 is the centre of the first column
    assert EB.pointer_pixel({"u": -1.0, "v": -1.0}, grid, 640, 360) == pytest.approx((19.5, 19.5))
    assert EB.pointer_pixel({"u": 1.0, "v": 1.0}, grid, 640, 360) == pytest.approx((619.5, 339.5))
    mask = np.zeros((360, 640), bool)
    mask[170:190, 300:340] = True
    near = {"not_in_view": 0.1, "u": 0.0, "v": 0.0}  # pixel (319.5, 179.5)
    assert EB.pointer_check(near, mask, grid)["error"] is None
    assert EB.pointer_check(near, mask, grid)["distance_px"] == pytest.approx(0.7)  # to the nearest pixel centre
    assert EB.pointer_check({**near, "not_in_view": 0.7}, mask, grid)["error"] == "absent"
    assert EB.pointer_check({"not_in_view": 0.1, "u": -1.0, "v": 1.0}, mask, grid)["error"] == "elsewhere"
    # one patch (40 px at 640 px over 16 columns) is the tolerance; each 1/15 of u is half a patch
    assert EB.pointer_check({"not_in_view": 0.1, "u": 2 / 15, "v": 0.0}, mask, grid)["distance_px"] == pytest.approx(20.5)
    assert EB.pointer_check({"not_in_view": 0.1, "u": 2 / 15, "v": 0.0}, mask, grid)["error"] is None
    assert EB.pointer_check({"not_in_view": 0.1, "u": 3 / 15, "v": 0.0}, mask, grid)["error"] == "elsewhere"  # 40.5 px
    empty = np.zeros_like(mask)
    assert EB.pointer_check({"not_in_view": 0.9, "u": 0, "v": 0}, empty, grid)["error"] is None
    assert EB.pointer_check({"not_in_view": 0.2, "u": 0, "v": 0}, empty, grid)["error"] == "phantom"


# ------------------------------------------------------------------------------------------------ a hand-written run folder
def _yaw(T: np.ndarray, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    out = T.copy()
    out[:3, :3] = R @ T[:3, :3]
    return out


def _at(T: np.ndarray, p) -> np.ndarray:
    out = T.copy()
    out[:3, 3] = p
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A run folder: 8 hand-made episodes of one target-approaching example and one of an exploration example."""
    from lime_sim.tasks.benchmark.evaluate import benchmark_meta, evaluate_run_config
    from lime_sim.tasks.benchmark.judges import aabb_distance
    from lime_sim.tasks.runs import RunConfig

    rc0, body = evaluate_run_config(["random"], runs=1, subset="quick")
    ovs = {ov["labels"]["example"]: ov for ov in rc0.overrides}
    exs = {e["id"]: e for e in body["examples"]}
    ta, ex = exs[TA_ID], exs[EX_ID]
    lo, hi = (np.array(v) for v in ta["target"]["aabb"])
    thr = ta["predicate"]["threshold"]
    T0, Tref = np.array(ta["start"]["T_world_cam"]), np.array(ta["reference"]["T_world_cam"])
    c0, cref, ctr = T0[:3, 3], Tref[:3, 3], (lo + hi) / 2

    def judge(T, success=False, px=0):
        d = aabb_distance(T[:3, 3], (lo, hi))
        return {"distance_m": d, "stage1": d < thr, "success": success, "visible_px": px, "recognisable": success}

    def toward(f):  # the start pose moved a share f of the way to the reference
        return _at(T0, c0 + f * (cref - c0))

    away = (c0 - ctr) / np.linalg.norm(c0 - ctr)
    beyond = ctr - away * (np.linalg.norm(c0 - ctr) + thr + 0.6)
    cases = {  # name: (stage, poses after each step, stopped_by, flags)
        "wrong_direction": ("wrong_direction", [_at(T0, c0 + away * 0.4 * k) for k in (1, 2, 3)], "max_steps", {}),
        "arrived_out_of_view": ("arrived_out_of_view", [toward(0.5), _yaw(Tref, np.pi)], "max_steps", {}),
        "past_budget": ("past_budget", [toward(0.5), Tref], "budget", {"last_success": True, "last_ineligible": True}),
        "overshoot": ("overshoot", [_at(T0, beyond)], "max_steps", {}),
        "stalled": ("stalled", [toward(0.6), T0, T0, T0, T0], "max_steps", {}),
        "out_of_budget": ("out_of_budget", [toward(0.2), toward(0.4), toward(0.5)], "budget", {}),
        "error": ("error", [], "", {"error": True}),
        "success": (None, [Tref], "max_steps", {"ok": True}),
    }
    d = tmp_path_factory.mktemp("eb") / "run"
    os.makedirs(d / "episodes")
    overrides, lines = [], []
    for i, (_name, (_stage, poses, stopped, fl)) in enumerate(cases.items()):
        overrides.append(ovs[TA_ID])
        rec = {"episode_id": i, "status": "error" if fl.get("error") else "ok", "success": bool(fl.get("ok")),
               "ca_success": False, "success_step": 1 if fl.get("ok") else None, "steps": len(poses), "stopped_by": stopped,
               "judge": {"start": judge(T0, px=900)}, "error": "RuntimeError: boom" if fl.get("error") else None}
        lines.append(rec)
        epd = d / "episodes" / f"ep_{i:05d}"
        os.makedirs(epd)
        with open(epd / "steps.jsonl", "w") as f:
            prev = T0
            for k, T in enumerate(poses, 1):
                last = k == len(poses)
                ok_here = bool(fl.get("ok")) or (last and fl.get("last_success", False))
                f.write(json.dumps({"step": k, "T_world_cam_before": prev.tolist(), "T_world_cam": T.tolist(),
                                    "eligible": not (last and fl.get("last_ineligible", False)),
                                    "judge": judge(T, success=ok_here, px=900 if ok_here else 0)}) + "\n")
                prev = T
    # one exploration failure: the camera backs off from the start, away from the reference view
    E0, Eref = np.array(ex["start"]["T_world_cam"]), np.array(ex["reference"]["T_world_cam"])
    back = (E0[:3, 3] - Eref[:3, 3]) / np.linalg.norm(E0[:3, 3] - Eref[:3, 3])
    overrides.append(ovs[EX_ID])
    lines.append({"episode_id": len(cases), "status": "ok", "success": False, "stopped_by": "max_steps",
                  "judge": {"start": {"success": False, "visible_px": 0}}})
    os.makedirs(d / "episodes" / f"ep_{len(cases):05d}")
    with open(d / "episodes" / f"ep_{len(cases):05d}" / "steps.jsonl", "w") as f:
        f.write(json.dumps({"step": 1, "T_world_cam_before": E0.tolist(), "T_world_cam": _at(E0, E0[:3, 3] + back).tolist(),
                            "eligible": True, "judge": {"success": False, "visible_px": 0}}) + "\n")
    rc = RunConfig(task="evaluate", seed=0, episode=rc0.episode, overrides=[*overrides, ovs[TA_ID]])  # the last never ran
    with open(d / "config.yaml", "w") as f:
        yaml.safe_dump({"type": "lime_sim.tasks.runs.RunConfig", **rc.model_dump(mode="json")}, f, sort_keys=False)
    with open(d / "benchmark.json", "w") as f:
        json.dump(benchmark_meta(body, "quick", rc), f)
    with open(d / "episodes.jsonl", "w") as f:
        f.writelines(json.dumps(r) + "\n" for r in lines)
    return str(d), {i: c[0] for i, c in enumerate(cases.values())}


@pytest.fixture(scope="module")
def budget(run_dir):
    return EB.error_budget(run_dir[0])


def test_run_folder_stages(run_dir, budget):
    want = run_dir[1]
    got = {v.episode_id: v.stage for v in budget.verdicts}
    assert {i: got[i] for i in want} == want
    assert budget.missing == 1 and any("have no result" in w for w in budget.warnings)
    assert budget.has_pointer is False  # the random policy has no pointer: its row says n/a
    ex = [v for v in budget.verdicts if v.family == "exploration"]
    # the duck is in the living room, the start view in the office
    assert [(v.column, v.stage) for v in ex] == [("exploration_elsewhere", "wrong_direction")]
    c = budget.counts()
    assert c["target_approaching"]["episodes"] == 8 and c["target_approaching"]["failures"] == 7
    assert c["all"]["failures"] == 8 and c["exploration_elsewhere"]["wrong_direction"] == 1


def test_markdown_single_and_side_by_side(budget):
    md = EB.budget_markdown([budget], command="lime-sim evaluate errors X")
    assert "lime-sim evaluate errors X" in md
    row = next(line for line in md.splitlines() if line.startswith("| not arrived: wrong direction"))
    assert row.split("|")[1:7] == [" not arrived: wrong direction (progress < 25 %) ", " 1 (14 %) ", " – ", " 1 (100 %) ", " – ", " 2 (25 %) "]
    assert "| not arrived: pointer says absent, target in the start view | n/a |" in md
    assert "not reproduced" not in md  # an optional row, absent when empty
    two = EB.budget_markdown([budget, budget])
    head = next(line for line in two.splitlines() if line.startswith("| | TA"))
    assert head.count("|") == 12 and "TA · run (1)" in head and "TA · run (2)" in head


def test_pointer_tables_and_json_round_trip():
    def v(i, fam, col, success, stage, err, patches):
        ptr = {"not_in_view": 0.9 if err == "absent" else 0.1, "target_px": int(1600 * patches),
               "target_patches": patches, "error": err, "wrong": err is not None}
        return EB.EpisodeVerdict(i, f"x{i}", fam, col, "approach", success, stage, {}, ptr)

    b = EB.ErrorBudget("runs/a", "lime", {"name": "lime", "params": {"checkpoint": "ck"}}, {"version": "v", "sha256": "s" * 64},
                       [v(0, "target_approaching", "target_approaching", True, None, None, 5.0),
                        v(1, "target_approaching", "target_approaching", False, "pointer_absent", "absent", 0.2),
                        v(2, "target_approaching", "target_approaching", True, None, "elsewhere", 0.5),
                        v(3, "exploration", "exploration_here", False, "pointer_phantom", "phantom", 0.0)],
                       has_pointer=True, checkpoint={"weights_sha256": "abcdef" * 10})
    md = EB.budget_markdown([b])
    assert "`lime@ck`, weights sha256 `abcdefabcdef…`" in md
    assert "| not arrived: pointer says absent, target in the start view | 1 (100 %) | 0 (0 %) | – | – | 1 (50 %) |" in md
    assert "| successes | 1 / 2 | – | – | – | 1 / 2 |" in md  # pointer wrong where the episode succeeded anyway
    assert "| < 1/3 patch | 1 | 0 % | 100 % | 100 % |" in md  # exploration (no target in view) left out
    assert "| 1/3 – 1 patch | 1 | 100 % | 100 % | 0 % |" in md and "| ≥ 3 patches | 1 | 100 % | 0 % | 0 % |" in md
    again = EB.ErrorBudget.from_dict(json.loads(json.dumps(b.to_dict())))
    assert EB.budget_markdown([again]) == md


def test_cli(run_dir, budget, tmp_path, monkeypatch):
    from lime_sim.cli.main import app

    seen = []  # the command is thin: reuse the module's budget instead of classifying the folder again
    monkeypatch.setattr(EB, "error_budget", lambda d, b, m, p, c: seen.append((d, b, m)) or budget)

    out = tmp_path / "docs" / "eb.md"
    r = CliRunner().invoke(app, ["evaluate", "errors", run_dir[0], "--quiet", "--out", str(out), "--json", str(tmp_path / "eb.json")])
    assert r.exit_code == 0, r.output
    assert out.read_text().startswith("# Error budget: run")
    data = json.loads((tmp_path / "eb.json").read_text())
    assert data[0]["counts"]["all"]["error"] == 1 and len(data[0]["episodes"]) == 9
    assert seen == [(run_dir[0], None, None)]
    r = CliRunner().invoke(app, ["evaluate", "errors", run_dir[0], "--against", str(tmp_path / "b"), "--method", "random",
                                 "--benchmark", "B.json", "--quiet"])
    assert r.exit_code == 0, r.output
    assert seen[1:] == [(run_dir[0], "B.json", "random"), (str(tmp_path / "b"), "B.json", "random")]
    assert "TA · run (1)" in r.output and "--against" in r.output  # side by side, and the command at the top


# ------------------------------------------------------------------------------------------------ bad input
def test_bad_run_folders(tmp_path, run_dir):
    import shutil

    with pytest.raises(ErrorBudgetError, match="no such folder"):
        EB.load_run(str(tmp_path / "nope"))
    (tmp_path / "file").write_text("x")
    with pytest.raises(ErrorBudgetError, match="not a folder"):
        EB.load_run(str(tmp_path / "file"))
    with pytest.raises(ErrorBudgetError, match="not a run folder"):
        EB.load_run(str(tmp_path))
    other = tmp_path / "scan"
    os.makedirs(other)
    (other / "config.yaml").write_text(yaml.safe_dump({"task": "scan", "episodes": 1}))
    with pytest.raises(ErrorBudgetError, match="'scan' run, not an evaluate run"):
        EB.load_run(str(other))
    d = tmp_path / "copy"
    shutil.copytree(run_dir[0], d)
    with pytest.raises(ErrorBudgetError, match="no method 'oracle'"):
        EB.error_budget(str(d), method="oracle")
    meta = json.loads((d / "benchmark.json").read_text())
    (d / "benchmark.json").write_text(json.dumps({**meta, "sha256": "0" * 64}))
    with pytest.raises(ErrorBudgetError, match="pass --benchmark the file the run was made with"):
        EB.error_budget(str(d))
    with pytest.raises(ErrorBudgetError, match=r"--benchmark .*not found"):
        EB.error_budget(str(d), benchmark=str(tmp_path / "missing.json"))
    (d / "benchmark.json").write_text(json.dumps(meta))
    os.remove(d / "episodes" / "ep_00000" / "steps.jsonl")
    with pytest.raises(ErrorBudgetError, match=r"steps\.jsonl: missing"):
        EB.error_budget(str(d))
    os.remove(d / "benchmark.json")
    with pytest.raises(ErrorBudgetError, match=r"no benchmark\.json"):
        EB.load_run(str(d))
    (d / "benchmark.json").write_text(json.dumps(meta))
    cfg = yaml.safe_load((d / "config.yaml").read_text())
    for ov in cfg["overrides"]:
        ov["policy"] = {"name": "lime", "params": {"checkpoint": str(tmp_path / "gone")}}
    (d / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    with pytest.raises(ErrorBudgetError, match="cannot load the run's LIME checkpoint"):
        EB.error_budget(str(d))
    (d / "episodes.jsonl").write_text("")
    with pytest.raises(ErrorBudgetError, match="no finished episodes"):
        EB.load_run(str(d))


def test_checkpoint_found_by_its_weights(tmp_path, monkeypatch):
    import lime_sim.policy.lime as L

    def ck(name, sha):
        os.makedirs(tmp_path / name)
        (tmp_path / name / "config.json").write_text(json.dumps({"weights_sha256": sha}))
        return str(tmp_path / name)

    monkeypatch.setattr(L, "DEFAULT_CHECKPOINT", tmp_path / "lime-small")
    ck("lime-small", "b" * 64)  # the shipped default now holds other weights
    moved = ck("lime-small-v9", "a" * 64)
    pol = {"name": "lime", "params": {"checkpoint": str(tmp_path / "lime-small-v7")}}  # renamed away since the run
    rec = {"weights_sha256": "a" * 64}
    assert EB.resolve_checkpoint(pol, rec) == (moved, EB.resolve_checkpoint(pol, rec)[1])
    assert "no longer holds its weights" in EB.resolve_checkpoint(pol, rec)[1]
    # the run's default checkpoint (no path in its spec) whose folder was replaced: found by hash as well
    assert EB.resolve_checkpoint({"name": "lime", "params": {}}, rec)[0] == moved
    assert EB.resolve_checkpoint({"name": "lime", "params": {}}, {"weights_sha256": "b" * 64}) == (str(tmp_path / "lime-small"), None)
    assert EB.resolve_checkpoint(pol, None) == (str(tmp_path / "lime-small-v7"), None)  # nothing recorded: as named
    assert EB.resolve_checkpoint(pol, rec, explicit=moved)[0] == moved
    with pytest.raises(ErrorBudgetError, match="not the ones the run used"):
        EB.resolve_checkpoint(pol, rec, explicit=str(tmp_path / "lime-small"))
    with pytest.raises(ErrorBudgetError, match="pass --checkpoint"):
        EB.resolve_checkpoint(pol, {"weights_sha256": "c" * 64})
    with pytest.raises(ErrorBudgetError, match="2 --checkpoint for 1 run folders"):
        EB.budgets_markdown(["x"], checkpoints=["a", "b"])


def test_cli_bad_input(run_dir, tmp_path):
    from lime_sim.cli.main import app

    runner = CliRunner()
    r = runner.invoke(app, ["evaluate", "errors", str(tmp_path)])
    assert r.exit_code == 2 and "not a run folder" in r.output
    r = runner.invoke(app, ["evaluate", "errors", run_dir[0], run_dir[0]])
    assert r.exit_code == 2 and "given twice" in r.output
    r = runner.invoke(app, ["evaluate", "errors", run_dir[0], run_dir[0], "--against", str(tmp_path)])
    assert r.exit_code == 2 and "one or two run folders" in r.output
    r = runner.invoke(app, ["evaluate", "errors", run_dir[0], "--out", str(tmp_path)])
    assert r.exit_code == 2 and "is a folder" in r.output
