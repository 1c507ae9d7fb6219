"""Navigation's own stop: the arrival rule on hand-made proposals and depth, episodes that end by it, the table's two SR
columns, the oracle's privileged stop, and a check that the rule reads no ground truth."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from lime_sim.policy.base import POLICIES, PolicyConfig, Proposal, check_request
from lime_sim.tasks.nav_stop import ArrivalRule, pointed_depth

SMALL = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}


def _prop(p: float | None, u: float = 0.0, v: float = 0.0, move: float = 0.3, n: int = 5) -> Proposal:
    T = np.repeat(np.eye(4)[None], n, axis=0)
    T[:, 2, 3] = move  # forward along the optical axis
    info = {} if p is None else {"pointer": {"not_in_view": p, "u": u, "v": v}}
    return Proposal(T_cam_target=T, info=info)


def _depth(near: float = 0.9, far: float = 4.0) -> np.ndarray:
    d = np.full((90, 160), far, dtype=np.float32)
    d[:, 120:] = near  # the right quarter of the image is near
    return d


# ------------------------------------------------------------------------------------------- the rule
def test_rule_stops_when_the_pointed_object_is_near_and_in_view():
    rule = ArrivalRule(max_not_in_view=0.5, max_depth_m=1.2)
    ok, sig = rule.decide(_depth(), _prop(0.1, u=0.8, v=0.0))
    assert ArrivalRule(edge=1.0).decide(_depth(), _prop(0.1, u=0.95))[0]  # the border is only excluded by ``edge``
    assert ok and sig["depth_m"] == pytest.approx(0.9, abs=1e-6)
    assert sig["move_m"] == pytest.approx(0.3)


@pytest.mark.parametrize("prop,why", [
    (_prop(0.1, u=-0.8), "pointed at the far part"),
    (_prop(0.9, u=0.8), "the pointer says the target is not in view"),
    (_prop(None), "no pointer at all (random, explorer)"),
    (_prop(float("nan"), u=0.8), "a non-finite pointer"),
    (_prop(0.1, u=0.95), "near, but at the image border (cut off, or the floor)"),
])
def test_rule_does_not_stop(prop, why):
    ok, _ = ArrivalRule().decide(_depth(), prop)
    assert not ok, why


def test_rule_move_limit_and_missing_depth():
    near = _prop(0.1, u=0.8, move=0.8)
    assert ArrivalRule().decide(_depth(), near)[0]
    assert not ArrivalRule(max_move_m=0.5).decide(_depth(), near)[0]  # the policy still wants to walk on
    d = _depth()
    d[:, 120:] = 0.0  # no depth return where it points: far, never "arrived"
    ok, sig = ArrivalRule().decide(d, near)
    assert not ok and sig["depth_m"] == float("inf")


def test_a_look_without_depth_return_is_recorded_as_none_and_replays_as_far():
    """A pointed window with no depth return reads inf; a step record holds None there (JSON has no inf: an episode
    of the v12 val run once failed to write its step), and the rule and its replay read None as far."""
    from lime_sim.tasks.nav_stop import look_value
    from lime_sim.tasks.recorders import dumps

    d = _depth()
    d[:, 120:] = 0.0
    _, sig = ArrivalRule(max_depth_m=100.0).decide(d, _prop(0.1, u=0.8, move=0.8))
    rec = {k: look_value(v) for k, v in sig.items()}
    assert rec["depth_m"] is None and rec["not_in_view"] == pytest.approx(0.1)
    assert json.loads(dumps(rec)) == rec  # writes (allow_nan=False) and reads back
    assert not ArrivalRule(max_depth_m=100.0).arrived(rec)
    assert ArrivalRule(max_depth_m=100.0).arrived({**rec, "depth_m": 0.9})
    assert look_value(True) is True and look_value(np.bool_(False)) is False and look_value(np.float32(0.5)) == 0.5
    assert look_value(float("nan")) is None and look_value(-np.inf) is None


def test_pointed_depth_maps_the_pointer_over_the_image_and_ignores_holes():
    d = np.arange(90 * 160, dtype=np.float64).reshape(90, 160) + 1.0
    assert pointed_depth(d, -1, -1, window=0.0) == pytest.approx(np.median(d[:2, :2]))  # top-left corner, clipped window
    assert pointed_depth(d, 1, 1, window=0.0) == pytest.approx(np.median(d[-2:, -2:]))
    assert pointed_depth(d, 5.0, -7.0, window=0.0) == pointed_depth(d, 1.0, -1.0, window=0.0)  # clipped to the image
    d[40:50, 75:85] = 0.0
    d[45, 80] = 2.5
    assert pointed_depth(d, 0.0, 0.0, window=0.01) == 2.5  # the only return in the window


def test_rule_rejects_bad_thresholds():
    for kw in ({"max_not_in_view": 1.5}, {"max_depth_m": 0.0}, {"window": 0.9}, {"max_move_m": -1.0}, {"edge": 0.0}):
        with pytest.raises(ValueError):
            ArrivalRule(**kw)


# ------------------------------------------------------------------------------------------- the oracle
def test_oracle_stops_only_at_its_goal_when_asked():
    from lime_sim.geometry.camera import Intrinsics
    from lime_sim.geometry.se3 import look_at
    from lime_sim.observation import Observation
    from lime_sim.policy import make_policy

    G = look_at(np.array([1.0, 2.0, 1.5]), np.array([3.0, 2.0, 1.0]))
    far = look_at(np.array([-2.0, 2.0, 1.5]), np.array([3.0, 2.0, 1.0]))
    pol = make_policy("oracle")
    intr = Intrinsics.from_focal(160, 90, 75.0)

    def stop(T, tgt):
        obs = Observation(np.zeros((90, 160, 3), np.uint8), np.ones((90, 160), np.float32), np.zeros((90, 160), np.int32),
                          intr, T, {"target": tgt})
        return pol.propose(obs, "go to the sofa", 3, np.random.default_rng(0)).stop

    asked = {"T_world_goal": G, "stop_at_goal": {"m": 0.15, "deg": 10.0}}
    assert stop(G, asked) and not stop(far, asked)
    near = G.copy()
    near[:3, 3] += [0.1, 0.0, 0.0]
    assert stop(near, asked)
    assert not stop(G, {"T_world_goal": G})  # the benchmark and scans never ask: no stop there


# ------------------------------------------------------------------------------------------- the table
def _rec(ever: bool, final: bool, stopped_by: str, spl: float = 0.5, status: str = "ok") -> dict:
    return {"status": status, "success": ever, "stopped_by": stopped_by, "steps": 3,
            "metrics": {"spl": spl if final else 0.0, "final_success": final, "base_path_m": 4.0, "shortest_path_m": 3.0,
                        "planning_total_ms": 10.0, "collisions": 0, "min_clearance_m": 0.3, "min_base_clearance_m": 0.1}}


def test_table_has_the_own_stop_sr_and_the_ever_within_sr():
    from lime_sim.tasks.nav_task import NavigateTask
    from lime_sim.tasks.navigation import nav_success, nav_table, nav_table_markdown

    recs = [
        _rec(True, True, "own_stop", 0.8),    # stopped itself where the judge accepts: a success
        _rec(True, False, "own_stop"),        # was within, stopped elsewhere
        _rec(True, True, "max_steps", 0.7),   # on a good frame when the steps ran out, but never stopped: a failure
        _rec(False, False, "max_steps"),
        _rec(True, True, "policy_stop", 0.6),  # the policy's own stop flag (the oracle)
        _rec(False, False, "own_stop", status="error"),
    ]
    t = nav_table(recs)
    assert t["episodes"] == 6 and t["errors"] == 1
    assert t["SR"] == pytest.approx(2 / 5)
    assert t["SR_ever_within"] == pytest.approx(4 / 5)
    assert t["SPL"] == pytest.approx((0.8 + 0.6) / 5)
    assert t["stopped"] == pytest.approx(3 / 5)
    md = nav_table_markdown({"lime": t})
    assert "| SR | SR ever within | SPL |" in md and "| lime | 6 | 0.40 | 0.80 | 0.28 | 0.60 |" in md
    assert [nav_success(r) for r in recs] == [True, False, False, False, True, False]
    # the judge's stop (--stop judge, and records from before the own stop) counts as that run's stop
    assert nav_success(_rec(True, True, "success")) and nav_success({"status": "ok", "success": True, "stopped_by": "success",
                                                                     "metrics": {"spl": 0.5}})
    out = NavigateTask().outcome(recs[2])
    assert not out.success and out.metrics["spl"] == 0.0 and out.metrics["ever_within"] == 1.0


def test_episode_configs_stop_by_the_robot_or_by_the_judge():
    from lime_sim.tasks.navigation import NAV_STRATEGY, draw_episode, nav_episode_config
    from lime_sim.world.catalog import load_scene

    d = draw_episode(load_scene("two_rooms"), np.random.default_rng(0), target="silver fridge", verify_view=False)
    own = nav_episode_config("two_rooms", 0, d)
    assert own.stop.name == "nav_own" and not own.stop.stop_on_success and own.strategy.name == NAV_STRATEGY
    assert own.extras["target"]["stop_at_goal"]
    old = nav_episode_config("two_rooms", 0, d, stop="judge")
    assert old.stop.name == "default" and old.stop.stop_on_success and "stop_at_goal" not in old.extras["target"]
    with pytest.raises(ValueError, match="own"):
        nav_episode_config("two_rooms", 0, d, stop="never")


def test_navigation_gives_its_strategies_the_overshoot_guard():
    from lime_sim.selection import make_strategy
    from lime_sim.tasks.navigation import NAV_KEEP_M, draw_episode, nav_episode_config
    from lime_sim.world.catalog import load_scene

    d = draw_episode(load_scene("two_rooms"), np.random.default_rng(0), target="silver fridge", verify_view=False)
    assert NAV_KEEP_M is not None
    cfg = nav_episode_config("two_rooms", 0, d)
    assert cfg.strategy.params == {"keep_m": NAV_KEEP_M}
    assert make_strategy(cfg.strategy.name, **cfg.strategy.params).keep_m == NAV_KEEP_M  # what the loop builds
    assert nav_episode_config("two_rooms", 0, d, strategy="frontier_then_mean").strategy.params == {"keep_m": NAV_KEEP_M}
    assert nav_episode_config("two_rooms", 0, d, strategy="mean").strategy.params == {}  # no guard to give


# ------------------------------------------------------------------------------------------- episodes
@POLICIES.register("_nav_stop_test_pointer")
@dataclass
class _PointerConfig(PolicyConfig):
    """Test policy: a small step forward, and a pointer read from the image only (like LIME)."""

    def build(self):
        return _Pointer()


class _Pointer:
    name = "_nav_stop_test_pointer"

    def propose(self, observation, intent, n_samples, rng):
        check_request(observation, intent, n_samples, rng)
        g = observation.rgb.astype(np.float64).mean(axis=2)
        iy, ix = np.unravel_index(int(np.argmax(g)), g.shape)  # "the target": the brightest pixel
        H, W = g.shape
        T = np.repeat(np.eye(4)[None], n_samples, axis=0)
        T[:, 2, 3] = 0.3 + 0.05 * rng.uniform(size=n_samples)
        return Proposal(T_cam_target=T, info={"pointer": {"not_in_view": float(1.0 - g.max() / 255.0),
                                                          "u": 2 * ix / (W - 1) - 1, "v": 2 * iy / (H - 1) - 1}})


_LOOK = __import__("lime_sim.tasks.nav_stop", fromlist=["OwnStop"]).OwnStop.look


def _episode(monkeypatch, rule: ArrivalRule, poison: bool = False, steps: int = 2, stop: str = "own",
             strategy: str = "mean"):
    import lime_sim.tasks.nav_stop as S
    from lime_sim.tasks.config import Component
    from lime_sim.tasks.episode import run_episode
    from lime_sim.tasks.navigation import draw_episode, nav_episode_config
    from lime_sim.world.catalog import load_scene

    monkeypatch.setattr(S, "OWN_STOP", rule)
    looks: list[dict] = []
    orig = _LOOK  # the rule's own look (not one a previous call wrapped)

    def look(self, ctx, step):
        out = orig(self, ctx, step)
        looks.append(dict(out[1]))
        return out

    monkeypatch.setattr(S.OwnStop, "look", look)
    d = draw_episode(load_scene("two_rooms"), np.random.default_rng(0), target="silver fridge", verify_view=False)
    cfg = nav_episode_config("two_rooms", 0, d, "_nav_stop_test_pointer", strategy=strategy, renderer="tiny", camera=SMALL,
                             steps=steps, pictures=False, stop=stop)
    if poison:  # another target, a goal far away, a judge that never succeeds: what the rule must not read
        bad = np.eye(4)
        bad[:3, 3] = [99.0, 99.0, 99.0]
        cfg = cfg.model_copy(update={"target": "blue sofa", "extras": {"target": {"T_world_goal": bad.tolist()}},
                                     "judge": Component(name="none")})
    r = run_episode(cfg)
    assert r.status == "ok", r.error
    return r, looks


def test_an_episode_ends_by_the_robots_own_stop(monkeypatch):
    r, looks = _episode(monkeypatch, ArrivalRule(max_not_in_view=1.0, max_depth_m=100.0, edge=1.0))
    assert r.stopped_by == "own_stop" and r.steps == 1 and len(looks) == 1
    assert r.metrics["final_success"] is False  # the judge only scored the frame it stopped in
    r, looks = _episode(monkeypatch, ArrivalRule(max_not_in_view=0.0, edge=1.0))  # never in view: the step limit ends it
    assert r.stopped_by == "max_steps" and r.steps == 2 and len(looks) == 2


def test_look_only_records_the_look_in_every_step_and_never_stops_on_it(monkeypatch):
    import lime_sim.tasks.nav_stop as S

    seen: list[tuple] = []
    orig = S.OwnStop.should_stop

    def should_stop(self, ctx, step, success_so_far):
        why = orig(self, ctx, step, success_so_far)
        seen.append((type(self).__name__, step.step, dict(step.stop_look), step.T_world_cam.round(9).tolist(), why))
        return why

    monkeypatch.setattr(S.OwnStop, "should_stop", should_stop)
    rule = ArrivalRule(max_not_in_view=1.0, max_depth_m=100.0, edge=1.0)  # fires at once under the own stop
    own, _ = _episode(monkeypatch, rule, steps=3)
    n_own = len(seen)
    look, _ = _episode(monkeypatch, rule, steps=3, stop="look")
    assert own.stopped_by == "own_stop" and own.steps == 1 and n_own == 1
    assert look.stopped_by == "max_steps" and look.steps == 3
    lk = seen[n_own:]
    assert [x[0] for x in lk] == ["LookOnly"] * 3 and [x[4] for x in lk] == [None, None, "max_steps"]
    assert all(x[2]["arrived"] is True and "depth_m" in x[2] and "not_in_view" in x[2] for x in lk)
    assert seen[0][1:4] == lk[0][1:4]  # the own-stop episode is the look-only one's prefix: same look, same pose


def test_the_own_stop_reads_no_ground_truth(monkeypatch):
    """Another target, a garbage goal and no judge: the rule sees the same inputs and decides the same."""
    rule = ArrivalRule(max_not_in_view=1.0, max_depth_m=4.0, edge=1.0)  # the pointed depth falls below 4 m at the third step
    a, la = _episode(monkeypatch, rule, steps=4)
    b, lb = _episode(monkeypatch, rule, poison=True, steps=4)
    assert a.stopped_by == "own_stop" and 1 < a.steps < 4  # a real decision: not at once, not never
    assert la == lb and a.stopped_by == b.stopped_by and a.steps == b.steps
    assert all("depth_m" in s for s in la)


def _record_steps(monkeypatch) -> list[tuple]:
    """Every step's chosen reason and camera pose, as the own stop sees them (appended as the episode runs)."""
    import lime_sim.tasks.nav_stop as S

    seen: list[tuple] = []
    orig = S.OwnStop.should_stop

    def should_stop(self, ctx, step, success_so_far):
        seen.append((step.chosen_reason, step.T_world_cam.round(9).tolist()))
        return orig(self, ctx, step, success_so_far)

    monkeypatch.setattr(S.OwnStop, "should_stop", should_stop)
    return seen


