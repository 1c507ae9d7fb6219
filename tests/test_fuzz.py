"""Fuzzing the inputs users hand to lime_sim (issue 16): mutated scene YAML and scene semantics, run/episode
configs, benchmark files and their examples field by field, checkpoint configs and checkpoint weights. Each
generated case must end in a typed error (the kind the CLI turns into exit 2) or a valid result — no other
exception, no hang (a deadline per case), no memory blow-up (each case's peak memory growth is measured and bounded
by :data:`MAX_CASE_BYTES`).

Hypothesis runs derandomised (the same cases every run, no example database), so a failure reproduces.
``CASES`` counts the cases actually run; the last test checks the total (≥ 1,000) and prints the counts per kind and
outcome, each kind's slowest case and its largest memory growth.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import resource
import struct
import time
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
SLOWEST: dict[str, float] = {}
PEAK_GROWTH: dict[str, int] = {}
#: the memory bound of one case: its peak resident memory may grow at most this much
MAX_CASE_BYTES = 2 * 1024**3
#: the time bound of one case (hypothesis fails a case that runs longer)
DEADLINE_MS = 10_000


def fuzz(n: int):
    return settings(max_examples=n, deadline=DEADLINE_MS, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


FUZZ = fuzz(150)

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


def _rss_bytes() -> int:
    """This process's resident memory now."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _peak_bytes() -> int:
    """This process's peak resident memory so far (Linux reports kilobytes)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _case(kind: str, fn) -> str:
    """Run one case (``fn`` returns its outcome), count it, and bound its memory: the peak after the case less the
    resident memory before it is at least what the case added at its peak (the peak may have been set earlier, which
    only makes the bound stricter)."""
    before = _rss_bytes()
    t0 = time.perf_counter()
    outcome = fn()
    dt = time.perf_counter() - t0
    grew = max(0, _peak_bytes() - before)
    SLOWEST[kind] = max(SLOWEST.get(kind, 0.0), dt)
    PEAK_GROWTH[kind] = max(PEAK_GROWTH.get(kind, 0), grew)
    assert grew <= MAX_CASE_BYTES, f"a {kind} case grew the peak memory by {grew / 1024**2:.0f} MB"
    CASES[kind] += 1
    OUTCOMES[f"{kind}:{outcome}"] += 1
    return outcome


# ------------------------------------------------------------------------------------------- scenes
SCENE = {"name": "t", "rooms": [{"name": "r", "footprint": [0, 0, 6, 5]}, {"name": "k", "footprint": [6, 0, 10, 5]}],
         "doors": [{"rooms": ["r", "k"], "at": [6, 2.5], "width": 0.9}],
         "objects": [{"name": "sofa", "category": "sofa", "position": [3, 2.5], "yaw": 90},
                     {"name": "mug", "category": "mug", "color": "red", "position": [8, 1]}],
         "robots": [{"name": "spot", "pose": [1, 1, 0]}]}
ROBOT_NAMES = ["legged_arm", "fetch", "free_camera", "legged_armm", "../../etc/passwd", "", "spot", "LEGGED_ARM"]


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


def _dump(d) -> str | None:
    try:
        return yaml.safe_dump(d, allow_unicode=True)
    except yaml.YAMLError:
        return None


@FUZZ
@given(mutated(SCENE, max_edits=4))
def test_fuzz_scene_mappings(d):
    text = _dump(d)
    if text is not None:
        _case("scene", lambda: _scene_case(text))


def _semantic_edit(draw, d: dict) -> bool:
    """One edit of a scene's meaning (not its types); True when the scene must be refused."""
    op = draw(st.sampled_from(["overlap", "door_self", "robot", "in_object", "on_wall", "spawn", "index"]))
    if op == "overlap":  # the kitchen slides into the living room
        d["rooms"][1]["footprint"][0] = 6 - draw(st.floats(0.01, 4.0))
        return True
    if op == "door_self":
        room = draw(st.sampled_from(["r", "k"]))
        d["doors"][0]["rooms"] = [room, room]
        return True
    if op == "robot":
        d["robots"][0]["robot"] = draw(st.sampled_from(ROBOT_NAMES))
        return d["robots"][0]["robot"] not in ("legged_arm", "fetch", "free_camera")
    if op == "in_object":  # a spawn on the sofa or the mug
        x, y = d["objects"][draw(st.integers(0, 1))]["position"]
        d["robots"][0]["pose"] = [x + draw(st.floats(-0.05, 0.05)), y + draw(st.floats(-0.05, 0.05)), draw(st.floats(-180, 180))]
        return True
    if op == "on_wall":  # on the shared wall away from the door, or on an outer wall
        d["robots"][0]["pose"] = draw(st.sampled_from([[6, 1.0, 0], [6, 4.0, 90], [0, 2.0, 0], [3, 0, 0], [10, 4.0, 45], [4, 5, 0]]))
        return True
    if op == "spawn":  # anywhere in the rooms: clear or not
        d["robots"][0]["pose"] = [draw(st.floats(0, 10)), draw(st.floats(0, 5)), draw(st.floats(-180, 180))]
        return False
    d["robots"].append({"name": "second", "pose": d["robots"][0]["pose"]})  # two robots on one spot: both clear or not
    return False


