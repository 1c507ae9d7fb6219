"""Every run names what it runs: policy, checkpoint (name, version, sha256), strategy, stop rule and judge."""

from __future__ import annotations

import json

import yaml

from lime_sim.policy.checkpoint_info import checkpoint_summary
from lime_sim.tasks.config import Component, EpisodeConfig, StrategyConfig
from lime_sim.tasks.runs import RunConfig, format_what_runs, load_run_config, run, what_runs


def test_the_shipped_default_is_named_with_its_version_and_sha():
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    meta = json.loads((DEFAULT_CHECKPOINT / "config.json").read_text())
    s = checkpoint_summary(None)
    assert s["name"] == "lime-small (shipped default)" and s["sha256"] == meta["weights_sha256"]
    assert s["version"] == meta["provenance"]["version"] != "unversioned"


def test_an_unreadable_checkpoint_is_reported_not_raised(tmp_path):
    (tmp_path / "ck").mkdir()
    (tmp_path / "ck" / "config.json").write_text("{not json")
    s = checkpoint_summary(str(tmp_path / "ck"))
    assert s["name"] == "ck" and s["error"].startswith("unreadable")
    assert format_what_runs([{"policy": "lime", "checkpoint": s, "strategy": "mean", "stop": "default", "judge": "none"}]) \
        == ["lime, checkpoint ck (unreadable: JSONDecodeError), strategy mean, stop default, judge none"]


def test_a_run_prints_and_records_what_it_runs(tmp_path, capsys):
    ck = tmp_path / "ck"
    ck.mkdir()
    (ck / "config.json").write_text(json.dumps({"provenance": {"version": "v99"}, "weights_sha256": "ab" * 32}))
    base = EpisodeConfig(policy=Component(name="random"), strategy=StrategyConfig(name="first"), motion="teleport",
                         embodiment="free_camera", renderer="tiny", recorders=[], render_stride=0)
    rc = RunConfig(episodes=2, episode=base, overrides=[{}, {"policy": {"name": "lime", "params": {"checkpoint": str(ck)}},
                                                         "strategy": {"name": "mean"}}])
    rows = what_runs(rc)
    assert [r["policy"] for r in rows] == ["random", "lime"]
    assert rows[1]["checkpoint"]["version"] == "v99" and rows[1]["strategy"] == "mean"
    out = tmp_path / "run"
    try:
        run(rc, out=str(out), quiet=True)
    except Exception:  # the lime checkpoint above has no weights: that episode errors, the header is printed first
        pass
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "[run] random, strategy first, stop default, judge none"
    assert printed[1] == f"[run] lime, checkpoint ck (v99, sha256 {'ab' * 6}), strategy mean, stop default, judge none"
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["provenance"] == rows
    assert load_run_config(str(out)).provenance == rows  # --resume reads it back
