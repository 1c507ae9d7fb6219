"""Fuzzing the inputs users hand to lime_sim (issue 16): mutated scene YAML, run/episode configs, benchmark JSON
and checkpoint configs. Each generated case must end in a typed error (the kind the CLI turns into exit 2) or a
valid result — no other exception, no hang (a deadline per case), no memory blow-up (size limits).

Hypothesis runs derandomised (the same cases every run, no example database), so a failure reproduces.
``CASES`` counts the cases actually run; the last test checks the total (≥ 500).
"""

from __future__ import annotations

import copy
import json
import math
import os
from collections import Counter

import pytest
import typer
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES: Counter = Counter()
OUTCOMES: Counter = Counter()

FUZZ = settings(max_examples=150, deadline=10_000, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

# ------------------------------------------------------------------------------------------- mutations
JUNK = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.sampled_from([0, -1, 1, 2**63, -(2**63)]),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["", "{bogus}", "\x00\x07", "é" * 3, "look under the table", "sofa", "../../etc/passwd"]),
    st.lists(st.floats(-1e6, 1e6, allow_nan=False), max_size=5), st.just([]), st.just({}),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


def _paths(obj, prefix=()):
    """Every (path, value) of a nested dict/list."""
    yield prefix, obj
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, (*prefix, i))


def _set(obj, path, value):
    for p in path[:-1]:
        obj = obj[p]
    obj[path[-1]] = value


def _delete(obj, path):
    for p in path[:-1]:
        obj = obj[p]
    if isinstance(obj, dict):
        del obj[path[-1]]
    elif isinstance(obj, list):
        obj.pop(path[-1])


@st.composite
def mutated(draw, base: dict, max_edits: int = 3):
    """``base`` with 1–``max_edits`` random edits: a value replaced by junk, a key or item deleted, an unknown
    key added, or a list duplicated."""
    d = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, max_edits))):
        paths = [p for p, _ in _paths(d) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["junk", "junk", "junk", "delete", "add", "grow"]))
        try:
            if op == "junk":
                _set(d, path, draw(JUNK))
            elif op == "delete":
                _delete(d, path)
            elif op == "add":
                parent = d
                for p in path[:-1]:
                    parent = parent[p]
                if isinstance(parent, dict):
                    parent[draw(st.text(min_size=1, max_size=8))] = draw(JUNK)
            else:  # grow: repeat a list (many objects / rooms / examples)
                parent = d
                for p in path[:-1]:
                    parent = parent[p]
                v = parent[path[-1]]
                if isinstance(v, list) and v:
                    parent[path[-1]] = v * draw(st.integers(2, 40))
        except (KeyError, IndexError, TypeError):
            pass
    return d


def _count(kind: str, outcome: str) -> None:
    CASES[kind] += 1
    OUTCOMES[f"{kind}:{outcome}"] += 1


# ------------------------------------------------------------------------------------------- scenes
SCENE = {"name": "t", "rooms": [{"name": "r", "footprint": [0, 0, 6, 5]}, {"name": "k", "footprint": [6, 0, 10, 5]}],
         "doors": [{"rooms": ["r", "k"], "at": [6, 2.5], "width": 0.9}],
         "objects": [{"name": "sofa", "category": "sofa", "position": [3, 2.5], "yaw": 90},
                     {"name": "mug", "category": "mug", "color": "red", "position": [8, 1]}],
         "robots": [{"name": "spot", "pose": [1, 1, 0]}]}


def _scene_case(text: str) -> str:
    from lime_sim.world.scene import build_scene
    from lime_sim.world.spec import SceneError, parse_scene, safe_load_yaml

    try:
        spec = parse_scene(safe_load_yaml(text, "<fuzz>"), source="<fuzz>")
        build_scene(spec, source="<fuzz>")
    except SceneError as e:
        assert "<fuzz>" in str(e)  # the message names its source
        return "error"
    return "ok"


@FUZZ
@given(mutated(SCENE, max_edits=4))
def test_fuzz_scene_mappings(d):
    try:
        text = yaml.safe_dump(d, allow_unicode=True)
    except yaml.YAMLError:
        return
    _count("scene", _scene_case(text))


@settings(max_examples=80, deadline=10_000, derandomize=True, database=None)
@given(st.one_of(
    st.text(max_size=300),
    st.binary(max_size=200).map(lambda b: b.decode("latin-1")),
    st.builds(lambda n: "a: " + "[" * n + "]" * n, st.integers(1, 2000)),
    st.builds(lambda k: "".join(f"{c}: &{c} [{', '.join([f'*{p}'] * k) if p else ', '.join(['x'] * k)}]\n"
                                for p, c in zip(["", *"abcdefg"], "abcdefgh", strict=True)), st.integers(2, 12)),
))
def test_fuzz_scene_text(text):
    _count("scene-text", _scene_case(text))


# ------------------------------------------------------------------------------------------- run configs
RUN = {"task": "run", "seed": 3, "episodes": 2,
       "episode": {"scene": "studio", "scene_seed": 1, "policy": {"name": "random", "params": {}}, "n_samples": 5,
                   "intent": {"name": "fixed", "params": {"text": "look under the table"}}, "start": [1.0, 1.0, 0.0],
                   "stop": {"max_steps": 4}, "camera": {"width": 64, "height": 36}}}