@fuzz(200)
@given(data=st.data())
def test_fuzz_scene_semantics(data):
    """A scene edited in what it means: overlapping rooms, a door from a room to itself, an unknown robot, a spawn in
    furniture or on a wall line (each must be refused), a spawn anywhere (either), plus junk edits."""
    d = data.draw(mutated(SCENE, max_edits=2)) if data.draw(st.booleans()) else copy.deepcopy(SCENE)
    try:  # after the junk edits, so that none of them undoes it
        must_fail = _semantic_edit(data.draw, d)
    except (KeyError, IndexError, TypeError, AttributeError, ValueError):
        must_fail = False  # the junk took away or reshaped what the edit changes (a position of one number)
    text = _dump(d)
    if text is None:
        return
    outcome = _case("scene-semantics", lambda: _scene_case(text))
    assert outcome == "error" or not must_fail, d


TAGS = ["!!int", "!!float", "!!bool", "!!timestamp", "!!binary", "!!null", "!!str", "!!set", "!!omap", "!!pairs",
        "!!python/object:os.system", "!custom", ""]
ODD_SCALARS = ["x", "2001-13-45", "2001-02-30", "'zz*'", "9999-12-31T23:59:60Z", "2001-01-01T25:00:00", "[1]", "{a: 1}",
               "0b2", "0x_", "1e999", "~", ".nan", "-.inf", "<<"]


@settings(max_examples=120, deadline=DEADLINE_MS, derandomize=True, database=None)
@given(st.one_of(
    st.builds(lambda key, tag, v: f"{key}: {tag} {v}\nrooms: [{{name: r, footprint: [0, 0, 6, 5]}}]\n",
              st.sampled_from(["name", "seed", "2001-13-45", "rooms", "<<"]), st.sampled_from(TAGS),
              st.sampled_from(ODD_SCALARS)),
    st.text(max_size=300),
    st.binary(max_size=200).map(lambda b: b.decode("latin-1")),
    st.builds(lambda n: "a: " + "[" * n + "]" * n, st.integers(1, 2000)),
    st.builds(lambda n: "[" * n, st.integers(1, 200_000)),
    st.builds(lambda k: "".join(f"{c}: &{c} [{', '.join([f'*{p}'] * k) if p else ', '.join(['x'] * k)}]\n"
                                for p, c in zip(["", *"abcdefg"], "abcdefgh", strict=True)), st.integers(2, 12)),
))
def test_fuzz_scene_text(text):
    _case("scene-text", lambda: _scene_case(text))


DUP = "__dup__"


def _plain_key(k: str) -> bool:
    try:
        return yaml.safe_load(f"{k}: 1") == {k: 1} and yaml.safe_dump({k: 1}) == f"{k}: 1\n"
    except yaml.YAMLError:
        return False


