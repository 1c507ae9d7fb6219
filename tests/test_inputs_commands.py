"""Hostile but realistic input to the task commands other than ``lime-sim run`` (``scan``, ``compare``, ``evaluate``,
``navigate``, ``serve``): another command's run folder handed to ``--resume``, checkpoints whose weights are NaN,
intent templates that would expand without bound, YAML bombs in a run folder's files, and a run whose every episode
failed (exit 1, as everywhere). Usage errors exit 2, name what was wrong and leave what exists as it was.
"""

import os

import pytest
import yaml
from test_hostile_input import assert_usage_error, invoke
from test_inputs_run import ALIAS_BOMB, _broken_checkpoint, _folder


# ------------------------------------------------------------------------------------ --resume across commands
@pytest.mark.parametrize("command, task, owner", [
    (("scan",), "evaluate", "evaluate"),
    (("scan",), "run", "run"),
    (("compare", "--task", "scan"), "scan", "scan"),
    (("compare", "--task", "scan"), "navigate", "navigate"),
])
def test_scan_and_compare_resume_refuse_a_folder_of_another_command(tmp_path, command, task, owner):
    d = _folder(tmp_path, task)
    (tmp_path / "run" / "report.md").write_text("# the other command's report\n")
    r, text = invoke(*command, "--resume", d, "--quiet")
    assert_usage_error(r, text, "--resume", f"a '{task}' run folder", f"lime-sim {owner} --resume")
    assert (tmp_path / "run" / "report.md").read_text() == "# the other command's report\n"
    assert sorted(os.listdir(d)) == ["config.yaml", "report.md"]


def test_evaluate_resume_refuses_a_folder_of_another_command(tmp_path):
    d = _folder(tmp_path, "scan")
    (tmp_path / "run" / "benchmark.json").write_text("{}")
    r, text = invoke("evaluate", "--resume", d, "--quiet")
    assert_usage_error(r, text, "--resume", "a 'scan' run folder", "not an evaluation", "lime-sim scan --resume")
    assert sorted(os.listdir(d)) == ["benchmark.json", "config.yaml"]


@pytest.mark.parametrize("content, needles", [
    ("episodes: 3\nlabels:\n" + ALIAS_BOMB, ["navigation_table.yaml", "expands to more than"]),
    ("episodes: 3\npolicies: [lime]\n", ["navigation_table.yaml", "not a navigation table's parameters", "strategy"]),
    ("- just\n- a list\n", ["navigation_table.yaml", "got list"]),
])
def test_navigate_resume_reads_its_table_with_the_safe_loader(tmp_path, content, needles):
    from lime_sim.tasks.nav_task import TABLE_FILE

    d = tmp_path / "table"
    d.mkdir()
    (d / TABLE_FILE).write_text(content)
    r, text = invoke("navigate", "--resume", str(d), "--quiet")
    assert_usage_error(r, text, *needles)
    assert sorted(os.listdir(d)) == [TABLE_FILE]


@pytest.mark.parametrize("report", ["compare", "evaluate"])
def test_reports_read_a_run_folders_config_with_the_safe_loader(tmp_path, report):
    """The tables of a comparison and of an evaluation read config.yaml with the budgeted loader: a bomb planted in
    a finished folder is a named error, not gigabytes."""
    from lime_sim.tasks.runs import RunConfigError

    d = tmp_path / "run"
    d.mkdir()
    (d / "config.yaml").write_text("task: evaluate\nepisode:\n  labels:\n" + ALIAS_BOMB)
    if report == "compare":
        from lime_sim.tasks.compare import compare_report as make
    else:
        from lime_sim.tasks.benchmark.evaluate import evaluate_report as make
    with pytest.raises(RunConfigError, match=r"config\.yaml: the YAML expands to more than .*corrupt"):
        make(str(d))


