"""Hostile but realistic input to ``lime-sim run`` (issue 33): every bad run config, checkpoint or run folder is a
usage error (exit 2 naming the file, the key path and the expectation) before any run folder exists — never a
traceback, a hang, a memory blow-up, a write outside the run folder or a run that fails episode by episode.

One test per case; only the resume tests run an episode (one step in the studio).
"""

import json
import os
import re
import shutil

import pytest
import typer
import yaml
from test_hostile_input import assert_usage_error, invoke, write  # the suite's CLI helpers

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CKPT = os.path.join(REPO, "lime_sim", "checkpoints", "lime-small")

#: nine levels of nine aliases: a few hundred bytes that plain ``yaml.safe_load`` expands to 9⁹ nodes
ALIAS_BOMB = "".join(f"    {c}: &{c} [{', '.join([f'*{p}'] * 9) if p else ', '.join(['lol'] * 9)}]\n"
                     for p, c in zip(["", *"abcdefgh"], "abcdefghi", strict=True))


def run_config(tmp_path, content, *extra: str):
    """``lime-sim run --config F --out D``: (result, flat text, D); D must not exist after bad input."""
    p = write(tmp_path, "cfg.yaml", content)
    out = tmp_path / "run"
    r, text = invoke("run", "--config", p, "--out", str(out), "--quiet", *extra)
    return r, text, out


def ep(**over) -> dict:
    return {"episode": {"scene": "studio", "renderer": "tiny", "stop": {"max_steps": 1}, **over}}


# ------------------------------------------------------------------------------------ memory bombs
def test_alias_bomb_in_labels_is_refused(tmp_path):
    r, text, out = run_config(tmp_path, "episode:\n  scene: studio\n  labels:\n" + ALIAS_BOMB)
    assert_usage_error(r, text, "--config", "cfg.yaml", "expands to more than 200,000 nodes", "run config")
    assert not out.exists()


def test_alias_bomb_in_a_resumed_config_is_refused(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "config.yaml").write_text("task: run\nepisode:\n  labels:\n" + ALIAS_BOMB)
    r, text = invoke("run", "--resume", str(d), "--quiet")
    assert_usage_error(r, text, "--resume", "config.yaml", "expands to more than")
    assert sorted(os.listdir(d)) == ["config.yaml"]


def test_node_budget_grows_with_the_file(tmp_path, monkeypatch):
    """A plain document with more nodes than the fixed budget loads when the file is that long (a full evaluation's
    config.yaml holds about a node per 10 bytes); aliases expanding past the file's length do not."""
    import lime_sim.world.spec as spec

    monkeypatch.setattr(spec, "MAX_YAML_NODES", 1000)
    plain = tmp_path / "plain.yaml"
    plain.write_text("labels: [" + ", ".join(["1"] * 3000) + "]\n")
    assert len(spec.read_yaml_file(plain, "run config")["labels"]) == 3000
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("labels:\n" + ALIAS_BOMB)
    with pytest.raises(spec.YamlFileError, match=r"bomb\.yaml: the YAML expands to more than 1,000 nodes"):
        spec.read_yaml_file(bomb, "run config")


@pytest.mark.parametrize("camera, needles", [
    ({"width": 100000, "height": 100000}, ["episode.camera.width", "less than or equal to 4096"]),
    ({"preview_width": 100000}, ["episode.camera.preview_width", "less than or equal to 4096"]),
    ({"f": float("nan")}, ["episode.camera.f", "finite number"]),
])
def test_camera_size_is_bounded(tmp_path, camera, needles):
    r, text, out = run_config(tmp_path, ep(camera=camera))
    assert_usage_error(r, text, "cfg.yaml", *needles)
    assert not out.exists()


@pytest.mark.parametrize("args", [
    ["--intent", "look at {target:>1500000000}"],
    ["--intent", "look at {target:^999999}", "--target", "sofa"],
])
def test_intent_is_bounded_after_target_expansion(tmp_path, args):
    r, text = invoke("run", "--scene", "studio", "--quiet", "--out", str(tmp_path / "r"), *args)
    assert_usage_error(r, text, "--intent", "characters", "once {target} is filled in")
    assert not (tmp_path / "r").exists()


def test_intent_of_a_long_target_name_is_bounded(tmp_path):
    from lime_sim.cli.run import check_intent

    check_intent("go to the {target}", target="sofa")
    with pytest.raises(typer.BadParameter, match=re.escape("once {target} is")):
        check_intent("{target} " * 20, target="a long name of thirty letters!")