@fuzz(80)
@given(data=st.data())
def test_fuzz_duplicate_keys(data):
    """A key given twice anywhere in a scene file is refused with the key path (YAML alone would keep the last)."""
    from lime_sim.world.spec import _fmt_loc

    d = copy.deepcopy(SCENE)
    if data.draw(st.booleans()):  # (unshared: a list grown by repetition holds one object many times, dumped as aliases)
        d = json.loads(json.dumps(data.draw(mutated(d, max_edits=2))))
    maps = [(p, v) for p, v in _paths(d) if isinstance(v, dict) and v and all(isinstance(k, str) for k in v)]
    if not maps:
        return
    path, m = data.draw(st.sampled_from(maps))
    plain = [k for k in sorted(m) if _plain_key(k)]  # written unquoted, so the copy below is the same key
    if not plain:
        return
    key = data.draw(st.sampled_from(plain))
    m[DUP + key] = data.draw(JUNK)
    text = _dump(d)
    if text is None or text.count(DUP) != 1:
        return
    text = text.replace(DUP, "")

    def run():
        from lime_sim.world.spec import SceneError, safe_load_yaml

        with pytest.raises(SceneError) as e:
            safe_load_yaml(text, "<fuzz>")
        assert f"<fuzz>: {_fmt_loc((*path, key))}: the key is given twice" in str(e.value), (str(e.value), text)
        return "error"

    _case("scene-duplicate-key", run)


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

    def run():
        try:
            rc = RunConfig.model_validate(d)
            check_run_config(rc)  # every plug-in by registry and parameters (issue 33)
            check_episode_inputs(rc, source="cfg.yaml")
        except ValidationError:
            return "invalid"
        except (typer.BadParameter, typer.Exit, RunConfigError):
            return "usage error"
        return "ok"

    _case("config", run)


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


def _load_bench(body: dict, tmp_path_factory) -> tuple[str, str]:
    """(outcome, path) of loading ``body`` as a file, whole and as the quick subset."""
    from lime_sim.tasks.benchmark.generate import load_benchmark

    p = tmp_path_factory.mktemp("b") / "b.json"
    p.write_text(json.dumps(body, allow_nan=True))
    try:
        for subset in (None, "quick"):
            load_benchmark(str(p), subset)
    except ValueError as e:
        assert str(p) in str(e) or "benchmark" in str(e).lower()
        return "error", str(p)
    return "ok", str(p)


@fuzz(100)
@given(data=st.data())
def test_fuzz_benchmark_files(tmp_path_factory, bench_small, data):
    d = data.draw(mutated(bench_small, max_edits=2))
    if data.draw(st.booleans()):  # re-derived and re-hashed edits reach the checks behind the hash
        try:
            _refresh(d)
        except (KeyError, TypeError, ValueError, AttributeError, IndexError):
            pass  # a body too broken to re-derive stays as it is (and must still be refused cleanly)
    _case("benchmark", lambda: _load_bench(d, tmp_path_factory)[0])


def _nan_pose(e, draw):
    key = draw(st.sampled_from(["start", "reference"]))
    e[key]["T_world_cam"][draw(st.integers(0, 3))][draw(st.integers(0, 3))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))


def _bend_pose(e, draw):  # a rotation block that is no rotation (scaled, sheared or mirrored)
    R = e["start"]["T_world_cam"]
    i, j = draw(st.integers(0, 2)), draw(st.integers(0, 2))
    R[i][j] = R[i][j] * draw(st.sampled_from([-1.0, 1.5, 3.0])) + draw(st.sampled_from([0.5, 1.0]))


#: each class of bad example (issue: benchmark examples edited with a recomputed hash); every one must be refused
BAD_EXAMPLE = {
    "unknown preset": lambda e, draw: e["scene"].update(preset=draw(st.sampled_from(["apartmnt", "office", "", "studio", "apartment-2"]))),
    "non-finite pose": _nan_pose,
    "non-rigid pose": _bend_pose,
    "unknown family": lambda e, draw: e.update(family=draw(st.sampled_from(["explore", "target", "", "EXPLORATION"]))),
    "no target": lambda e, draw: e.pop("target"),
    "target without a box": lambda e, draw: e["target"].pop(draw(st.sampled_from(["aabb", "name", "max_side"]))),
    "non-finite threshold": lambda e, draw: e["predicate"].update(threshold=draw(st.sampled_from([math.nan, math.inf, -1.0, 0.0]))),
    "huge intrinsics": lambda e, draw: e["start"]["intrinsics"].update(width=100_000, height=100_000),
    "zero intrinsics": lambda e, draw: e["start"]["intrinsics"].update(
        **{draw(st.sampled_from(["width", "height", "fx", "fy"])): 0}),
    "nan focal": lambda e, draw: e["start"]["intrinsics"].update(fx=math.nan, fy=math.nan),
    "unknown kind": lambda e, draw: e.update(kind=draw(st.sampled_from(["sideways", "approach!", ""]))),
}


