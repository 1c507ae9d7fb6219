"""Bad input to run / scan / compare / export is a usage error (exit 2) with a message, never a traceback."""

import json
import os
import re

import pytest
from typer.testing import CliRunner

from lime_sim.cli.main import app

runner = CliRunner()


def invoke(*args: str):
    r = runner.invoke(app, list(args))
    # typer draws usage errors in a box and wraps them: compare the text without the frame
    text = re.sub(r"\s+", " ", re.sub("[│╭╮╰╯─]", " ", r.output))
    return r, text


def assert_usage_error(r, text: str, *needles: str) -> None:
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    for n in needles:
        assert n in text, (n, text)


def closet_scene(tmp_path) -> str:
    """A 1.5 m × 1.5 m room with a duck in its middle: the robot fits nowhere near it."""
    from lime_sim.world import parse_scene

    spec = parse_scene({"name": "closet", "rooms": [{"name": "r", "footprint": [0, 0, 1.5, 1.5], "height": 2.5}],
                        "objects": [{"name": "duck", "category": "rubber duck", "color": "yellow", "placement": "floor",
                                     "position": [0.75, 0.75]}]})
    p = tmp_path / "closet.yaml"
    p.write_text(spec.to_yaml())
    return str(p)


@pytest.mark.parametrize("args, needles", [
    (["--steps", "0"], ["--steps", "greater than or equal to 1"]),
    (["--samples", "0"], ["--samples"]),
    (["--robot", "foo"], ["--robot", "unknown embodiment 'foo'", "legged_arm"]),
    (["--robot", "legged_amr"], ["--robot", "did you mean 'legged_arm'"]),
    (["--policy", "rndom"], ["--policy", "unknown policy 'rndom'", "did you mean 'random'"]),
    (["--strategy", "meen"], ["--strategy", "did you mean 'mean'"]),
    (["--judge", "near"], ["--judge", "unknown judge 'near'"]),
    (["--renderer", "minimal"], ["--renderer", "--backend sapien"]),
    (["--resume", "/nonexistent/run"], ["--resume", "not a run folder"]),
    (["--config", "/nonexistent/cfg.yaml"], ["--config", "does not exist"]),
])
def test_run_bad_input(args, needles):
    r, text = invoke("run", *args)
    assert_usage_error(r, text, *needles)


def test_run_bad_config_file_names_the_field(tmp_path):
    p = tmp_path / "cfg.yaml"
    p.write_text("episodes: 2\nepisode:\n  stop:\n    max_steps: 0\n")
    r, text = invoke("run", "--config", str(p), "--steps", "3")
    assert_usage_error(r, text, "episode.stop.max_steps", "greater than or equal to 1")
    assert "ignoring --steps" in text  # explicit options do not apply on top of --config


def test_run_exits_1_when_every_episode_failed(tmp_path):
    # (an unknown --target used to be this test's failing episode; since issue 16 it is a usage error before the
    # run, so the episode fails another way: the near_target judge without a target raises in the episode)
    r = runner.invoke(app, ["run", "--scene", "studio", "--judge", "near_target", "--steps", "1", "--renderer", "tiny",
                            "--quiet", "--out", str(tmp_path / "r")])
    assert r.exit_code == 1, r.output
    assert "error: the episode failed" in r.output and "needs config.target" in r.output
    assert "Traceback" not in r.output


def test_run_unknown_target_is_a_usage_error_before_the_run(tmp_path):
    r, text = invoke("run", "--scene", "studio", "--target", "no such thing", "--quiet", "--out", str(tmp_path / "r"))
    assert_usage_error(r, text, "--target", "no object named 'no such thing'")
    assert not os.path.exists(tmp_path / "r")


@pytest.mark.parametrize("args, needles", [
    (["--target", "nope"], ["--target", "no object named 'nope' in scene 'studio'", "objects:", "teddy bear"]),
    (["--target", "teddy bar"], ["--target", "did you mean 'teddy bear'"]),
    (["--policy", "limee"], ["--policy", "did you mean 'lime'"]),
    (["--strategy", "novelt"], ["--strategy", "did you mean 'novelty'"]),
    (["--scene", "stuido"], ["--scene", "unknown scene 'stuido'"]),
    (["--robot", "foo", "--policy", "orbit"], ["--robot", "unknown embodiment 'foo'"]),
])
def test_scan_bad_input(args, needles):
    r, text = invoke("scan", *args)
    assert_usage_error(r, text, *needles)


def test_scan_target_words_resolve_to_the_scene_name():
    """What a user types names the object; the config, and so the run folder and the judge, hold the scene's name."""
    from lime_sim.tasks.scan import UnknownTargetError, scan_episode_config

    cfg = scan_episode_config("studio", 0, "the Teddy Bear", "orbit", None, "first", 3)
    assert cfg.target == "teddy bear"
    assert scan_episode_config("studio", 0, "mug", "orbit", None, "first", 3).target == "red mug"
    with pytest.raises(UnknownTargetError, match="names 2 objects"):
        scan_episode_config("studio", 0, "table", "orbit", None, "first", 3)