# ------------------------------------------------------------------------------------ hangs
@pytest.mark.parametrize("planning, needles", [
    ({"base_step_m": 1e-9}, ["episode.planning", "base_step_m must be a number in [0.001, 1]"]),
    ({"base_restarts": 1_000_000_000}, ["episode.planning", "base_restarts must be a number in [1, 64]"]),
    ({"recheck_base_step_m": 1e-12}, ["recheck_base_step_m"]),
    ({"base_time_s": 1e9}, ["base_time_s"]),
])
def test_planning_work_is_bounded(tmp_path, planning, needles):
    r, text, out = run_config(tmp_path, ep(planning=planning))
    assert_usage_error(r, text, "cfg.yaml", *needles)
    assert not out.exists()


@pytest.mark.parametrize("option", ["--config", "--scene"])
def test_a_fifo_is_refused_before_it_is_opened(tmp_path, option):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # opening it for reading would block until a writer comes: for ever
    r, text = invoke("run", option, str(fifo), "--quiet", "--out", str(tmp_path / "r"))
    assert_usage_error(r, text, option, "fifo.yaml", "not a regular file")
    assert not (tmp_path / "r").exists()


# ------------------------------------------------------------------------------------ writes outside the run folder
@pytest.mark.parametrize("recorder, needles", [
    ({"name": "steps", "params": {"filename": "/tmp/lime-victim"}}, ["recorders[0].params: filename", "no absolute path"]),
    ({"name": "gif", "params": {"filename": "../../../camera.gif"}}, ["recorders[0].params: filename", "no '..'"]),
    ({"name": "topdown", "params": {"filename": "a/../../x.png"}}, ["recorders[0].params", "no '..'"]),
    ({"name": "rerun", "params": {"file": "~/live.rrd"}}, ["recorders[0].params: file"]),
])
def test_recorder_files_stay_in_the_episode_folder(tmp_path, recorder, needles):
    r, text, out = run_config(tmp_path, ep(recorders=[recorder]))
    assert_usage_error(r, text, "cfg.yaml", *needles)
    assert not out.exists()


def test_steps_recorder_never_truncates_a_file_outside(tmp_path):
    from types import SimpleNamespace

    from lime_sim.tasks.recorders import StepsRecorder

    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (tmp_path / "ep").mkdir()
    os.symlink(victim, tmp_path / "ep" / "link.jsonl")
    for name in (str(victim), "../victim.txt", "link.jsonl"):
        with pytest.raises(ValueError, match="episode folder"):
            StepsRecorder(filename=name).reset(SimpleNamespace(out_dir=str(tmp_path / "ep")))
    assert victim.read_text() == "precious"


# ------------------------------------------------------------------------------------ tracebacks
@pytest.mark.parametrize("content, needles", [
    ("episode: {scene: caf\xe9}\n".encode("latin-1"), ["not UTF-8 text", "byte 0xe9"]),
    (bytes(range(256)) * 4, ["not UTF-8 text"]),
    ("episode: " + "[" * 5000 + "]" * 5000 + "\n", ["nested more than 32 levels"]),
    ("{{{ not yaml", ["not valid YAML"]),
])
def test_unreadable_config_files(tmp_path, content, needles):
    r, text, out = run_config(tmp_path, content)
    assert_usage_error(r, text, "--config", "cfg.yaml", *needles)
    assert not out.exists()


def test_overrides_with_an_unknown_key(tmp_path):
    r, text, out = run_config(tmp_path, {**ep(), "overrides": [{}, {"bogus": 1}]})
    assert_usage_error(r, text, "cfg.yaml", "overrides[1].bogus", "Extra inputs are not permitted")
    assert not out.exists()