@fuzz(250)
@given(data=st.data())
def test_fuzz_benchmark_examples(tmp_path_factory, bench_small, data):
    """One example of the benchmark edited field by field and the file re-derived and re-hashed: a recomputed hash
    does not make a bad example good. Each class of bad example is refused; whatever loads also makes a valid run
    config (every episode's camera, scene seed, judge and intent) — an example the checks let through never fails
    inside the evaluation."""
    from lime_sim.tasks.benchmark.evaluate import evaluate_run_config
    from lime_sim.tasks.runs import check_run_config

    d = copy.deepcopy(bench_small)
    i = data.draw(st.integers(0, len(d["examples"]) - 1))
    ex = d["examples"][i]
    cls = data.draw(st.sampled_from([None, None, *BAD_EXAMPLE]))
    if cls == "non-finite threshold" and ex["family"] != "target_approaching":
        ex["family"], ex["kind"] = "target_approaching", "approach"  # only that family has a threshold
        ex["predicate"] = {"type": "approach", "threshold": 1.0, "start_distance": 2.0}
    if cls is not None:
        BAD_EXAMPLE[cls](ex, data.draw)
    else:
        d["examples"][i] = data.draw(mutated(ex, max_edits=2))
    if data.draw(st.integers(0, 9)) == 0:  # a repeated id
        d["examples"][(i + 1) % len(d["examples"])]["id"] = d["examples"][i].get("id")
        cls = cls or "duplicate id"
    try:
        _refresh(d)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError):
        pass

    def run():
        outcome, path = _load_bench(d, tmp_path_factory)
        assert outcome == "error" or cls is None, (cls, d["examples"][i])
        if outcome == "ok":
            rc, _ = evaluate_run_config(["random"], 1, None, path)
            check_run_config(rc)
        return outcome

    _case("benchmark-example", run)


# ------------------------------------------------------------------------------------------- checkpoints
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


@fuzz(100)
@given(data=st.data())
def test_fuzz_checkpoint_configs(tmp_path_factory, tiny_ckpt, data):
    import shutil

    from lime_sim.policy.checkpoint import CheckpointError, load_checkpoint

    meta, src = tiny_ckpt
    d = data.draw(mutated(meta, max_edits=2))
    dst = tmp_path_factory.mktemp("ck")
    shutil.copy(src / "model.safetensors", dst / "model.safetensors")
    (dst / "config.json").write_text(json.dumps(d, allow_nan=True))

    def run():
        try:
            load_checkpoint(dst)
        except CheckpointError as e:
            assert str(dst) in str(e)
            return "error"
        return "ok"

    _case("checkpoint", run)


def _split_safetensors(raw: bytes) -> tuple[dict, bytes]:
    n = struct.unpack("<Q", raw[:8])[0]
    return json.loads(raw[8 : 8 + n]), raw[8 + n :]


def _join_safetensors(header: dict, data: bytes) -> bytes:
    h = json.dumps(header, allow_nan=True).encode()
    return struct.pack("<Q", len(h)) + h + data


