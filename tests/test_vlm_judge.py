"""The optional VLM judge against a fake local OpenAI-compatible server (never the network)."""

import json
import os

import numpy as np
import pytest
from fake_openai import FakeChat, serve_fake_chat

from lime_sim.tasks.benchmark.vlm_judge import FAMILY_CRITERIA, VerdictError, VLMJudge, parse_verdict


@pytest.fixture()
def fake_judge():
    with serve_fake_chat() as url:
        yield url


RGB = np.full((24, 32, 3), 120, np.uint8)


def test_parse_verdict_accepts_only_the_schema():
    assert parse_verdict('{"success": true, "reason": "the chair fills the view"}') == (True, "the chair fills the view")
    assert parse_verdict('```json\n{"success": false, "reason": "no sink"}\n```') == (False, "no sink")
    for bad in ["yes", '["success"]', '{"success": "true", "reason": "x"}', '{"success": 1, "reason": "x"}',
                '{"success": true}', '{"success": true, "reason": "  "}', '{"reason": "x"}']:
        with pytest.raises(VerdictError):
            parse_verdict(bad)
    with pytest.raises(VerdictError):
        parse_verdict(None)


def test_malformed_replies_are_retried_then_validated(fake_judge):
    FakeChat.replies = ["I think so!", '{"success": "yes", "reason": "x"}',
                          '{"success": true, "reason": "the red armchair is close and fully visible"}']
    j = VLMJudge(base_url=fake_judge, model="judge-m", retries=2, backoff_s=0.0)
    v = j.judge(RGB, "go to the red armchair", "target_approaching")
    assert v.success and v.status == "success" and v.attempts == 3 and len(v.errors) == 2
    assert j.stats == {"requests": 3, "invalid": 2, "errors": 0, "undecided": 0, "ok": 1}
    body = FakeChat.bodies[0]
    assert body["model"] == "judge-m" and body["messages"][0]["role"] == "system"
    assert "JSON" in body["messages"][0]["content"]
    user = body["messages"][1]["content"]
    assert sum(p["type"] == "image_url" for p in user) == 1  # target-approaching: the current view only
    assert user[1]["image_url"]["url"].startswith("data:image/")
    text = user[-1]["text"]
    assert "go to the red armchair" in text and FAMILY_CRITERIA["target_approaching"] in text


def test_repeated_failure_is_undecided_never_success(fake_judge):
    FakeChat.default = '{"success": "maybe", "reason": "hm"}'
    j = VLMJudge(base_url=fake_judge, retries=1, backoff_s=0.0)
    v = j.judge(RGB, "look under the table", "perspective_shift", start_rgb=RGB)
    assert v.status == "undecided" and not v.success and v.attempts == 2
    assert j.stats["requests"] == 2 and j.stats["undecided"] == 1
    assert sum(p["type"] == "image_url" for p in FakeChat.bodies[0]["messages"][1]["content"]) == 2  # start + current
    # an unreachable endpoint is undecided too (and never raises)
    dead = VLMJudge(base_url="http://127.0.0.1:9/v1", retries=0, timeout_s=2.0, backoff_s=0.0)
    v = dead.judge(RGB, "look under the table", "perspective_shift")
    assert v.status == "undecided" and dead.stats["errors"] == 1
    with pytest.raises(ValueError, match="unknown intent family"):
        j.judge(RGB, "x", "sightseeing")


def test_evaluate_with_vlm_judge_reports_agreement(fake_judge, tmp_path):
    from lime_sim.tasks.benchmark.evaluate import benchmark_meta, evaluate_report, evaluate_run_config
    from lime_sim.tasks.runs import RunConfig, run

    FakeChat.default = '{"success": true, "reason": "the target is right there"}'
    rc, body = evaluate_run_config(["oracle"], runs=1, subset="quick",
                                   judge={"base_url": fake_judge, "model": "fake", "backoff_s": 0.0})
    rc = RunConfig.model_validate({**rc.model_dump(mode="json"), "overrides": rc.overrides[:1]})
    assert rc.overrides[0]["judge"]["name"] == "benchmark_vlm"
    d = run(rc, out=str(tmp_path / "run"), quiet=True)
    with open(os.path.join(d, "benchmark.json"), "w") as f:
        json.dump({**benchmark_meta(body, "quick", rc), "n_examples": 1}, f)
    rec = json.loads(open(os.path.join(d, "episodes.jsonl")).readline())  # noqa: SIM115
    assert rec["status"] == "ok", rec.get("error")
    vlm = rec["judge"]["final"]["vlm"]
    assert vlm["success"] and vlm["first_step"] == 1 and vlm["calls"] == 1  # stops asking after the first success
    assert len(FakeChat.bodies) == 1
    rep = evaluate_report(d)
    t = rep["table"]["oracle"]["vlm"]
    assert t["n"] == 1 and t["calls"] == 1 and t["agreement"] == float(rec["success"])
    assert "## VLM judge vs ground truth" in rep["markdown"]
