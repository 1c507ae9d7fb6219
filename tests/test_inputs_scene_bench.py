"""Scene semantics and benchmark examples as hostile input: each bad scene (overlapping rooms, a spawn in the sofa or
on a wall line, a door from a room to itself, an unknown robot, a key given twice) is a SceneError naming the file,
the key path and what was expected, and ``lime-sim run --scene`` exits 2 without a run folder; a ``robot_index``
past the scene's spawns is refused, never read as the last spawn; each bad benchmark example, hash recomputed, makes
``lime-sim evaluate`` exit 2 naming the file, the example and the field, before any run folder exists.

One test per case; nothing here runs an episode.
"""

import copy
import json
import math
import time

import numpy as np
import pytest
from test_hostile_input import BENCH, assert_usage_error, invoke, run_scene, write  # the suite's CLI helpers

# two rooms sharing the wall x = 6 (a door at y = 2.5), a sofa against the north wall, a robot clear of everything
SCENE = {"name": "t",
         "rooms": [{"name": "living", "footprint": [0, 0, 6, 5]}, {"name": "kitchen", "footprint": [6, 0, 10, 5]}],
         "doors": [{"rooms": ["living", "kitchen"], "at": [6, 2.5]}],
         "objects": [{"name": "grey sofa", "category": "sofa", "placement": "wall", "room": "living", "wall": "north",
                      "along": 3.0}],
         "robots": [{"name": "spot", "robot": "legged_arm", "pose": [1.5, 1.5, 0]}]}


def scene(edit) -> dict:
    d = copy.deepcopy(SCENE)
    edit(d)
    return d


def _sofa_xy() -> tuple[float, float]:
    from lime_sim.world.scene import build_scene
    from lime_sim.world.spec import parse_scene

    x, y = build_scene(parse_scene(SCENE)).by_name("grey sofa").T_world_obj[:2, 3]
    return float(x), float(y)


BAD_SCENES = {
    "overlapping rooms": (lambda d: d["rooms"][1].update(footprint=[5, 0, 10, 5]),
                          ["rooms[1].footprint", "overlaps room 'living'", "share a wall but not floor"]),
    "spawn in the sofa": (lambda d: d["robots"][0].update(pose=[*_sofa_xy(), 0]),
                          ["robots[0].pose", "footprint 1.2 × 0.62 m", "overlaps 'grey sofa'"]),
    "spawn on a wall line": (lambda d: d["robots"][0].update(pose=[6, 1.0, 90]),
                             ["robots[0].pose", "overlaps 'wall", "clear of walls and furniture"]),
    "door to itself": (lambda d: d["doors"][0].update(rooms=["living", "living"], at=[0, 2.5]),
                       ["doors[0].rooms", "a door joins two different rooms"]),
    "robot name": (lambda d: d["robots"][0].update(robot="../../etc/passwd"),
                   ["robots[0].robot", "unknown robot '../../etc/passwd'", "legged_arm"]),
    "robot name typo": (lambda d: d["robots"][0].update(robot="legged_armm"),
                        ["robots[0].robot", "did you mean 'legged_arm'"]),
}


def test_the_good_scene_loads(tmp_path):
    from lime_sim.world.catalog import load_scene

    sc = load_scene(write(tmp_path, "good.yaml", SCENE))
    assert [r.name for r in sc.spec.robots] == ["spot"]


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_bad_scene_is_a_scene_error_naming_file_and_key_path(tmp_path, case):
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.spec import SceneError

    edit, needles = BAD_SCENES[case]
    path = write(tmp_path, "bad.yaml", scene(edit))
    with pytest.raises(SceneError) as e:
        load_scene(path)
    for n in [path, *needles]:
        assert n in str(e.value), (n, str(e.value))


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_run_with_a_bad_scene_exits_2_without_a_run_folder(tmp_path, case):
    edit, needles = BAD_SCENES[case]
    path = write(tmp_path, "bad.yaml", scene(edit))
    r, text, out = run_scene(tmp_path, path)
    assert_usage_error(r, text, "--scene", "bad.yaml", *needles)
    assert not out.exists()


DUPLICATE_KEY = """name: t
rooms:
  - name: living
    footprint: [0, 0, 6, 5]
    name: kitchen
robots:
  - {name: spot, pose: [1.5, 1.5, 0]}
"""


def test_a_key_given_twice_is_refused_with_its_path(tmp_path):
    from lime_sim.world.spec import SceneError, load_scene_file

    path = write(tmp_path, "dup.yaml", DUPLICATE_KEY)
    with pytest.raises(SceneError, match=r"dup\.yaml: rooms\[0\]\.name: the key is given twice \(lines 3 and 5\)"):
        load_scene_file(path)
    r, text, out = run_scene(tmp_path, path)
    assert_usage_error(r, text, "--scene", "rooms[0].name", "given twice")
    assert not out.exists()


