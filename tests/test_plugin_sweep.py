"""A sweep over every registered plug-in of the loop: intent sources, judges, metrics, stop rules, recorders,
backends (policies, strategies and robots have their own sweeps in test_policy, test_selection, test_embodiment).

Each implements its protocol's methods, builds from its defaults when it has them, and a bad parameter raises a
TypeError naming the parameter and the known fields."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

import lime_sim.tasks  # noqa: F401  (registers every built-in task plug-in)
from lime_sim.tasks.components import INTENTS, JUDGES, METRICS, STOP_RULES, build
from lime_sim.tasks.recorders import RECORDERS
from lime_sim.tasks.task import gym_tasks
from lime_sim.world.backend import BACKENDS

PROTOCOLS = {
    "intent source": (INTENTS, ("reset", "intent")),
    "judge": (JUDGES, ("reset", "update")),
    "metric": (METRICS, ("reset", "update", "value")),
    "stop rule": (STOP_RULES, ("reset", "should_stop")),
    "recorder": (RECORDERS, ("reset", "on_step", "finish")),
}
CASES = [(kind, name) for kind, (reg, _) in PROTOCOLS.items() for name in reg.names()]


def test_the_built_in_plug_ins_are_all_registered():
    assert {"fixed", "cycle"} <= set(INTENTS.names())
    assert {"none", "benchmark", "scan_coverage", "team_scan_coverage"} <= set(JUDGES.names())
    assert {"path", "planning", "clearance", "navigation"} <= set(METRICS.names())
    assert {"steps", "frames", "gif", "topdown", "recon", "bench_frames"} <= set(RECORDERS.names())
    import lime_sim.world.pybullet_backend  # noqa: F401

    assert "pybullet" in BACKENDS


@pytest.mark.parametrize(("kind", "name"), CASES)
def test_every_plug_in_implements_its_protocol_and_checks_its_parameters(kind, name):
    reg, methods = PROTOCOLS[kind]
    cls = reg.get(name)
    for m in methods:
        assert callable(getattr(cls, m, None)), f"{kind} {name!r} has no {m}()"
    if dataclasses.is_dataclass(cls):
        required = [f.name for f in dataclasses.fields(cls)
                    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING and f.init]
        if not required:
            build(reg, name, {})  # its defaults are a working configuration
        with pytest.raises(TypeError, match="no_such_parameter"):
            build(reg, name, {"no_such_parameter": 1})


@pytest.mark.parametrize("name", ["pybullet", "sapien"])
def test_every_backend_implements_the_backend_interface(name):
    import importlib

    from lime_sim.world.backend import Backend

    importlib.import_module(f"lime_sim.world.{name}_backend")  # a backend registers itself where it is defined
    cls = BACKENDS.get(name)
    wanted = [n for n, v in inspect.getmembers(Backend) if callable(v) and not n.startswith("_")]
    missing = [n for n in wanted if not callable(getattr(cls, n, None))]
    assert not missing, f"backend {name!r} lacks {missing}"


# ------------------------------------------------------------------------------------------------ tasks
def test_every_task_is_registered_builds_from_defaults_and_checks_its_options():
    from lime_sim.registry import RegistryError
    from lime_sim.tasks.task import TASKS, Task, load_builtin_tasks, task_of

    load_builtin_tasks()
    assert {"evaluate", "navigate", "scan", "camera_motion"} <= set(TASKS.names())
    for name in TASKS.names():
        t = task_of(name)
        assert isinstance(t, Task) and t.name == name
        _sweep_task(t)
        _sweep_verdicts(t)
        with pytest.raises(TypeError, match="no_such_option"):
            task_of(name, no_such_option=1)
    with pytest.raises(RegistryError, match="navigate"):
        task_of("navgate")


#: options of a task's run config beyond its defaults (the benchmark needs its methods; two navigation episodes do)
RUN_OPTIONS = {"evaluate": {"policies": ["random"], "subset": "quick", "runs": 1}, "navigate": {"n": 2}}


def _sweep_task(t) -> None:
    """What a task supports runs on its defaults and gives a valid config of that task; what it does not support
    says so (NotImplementedError), never a silent default: its Gym episode and its run config."""
    import numpy as np

    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.config import component_problems as problems
    from lime_sim.tasks.runs import RunConfig, check_run_config
    from lime_sim.tasks.task import Task

    supported = 0
    if type(t).gym_episode is Task.gym_episode:
        with pytest.raises(NotImplementedError, match=t.name):
            t.gym_episode(0, np.random.default_rng(0))
    else:
        ep = t.gym_episode(0, np.random.default_rng(0))
        assert isinstance(ep, EpisodeConfig) and ep.task == t.name
        assert problems(ep) == [], (t.name, problems(ep))
        assert t.gym_episode(0, np.random.default_rng(0)) == ep  # same seed, same episode
        supported += 1
    if type(t).run_config is Task.run_config and type(t).episodes is Task.episodes:
        with pytest.raises(NotImplementedError, match=t.name):
            t.run_config()
        with pytest.raises(NotImplementedError, match=t.name):
            list(t.episodes(t.make_config()))
    else:
        rc = t.run_config(**RUN_OPTIONS.get(t.name, {}))
        rc = rc[0] if isinstance(rc, tuple) else rc
        assert isinstance(rc, RunConfig) and rc.task == t.name
        check_run_config(rc)  # every episode's plug-ins build: raises RunConfigError otherwise
        eps = list(t.episodes(t.make_config(RUN_OPTIONS.get(t.name, {}))))  # the same episodes, one by one
        assert [e.model_dump(exclude={"out_dir"}) for e in eps] == \
            [e.model_dump(exclude={"out_dir"}) for e in rc.episode_configs(None)]
        supported += 1
    assert supported, f"task {t.name!r} makes neither a run config nor a Gym episode"


def _sweep_verdicts(t) -> None:
    """Every task's verdicts on tiny inputs: a step's success is the judge's on an eligible frame only, the start
    outcome never succeeds, a finished record's outcome and the table agree (errors never succeed), the task builds
    the judge its episodes name and a state for them."""
    from types import SimpleNamespace

    from lime_sim.tasks.components import TaskState
    from lime_sim.tasks.records import StepRecord
    from lime_sim.tasks.task import Outcome

    eye = np.eye(4)
    step = StepRecord(1, "x", None, eye, eye, eye[None], eye[None], judge={"success": True})
    step.eligible, step.success, step.cost, step.cum_cost = True, True, 6.0, 6.0
    assert t.step_success(None, step) is True
    step.eligible = False
    assert t.step_success(None, step) is False  # past the budget: never a success
    step.eligible, step.judge = True, {"success": False}
    assert t.step_success(None, step) is False
    step.judge, step.success = {"success": True}, True
    ctx = _Ctx([step], scan=SimpleNamespace(curve=[{"coverage@2cm": 0.3}]))
    start = t.start_outcome(ctx, SimpleNamespace(first_success=None))
    assert isinstance(start, Outcome) and not start.success
    out = t.step_outcome(ctx, SimpleNamespace(first_success=1), 1, start)
    assert isinstance(out, Outcome) and out.success and np.isfinite(out.reward)
    ok = {"status": "ok", "success": True, "ca_success": True, "success_step": 1, "steps": 1, "stopped_by": "success",
          "metrics": {"final_success": True, "spl": 1.0, "coverage@2cm": 0.9, "base_path_m": 2.0, "shortest_path_m": 2.0,
                      "camera_path_m": 2.0, "planning_total_ms": 1.0, "collisions": 0, "min_clearance_m": 0.2,
                      "min_base_clearance_m": 0.1}, "judge": {"final": {"success": True}}}
    bad = {"status": "error", "success": True, "steps": 0, "metrics": {}, "judge": {}}
    assert t.outcome(ok).success and not t.outcome(bad).success
    row = t.aggregate([ok, bad])
    assert row == t.table([ok, bad]) and row["episodes"] == 2 and row["errors"] == 1 and row["SR"] == 1.0
    ep = t.gym_episode(0, np.random.default_rng(0)) if t.name in gym_tasks() else \
        next(iter(t.episodes(t.make_config(RUN_OPTIONS.get(t.name, {})))))
    assert callable(t.judge(ep).update) and isinstance(t.new_state(ep), TaskState)


class _Step:
    def __init__(self, success, cost, cum_cost):
        self.success, self.cost, self.cum_cost = success, cost, cum_cost


class _Ctx:
    def __init__(self, steps, budget=60.0, scan=None):
        from types import SimpleNamespace

        self.steps = steps
        self.config = SimpleNamespace(stop=SimpleNamespace(budget=budget))
        self.scan = scan


def test_task_outcomes_are_computed_by_hand():
    from types import SimpleNamespace

    from lime_sim.tasks.task import Outcome, task_of

    nav = task_of("navigate")
    # +1 at the first success, minus cost / budget: 1 − 6/60
    out = nav.step_outcome(_Ctx([_Step(True, 6.0, 10.0)]), SimpleNamespace(first_success=2), 2, Outcome(False))
    assert out.success and out.reward == pytest.approx(0.9) and out.metrics["cum_cost"] == 10.0
    # a later successful step earns no second bonus
    out = nav.step_outcome(_Ctx([_Step(True, 3.0, 13.0)]), SimpleNamespace(first_success=2), 3, out)
    assert out.reward == pytest.approx(-0.05)
    # scanning: the gain in coverage@2cm since the previous outcome
    scan = task_of("scan")
    st = SimpleNamespace(curve=[{"coverage@2cm": 0.5}])
    ctx = _Ctx([], scan=st)
    o0 = scan.start_outcome(ctx, SimpleNamespace(first_success=None))
    st.curve.append({"coverage@2cm": 0.72})
    o1 = scan.step_outcome(ctx, SimpleNamespace(first_success=None), 1, o0)
    assert o0.metrics["coverage@2cm"] == 0.5 and o1.reward == pytest.approx(0.22) and not o1.success
    # finished records: errors never succeed; the benchmark's outcome carries CA
    bench = task_of("evaluate")
    ok = {"status": "ok", "success": True, "ca_success": False, "success_step": 3}
    bad = {"status": "error", "success": True, "ca_success": True}
    assert bench.outcome(ok) == Outcome(True, 1.0, {"ca_success": 0.0, "success_step": 3.0})
    assert not bench.outcome(bad).success
    t = bench.table([ok, bad, {"status": "ok", "success": False, "ca_success": False}])
    assert t == {"episodes": 3, "errors": 1, "SR": 0.5, "CA-SR": 0.0}


def test_navigation_table_goes_through_the_task():
    from lime_sim.tasks.navigation import nav_table
    from lime_sim.tasks.task import task_of

    m = {"spl": 0.5, "base_path_m": 4.0, "shortest_path_m": 3.0, "planning_total_ms": 1200.0, "collisions": 0,
         "min_clearance_m": 0.2, "min_base_clearance_m": 0.1}
    recs = [{"status": "ok", "success": True, "steps": 4, "stopped_by": "own_stop", "metrics": {**m, "final_success": True}},
            {"status": "ok", "success": True, "steps": 12, "stopped_by": "max_steps",  # within reach once, never stopped
             "metrics": {**m, "spl": 0.0, "final_success": False}}]
    assert task_of("navigate").table(recs) == nav_table(recs)
    assert task_of("navigate").table(recs)["SR"] == 0.5


def test_third_party_plug_ins_register_through_entry_points(monkeypatch, tmp_path):
    import sys
    from importlib.metadata import EntryPoint

    import lime_sim.registry as reg
    from lime_sim.registry import Registry, RegistryError

    mod = tmp_path / "lime_sim_ep_probe.py"
    mod.write_text("from lime_sim.tasks.components import INTENTS\n"
                   "@INTENTS.register('ep_probe')\nclass P:\n    def reset(self, ctx): pass\n"
                   "    def intent(self, ctx, step): return 'x'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    eps = [EntryPoint("probe", "lime_sim_ep_probe", reg.ENTRY_POINT_GROUP),
           EntryPoint("broken", "lime_sim_no_such_module_xyz", reg.ENTRY_POINT_GROUP)]
    monkeypatch.setattr("importlib.metadata.entry_points", lambda group=None: eps if group == reg.ENTRY_POINT_GROUP else [])
    monkeypatch.setattr(reg, "_plugins_loaded", False)
    monkeypatch.setattr(reg, "_plugin_errors", [])
    try:
        assert INTENTS.get("ep_probe").__name__ == "P"  # imported on the first unknown lookup
        with pytest.raises(RegistryError, match="lime_sim_no_such_module_xyz"):  # a broken plug-in is named
            Registry("thing").get("nothing")
    finally:
        INTENTS._items.pop("ep_probe", None)
        sys.modules.pop("lime_sim_ep_probe", None)
