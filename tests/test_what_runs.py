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
    rc = RunConfig(episodes=3, episode=base, overrides=[
        {}, {"policy": {"name": "lime", "params": {"checkpoint": str(ck)}}, "strategy": {"name": "mean"}},
        {"policy": {"name": "lime", "params": {"checkpoint": str(ck), "zoom": 0}}, "strategy": {"name": "mean"}}])
    rows = what_runs(rc)
    assert [r["policy"] for r in rows] == ["random", "lime", "lime"]
    assert rows[1]["checkpoint"]["version"] == "v99" and rows[1]["strategy"] == "mean"
    assert rows[1]["close_ups"] == 2.0 and rows[2]["close_ups"] == 0.0  # the default zoom, then turned off
    assert rows[1]["close_up_overrule_px"] == 40.0
    out = tmp_path / "run"
    try:
        run(rc, out=str(out), quiet=True)
    except Exception:  # the lime checkpoint above has no weights: that episode errors, the header is printed first
        pass
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "[run] random, strategy first, stop default, judge none"
    assert printed[1] == (f"[run] lime, checkpoint ck (v99, sha256 {'ab' * 6}), close-ups ×2 (overrule beyond 40 px), "
                          "strategy mean, stop default, judge none")
    assert printed[2] == (f"[run] lime, checkpoint ck (v99, sha256 {'ab' * 6}), no close-ups, strategy mean, "
                          "stop default, judge none")
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["provenance"] == rows
    assert load_run_config(str(out)).provenance == rows  # --resume reads it back


def test_a_run_that_started_before_close_ups_resumes_and_is_analysed_without_them(tmp_path):
    base = EpisodeConfig(policy=Component(name="lime"), strategy=StrategyConfig(name="mean"), motion="teleport",
                         embodiment="free_camera", renderer="tiny", recorders=[], render_stride=0)
    fresh = RunConfig(episodes=2, episode=base)
    assert not fresh.before_close_ups()
    assert all("zoom" not in c.policy.params for c in fresh.episode_configs(None))  # the policy's default applies
    old = fresh.model_copy(update={"provenance": [{"policy": "lime", "strategy": "mean", "stop": "default", "judge": "none"}]})
    assert old.before_close_ups()
    assert [c.policy.params["zoom"] for c in old.episode_configs(None)] == [0.0, 0.0]
    new = fresh.model_copy(update={"provenance": [{"policy": "lime", "close_ups": 2.0, "strategy": "mean"}]})
    assert not new.before_close_ups()
    assert all("zoom" not in c.policy.params for c in new.episode_configs(None))
    # it started with close-ups but before a close-up could overrule the whole image: it resumes without that
    assert [c.policy.params for c in new.episode_configs(None)] == [{"zoom_overrule": 0.0}] * 2
    newest = fresh.model_copy(update={"provenance": [{"policy": "lime", "close_ups": 2.0, "close_up_overrule_px": 40.0}]})
    assert all(c.policy.params == {} for c in newest.episode_configs(None))
    # a zoom the run's config gives is kept either way; other policies are untouched
    pinned = old.model_copy(update={"episode": base.model_copy(update={"policy": Component(name="lime", params={"zoom": 3.0})})})
    assert [c.policy.params["zoom"] for c in pinned.episode_configs(None)] == [3.0, 3.0]
    other = old.model_copy(update={"episode": base.model_copy(update={"policy": Component(name="random")})})
    assert all(c.policy.params == {} for c in other.episode_configs(None))
