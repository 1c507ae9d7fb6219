"""Hostile but realistic input (issue 16): a clear error (exit 2 naming the file, key path and limit) before any
run folder exists, never a traceback, a hang or a memory blow-up; a killed parent leaves no worker behind.

One test per case; every case is fast (nothing here runs an episode to its end).
"""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import pytest
import yaml
from typer.testing import CliRunner

from lime_sim.cli.main import app

runner = CliRunner()
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(REPO, "scenes", "benchmarks", "lime-bench-v2.json")


def invoke(*args: str):
    r = runner.invoke(app, list(args))
    text = re.sub(r"\s+", " ", re.sub("[│╭╮╰╯─]", " ", r.output))
    return r, text


def assert_usage_error(r, text: str, *needles: str) -> None:
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    flat = text.replace(" ", "")  # typer wraps long lines (paths) inside its box, even mid-word
    for n in needles:
        assert n.replace(" ", "") in flat, (n, text)


def good_scene(**over) -> dict:
    d = {"name": "t", "rooms": [{"name": "r", "footprint": [0, 0, 6, 5]}],
         "objects": [{"name": "sofa", "category": "sofa", "position": [3, 2.5]}],
         "robots": [{"name": "spot", "pose": [1, 1, 0]}]}
    d.update(over)
    return d


def write(tmp_path, name: str, content) -> str:
    p = tmp_path / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    elif isinstance(content, dict):
        p.write_text(yaml.safe_dump(content))
    else:
        p.write_text(content)
    return str(p)


def run_scene(tmp_path, scene: str, *extra: str):
    """``lime-sim run --scene F``; the run folder must not be created for bad input."""
    out = tmp_path / "run"
    r, text = invoke("run", "--scene", scene, "--steps", "1", "--renderer", "tiny", "--quiet", "--out", str(out), *extra)
    return r, text, out


# ------------------------------------------------------------------------------------ scene files (run --scene)
ALIAS_BOMB = "".join(f"{c}: &{c} [{', '.join([f'*{p}'] * 9) if p else ', '.join(['lol'] * 9)}]\n"
                     for p, c in zip(["", *"abcdefgh"], "abcdefghi", strict=True))


@pytest.mark.parametrize("case, content, needles", [
    ("latin1", "name: caf\xe9\n".encode("latin-1"), ["not UTF-8 text", "byte 0xe9"]),
    ("binary", bytes(range(256)) * 4, ["not UTF-8 text"]),
    ("deep", "name: " + "[" * 20000 + "]" * 20000 + "\n", ["nested more than 32 levels"]),
    ("bomb", ALIAS_BOMB, ["expands to more than 200,000 nodes"]),
    ("inf", good_scene(objects=[{"name": "sofa", "category": "sofa", "position": [3, 2.5], "size": [float("inf"), 1, 1]}]),
     ["objects[0].size[0]", "finite number"]),
    ("nanyaw", good_scene(objects=[{"name": "sofa", "category": "sofa", "position": [3, 2.5]},
                                   {"name": "mug", "category": "mug", "position": [1, 4], "yaw": float("nan")}]),
     ["objects[1].yaw", "finite number"]),
    ("spawn", good_scene(robots=[{"name": "spot", "pose": [40, 40, 0]}]), ["robots[0].pose", "outside every room"]),
])
def test_run_scene_file_is_validated_before_the_run_folder(tmp_path, case, content, needles):
    path = write(tmp_path, f"{case}.yaml", content)
    t0 = time.process_time()  # CPU time: a busy machine does not make the test flaky
    r, text, out = run_scene(tmp_path, path)
    assert_usage_error(r, text, "--scene", path, *needles)
    assert "overlaps" not in text
    assert not out.exists()  # no half-made run folder
    assert time.process_time() - t0 < 20


def test_run_scene_directory(tmp_path):
    d = tmp_path / "scenes_dir.yaml"
    d.mkdir()
    r, text, out = run_scene(tmp_path, str(d))
    assert_usage_error(r, text, "--scene", "is a directory")
    assert not out.exists()


def test_run_scene_with_a_bad_key_exits_2_with_the_key_path(tmp_path):
    path = write(tmp_path, "bad.yaml", good_scene(objects=[{"name": "sofa", "category": "sofa", "position": [3, 2.5],
                                                            "placement": "floor", "colour": "red"}]))
    r, text, out = run_scene(tmp_path, path)
    assert_usage_error(r, text, "--scene", "objects[0].colour")
    assert not out.exists()