def test_a_key_given_twice_in_a_run_config_is_refused(tmp_path):
    path = write(tmp_path, "cfg.yaml", "episode:\n  scene: studio\n  stop: {max_steps: 1, max_steps: 50}\n")
    out = tmp_path / "run"
    r, text = invoke("run", "--config", path, "--out", str(out), "--quiet")
    assert_usage_error(r, text, "cfg.yaml", "episode.stop.max_steps", "given twice")
    assert not out.exists()


def test_merged_keys_may_be_overridden():
    """``<<: *base`` then one of its keys again is YAML's way to override, not a repeated key."""
    from lime_sim.world.spec import safe_load_yaml

    assert safe_load_yaml("base: &b {x: 1, y: 2}\nthis: {<<: *b, x: 3}\n", "m.yaml") == \
        {"base": {"x": 1, "y": 2}, "this": {"x": 3, "y": 2}}


def test_deeply_nested_flow_sequences_are_refused_quickly():
    """PyYAML's scanner is quadratic in nested ``[`` (2,000 took seconds; a 2 MB file of them would never end)."""
    from lime_sim.world.spec import SceneError, safe_load_yaml

    t0 = time.process_time()
    with pytest.raises(SceneError, match="nested more than 32 levels deep"):
        safe_load_yaml("rooms: " + "[" * 1_000_000, "deep.yaml")
    assert time.process_time() - t0 < 2


@pytest.mark.parametrize("value, why", [
    ("2001-13-45", "'2001-13-45' cannot be read as timestamp (month must be in 1..12)"),
    ("!!int x", "'x' cannot be read as int"),
    ("!!bool x", "'x' cannot be read as bool"),
])
def test_a_value_yaml_cannot_read_is_a_yaml_error_with_its_line(tmp_path, value, why):
    """PyYAML's constructors raise ValueError, KeyError or AttributeError for these; the loader names file and line."""
    from lime_sim.world.spec import SceneError, load_scene_file

    path = write(tmp_path, "odd.yaml", f"name: t\nseed: {value}\nrooms: [{{name: r, footprint: [0, 0, 6, 5]}}]\n")
    with pytest.raises(SceneError) as e:
        load_scene_file(path)
    assert f"{path}: not valid YAML: {why}" in str(e.value) and "line 2" in str(e.value), str(e.value)
    cfg = write(tmp_path, "cfg.yaml", f"seed: {value}\nepisode: {{scene: studio}}\n")
    out = tmp_path / "run"
    r, text = invoke("run", "--config", cfg, "--out", str(out), "--quiet")
    assert_usage_error(r, text, "cfg.yaml", "cannot be read as")
    assert not out.exists()


def test_robot_index_past_the_spawns_is_refused():
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.spec import SceneError

    sc = load_scene("studio")
    assert sc.spawn(0).name == "spot"
    for bad in (99, 1, -1):
        with pytest.raises(SceneError, match=rf"robot_index {bad}: scene 'studio' has 1 robot spawn \(robots\[0\]"):
            sc.spawn(bad)


def test_an_episode_does_not_start_from_a_spawn_it_does_not_have():
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.episode import setup_episode
    from lime_sim.world.spec import SceneError

    with pytest.raises(SceneError, match="robot_index 99: scene 'studio' has 1 robot spawn"):
        setup_episode(EpisodeConfig(scene="studio", renderer="tiny", robot_index=99))


def test_spawn_check_is_the_occupancy_grids_footprint_test():
    """``footprint_blockers`` rasterises only the cells under the footprint: its verdict is the whole grid's."""
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.scene import footprint_blockers

    rng = np.random.default_rng(0)
    for name, seed in (("two_rooms", 0), ("apartment", 9000), ("apartment", 3)):
        sc = load_scene(name, seed)
        occ = sc.occupancy()
        lo, hi = sc.bounds
        verdicts = set()
        for _ in range(150):
            x, y = rng.uniform(lo[0] - 0.3, hi[0] + 0.3), rng.uniform(lo[1] - 0.3, hi[1] + 0.3)
            yaw = rng.uniform(-math.pi, math.pi)
            free = occ.footprint_free(x, y, yaw, 1.2, 0.62)
            assert free == (not footprint_blockers(sc, x, y, yaw, 1.2, 0.62)), (name, seed, x, y, yaw)
            verdicts.add(free)
        assert verdicts == {True, False}


def test_generated_and_shipped_scenes_pass_the_scene_checks():
    from lime_sim.world.catalog import load_scene, scene_files
    from lime_sim.world.generator import PRESETS

    for name in scene_files():
        assert load_scene(name).spec.robots
    for preset in PRESETS:
        for seed in range(3):
            assert load_scene(preset, seed).spec.robots


