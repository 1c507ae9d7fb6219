"""Training loop: a short run lowers both losses, checkpoints load into the ``lime`` policy, resume continues."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from lime_sim.data.mining import MineConfig, mine
from lime_sim.data.trajectories import TrajectoryConfig
from lime_sim.train.loop import TrainConfig, lr_at, train

TINY_BACKBONE = {"width": 64, "depth": 2, "heads": 2, "stem_channels": [16, 32]}
TINY_HEAD = {"hidden": 64, "depth": 1, "heads": 2}


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    traj = TrajectoryConfig(interactions=3, tour_max_frames=16)
    kw = {"scenes": 1, "pairs_per_tour": 16, "pairs_per_interaction": 5, "trajectories": traj}
    mine(root / "train", MineConfig(split="train", **kw), progress=False)
    mine(root / "val", MineConfig(split="val", **kw), progress=False)
    return root


def _cfg(tiny_data, out, **kw) -> TrainConfig:
    base = {"data": str(tiny_data / "train"), "out": str(out), "batch_size": 16, "lr": 3e-3, "threads": 2,
            "backbone": TINY_BACKBONE, "head": TINY_HEAD, "final_eval": False, "eval_every": 10**6, "vocab_min_count": 1}
    return TrainConfig(**{**base, **kw})


def test_lr_schedule_warmup_then_cosine():
    cfg = TrainConfig(data="x", out="y", steps=1000, lr=1e-3)
    lrs = [lr_at(s, 1000, cfg) for s in range(1000)]
    assert lrs[0] < lrs[29] and abs(max(lrs) - 1e-3) < 1e-9 and int(np.argmax(lrs)) == 29  # 3 % warm-up
    assert all(a >= b for a, b in itertools.pairwise(lrs[30:])) and lrs[-1] >= 0.05e-3 - 1e-12


def test_short_training_lowers_both_losses(tiny_data, tmp_path):
    from lime_sim.policy.checkpoint import load_checkpoint
    from lime_sim.policy.model import Normalization, build_small_model
    from lime_sim.train.data import load_examples, vocabulary_texts
    from lime_sim.train.evaluate import teacher_forced

    cfg = _cfg(tiny_data, tmp_path / "ck", steps=40, val_data=str(tiny_data / "val"), eval_every=20, val_examples=32)
    summary = train(cfg, progress=False, log=lambda *_: None)
    assert summary["steps"] == 40 and summary["examples_per_s"] > 0
    ex = load_examples(cfg.data, 160, 96)
    idx = np.arange(min(len(ex), 64))
    torch.manual_seed(0)
    fresh = build_small_model(vocabulary_texts(ex), backbone=TINY_BACKBONE, head=TINY_HEAD, min_count=1)
    fresh.set_normalization(Normalization.fit(ex.psi))
    before = teacher_forced(fresh, ex, idx, seed=3)
    trained = load_checkpoint(tmp_path / "ck")
    after = teacher_forced(trained, ex, idx, seed=3)
    assert after["gain"] < 0.7 * before["gain"], (before, after)
    assert after["pose"] < 0.95 * before["pose"], (before, after)
    hist = [json.loads(x) for x in (tmp_path / "ck" / "metrics.jsonl").read_text().splitlines()]
    assert len(hist) == 40 and "val_gain" in hist[19]
    assert (tmp_path / "ck" / "curves.png").is_file()
    # the checkpoint is what the lime policy loads
    from lime_sim.observation import Observation
    from lime_sim.policy.lime import LimePolicy, LimePolicyConfig

    pol = LimePolicy.from_config(LimePolicyConfig(checkpoint=str(tmp_path / "ck")))
    from lime_sim.geometry.camera import Intrinsics

    intr = Intrinsics.from_focal(64, 36, 30)
    obs = Observation(np.zeros((36, 64, 3), np.uint8), np.ones((36, 64), np.float32), -np.ones((36, 64), np.int32), intr, np.eye(4))
    prop = pol.propose(obs, "find the red mug", 5, np.random.default_rng(0))
    assert prop.T_cam_target.shape == (5, 4, 4)


def test_resume_continues_the_same_run(tiny_data, tmp_path):
    out = tmp_path / "ck"
    train(_cfg(tiny_data, out, steps=6, save_every_minutes=1e-6), progress=False, log=lambda *_: None)
    st = json.loads((out / "train_state" / "state.json").read_text())
    assert st["step"] == 6 and (out / "train_state" / "optimizer.safetensors").is_file()
    s = train(_cfg(tiny_data, out, steps=10), progress=False, log=lambda *_: None)
    assert s["steps"] == 10
    hist = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [h["step"] for h in hist] == list(range(1, 11))


@pytest.mark.slow
def test_two_minute_training_run(tiny_data, tmp_path):
    """The issue's two-minute run with the default-size model: both losses fall."""
    cfg = TrainConfig(data=str(tiny_data / "train"), out=str(tmp_path / "ck"), val_data=str(tiny_data / "val"),
                      max_minutes=2.0, batch_size=16, threads=2, final_eval=False, eval_every=50, vocab_min_count=1)
    train(cfg, progress=False, log=lambda *_: None)
    hist = [json.loads(x) for x in (tmp_path / "ck" / "metrics.jsonl").read_text().splitlines()]
    k = max(3, len(hist) // 5)
    for key in ("gain", "pose"):
        assert np.mean([h[key] for h in hist[-k:]]) < np.mean([h[key] for h in hist[:k]])


def test_shipped_checkpoint_loads_and_proposes():
    """The committed default (lime_sim/checkpoints/lime-small) is small, loads, and generates a gain."""
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT, LimePolicy, LimePolicyConfig

    if not (DEFAULT_CHECKPOINT / "config.json").is_file():
        pytest.skip("no default checkpoint shipped")
    assert (DEFAULT_CHECKPOINT / "model.safetensors").stat().st_size <= 50 * 2**20
    assert (DEFAULT_CHECKPOINT / "TRAINING_REPORT.md").is_file()
    from lime_sim.geometry.camera import Intrinsics
    from lime_sim.observation import Observation

    pol = LimePolicy.from_config(LimePolicyConfig())
    intr = Intrinsics.from_focal(640, 360, 300)
    rgb = np.random.default_rng(0).integers(0, 255, (360, 640, 3), dtype=np.uint8)
    obs = Observation(rgb, np.ones((360, 640), np.float32), -np.ones((360, 640), np.int32), intr, np.eye(4))
    prop = pol.propose(obs, "find the red mug", 5, np.random.default_rng(0))
    assert prop.T_cam_target.shape == (5, 4, 4) and prop.gain_text
    assert np.isfinite(prop.T_cam_target).all()


def test_pose_grad_switch_decides_whether_the_pose_loss_reaches_the_backbone(tiny_data):
    from lime_sim.policy.model import Normalization, build_small_model
    from lime_sim.train.data import load_examples, vocabulary_texts

    ex = load_examples(str(tiny_data / "train"), 160, 96)
    rng = np.random.default_rng(0)
    b = np.arange(8)
    texts = [ex.texts(int(e), rng) for e in b]
    for pose_grad in (False, True):
        torch.manual_seed(0)
        m = build_small_model(vocabulary_texts(ex), backbone=TINY_BACKBONE, head=TINY_HEAD, min_count=1,
                              model={"pose_grad": pose_grad})
        m.set_normalization(Normalization.fit(ex.psi))
        # a non-zero output projection, so that the pose loss depends on the condition at all
        torch.nn.init.normal_(m.head.out_proj.weight, std=0.1)
        m.train()
        batch = m.make_batch(ex.images[ex.frame_of[b]], [t[0] for t in texts], [t[1] for t in texts], psi=ex.psi[b])
        m.zero_grad()
        m.training_loss(batch, generator=torch.Generator().manual_seed(0))["pose"].backward()
        g = sum(float(p.grad.abs().sum()) for p in m.backbone.parameters() if p.grad is not None)
        assert (g > 0) == pose_grad, (pose_grad, g)


def test_warm_start_continues_from_the_checkpoint_and_reports_both_stages(tiny_data, tmp_path):
    from lime_sim.policy.checkpoint import load_checkpoint
    from lime_sim.train.report import write_report

    s1, s2 = tmp_path / "s1", tmp_path / "s2"
    train(_cfg(tiny_data, s1, steps=8), progress=False, log=lambda *_: None)
    first = load_checkpoint(s1)
    # zero steps of stage 2 would be the stage-1 model; a few steps move it, from there, not from scratch
    train(_cfg(tiny_data, s2, steps=3, init_from=str(s1), model={"pose_grad": True}, lr=1e-5), progress=False,
          log=lambda *_: None)
    second = load_checkpoint(s2)
    assert second.config.pose_grad and not first.config.pose_grad
    assert second.backbone.tokenizer.itos == first.backbone.tokenizer.itos
    a, b = first.state_dict(), second.state_dict()
    rel = max(float((a[k] - b[k]).norm() / (a[k].norm() + 1e-9)) for k in a if a[k].dtype.is_floating_point)
    assert 0 < rel < 0.05, rel  # moved a little (lr 1e-5, 3 steps) — a fresh init would differ by ~1
    md = write_report(str(s2), str(tiny_data / "train"), None, previous=[str(s1)])
    text = Path(md).read_text()
    assert "Stage 1 (" in text and "Stage 2 (" in text and "--init-from" in text and "--pose-grad" in text
    assert (s2 / "curves_stage1.png").is_file()


def _fake_trained_eval(mean_t: float, n: int = 4) -> dict:
    row = {"n": n, "mean_t": mean_t, "mean_r": 40.0, "best_t": 0.5, "best_r": 30.0, "base_t": 1.4, "base_r": 54.0,
           "spread_t": 0.7, "spread_r": 20.0, "target_named_rate": 0.75, "gt_caption_target_rate": 0.5}
    return {"seen": {"all": row, "by_kind": {"find": row}, "examples": []}, "heldout": {"all": {}, "by_kind": {}},
            "teacher_forced": {"gain": 0.4}, "seconds": 1.0}


def test_report_compare_row_and_its_checks(tiny_data, tmp_path):
    from lime_sim.train.report import write_report

    runs = {}
    for name in ("new", "old"):
        d = tmp_path / name
        train(_cfg(tiny_data, d, steps=2, val_data=str(tiny_data / "val")), progress=False, log=lambda *_: None)
        ev = json.loads((d / "eval.json").read_text())
        ev["evals"]["trained"] = _fake_trained_eval(1.111 if name == "new" else 2.222)
        ev["train_seconds"] = 600.0 if name == "new" else 1800.0
        (d / "eval.json").write_text(json.dumps(ev))
        runs[name] = d
    text = Path(write_report(str(runs["new"]), str(tiny_data / "train"), str(tiny_data / "val"),
                             compare=[f"{runs['old']}=two-stage"])).read_text()
    row = next(line for line in text.splitlines() if line.startswith("| two-stage ("))
    assert "30 min of training" in row and "| 2.222 |" in row and "**1.111**" in text
    # a folder validated on other examples is refused, naming both
    ev = json.loads((runs["old"] / "eval.json").read_text())
    ev["evals"]["trained"]["seen"]["all"]["n"] = 5
    (runs["old"] / "eval.json").write_text(json.dumps(ev))
    with pytest.raises(ValueError, match="not be comparable"):
        write_report(str(runs["new"]), str(tiny_data / "train"), str(tiny_data / "val"), compare=[str(runs["old"])])
    with pytest.raises(ValueError, match="not found"):
        write_report(str(runs["new"]), str(tiny_data / "train"), str(tiny_data / "val"), compare=[str(tmp_path / "nope")])


def test_report_of_a_no_gain_checkpoint_shows_no_gain_figures(tiny_data, tmp_path):
    from lime_sim.train.report import write_report

    d = tmp_path / "ng"
    train(_cfg(tiny_data, d, steps=2, val_data=str(tiny_data / "val"), model={"use_gain": False, "pose_grad": True}),
          progress=False, log=lambda *_: None)
    ev = json.loads((d / "eval.json").read_text())
    ev["evals"]["trained"] = _fake_trained_eval(1.5)
    (d / "eval.json").write_text(json.dumps(ev))
    text = Path(write_report(str(d), str(tiny_data / "train"), str(tiny_data / "val"))).read_text()
    assert text.startswith("# LIME-small w/o gain") and "--no-gain" in text
    row = next(line for line in text.splitlines() if line.startswith("| **LIME-small, trained"))
    assert row.endswith("| – |") and "75.0 %" not in text  # no gain CE, no 'names target' rate


def test_epochs_with_a_time_cap_train_by_step(tiny_data, tmp_path):
    """--epochs with --max-minutes: the schedule is by step (ceil(epochs·N/batch) steps), the minutes only cap it."""
    cfg = _cfg(tiny_data, tmp_path / "ck", epochs=2.0, max_minutes=10.0)
    s = train(cfg, progress=False, log=lambda *_: None)
    n = json.loads((tmp_path / "ck" / "eval.json").read_text())["train_examples"]
    assert s["steps"] == int(np.ceil(2.0 * n / 16)) and not s["stopped_by_time"], (s["steps"], n)
    lrs = [json.loads(x)["lr"] for x in (tmp_path / "ck" / "metrics.jsonl").read_text().splitlines()]
    assert lrs[-1] < max(lrs)  # the cosine decayed within those steps


def test_shipped_checkpoints_record_no_machine_paths():
    """Provenance and reports of every checkpoint in the package: relative paths only (no /work, /root, /tmp, /home)."""
    import re
    from pathlib import Path

    import lime_sim

    root = Path(lime_sim.__file__).parent / "checkpoints"
    files = sorted(p for p in root.glob("*/*") if p.suffix in (".json", ".md"))
    assert len(files) >= 4
    bad = re.compile(r"(?<![\w.])/(work|root|tmp|home|Users)/")
    hits = [(p.relative_to(root), m.group(0)) for p in files for m in [bad.search(p.read_text())] if m]
    assert not hits, hits


def test_the_report_writes_each_dataset_s_mine_command_with_every_option():
    """The report's commands re-make the datasets: the train and val datasets' lines carry their offset, activities,
    kinds, seed and preset like the supplementary ones (a val set of walks at offset 300 was once printed as a plain
    `mine --split val --scenes 40`, which mines another dataset)."""
    from lime_sim.train.report import _commands_md

    def meta(split, offset, acts, kinds, seed, preset="apartment"):
        return {"config": {"split": split, "offset": offset, "scenes": 40, "workers": 2, "seed": seed, "preset": preset,
                           "trajectories": {"tours": 0, "interactions": 4, "activities": acts},
                           "balance": {"kinds": kinds}}}

    tcfg = {"data": "data/t", "val_data": "data/v", "out": "ckpt/x", "steps": 10, "lr": 3e-4, "threads": 1}
    L = _commands_md(None, meta("train", 1800, ["walk_past"], ["navigate"], 8, "apartment-varied"),
                     meta("val", 300, ["walk_to"], ["navigate"], 3), [], [], tcfg, {}, "data/t", "data/v", "ckpt/x", [], [])
    text = "\n".join(L)
    assert ("lime-sim mine --split train --offset 1800 --scenes 40 --tours 0 --interactions 4 --activities walk_past "
            "--seed 8 --kinds navigate --preset apartment-varied --workers 2 --out data/t") in text
    assert ("lime-sim mine --split val --offset 300 --scenes 40 --tours 0 --interactions 4 --activities walk_to --seed 3 "
            "--kinds navigate --workers 2 --out data/v") in text
