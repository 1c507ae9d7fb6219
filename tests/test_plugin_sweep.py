"""A sweep over every registered plug-in of the loop: intent sources, judges, metrics, stop rules, recorders,
backends (policies, strategies and robots have their own sweeps in test_policy, test_selection, test_embodiment).

Each implements its protocol's methods, builds from its defaults when it has them, and a bad parameter raises a
TypeError naming the parameter and the known fields."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

import lime_sim.tasks  # noqa: F401  (registers every built-in task plug-in)
from lime_sim.tasks.components import INTENTS, JUDGES, METRICS, STOP_RULES, build
from lime_sim.tasks.recorders import RECORDERS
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