# ------------------------------------------------------------------------------------ benchmark examples
def _bench() -> dict:
    with open(BENCH) as f:
        return json.load(f)


def _rehash(body: dict) -> None:
    """Re-derive the quick subset, size percentiles, counts and hash from the examples, as an editor would."""
    from lime_sim.tasks.benchmark.generate import FAMILIES, _quick_subset, _size_percentiles, benchmark_hash

    ex = body["examples"]
    body["quick_subset"] = _quick_subset(ex, 10)
    body["size_percentiles"] = _size_percentiles(ex)
    body["counts"] = {f: sum(e.get("family") == f for e in ex) for f in FAMILIES}
    body["sha256"] = benchmark_hash(body)


def _set_pose_nan(b):
    b["examples"][3]["start"]["T_world_cam"][1][3] = float("nan")


def _threshold_nan(b):
    e = next(e for e in b["examples"] if e["family"] == "target_approaching")
    e["predicate"]["threshold"] = float("nan")


def _first_approach(b) -> int:
    return next(i for i, e in enumerate(b["examples"]) if e["family"] == "target_approaching")


BAD_EXAMPLES = {
    "unknown preset": (lambda b: b["examples"][3]["scene"].update(preset="apartmnt"),
                       "examples[3].scene.preset", "unknown scene preset; did you mean 'apartment'"),
    "another preset": (lambda b: b["examples"][3]["scene"].update(preset="apartment-2"),
                       "examples[3].scene.preset", "built from the preset 'apartment'"),
    "nan pose": (_set_pose_nan, "examples[3].start.T_world_cam[1][3]", "expected a finite number, got nan"),
    "unknown family": (lambda b: b["examples"][3].update(family="explorations"),
                       "examples[3].family", "unknown family 'explorations'; did you mean 'exploration'"),
    "missing target": (lambda b: b["examples"][3].pop("target"), "examples[3].target", "missing"),
    "duplicate id": (lambda b: b["examples"][3].update(id=b["examples"][0]["id"]),
                     "examples[3].id", "is the id of an earlier example"),
    "nan threshold": (_threshold_nan, ".predicate.threshold", "expected a finite number > 0"),
    "huge intrinsics": (lambda b: b["examples"][3]["start"]["intrinsics"].update(width=100000, height=100000),
                        "examples[3].start.intrinsics.width", "an integer from 1 to 4096"),
    "zero intrinsics": (lambda b: b["examples"][3]["start"]["intrinsics"].update(fx=0, fy=0),
                        "examples[3].start.intrinsics.fx", "expected a finite number > 0"),
    "zero width": (lambda b: b["examples"][3]["start"]["intrinsics"].update(width=0),
                   "examples[3].start.intrinsics.width", "an integer from 1 to 4096"),
}


def _bad_benchmark(tmp_path, case: str):
    """The shipped benchmark with one bad edit and its hash recomputed, written to ``b.json``: (path, key, why)."""
    edit, key, why = BAD_EXAMPLES[case]
    body = _bench()
    edit(body)
    _rehash(body)
    p = tmp_path / "b.json"
    p.write_text(json.dumps(body))
    return p, key, why


@pytest.mark.parametrize("case", sorted(BAD_EXAMPLES))
def test_bad_example_with_a_recomputed_hash_is_refused(tmp_path, case):
    from lime_sim.tasks.benchmark.generate import load_benchmark

    p, key, why = _bad_benchmark(tmp_path, case)
    with pytest.raises(ValueError) as e:
        load_benchmark(str(p), "quick")
    for n in (str(p), key, why):
        assert n in str(e.value), (n, str(e.value))


@pytest.mark.parametrize("case", sorted(BAD_EXAMPLES))
def test_evaluate_with_a_bad_example_exits_2_without_a_run_folder(tmp_path, case):
    p, key, why = _bad_benchmark(tmp_path, case)
    out = tmp_path / "ev"
    r, text = invoke("evaluate", "--benchmark", str(p), "--policies", "random", "--runs", "1", "--out", str(out))
    assert_usage_error(r, text, "--benchmark", "b.json", key, why)
    assert not out.exists()


def test_the_shipped_benchmark_passes_the_example_checks_quickly():
    from lime_sim.tasks.benchmark.generate import check_examples, load_benchmark

    body = load_benchmark()
    t0 = time.process_time()
    check_examples(body, "lime-bench-v2.json")
    assert time.process_time() - t0 < 0.5  # 425 examples: milliseconds


def test_a_huge_benchmark_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    import lime_sim.tasks.benchmark.generate as G

    monkeypatch.setattr(G, "MAX_BENCHMARK_BYTES", 1000)
    p = tmp_path / "b.json"
    p.write_text(json.dumps(_bench()))
    with pytest.raises(ValueError, match=r"b\.json: [\d,]+ bytes; a benchmark file may hold at most 1,000"):
        G.load_benchmark(str(p))