def test_too_many_objects_is_refused_quickly():
    from lime_sim.world.spec import MAX_OBJECTS, SceneError, parse_scene

    objs = [{"name": f"m{i}", "category": "mug", "position": [1 + (i % 90) * 0.05, 1 + (i // 90) * 0.05]}
            for i in range(MAX_OBJECTS + 1)]
    with pytest.raises(SceneError, match=f"objects: List should have at most {MAX_OBJECTS} items") as e:
        parse_scene(good_scene(objects=objs), "many.yaml")
    assert len(str(e.value)) < 400  # the 1001 objects are not printed


def test_huge_room_is_refused():
    from lime_sim.world.spec import SceneError, parse_scene

    with pytest.raises(SceneError, match=r"rooms\[0\].footprint: footprint sides must be at most 50 m"):
        parse_scene(good_scene(rooms=[{"name": "r", "footprint": [0, 0, 2000, 2000]}]), "big.yaml")


def test_rooms_far_apart_are_refused():
    from lime_sim.world.spec import SceneError, parse_scene

    rooms = [{"name": "a", "footprint": [0, 0, 6, 5]}, {"name": "b", "footprint": [1000, 1000, 1006, 1005]}]
    with pytest.raises(SceneError, match="at most 100 m a side"):
        parse_scene(good_scene(rooms=rooms), "apart.yaml")


def test_overlap_check_of_many_objects_does_not_hang():
    from lime_sim.world.scene import build_scene
    from lime_sim.world.spec import parse_scene

    objs = [{"name": f"m{i}", "category": "mug", "position": [1 + (i % 30) * 1.5, 1 + (i // 30) * 1.4]} for i in range(1000)]
    spec = parse_scene(good_scene(rooms=[{"name": "r", "footprint": [0, 0, 50, 50]}], objects=objs,
                                  robots=[{"name": "spot", "pose": [48, 48, 0]}]), "k.yaml")  # a spawn clear of the mugs
    t0 = time.process_time()
    sc = build_scene(spec)
    assert len(sc.objects) == 1000
    assert time.process_time() - t0 < 6


def test_overlap_verdicts_unchanged_for_touching_and_rotated_objects():
    """The bounding-box shortcut only skips pairs that are strictly apart: overlaps are still found."""
    from lime_sim.world.scene import build_scene
    from lime_sim.world.spec import SceneError, parse_scene

    objs = [{"name": "a", "category": "coffee table", "position": [3, 2.5], "yaw": 45},
            {"name": "b", "category": "coffee table", "position": [3.5, 2.9], "yaw": 10}]
    with pytest.raises(SceneError, match="overlaps 'a'"):
        build_scene(parse_scene(good_scene(objects=objs)))


def test_navigate_start_outside_every_room(tmp_path):
    out = tmp_path / "nav"
    r, text = invoke("navigate", "--scene", "studio", "--target", "teddy bear", "--start", "50,50,0", "--out", str(out),
                     "--quiet")
    assert_usage_error(r, text, "--start", "outside every room")
    assert not out.exists()


def test_scenes_show_with_a_nan_robot_pose(tmp_path):
    path = write(tmp_path, "nanpose.yaml", good_scene(robots=[{"name": "spot", "pose": [1, 1, float("nan")]}]))
    out = tmp_path / "show"
    r, text = invoke("scenes", "show", path, "--out", str(out))
    assert_usage_error(r, text, "robots[0].pose[2]", "finite number")
    assert not out.exists()


# ------------------------------------------------------------------------------------ intents, targets, bounds
class _Ctx:
    target = None


@pytest.mark.parametrize("text, want", [
    ("look at the {bogus}", "look at the {bogus}"),
    ("go to the {target} {}", "go to the object {}"),
    ("{0} then the {target}", "{0} then the object"),
    ("go to the {target}", "go to the object"),  # unchanged
])
def test_intent_braces_do_not_crash(text, want):
    from lime_sim.tasks.components import CycleIntent, FixedIntent

    assert FixedIntent(text=text).intent(_Ctx(), 1) == want
    assert CycleIntent(texts=[text]).intent(_Ctx(), 1) == want


@pytest.mark.parametrize("intent, needles", [
    ("look\x1b[31m around", ["--intent", "control character '\\x1b' at position 4"]),
    ("look\naround", ["--intent", "control character '\\n'"]),
    ("x" * 513, ["--intent", "at most 512"]),
])
def test_run_intent_is_checked(tmp_path, intent, needles):
    r, text, out = run_scene(tmp_path, "studio", "--intent", intent)
    assert_usage_error(r, text, *needles)
    assert not out.exists()


def test_fixed_intent_refuses_control_characters_in_a_config():
    from lime_sim.tasks.components import FixedIntent

    with pytest.raises(ValueError, match="control character"):
        FixedIntent(text="look\x00around").reset(_Ctx())


def test_run_unknown_target_is_a_usage_error(tmp_path):
    r, text, out = run_scene(tmp_path, "studio", "--target", "bogus")
    assert_usage_error(r, text, "--target", "no object named 'bogus' in scene 'studio'")
    assert not out.exists()


def test_run_config_start_outside_every_room(tmp_path):
    cfg = write(tmp_path, "cfg.yaml", {"episode": {"scene": "studio", "start": [80.0, 80.0, 0.0]}})
    out = tmp_path / "run"
    r, text = invoke("run", "--config", cfg, "--out", str(out), "--quiet")
    assert_usage_error(r, text, "--config episode.start", "outside every room")
    assert not out.exists()


@pytest.mark.parametrize("args, needles", [
    (["--samples", "1000000"], ["--samples", "less than or equal to 1024"]),
    (["--steps", "100000"], ["--steps", "less than or equal to 1000"]),
])
def test_run_bounds(tmp_path, args, needles):
    out = tmp_path / "run"
    r, text = invoke("run", "--scene", "studio", "--quiet", "--out", str(out), *args)
    assert_usage_error(r, text, *needles)
    assert not out.exists()


@pytest.mark.parametrize("args, needles", [
    (["--judge-timeout", "-1"], ["--judge-timeout -1", "more than 0"]),
    (["--judge-timeout", "nan"], ["--judge-timeout nan"]),
    (["--samples", "1000000"], ["--samples"]),
])
def test_evaluate_bounds(tmp_path, args, needles):
    out = tmp_path / "ev"
    r, text = invoke("evaluate", "--policies", "random", "--out", str(out), *args)
    assert_usage_error(r, text, *needles)
    assert not out.exists()


def test_perf_plan_steps_0():
    r, text = invoke("perf", "plan", "--steps", "0")
    assert_usage_error(r, text, "--steps")


# ------------------------------------------------------------------------------------ benchmark files
def _bench() -> dict:
    with open(BENCH) as f:
        return json.load(f)


def _save(tmp_path, body) -> str:
    p = tmp_path / "b.json"
    p.write_text(json.dumps(body))
    return str(p)


@pytest.mark.parametrize("edit, match", [
    (lambda b: b["quick_subset"].reverse() or b["quick_subset"].pop(), "quick_subset does not match"),
    (lambda b: b["quick_subset"].clear(), "quick_subset"),
    (lambda b: b["size_percentiles"].update(p90=3.0), "size_percentiles"),
    (lambda b: b["counts"].update(exploration=1), "counts"),
])
def test_benchmark_derived_fields_are_checked(tmp_path, edit, match):
    from lime_sim.tasks.benchmark.generate import load_benchmark

    body = _bench()
    edit(body)
    with pytest.raises(ValueError, match=match):
        load_benchmark(_save(tmp_path, body), "quick")


def test_benchmark_sha_is_unchanged():
    """The stored sha256 still covers the examples (the shipped file is not rewritten)."""
    from lime_sim.tasks.benchmark.generate import benchmark_hash, load_benchmark

    body = load_benchmark()
    assert body["sha256"] == benchmark_hash(body) == "c06c51ca3e0937e67b7087fbcb01d53368c52f36d1eab888c7de60103d28897f"


@pytest.mark.parametrize("content, match", [
    ("[1, 2, 3]", "got a list"),
    ('{"version": "x"}', "missing examples"),
    ("{not json", "not a benchmark JSON file"),
    ("[" * 100000, "not a benchmark JSON file"),
])
def test_benchmark_file_shapes(tmp_path, content, match):
    from lime_sim.tasks.benchmark.generate import load_benchmark

    p = tmp_path / "b.json"
    p.write_text(content)
    with pytest.raises(ValueError, match=match):
        load_benchmark(str(p))


def test_benchmark_directory_is_a_usage_error(tmp_path):
    r, text = invoke("evaluate", "stats", "--path", str(tmp_path))
    assert r.exit_code == 2 and "is a directory" in text and "Traceback" not in r.output, r.output


# ------------------------------------------------------------------------------------ resume, checkpoints
@pytest.mark.parametrize("content, needles", [
    ("{{{ not yaml", ["--resume", "config.yaml", "not valid YAML", "the run folder's config is corrupt"]),
    ("- a\n- b\n", ["--resume", "expected a RunConfig mapping"]),
    ("episodes: many\n", ["--resume", "not a valid RunConfig", "episodes"]),
])
def test_resume_with_a_corrupt_config(tmp_path, content, needles):
    d = tmp_path / "run"
    d.mkdir()
    (d / "config.yaml").write_text(content)
    r, text = invoke("run", "--resume", str(d), "--quiet")
    assert_usage_error(r, text, *needles)
    assert sorted(os.listdir(d)) == ["config.yaml"]


@pytest.mark.parametrize("key, value, match", [
    ("tensors", [1, 2], "'tensors' must be a JSON object, got list"),
    ("architecture", None, "'architecture' must be a JSON object, got null"),
])
def test_checkpoint_config_shapes(tmp_path, key, value, match):
    from lime_sim.policy.checkpoint import CheckpointError, read_config

    with open(os.path.join(REPO, "lime_sim", "checkpoints", "lime-small", "config.json")) as f:
        meta = json.load(f)
    meta[key] = value
    (tmp_path / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match=match):
        read_config(tmp_path)


# ------------------------------------------------------------------------------------ orphans
def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_pool_workers_die_with_a_killed_parent(tmp_path):
    """kill -9 of the parent of a --workers 2 pool: its workers (and so the resource tracker) exit."""
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent("""
        import os, signal, time
        from lime_sim.tasks.runs import worker_pool
        if __name__ == "__main__":
            ex = worker_pool(2)
            futs = [ex.submit(time.sleep, 300) for _ in range(2)]
            while len(ex._processes) < 2:
                time.sleep(0.05)
            pids = list(ex._processes)
            print(" ".join(str(p) for p in pids), flush=True)
            t0 = time.time()  # wait until both workers run their initializer (it starts the watcher thread)
            while time.time() - t0 < 200 and not all(len(os.listdir(f"/proc/{p}/task")) > 1 for p in pids):
                time.sleep(0.1)
            os.kill(os.getpid(), signal.SIGKILL)
    """))
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert p.returncode == -signal.SIGKILL, p.stderr
    pids = [int(x) for x in p.stdout.split()]
    assert len(pids) == 2
    deadline = time.time() + 30
    while time.time() < deadline and any(_alive(x) for x in pids):
        time.sleep(0.2)
    left = [x for x in pids if _alive(x)]
    for x in left:  # do not leave them behind even when the test fails
        os.kill(x, signal.SIGKILL)
    assert not left, f"workers {left} outlived their killed parent"


# ------------------------------------------------------------------------------------ train
@pytest.mark.parametrize("args, needles", [
    (["--data", "/nonexistent/data", "--steps", "1"], ["--data", "/nonexistent/data", "no dataset.json"]),
    (["--data", "DATA", "--steps", "1", "--batch-size", "0"], ["--batch-size", "greater than or equal to 1"]),
    (["--data", "DATA", "--steps", "0"], ["--steps"]),
    (["--data", "DATA"], ["--steps, --epochs or --max-minutes"]),
    (["--data", "DATA", "--steps", "1", "--val-data", "/nope"], ["--val-data", "no dataset.json"]),
])
def test_train_bad_input(tmp_path, args, needles):
    data = tmp_path / "data"
    data.mkdir()
    (data / "dataset.json").write_text("{}")
    args = [str(data) if a == "DATA" else a for a in args]
    out = tmp_path / "ck"
    r, text = invoke("train", "--out", str(out), *args)
    assert_usage_error(r, text, *needles)
    assert not out.exists()


def test_run_start_inside_furniture_is_a_usage_error(tmp_path):
    cfg = write(tmp_path, "cfg.yaml", {"episode": {"scene": "studio", "start": [3.0, 3.2, 0.0]}})
    out = tmp_path / "run"
    r, text = invoke("run", "--config", cfg, "--out", str(out), "--quiet")
    assert_usage_error(r, text, "--config episode.start", "footprint", "overlaps")
    assert not out.exists()