# the approach walks across the room (about 16 s): in the slow set; its goal is checked by hand in test_selection_explore
@pytest.mark.parametrize("strategy", ["frontier_then_mean", "explore_then_mean",
                                      pytest.param("explore_then_approach", marks=pytest.mark.slow)])
def test_the_depth_reading_strategies_read_no_ground_truth(monkeypatch, strategy):
    """Another target, a garbage goal and no judge: the strategies that read the robot's depth choose the same
    (``explore_then_mean`` through navigation's overshoot guard)."""

    seen = _record_steps(monkeypatch)
    from lime_sim.selection.explore import ExploreThenMean
    from lime_sim.tasks import navigation

    if strategy == "explore_then_mean":
        monkeypatch.setattr(navigation, "NAV_KEEP_M", 1.0)  # the guard's geometry: test_frontier's hand-made view
    explore = strategy.startswith("frontier")  # the test policy's pointer decides nothing here: each branch is forced
    monkeypatch.setattr(ExploreThenMean, "target_in_view", lambda self, T, ctx: (not explore, "forced"))
    rule = ArrivalRule(max_not_in_view=0.0)  # never fires: every step is taken
    _episode(monkeypatch, rule, steps=2, stop="look", strategy=strategy)
    n = len(seen)
    _episode(monkeypatch, rule, poison=True, steps=2, stop="look", strategy=strategy)
    assert n == 2 and seen[:n] == seen[n:], [r for r, _ in seen]
    if strategy != "explore_then_mean":
        used = "frontier of the robot's floor map" if explore else "approaching the pointed object"
        assert any(used in r for r, _ in seen[:n]), [r for r, _ in seen[:n]]  # the depth-reading candidate was taken