def _weights_edit(draw, raw: bytes) -> tuple[bytes, str]:
    """(new bytes of model.safetensors, what was done)."""
    import torch
    from safetensors.torch import load, save

    op = draw(st.sampled_from(["truncate", "flip", "header", "prefix", "shape", "dtype", "nan", "drop", "extra"]))
    if op == "truncate":
        return raw[: draw(st.integers(0, len(raw) - 1))], op
    if op == "flip":
        b = bytearray(raw)
        for _ in range(draw(st.integers(1, 8))):
            b[draw(st.integers(0, len(b) - 1))] = draw(st.integers(0, 255))
        return bytes(b), op
    if op == "header":  # the JSON header edited, its length prefix kept right
        header, data = _split_safetensors(raw)
        return _join_safetensors(draw(mutated(header, max_edits=2)), data), op
    if op == "prefix":  # the header length itself: past the file, huge, or zero
        return struct.pack("<Q", draw(st.sampled_from([0, 1, len(raw), 2**40, 2**63 - 1, 2**64 - 1]))) + raw[8:], op
    state = load(raw)
    name = draw(st.sampled_from(sorted(state)))
    if op == "shape":
        shape = draw(st.lists(st.integers(0, 8), min_size=0, max_size=3))
        state[name] = torch.zeros(shape, dtype=state[name].dtype)
    elif op == "dtype":
        state[name] = state[name].to(draw(st.sampled_from([torch.float16, torch.float64, torch.int64, torch.bool])))
    elif op == "nan":
        t = state[name].clone()
        if t.is_floating_point() and t.numel():
            t.view(-1)[draw(st.integers(0, t.numel() - 1))] = draw(st.sampled_from([math.nan, math.inf]))
        else:
            op = "nan (not a float tensor: unchanged)"
        state[name] = t
    elif op == "drop":
        del state[name]
    else:
        state[name + ".extra"] = torch.zeros(2)
    return save(state), op


@fuzz(200)
@given(data=st.data())
def test_fuzz_checkpoint_weights(tmp_path_factory, tiny_ckpt, data):
    """model.safetensors truncated, with bytes flipped, its header edited or its length prefix wrong, a tensor of
    another shape or dtype, a NaN weight, a tensor dropped or added; with the config's hash and shapes recomputed or
    not. ``verify_checkpoint`` (the check every command runs up front) refuses each with a CheckpointError naming
    the checkpoint, or loads it (then its weights match the model and are finite)."""
    from safetensors.torch import load

    from lime_sim.policy.checkpoint import CheckpointError, verify_checkpoint

    meta, src = tiny_ckpt
    raw = (src / "model.safetensors").read_bytes()
    new, op = _weights_edit(data.draw, raw)
    cfg = copy.deepcopy(meta)
    rehash = data.draw(st.booleans())
    if rehash:  # the edit made to look deliberate: the recorded hash (and shapes) follow the new file
        cfg["weights_sha256"] = hashlib.sha256(new).hexdigest()
        if data.draw(st.booleans()):
            try:
                cfg["tensors"] = {k: list(v.shape) for k, v in load(new).items()}
            except Exception:  # a file safetensors cannot read keeps the recorded shapes
                pass
    dst = tmp_path_factory.mktemp("ckw")
    (dst / "model.safetensors").write_bytes(new)
    (dst / "config.json").write_text(json.dumps(cfg))

    def run():
        try:
            verify_checkpoint(dst)
        except CheckpointError as e:
            assert str(dst) in str(e), str(e)
            return "error"
        assert new == raw or rehash, op  # any other change is refused by the recorded hash
        assert op not in ("nan", "truncate", "drop", "extra"), op  # refused even with the hash recomputed
        return "ok"

    _case("checkpoint-weights", run)


def test_fuzz_case_count():
    """Runs last in this file: every fuzz test above ran its cases (≥ 1,000 in all) and none raised."""
    total = sum(CASES.values())
    print(f"\nfuzz cases: {dict(CASES)}; outcomes: {dict(OUTCOMES)}; total {total}")
    print("slowest case per kind (s): " + ", ".join(f"{k} {v:.2f}" for k, v in SLOWEST.items()))
    print("largest peak-memory growth per kind (MB): " + ", ".join(f"{k} {v / 1024**2:.0f}" for k, v in PEAK_GROWTH.items()))
    if total == 0:
        pytest.skip("run with the fuzz tests above (this file alone or the whole suite)")
    assert total >= 1000, dict(CASES)
    assert len(CASES) >= 9, dict(CASES)  # every input kind ran
    assert max(PEAK_GROWTH.values()) <= MAX_CASE_BYTES
    assert math.isfinite(total)