# ------------------------------------------------------------------------------------ checkpoints
def test_evaluate_refuses_a_checkpoint_with_nan_weights_up_front(tmp_path):
    ck = _broken_checkpoint(tmp_path, "nan")
    out = tmp_path / "ev"
    r, text = invoke("evaluate", "--policies", f"lime@{ck}", "--runs", "1", "--subset", "quick", "--out", str(out),
                     "--quiet")
    assert_usage_error(r, text, f"--policies lime@{ck}", "NaN or infinite")
    assert not out.exists()


def test_serve_refuses_a_checkpoint_with_nan_weights_before_listening(tmp_path):
    ck = _broken_checkpoint(tmp_path, "nan")
    r, text = invoke("serve", "--policy", f"lime@{ck}", "--port", "0")
    assert_usage_error(r, text, f"--policy lime@{ck}", "NaN or infinite")
    assert "listening" not in text.lower()


@pytest.mark.parametrize("how, needle", [("nan", "NaN or infinite"), ("truncated", "corrupted"),
                                          ("shapes", "does not match")])
@pytest.mark.parametrize("command", [
    ("scan", "--policy", "lime"),
    ("navigate", "--scene", "two_rooms", "--target", "silver fridge", "--policy", "lime"),
    ("navigate", "--episodes", "2", "--small", "--policy", "lime,oracle"),
    ("team", "--policy", "lime"),
    ("mission", "--scene", "two_rooms", "--target", "red bowl"),
])
def test_scan_navigate_team_and_mission_verify_the_checkpoint_before_the_folder(tmp_path, command, how, needle):
    ck = _broken_checkpoint(tmp_path, how)
    out = tmp_path / "out"
    r, text = invoke(*command, "--ckpt", ck, "--out", str(out), "--quiet")
    assert_usage_error(r, text, f"--ckpt {ck}", "not a usable LIME checkpoint", needle)
    assert not out.exists()


# ------------------------------------------------------------------------------------ intents
class _Ctx:
    def __init__(self, name):
        self.target = type("T", (), {"name": name})() if name else None


@pytest.mark.parametrize("text, needle", [
    ("look at {target:>1500000000}", "pads or cuts to 1,500,000,000 characters"),
    ("look at {target:.>99999}", "pads or cuts to 99,999 characters"),
    ("look at {0:>100000}", "pads or cuts"),
])
def test_fill_target_bounds_format_specs_before_expanding(text, needle):
    from lime_sim.tasks.components import fill_target

    with pytest.raises(ValueError, match=needle):
        fill_target(text, _Ctx("sofa"))


def test_fill_target_fills_the_target_and_keeps_other_braces():
    from lime_sim.policy.base import MAX_INTENT_CHARS
    from lime_sim.tasks.components import fill_target

    assert fill_target("go to the {target}", _Ctx("blue_sofa")) == "go to the blue sofa"
    assert fill_target("go to the {target:>6}", _Ctx("tv")) == "go to the     tv"
    assert fill_target("look at {bogus} and {target}", _Ctx("tv")) == "look at {bogus} and tv"
    assert fill_target("look at {target}", _Ctx(None)) == "look at object"
    with pytest.raises(ValueError, match=f"at most {MAX_INTENT_CHARS}"):
        fill_target("{target}" * 3, _Ctx("x" * MAX_INTENT_CHARS))


@pytest.mark.parametrize("intent", [
    {"name": "fixed", "params": {"text": "look at {target:>1500000000}"}},
    {"name": "cycle", "params": {"texts": ["go to the {target}", "see {target:^900000}"]}},
    {"name": "cycle", "params": {"texts": []}},
])
def test_intent_templates_in_a_run_config_are_checked_before_the_folder(tmp_path, intent):
    from test_inputs_run import ep, run_config

    r, text, out = run_config(tmp_path, ep(intent=intent))
    assert_usage_error(r, text, "cfg.yaml", "episode.intent.params")
    assert not out.exists()