# ------------------------------------------------------------------------------------ checked before the run
@pytest.mark.parametrize("over, needles", [
    ({"intent": {"name": "fixd"}}, ["episode.intent.name", "did you mean 'fixed'"]),
    ({"metrics": [{"name": "pth"}]}, ["episode.metrics[0].name", "did you mean 'path'"]),
    ({"recorders": [{"name": "gfi"}]}, ["episode.recorders[0].name", "did you mean 'gif'"]),
    ({"judge": {"name": "near_targt"}}, ["episode.judge.name", "did you mean 'near_target'"]),
    ({"stop": {"name": "defualt"}}, ["episode.stop.name", "did you mean 'default'"]),
    ({"intent": {"name": "fixed", "params": {"txt": "hi"}}}, ["episode.intent.params", "txt"]),
    ({"metrics": [{"name": "path", "params": {"bogus": 1}}]}, ["episode.metrics[0].params", "bogus"]),
    ({"strategy": {"name": "mean", "params": {"zz": 1}}}, ["episode.strategy.params", "zz"]),
    ({"strategy": {"name": "mean", "fallback": "teleport"}}, ["episode.strategy.fallback"]),
    ({"policy": {"name": "random", "params": {"zz": 1}}}, ["episode.policy.params", "zz"]),
    ({"policy": {"name": "lime", "params": {"noise_scale": 100}}}, ["episode.policy.params", "noise_scale"]),
    ({"start": [float("nan"), 1, 0]}, ["episode.start.0", "finite number"]),
    ({"start": [1, 1]}, ["episode.start"]),
    ({"start_T_world_cam": [[1, 0, 0], [0, 1, 0]]}, ["episode.start_T_world_cam", "4×4"]),
    ({"motion": "teleport"}, ["motion 'teleport'", "free_camera", "not 'legged_arm'"]),
    ({"stop": {"budget": float("inf")}}, ["episode.stop.budget", "finite number"]),
])
def test_whole_config_is_checked_before_the_run_folder(tmp_path, over, needles):
    r, text, out = run_config(tmp_path, ep(**over))
    assert_usage_error(r, text, "cfg.yaml", *needles)
    assert not out.exists()


def test_robot_index_past_the_scenes_spawns(tmp_path):
    r, text, out = run_config(tmp_path, ep(robot_index=99))
    assert_usage_error(r, text, "--config", "episode.robot_index", "robot_index 99", "has 1 robot spawn")
    assert not out.exists()


def test_negative_seed(tmp_path):
    r, text, out = run_config(tmp_path, {"seed": -1, **ep()})
    assert_usage_error(r, text, "cfg.yaml", "seed", "greater than or equal to 0")
    assert not out.exists()
    r, text = invoke("run", "--scene", "studio", "--seed", "-1", "--quiet", "--out", str(tmp_path / "r2"))
    assert_usage_error(r, text, "--seed", "greater than or equal to 0")
    assert not (tmp_path / "r2").exists()


def test_an_override_naming_an_unknown_plugin(tmp_path):
    r, text, out = run_config(tmp_path, {**ep(), "overrides": [{}, {"judge": {"name": "nope"}}]})
    assert_usage_error(r, text, "overrides[1].judge.name", "unknown judge 'nope'")
    assert not out.exists()