# ------------------------------------------------------------------------------------------- the CLI
def _cli(args):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    return CliRunner().invoke(app, args)


def test_cli_stop_option_and_team_quiet(tmp_path):
    bad = _cli(["navigate", "--scene", "two_rooms", "--target", "silver fridge", "--stop", "jduge", "--out",
                str(tmp_path / "never")])
    assert bad.exit_code == 2 and "--stop" in bad.output and "did you mean 'judge'" in " ".join(bad.output.replace("│", " ").split())
    assert not (tmp_path / "never").exists()
    nav = " ".join(_cli(["navigate", "--help"]).output.split())
    assert "explore_then_mean" in nav and "--stop" in nav
    assert "--quiet" in _cli(["team", "--help"]).output
    assert "--stop" in _cli(["demo", "navigate", "--help"]).output


# ------------------------------------------------------------------------------------------- the stop sweep
def _look_steps(looks, success, base_step=1.0):
    """Look-only step records: each step walks ``base_step`` m along x and costs 10."""
    out = []
    for k, (look, ok) in enumerate(zip(looks, success, strict=True)):
        out.append({"step": k + 1, "stop_look": look, "success": ok, "cum_cost": 10.0 * (k + 1), "chosen_reason": "",
                    "clipped": False, "base_path": [[k * base_step, 0.0, 0.0], [(k + 1) * base_step, 0.0, 0.0]]})
    return out