# ------------------------------------------------------------------------------------ exit codes
def test_evaluate_exits_1_when_every_episode_failed(tmp_path, monkeypatch):
    """Every episode errors (a policy that cannot act): the report is still written, and the command says so with
    exit 1 and the first error, as ``run`` and ``scan`` do."""
    import lime_sim.tasks.episode as episode
    from lime_sim.tasks.records import EpisodeResult

    def failing(cfg, progress=False, worker=None):
        return EpisodeResult(episode_id=cfg.episode_id, task=cfg.task, scene=str(cfg.scene), scene_seed=0,
                             policy=cfg.policy.name, strategy=cfg.strategy.name, intent="", status="error",
                             error="RuntimeError: the policy could not act\nmore lines")

    monkeypatch.setattr(episode, "run_episode", failing)
    out = tmp_path / "ev"
    r, text = invoke("evaluate", "--policies", "random", "--runs", "1", "--subset", "quick", "--out", str(out),
                     "--quiet")
    assert r.exit_code == 1, r.output
    assert "failed" in text and "the policy could not act" in text
    assert (out / "report.md").is_file()
    with open(out / "config.yaml") as f:
        assert yaml.safe_load(f)["task"] == "evaluate"


# ------------------------------------------------------------------------------------ exports
def _recon(tmp_path, n_points=5000):
    import numpy as np

    from lime_sim.recon.export import write_mesh, write_point_cloud

    rdir = tmp_path / "scan" / "episodes" / "ep_00000" / "recon"
    rdir.mkdir(parents=True)
    rng = np.random.default_rng(0)
    write_point_cloud(str(rdir / "cloud.ply"), rng.uniform(-1, 1, (n_points, 3)), rng.uniform(0, 1, (n_points, 3)))
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    write_mesh(str(rdir / "mesh.ply"), v, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]))
    return tmp_path / "scan", rdir


def test_export_of_a_good_reconstruction_round_trips(tmp_path):
    run, _ = _recon(tmp_path)
    r, text = invoke("export", str(run), "--out", str(tmp_path / "out.pcd"), "--format", "pcd")
    assert r.exit_code == 0, r.output
    assert "5000 points" in text
    r, text = invoke("export", str(run), "--format", "mesh", "--out", str(tmp_path / "m.obj"))
    assert r.exit_code == 0 and "4 vertices, 4 triangles" in text, r.output


@pytest.mark.parametrize("what, cut, needles", [
    ("cloud.ply", 0.5, ["cloud.ply", "truncated", "5000 vertex elements"]),
    ("cloud.ply", "garbage", ["cloud.ply", "not a PLY file"]),
    ("cloud.ply", "count", ["cloud.ply", "count"]),
    ("mesh.ply", 0.6, ["mesh.ply"]),
])
def test_export_refuses_a_corrupt_reconstruction_and_writes_nothing(tmp_path, what, cut, needles):
    run, rdir = _recon(tmp_path)
    src = rdir / what
    b = src.read_bytes()
    if cut == "garbage":
        src.write_bytes(b"\x00" * 64 + b[64:])
    elif cut == "count":
        src.write_bytes(b.replace(b"element vertex 5000", b"element vertex lots"))
    else:
        src.write_bytes(b[: int(len(b) * cut)])
    out = tmp_path / ("o.ply" if what == "cloud.ply" else "o.obj")
    r, text = invoke("export", str(run), "--out", str(out), *(["--format", "mesh"] if what == "mesh.ply" else []))
    assert_usage_error(r, text, "RUN_DIR", *needles)
    assert not out.exists()


def test_export_of_an_empty_cloud_is_an_error(tmp_path):
    import numpy as np

    from lime_sim.recon.export import write_point_cloud

    run, rdir = _recon(tmp_path)
    write_point_cloud(str(rdir / "cloud.ply"), np.zeros((0, 3)))
    out = tmp_path / "o.ply"
    r, text = invoke("export", str(run), "--out", str(out))
    assert r.exit_code == 1 and "has no points" in text, r.output
    assert not out.exists()
