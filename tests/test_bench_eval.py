import json
import os
import shutil

import pytest
import yaml
from typer.testing import CliRunner

from lime_sim.cli.main import app
from lime_sim.tasks.benchmark.evaluate import benchmark_meta, evaluate_report, evaluate_run_config
from lime_sim.tasks.config import EpisodeConfig
from lime_sim.tasks.episode import run_episode
from lime_sim.tasks.runs import RunConfig, run


def _shipped_sha():
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    with open(DEFAULT_CHECKPOINT / "config.json") as f:
        return json.load(f)["weights_sha256"]


@pytest.fixture(scope="module")
def small_eval(tmp_path_factory):
    variants = [
        {"method": "random (n=1)", "policy": {"name": "random", "params": {}}, "n_samples": 1, "strategy": "mean",
         "group": "ablation", "setting": "flow samples 1"},
        {"method": "broken", "policy": {"name": "lime", "params": {"checkpoint": "/nonexistent/ckpt"}}, "n_samples": 5,
         "strategy": "mean", "group": "main", "setting": ""},
    ]
    rc, body = evaluate_run_config(["oracle", "random", "lime"], runs=1, subset="quick", variants=variants)
    # three examples, one per family
    keep, seen = [], set()
    for i, ov in enumerate(rc.overrides):
        fam = ov["labels"]["family"]
        if fam not in seen or ov["labels"]["example"] in {rc.overrides[k]["labels"]["example"] for k in keep}:
            seen.add(fam)
            keep.append(i)
    first = rc.overrides[keep[0]]["labels"]["example"]
    # the shipped LIME model on CPU: one episode of two steps is enough to check the report
    ovs = [rc.overrides[i] for i in keep if rc.overrides[i]["labels"]["method"] != "lime"
           or rc.overrides[i]["labels"]["example"] == first]
    for ov in ovs:
        if ov["labels"]["method"] == "lime":
            ov["stop"] = {**rc.episode.stop.model_dump(), "max_steps": 2}
    rc = RunConfig.model_validate({**rc.model_dump(mode="json"), "overrides": ovs})
    d = str(tmp_path_factory.mktemp("ev") / "run")
    d = run(rc, out=d, quiet=True)
    with open(os.path.join(d, "benchmark.json"), "w") as f:
        json.dump({**benchmark_meta(body, "quick", rc), "n_examples": 3}, f)
    return d, rc


def _recs(d):
    with open(os.path.join(d, "episodes.jsonl")) as f:
        return sorted((json.loads(line) for line in f), key=lambda r: r["episode_id"])


def test_oracle_succeeds_and_ca_sr_never_exceeds_sr(small_eval):
    d, rc = small_eval
    by = dict(enumerate(_recs(d)))
    methods = [ov["labels"]["method"] for ov in rc.overrides]
    assert all(by[i]["status"] == "ok" for i, m in enumerate(methods) if m != "broken"), [r.get("error") for r in by.values()]
    oracle = [by[i] for i, m in enumerate(methods) if m == "oracle"]
    assert sum(r["success"] for r in oracle) >= 2
    for r in by.values():
        assert not r["ca_success"] or r["success"]
    rep = evaluate_report(d)
    assert "| oracle |" in rep["markdown"] and "sha256" in rep["markdown"]
    assert os.path.exists(os.path.join(d, "qualitative.png"))


def test_report_md_is_the_benchmark_report(small_eval):
    d, _ = small_eval
    rep = evaluate_report(d)
    text = open(os.path.join(d, "report.md")).read()  # noqa: SIM115
    assert text == rep["markdown"] and text.startswith("# Benchmark evaluation")
    assert "random / mean" not in text  # not the generic run report any more …
    listing = open(os.path.join(d, "episodes.md")).read()  # noqa: SIM115
    assert "## Episodes" in listing and "report.md" in listing  # … which lives on as episodes.md
    assert not os.path.exists(os.path.join(d, "evaluate.md"))
    main = text.split("## Main table")[1].split("## Ablations")[0]
    abl = text.split("## Ablations")[1].split("## Efficiency")[0]
    assert "| oracle |" in main and "| random (n=1) |" not in main
    assert "| random (n=1) | flow samples 1 | 1 | mean |" in abl
    assert "| lime | reference | 5 | sweep_then_frontier |" in abl  # the main LIME row is the ablation's reference (its default strategy)
    # checkpoints: every LIME row with its weights' sha256
    ck = text.split("## Checkpoints evaluated")[1].split("## Main table")[0]
    assert f"`{_shipped_sha()}`" in ck and "(shipped default)" in ck
    assert "| broken | `/nonexistent/ckpt` | unreadable" in ck and "| lime | `" in ck
    # errored episodes: per method in the table, and a warning
    assert "| broken | 1 | 3 / 3 |" in main and "| oracle | 1 | 0 / 3 |" in main
    assert any(w.startswith("broken: 3 of 3 episodes errored") for w in rep["warnings"])
    assert rep["table"]["broken"]["errors"] == 3 and rep["table"]["oracle"]["errors"] == 0
    evj = json.load(open(os.path.join(d, "evaluate.json")))  # noqa: SIM115
    assert evj["checkpoints"]["lime"]["weights_sha256"] == _shipped_sha()
    # idempotent: a second report gives the same files
    assert evaluate_report(d)["markdown"] == text