# ------------------------------------------------------------------------------------ checkpoints
def _broken_checkpoint(tmp_path, how: str) -> str:
    d = tmp_path / f"ck-{how}"
    shutil.copytree(CKPT, d)
    w = d / "model.safetensors"
    meta = json.loads((d / "config.json").read_text())
    if how == "truncated":
        w.write_bytes(w.read_bytes()[: w.stat().st_size // 2])
    elif how == "corrupted":
        b = bytearray(w.read_bytes())
        b[-100:] = bytes(100)
        w.write_bytes(bytes(b))
    elif how == "config":
        (d / "config.json").write_text("{not json")
    elif how == "shapes":
        name = next(iter(meta["tensors"]))
        meta["tensors"][name] = [n + 1 for n in meta["tensors"][name]]
        (d / "config.json").write_text(json.dumps(meta))
    elif how in ("nan", "architecture"):
        if how == "nan":
            from safetensors.numpy import load_file, save_file

            from lime_sim.policy.checkpoint import _sha256

            state = load_file(str(w))
            k = next(k for k, v in state.items() if v.dtype.kind == "f")
            state[k] = state[k].copy()
            state[k].flat[0] = float("nan")
            save_file(state, str(w), metadata={"format": meta["format"]})
            meta["weights_sha256"] = _sha256(w)
        else:
            meta["architecture"] = {"type": "LimeModel", "backbone": "nope"}
        (d / "config.json").write_text(json.dumps(meta))
    return str(d)


@pytest.mark.parametrize("how, needles", [
    ("truncated", ["corrupted"]),
    ("corrupted", ["corrupted"]),
    ("config", ["not valid JSON"]),
    ("shapes", ["does not match"]),
    ("architecture", ["cannot build the model"]),
    ("nan", ["NaN or infinite"]),
])
def test_run_verifies_checkpoints_up_front(tmp_path, how, needles):
    ck = _broken_checkpoint(tmp_path, how)
    out = tmp_path / "r"
    r, text = invoke("run", "--scene", "studio", "--policy", f"lime@{ck}", "--quiet", "--out", str(out))
    assert_usage_error(r, text, "policy.params.checkpoint", f"ck-{how}", *needles)
    assert not out.exists()
    r, text, out = run_config(tmp_path, ep(policy={"name": "lime", "params": {"checkpoint": ck}}))
    assert_usage_error(r, text, "cfg.yaml", "episode.policy.params.checkpoint", *needles)
    assert not out.exists()


# ------------------------------------------------------------------------------------ --resume
def _folder(tmp_path, task: str = "run", episodes: int = 1) -> str:
    from lime_sim.tasks.runs import RunConfig

    d = tmp_path / "run"
    d.mkdir()
    rc = RunConfig.model_validate({"task": task, "episodes": episodes, **ep(recorders=[])})
    (d / "config.yaml").write_text(yaml.safe_dump({"type": "lime_sim.tasks.runs.RunConfig", **rc.model_dump(mode="json")}))
    return str(d)


@pytest.mark.parametrize("task, owner", [("evaluate", "evaluate"), ("navigate", "navigate"), ("scan", "scan"),
                                         ("compare-scan", "compare")])
def test_run_resume_refuses_a_folder_of_another_command(tmp_path, task, owner):
    d = _folder(tmp_path, task)
    (tmp_path / "run" / "report.md").write_text("# the evaluation's own report\n")
    r, text = invoke("run", "--resume", d, "--quiet")
    assert_usage_error(r, text, "--resume", f"a '{task}' run folder", f"lime-sim {owner} --resume")
    assert (tmp_path / "run" / "report.md").read_text() == "# the evaluation's own report\n"
    assert sorted(os.listdir(d)) == ["config.yaml", "report.md"]


def test_resume_refuses_an_invalid_plugin_in_config_yaml(tmp_path):
    d = _folder(tmp_path)
    cfg = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())
    cfg["episode"]["metrics"] = [{"name": "pth"}]
    (tmp_path / "run" / "config.yaml").write_text(yaml.safe_dump(cfg))
    r, text = invoke("run", "--resume", d, "--quiet")
    assert_usage_error(r, text, "--resume", "episode.metrics[0].name", "did you mean 'path'")
    assert sorted(os.listdir(d)) == ["config.yaml"]


@pytest.mark.parametrize("content, stale", [
    (bytes(range(256)) * 8, 0),  # binary
    (b'{"episode_id": "0", "status": "ok"}\n', 0),  # a string id: no record
    (b'{"episode_id": 7, "status": "ok", "success": true, "steps": 1, "cost": 1.0, "stopped_by": "x"}\n', 1),  # stale
    (b'{"episode_id": 0}\n[1, 2]\n"text"\n', 1),  # not a finished episode's record
    (None, 0),  # no episodes.jsonl at all
])
def test_resume_with_a_bad_episodes_file_runs_the_episodes(tmp_path, content, stale):
    d = _folder(tmp_path)
    if content is not None:
        (tmp_path / "run" / "episodes.jsonl").write_bytes(content)
    r, text = invoke("run", "--resume", d, "--quiet")
    assert r.exit_code == 0, r.output
    assert "Traceback" not in r.output
    with open(os.path.join(d, "summary.json")) as f:
        assert json.load(f)["episodes"] == 1  # only this run's episode is counted
    lines = (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()
    assert [json.loads(x)["episode_id"] for x in lines] == [0]
    assert ("moved to episodes.stale.jsonl" in text) == bool(stale)
    if stale:
        assert len((tmp_path / "run" / "episodes.stale.jsonl").read_text().splitlines()) == stale


def test_stale_record_outside_the_run_is_not_counted(tmp_path):
    from lime_sim.tasks.runs import read_episodes, split_stale

    p = tmp_path / "episodes.jsonl"
    good = {"episode_id": 0, "status": "ok", "success": True, "steps": 1, "cost": 1.0, "stopped_by": "x",
            "metrics": {}, "timing": {}}
    p.write_text("\n".join(json.dumps(r) for r in [good, {**good, "episode_id": 5}, {**good, "episode_id": -1},
                                                   {**good, "episode_id": True}, {**good, "episode_id": 1, "metrics": 3}]))
    recs = read_episodes(str(p))
    assert [r["episode_id"] for r in recs] == [0, 5, -1, 1]  # a bool is no episode id
    ok, stale = split_stale(recs, 2)
    assert [r["episode_id"] for r in ok] == [0] and [r["episode_id"] for r in stale] == [5, -1, 1]