@pytest.fixture(scope="module")
def cached_scenes():
    """``load_scene`` memoised for this module (scenes are deterministic in name and seed; building one per case
    would spend the time budget on scene generation rather than on the inputs)."""
    import functools

    import lime_sim.world.catalog as catalog

    orig = catalog.load_scene
    catalog.load_scene = functools.lru_cache(maxsize=64)(orig)
    yield
    catalog.load_scene = orig


@FUZZ
@given(mutated(RUN, max_edits=3))
def test_fuzz_run_configs(cached_scenes, d):
    from lime_sim.cli.run import check_episode_inputs
    from lime_sim.tasks.runs import RunConfig, RunConfigError, check_run_config

    try:
        rc = RunConfig.model_validate(d)
        check_run_config(rc)  # every plug-in by registry and parameters (issue 33)
        check_episode_inputs(rc, source="cfg.yaml")
    except ValidationError:
        return _count("config", "invalid")
    except (typer.BadParameter, typer.Exit, RunConfigError):
        return _count("config", "usage error")
    _count("config", "ok")


# ------------------------------------------------------------------------------------------- benchmark files
@pytest.fixture(scope="module")
def bench_small():
    """The shipped benchmark cut to its first 12 examples, re-hashed: a valid file that loads quickly."""
    from lime_sim.tasks.benchmark.generate import load_benchmark

    small = copy.deepcopy(load_benchmark())
    small["examples"] = small["examples"][:12]
    _refresh(small)
    return small


def _refresh(body: dict) -> None:
    """Re-derive a benchmark body's quick subset, size percentiles, counts and hash from its examples (so edits
    reach the checks behind them)."""
    from lime_sim.tasks.benchmark.generate import FAMILIES, _quick_subset, _size_percentiles, benchmark_hash

    ex = body["examples"]
    body["quick_subset"] = _quick_subset(ex, 10)
    body["size_percentiles"] = _size_percentiles(ex)
    body["counts"] = {f: sum(e.get("family") == f for e in ex) for f in FAMILIES}
    body["sha256"] = benchmark_hash(body)


@FUZZ
@given(data=st.data())
def test_fuzz_benchmark_files(tmp_path_factory, bench_small, data):
    from lime_sim.tasks.benchmark.generate import load_benchmark

    d = data.draw(mutated(bench_small, max_edits=2))
    if data.draw(st.booleans()):  # re-derived and re-hashed edits reach the checks behind the hash
        try:
            _refresh(d)
        except (KeyError, TypeError, ValueError, AttributeError, IndexError):
            pass  # a body too broken to re-derive stays as it is (and must still be refused cleanly)
    p = tmp_path_factory.mktemp("b") / "b.json"
    p.write_text(json.dumps(d, allow_nan=True))
    try:
        for subset in (None, "quick"):
            load_benchmark(str(p), subset)
    except ValueError as e:
        assert str(p) in str(e) or "benchmark" in str(e).lower()
        return _count("benchmark", "error")
    _count("benchmark", "ok")


# ------------------------------------------------------------------------------------------- checkpoint configs
@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    import torch

    from lime_sim.policy.checkpoint import save_checkpoint
    from lime_sim.policy.model import build_small_model

    torch.manual_seed(0)
    tiny = {"image_width": 64, "image_height": 32, "patch": 16, "stem_channels": [8, 16], "width": 32, "depth": 1,
            "heads": 2, "max_intent_tokens": 12, "max_gain_tokens": 16}
    m = build_small_model(["go to the mug", "the mug up close"], backbone=tiny,
                          head={"hidden": 16, "depth": 1, "heads": 2, "time_dim": 16}, min_count=1)
    d = save_checkpoint(m, tmp_path_factory.mktemp("ck") / "tiny", provenance={"data": "none"})
    return json.loads((d / "config.json").read_text()), d


@FUZZ
@given(data=st.data())
def test_fuzz_checkpoint_configs(tmp_path_factory, tiny_ckpt, data):
    import shutil

    from lime_sim.policy.checkpoint import CheckpointError, load_checkpoint

    meta, src = tiny_ckpt
    d = data.draw(mutated(meta, max_edits=2))
    dst = tmp_path_factory.mktemp("ck")
    shutil.copy(src / "model.safetensors", dst / "model.safetensors")
    (dst / "config.json").write_text(json.dumps(d, allow_nan=True))
    try:
        load_checkpoint(dst)
    except CheckpointError as e:
        assert str(dst) in str(e)
        return _count("checkpoint", "error")
    _count("checkpoint", "ok")


def test_fuzz_case_count():
    """Runs last in this file: every fuzz test above ran its cases (≥ 500 in all) and none raised."""
    total = sum(CASES.values())
    print(f"\nfuzz cases: {dict(CASES)}; outcomes: {dict(OUTCOMES)}; total {total}")
    if total == 0:
        pytest.skip("run with the fuzz tests above (this file alone or the whole suite)")
    assert total >= 500, dict(CASES)
    assert math.isfinite(total)