def test_no_checkpoint_section_when_no_lime_ran(small_eval, tmp_path):
    d, rc = small_eval
    keep = [i for i, ov in enumerate(rc.overrides) if ov["policy"]["name"] != "lime"]
    sub = str(tmp_path / "nolime")
    os.makedirs(sub)
    data = rc.model_dump(mode="json")
    data["overrides"] = [rc.overrides[i] for i in keep]
    with open(os.path.join(sub, "config.yaml"), "w") as f:
        yaml.safe_dump(data, f)
    recs = _recs(d)
    with open(os.path.join(sub, "episodes.jsonl"), "w") as f:
        for new, i in enumerate(keep):
            f.write(json.dumps({**recs[i], "episode_id": new}) + "\n")
    meta = json.load(open(os.path.join(d, "benchmark.json")))  # noqa: SIM115
    meta.pop("checkpoints")
    with open(os.path.join(sub, "benchmark.json"), "w") as f:
        json.dump(meta, f)
    text = evaluate_report(sub)["markdown"]
    assert "Checkpoints evaluated" not in text and "lime-small" not in text and "## Ablations" in text
    shutil.rmtree(sub)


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


@pytest.mark.parametrize("args,msg", [
    (["--policies", "oracel"], "did you mean 'oracle'"),
    (["--policies", "foo,random"], "unknown policy 'foo'"),
    (["--policies", "random,random"], "more than once"),
    (["--policies", "lime@/nonexistent/ckpt"], "not a loadable LIME checkpoint"),
    (["--policies", "random@x"], "only lime takes"),
    (["--policies", "random", "--subset", "foo"], "unknown subset 'foo'"),
    (["--policies", "random", "--benchmark", "missing.json"], "not found"),
    (["--policies", "random", "--strategy", "meen"], "did you mean 'mean'"),
    (["--policies", "random", "--judge", "vlm"], "needs --judge-url"),
    (["--policies", "lime", "--nogain-ckpt", "SHIPPED"], "use_gain true"),
])
def test_evaluate_usage_errors_exit_2(args, msg, tmp_path):
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    args = [str(DEFAULT_CHECKPOINT) if a == "SHIPPED" else a for a in args]
    r = CliRunner().invoke(app, ["evaluate", *args, "--out", str(tmp_path / "run"), "--quiet"])
    assert r.exit_code == 2, r.output
    assert msg in r.output and "Traceback" not in r.output
    assert not os.path.exists(tmp_path / "run" / "episodes.jsonl")


def test_train_no_gain_writes_a_use_gain_false_checkpoint(tmp_path):
    from lime_sim.data.mining import MineConfig, mine
    from lime_sim.data.trajectories import TrajectoryConfig
    from lime_sim.tasks.benchmark.evaluate import ablation_variants, check_checkpoint

    traj = TrajectoryConfig(interactions=1, tour_max_frames=8)
    mine(tmp_path / "train", MineConfig(split="train", scenes=1, pairs_per_tour=8, pairs_per_interaction=3,
                                        trajectories=traj), progress=False)
    ck = tmp_path / "nogain"
    r = CliRunner().invoke(app, ["train", "--data", str(tmp_path / "train"), "--out", str(ck), "--steps", "3",
                                 "--batch-size", "4", "--no-eval", "--no-gain", "--width", "64", "--depth", "2",
                                 "--threads", "2"])
    assert r.exit_code == 0, r.output
    meta = check_checkpoint(str(ck))  # loadable, as evaluate --nogain-ckpt checks it
    assert meta["architecture"]["model"]["use_gain"] is False
    assert meta["provenance"]["train_config"]["model"]["use_gain"] is False
    v = ablation_variants(["lime", "random"], 5, "mean", str(ck))
    assert [x["setting"] for x in v][:2] == ["flow samples 1", "flow samples 10"]
    assert v[-1]["method"] == "lime w/o gain" and v[-1]["policy"]["params"]["checkpoint"] == str(ck)
    assert {x["strategy"] for x in v} >= {"first", "medoid", "random"}


def test_run_bookkeeping_never_reaches_a_policy():
    """method / run / group / example / family are labels of the run, not observation extras."""
    from lime_sim.tasks.components import EpisodeContext
    from lime_sim.tasks.config import EpisodeConfig

    rc, _ = evaluate_run_config(["random"], runs=1, subset="quick")
    ov = rc.overrides[0]
    assert set(ov["labels"]) == {"example", "family", "method", "run", "group", "setting"}
    assert set(ov["extras"]) == {"target"}
    cfg = EpisodeConfig.model_validate({**rc.episode.model_dump(mode="json"), **ov})
    seen = EpisodeContext(cfg, None, None, None, None).extras()
    assert not set(seen) & set(ov["labels"]), seen


def test_lime_looks_around_by_default_every_other_policy_takes_the_papers_mean():
    from lime_sim.tasks.benchmark.evaluate import BENCH_LIME_STRATEGY, ablation_variants, default_strategy

    assert BENCH_LIME_STRATEGY == "sweep_then_frontier"
    rc, _ = evaluate_run_config(["lime", "random", "visible_oracle"], runs=1, subset="quick")
    got = {ov["labels"]["method"]: ov["strategy"]["name"] for ov in rc.overrides}
    assert got == {"lime": "sweep_then_frontier", "random": "mean", "visible_oracle": "mean"}
    rc, _ = evaluate_run_config(["lime", "random"], runs=1, subset="quick", strategy="first")  # --strategy: for all
    assert {ov["strategy"]["name"] for ov in rc.overrides} == {"first"}
    assert default_strategy("lime@some/ckpt") == "sweep_then_frontier" and default_strategy("oracle") == "mean"
    v = ablation_variants(["lime"], 5, None)  # the ablation's "every other strategy" is relative to lime's default
    assert "selection sweep_then_frontier" not in [x["setting"] for x in v] and "selection mean" in [x["setting"] for x in v]
    assert "selection sweep_then_mean" in [x["setting"] for x in v]  # the look-around without the walks out
    assert {x["strategy"] for x in v if x["setting"].startswith("flow")} == {"sweep_then_frontier"}
