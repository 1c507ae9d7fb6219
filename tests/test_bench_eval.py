import json
import os

import pytest

from lime_sim.tasks.benchmark.evaluate import evaluate_report, evaluate_run_config
from lime_sim.tasks.config import EpisodeConfig
from lime_sim.tasks.episode import run_episode
from lime_sim.tasks.runs import RunConfig, run


@pytest.fixture(scope="module")
def small_eval(tmp_path_factory):
    rc, body = evaluate_run_config(["oracle", "random"], runs=1, subset="quick")
    # three examples, one per family
    keep, seen = [], set()
    for i, ov in enumerate(rc.overrides):
        fam = ov["extras"]["family"]
        if fam not in seen or ov["extras"]["example"] in {rc.overrides[k]["extras"]["example"] for k in keep}:
            seen.add(fam)
            keep.append(i)
    rc = RunConfig.model_validate({**rc.model_dump(mode="json"), "overrides": [rc.overrides[i] for i in keep]})
    d = str(tmp_path_factory.mktemp("ev") / "run")
    d = run(rc, out=d, quiet=True)
    with open(os.path.join(d, "benchmark.json"), "w") as f:
        json.dump({"version": body["version"], "sha256": body["sha256"], "subset": "quick", "n_examples": 3}, f)
    return d, rc


def test_oracle_succeeds_and_ca_sr_never_exceeds_sr(small_eval):
    d, rc = small_eval
    recs = [json.loads(line) for line in open(os.path.join(d, "episodes.jsonl"))]  # noqa: SIM115
    assert all(r["status"] == "ok" for r in recs), [r.get("error") for r in recs]
    by = {i: r for i, r in enumerate(sorted(recs, key=lambda r: r["episode_id"]))}
    oracle = [by[i] for i, ov in enumerate(rc.overrides) if ov["extras"]["method"] == "oracle"]
    assert sum(r["success"] for r in oracle) >= 2
    for r in recs:
        assert not r["ca_success"] or r["success"]
    rep = evaluate_report(d)
    assert "| oracle |" in rep["markdown"] and "sha256" in rep["markdown"]
    assert os.path.exists(os.path.join(d, "qualitative.png"))


def test_frame_past_budget_never_counts(small_eval):
    _, rc = small_eval
    cfg = rc.episode_configs(None)[0]
    assert cfg.policy.name == "oracle"
    ok = run_episode(cfg)
    assert ok.success  # the oracle reaches the reference …
    tight = EpisodeConfig.model_validate({**cfg.model_dump(mode="json"), "stop": {**cfg.stop.model_dump(), "budget": 0.5}})
    res = run_episode(tight)
    assert not res.success  # … but not when its first move already exceeds the budget
    assert res.steps >= 1