def test_replay_stops_where_the_rule_first_holds_and_scores_the_path_up_to_there():
    from lime_sim.tasks.nav_stop import StopVariant, replay_stop

    far = {"not_in_view": 0.1, "depth_m": 3.0, "u": 0.0, "v": 0.0, "move_m": 0.5}
    near = dict(far, depth_m=0.9)
    unseen = dict(far, not_in_view=0.9, depth_m=0.5)
    st = _look_steps([unseen, far, near, near], [False, False, True, True])
    rec = {"metrics": {"shortest_path_m": 2.0}}
    r = replay_stop(rec, st, StopVariant(ArrivalRule(max_depth_m=1.1)))
    assert r == {"stop_step": 3, "own_stop": True, "success": True, "ever": True, "spl": pytest.approx(2.0 / 3.0),
                 "path_m": pytest.approx(3.0)}
    r = replay_stop(rec, st, StopVariant(ArrivalRule(max_depth_m=1.1), persist=True))  # twice running: one step later
    assert r["stop_step"] == 4 and r["spl"] == pytest.approx(0.5)
    r = replay_stop(rec, st, StopVariant(ArrivalRule(max_depth_m=5.0)))  # stops at the far sighting: not accepted
    assert r["stop_step"] == 2 and r["own_stop"] and not r["success"] and r["spl"] == 0.0
    r = replay_stop(rec, st, StopVariant(ArrivalRule(max_depth_m=0.5)))  # never: the step limit, ever within only
    assert r["stop_step"] == 4 and not r["own_stop"] and not r["success"] and r["ever"]
    st[1]["chosen_reason"] = "approaching the pointed object (2.00 m away ...)"  # an approach reached, still in view
    r = replay_stop(rec, st, StopVariant(ArrivalRule(max_depth_m=0.5), after_approach=True))
    assert r["stop_step"] == 2
    assert replay_stop(rec, st, StopVariant(ArrivalRule(max_depth_m=0.5)), budget=20.0)["stop_step"] == 2  # budget