def test_scan_without_a_free_stance_is_a_clear_error(tmp_path):
    r, text = invoke("scan", "--scene", closet_scene(tmp_path), "--target", "duck", "--policy", "orbit",
                     "--out", str(tmp_path / "run"))
    assert_usage_error(r, text, "error: cannot scan 'duck'", "no free stance", "footprint")
    assert not os.path.exists(tmp_path / "run" / "episodes.jsonl")  # nothing ran


@pytest.mark.parametrize("args, needles", [
    (["--strategies", "novelty,bogus"], ["--strategies", "unknown selection strategy 'bogus'"]),
    (["--policy", "orbitt"], ["--policy", "did you mean 'orbit'"]),
    (["--anchors", "orbit,nvb"], ["--anchors", "unknown anchor 'nvb'", "did you mean 'nbv'"]),
    (["--seeds", "0,x"], ["--seeds", "comma-separated integers"]),
    (["--objects", "teddy bear,nope"], ["--objects", "no object named 'nope'"]),
    (["--task", "nav"], ["--task", "only --task scan"]),
])
def test_compare_bad_input(args, needles):
    r, text = invoke("compare", *args)
    assert_usage_error(r, text, *needles)


@pytest.mark.parametrize("fmt, out, needles", [
    ("ply", "x.xyz", ["--out", "--format ply writes a .ply file", "ends in .xyz"]),
    ("pcd", "a.ply", ["--out", "--format pcd writes a .pcd file", "ends in .ply", "--format ply"]),
    ("mesh", "m.pcd", ["--out", "a mesh is written as .ply or .obj"]),
    ("xyz", None, ["--format", "unknown format 'xyz'"]),
])
def test_export_format_and_extension_must_match(tmp_path, fmt, out, needles):
    rdir = tmp_path / "run" / "episodes" / "ep_00000" / "recon"
    rdir.mkdir(parents=True)
    args = ["export", str(tmp_path / "run"), "--format", fmt] + (["--out", str(tmp_path / out)] if out else [])
    r, text = invoke(*args)
    assert_usage_error(r, text, *needles)
    assert not [p for p in os.listdir(tmp_path) if p != "run"]  # nothing written


def test_compare_records_an_object_without_stance(tmp_path):
    """Inside a comparison, no free stance is each method's recorded failure; all failed → exit 1."""
    d = tmp_path / "cmp"
    r = runner.invoke(app, ["compare", "--scene", closet_scene(tmp_path), "--objects", "duck", "--strategies", "first",
                            "--policy", "orbit", "--views", "2", "--samples", "1", "--seeds", "0", "--anchors", "",
                            "--out", str(d), "--quiet"])
    assert r.exit_code == 1, r.output
    assert "Traceback" not in r.output
    rows = json.loads((d / "compare.json").read_text())
    assert [(x["method"], x["episodes"], x["errors"]) for x in rows] == [("first", 0, 1)]
    assert "no free stance" in rows[0]["first_error"]
    assert "every episode of the comparison failed" in r.output


def test_device_options_are_checked_before_any_work(tmp_path):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    r = CliRunner().invoke(app, ["evaluate", "--policies", "random", "--device", "tpu9", "--out", str(tmp_path / "e")])
    assert r.exit_code == 2 and "--device tpu9" in r.output
    assert not (tmp_path / "e").exists()
    from lime_sim.policy.lime import LimePolicyConfig

    with pytest.raises(ValueError, match="device"):
        LimePolicyConfig(device="gpu")


def test_navigate_intent_is_said_at_every_step_and_refused_for_a_table(monkeypatch, tmp_path):
    """``--intent`` replaces the three phrasings of one episode, ``{target}`` filled with the scene's name of the
    object the user's words name; a table refuses it, a malformed template is a usage error."""
    import lime_sim.tasks.runs as runs

    seen = {}

    def fake_run(rc, out=None, quiet=False):  # the config the one episode would run, not the episode
        seen["rc"] = rc
        os.makedirs(out, exist_ok=True)
        return out

    monkeypatch.setattr(runs, "run", fake_run)
    r, text = invoke("navigate", "--scene", "two_rooms", "--target", "fridge", "--intent", "find the {target} please",
                     "--quiet", "--out", str(tmp_path / "one"))
    assert r.exit_code in (0, 1), r.output  # the fake run wrote no episodes
    from types import SimpleNamespace

    from lime_sim.tasks.components import CycleIntent

    intent = seen["rc"].episode.intent
    said = CycleIntent(**intent.params).intent(SimpleNamespace(target=SimpleNamespace(name="silver fridge")), 1)
    assert (intent.name, len(intent.params["texts"]), said) == ("cycle", 1, "find the silver fridge please")
    assert seen["rc"].episode.target == "silver fridge"
    r, text = invoke("navigate", "--episodes", "2", "--intent", "find the {target}")
    assert_usage_error(r, text, "--intent", "for one episode")
    r, text = invoke("navigate", "--scene", "two_rooms", "--target", "bunny", "--intent", "go to {target:>999999999}")
    assert_usage_error(r, text, "--intent")