def test_stop_sweep_command_reads_a_look_only_folder_and_refuses_others(tmp_path):
    import json

    d = tmp_path / "run" / "lime"
    (d / "episodes" / "ep_00000").mkdir(parents=True)
    rec = {"episode_id": 0, "status": "ok", "metrics": {"shortest_path_m": 2.0}}
    (d / "episodes.jsonl").write_text(json.dumps(rec) + "\n")
    near = {"not_in_view": 0.1, "depth_m": 0.9, "u": 0.0, "v": 0.0, "move_m": 0.5}
    steps = _look_steps([near, near], [True, True])
    (d / "episodes" / "ep_00000" / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    r = _cli(["stop-sweep", str(tmp_path / "run"), "--top", "3"])
    assert r.exit_code == 0, r.output
    assert "shipped rule: SR 1.000" in r.output and (d / "stop_sweep.md").is_file()
    rows = json.loads((d / "stop_sweep.json").read_text())
    assert len(rows) == 72 and {"rule", "sr", "ever", "spl", "stopped"} <= set(rows[0])  # no approach step: 144 / 2
    # an episode that ended in an error counts as a failure under every rule, and the table says so
    err = {"episode_id": 1, "status": "error", "error": "ValueError: ...", "metrics": {}}
    (d / "episodes.jsonl").write_text(json.dumps(rec) + "\n" + json.dumps(err) + "\n")
    r = _cli(["stop-sweep", str(tmp_path / "run")])
    assert r.exit_code == 0 and "shipped rule: SR 0.500" in r.output, r.output
    assert "1 episode(s) ended in an error" in (d / "stop_sweep.md").read_text()
    assert json.loads((d / "stop_sweep.json").read_text())[0]["episodes"] == 2
    (d / "episodes.jsonl").write_text(json.dumps(rec) + "\n")
    for s in steps:
        del s["stop_look"]
    (d / "episodes" / "ep_00000" / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    bad = _cli(["stop-sweep", str(tmp_path / "run")])
    assert bad.exit_code != 0 and "--stop look" in bad.output
    assert _cli(["stop-sweep", str(tmp_path / "nowhere")]).exit_code != 0


def _framing_back(monkeypatch, calls: list):
    """framing_pose stand-in: the camera 0.3 m back along its gaze (a pose the test knows), recording its inputs."""
    import lime_sim.tasks.nav_stop as S

    def fake(depth, intrinsics, T, u, v, f):
        calls.append((float(u), float(v), np.asarray(T).round(9).tolist(), float(np.asarray(depth).mean())))
        goal = np.asarray(T, dtype=np.float64).copy()
        goal[:3, 3] -= 0.3 * goal[:3, 2] * np.array([1.0, 1.0, 0.0])
        return goal, {"stand_m": 0.8, "near3d_m": 1.1, "size_m": 0.5, "border": False}

    monkeypatch.setattr(S, "framing_pose", fake)


def test_the_framed_stop_takes_one_framing_step_then_stops(monkeypatch):
    from lime_sim.selection.framing import FRAMING_REASON

    calls: list = []
    _framing_back(monkeypatch, calls)
    import lime_sim.tasks.nav_stop as S

    seen: list[tuple] = []
    orig = S.OwnStop.should_stop

    def should_stop(self, ctx, step, success_so_far):
        why = orig(self, ctx, step, success_so_far)
        seen.append((step.step, step.chosen_reason, dict(step.stop_look or {}), why))
        return why

    monkeypatch.setattr(S.OwnStop, "should_stop", should_stop)
    rule = ArrivalRule(max_not_in_view=1.0, max_depth_m=100.0, edge=1.0)  # the rule holds at once
    r, looks = _episode(monkeypatch, rule, steps=4, stop="own", strategy="explore_then_mean")
    assert len(calls) == 1 and calls[0][:2] == (looks[0]["u"], looks[0]["v"])  # framed from the first look's pointer
    assert seen[0][3] is None and seen[0][2]["framing"]["stand_m"] == 0.8  # arrived, but one framing step first
    assert seen[1][1].startswith(FRAMING_REASON) and seen[1][2]["framed"] is True
    assert r.stopped_by == "own_stop" and r.steps == 2
    # the same episode under the own stop without framing ends where the rule first holds
    plain, _ = _episode(monkeypatch, rule, steps=4, stop="unframed", strategy="explore_then_mean")
    assert plain.stopped_by == "own_stop" and plain.steps == 1
    # at the step limit there is no step left to frame: it stops there
    calls.clear()
    last, _ = _episode(monkeypatch, rule, steps=1, stop="own", strategy="explore_then_mean")
    assert last.stopped_by == "own_stop" and last.steps == 1 and calls == []


def test_the_framed_stop_reads_no_ground_truth(monkeypatch):
    """The real framing (the robot's depth and the pointer) with another target, a garbage goal and no judge:
    the same framing inputs, the same steps, the same stop."""
    import lime_sim.tasks.nav_stop as S

    calls: list = []
    real = S.framing_pose

    def spy(depth, intrinsics, T, u, v, f):
        out = real(depth, intrinsics, T, u, v, f)
        calls.append((round(float(u), 9), round(float(v), 9), None if out is None else out[0].round(9).tolist()))
        return out

    monkeypatch.setattr(S, "framing_pose", spy)
    rule = ArrivalRule(max_not_in_view=1.0, max_depth_m=4.0, edge=1.0)
    a, la = _episode(monkeypatch, rule, steps=4, stop="own", strategy="explore_then_mean")
    n = len(calls)
    b, lb = _episode(monkeypatch, rule, poison=True, steps=4, stop="own", strategy="explore_then_mean")
    assert n == 1 and calls[:n] == calls[n:] and la == lb
    assert a.stopped_by == b.stopped_by == "own_stop" and a.steps == b.steps


def test_only_border_names_a_sighting_the_rule_refuses_for_its_edge_alone():
    rule = ArrivalRule(max_not_in_view=0.5, max_depth_m=1.2, edge=0.8)
    d = _depth()
    assert rule.only_border(rule.signals(d, _prop(0.1, u=0.9)))  # near, seen, at the right edge
    assert not rule.only_border(rule.signals(d, _prop(0.1, u=0.7)))  # inside the edge: the rule holds itself
    assert not rule.only_border(rule.signals(d, _prop(0.9, u=0.9)))  # not seen
    assert not rule.only_border(rule.signals(d, _prop(0.1, u=-0.9)))  # seen far (the left of the image is far)
    assert not rule.only_border(rule.signals(d, _prop(None)))  # no pointer


def test_a_sighting_at_the_border_turns_the_camera_to_it_once_then_the_rule_looks_again(monkeypatch):
    import lime_sim.tasks.nav_stop as S

    seen: list[tuple] = []
    orig = S.OwnStop.should_stop

    def should_stop(self, ctx, step, success_so_far):
        why = orig(self, ctx, step, success_so_far)
        seen.append((step.chosen_reason, dict(step.stop_look or {}), np.asarray(step.T_world_cam_before),
                     np.asarray(step.T_world_reached), why))
        return why

    monkeypatch.setattr(S.OwnStop, "should_stop", should_stop)
    # every sighting fails the border test (edge 0.01) and nothing else: the robot turns once, never stops itself
    rule = ArrivalRule(max_not_in_view=1.0, max_depth_m=100.0, edge=0.01)
    r, looks = _episode(monkeypatch, rule, steps=4, stop="own", strategy="explore_then_mean")
    turns = [k for k, s in enumerate(seen) if str(s[0]).startswith(S.CENTRING_REASON)]
    offered = [k for k, s in enumerate(seen) if "centring" in s[1]]
    assert len(offered) == 1 and turns == [offered[0] + 1] and r.stopped_by == "max_steps"
    k = turns[0]
    before, after = seen[k][2], seen[k][3]
    np.testing.assert_allclose(after[:3, 3], before[:3, 3], atol=0.02)  # on the spot
    p = np.asarray(seen[offered[0]][1]["centring"]["point"])  # the pointed point of the look before it
    ray = (p - after[:3, 3]) / np.linalg.norm(p - after[:3, 3])
    assert float(ray @ after[:3, 2]) > np.cos(np.radians(3))  # the camera now looks at it
    # another target, a garbage goal and no judge: the same looks, the same turn to the same point
    seen_a = [(s[0], s[1]) for s in seen]
    seen.clear()
    _, looks_b = _episode(monkeypatch, rule, poison=True, steps=4, stop="own", strategy="explore_then_mean")
    assert [(s[0], s[1]) for s in seen] == seen_a and looks_b == looks
    # without the turn (the own stop as it was before framing) no step turns to the pointer
    seen.clear()
    _episode(monkeypatch, rule, steps=4, stop="unframed", strategy="explore_then_mean")
    assert not any(str(s[0]).startswith(S.CENTRING_REASON) for s in seen)


@pytest.mark.parametrize("strategy", ["sweep_then_explore", "sweep_then_frontier"])
def test_the_look_around_reads_no_ground_truth(monkeypatch, strategy):
    """Another target, a garbage goal and no judge: ``sweep_then_explore`` turns the same way to the same poses, and
    ``sweep_then_frontier`` (half turns: its sweep ends after one) walks out to the same frontiers."""
    from lime_sim.selection.explore import ExploreThenMean, SweepThenMean

    seen = _record_steps(monkeypatch)
    monkeypatch.setattr(ExploreThenMean, "target_in_view", lambda self, T, ctx: (False, "forced"))
    post = SweepThenMean.__post_init__

    def begin_always(self):  # the test policy's pointer is never sure enough: every out-of-view step may sweep
        post(self)
        self.begin_above, self.seen_below = 0.0, None
        if self.after == "frontier":
            self.sweep_deg = 180.0

    monkeypatch.setattr(SweepThenMean, "__post_init__", begin_always)
    rule = ArrivalRule(max_not_in_view=0.0)  # never fires: every step is taken
    steps = 2 if strategy == "sweep_then_explore" else 3
    _episode(monkeypatch, rule, steps=steps, stop="look", strategy=strategy)
    n = len(seen)
    _episode(monkeypatch, rule, poison=True, steps=steps, stop="look", strategy=strategy)
    assert n == steps and seen[:n] == seen[n:], [r for r, _ in seen]
    turns = 2 if strategy == "sweep_then_explore" else 1  # a half turn, then the next would look back at the start
    assert all("looking around" in r for r, _ in seen[:turns]), [r for r, _ in seen[:n]]
    assert all("a frontier of the robot's floor map" in r for r, _ in seen[turns:n]), [r for r, _ in seen[:n]]


@POLICIES.register("_nav_stop_test_doubted")
@dataclass
class _DoubtedConfig(PolicyConfig):
    """Test policy: ``_nav_stop_test_pointer`` whose pointer also carries a fixed category-verifier verdict."""

    verified: float = 0.0

    def build(self):
        return _Doubted(self.verified)


class _Doubted(_Pointer):
    name = "_nav_stop_test_doubted"

    def __init__(self, verified: float) -> None:
        self.verified = verified

    def propose(self, observation, intent, n_samples, rng):
        p = super().propose(observation, intent, n_samples, rng)
        p.info["pointer"]["verified"] = self.verified
        return p


@pytest.mark.parametrize("verified, stops", [(0.9, True), (0.05, False)])
def test_the_verifier_holds_a_stop_back_and_the_search_goes_on(monkeypatch, verified, stops):
    import lime_sim.tasks.nav_stop as S
    from lime_sim.tasks.episode import run_episode
    from lime_sim.tasks.navigation import draw_episode, nav_episode_config
    from lime_sim.world.catalog import load_scene

    reasons = _record_steps(monkeypatch)
    monkeypatch.setattr(S, "OWN_STOP", ArrivalRule(max_not_in_view=1.0, max_depth_m=100.0, edge=1.0, min_verified=0.5))
    d = draw_episode(load_scene("two_rooms"), np.random.default_rng(0), target="silver fridge", verify_view=False)
    cfg = nav_episode_config("two_rooms", 0, d, "_nav_stop_test_doubted", {"verified": verified},
                             strategy="explore_then_mean", renderer="tiny", camera=SMALL, steps=3, pictures=False)
    r = run_episode(cfg)
    assert r.status == "ok", r.error
    if stops:  # the verifier agrees: the rule fires at once
        assert r.stopped_by == "own_stop" and r.steps == 1
    else:  # it doubts every look: no stop, and every step after a doubted look searches on
        assert r.stopped_by == "max_steps" and r.steps == 3
        assert all("the own stop's verifier doubted it (0.05)" in why for why, _ in reasons[1:])
        assert "verifier" not in reasons[0][0]  # the first step had no look before it


def test_the_sweep_scores_the_verifiers_threshold_when_the_looks_carry_it(tmp_path):
    import json

    from lime_sim.tasks.nav_stop import StopVariant, default_variants, looks_verified, replay_stop

    assert len(default_variants(verified=True)) == 6 * len(default_variants())
    assert all(v.rule.min_verified is None for v in default_variants())
    near = {"not_in_view": 0.1, "depth_m": 0.9, "u": 0.0, "v": 0.0, "move_m": 0.5}
    st = _look_steps([dict(near, verified=0.02), dict(near, verified=0.9)], [False, True])
    rec = {"metrics": {"shortest_path_m": 1.0}}
    assert replay_stop(rec, st, StopVariant(ArrivalRule(max_depth_m=1.1)))["stop_step"] == 1  # stops at the look-alike
    held = replay_stop(rec, st, StopVariant(ArrivalRule(max_depth_m=1.1, min_verified=0.1)))
    assert held["stop_step"] == 2 and held["success"]  # the doubted look is held back
    assert "verified ≥ 0.1" in StopVariant(ArrivalRule(min_verified=0.1)).label()
    ep = tmp_path / "episodes" / "ep_00000"
    ep.mkdir(parents=True)
    (ep / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in st))
    assert looks_verified(str(tmp_path))
    (ep / "steps.jsonl").write_text(json.dumps(_look_steps([near], [False])[0]) + "\n")
    assert not looks_verified(str(tmp_path))
