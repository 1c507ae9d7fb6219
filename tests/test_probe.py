"""Grounding probes (``lime-sim policy probe``): the metric math, the oracle and constant rows, the CLI."""

import json
import os
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from lime_sim.geometry.se3 import camera_pose, make_T, psi, rot_y
from lime_sim.tasks.benchmark.probe import (
    ConstantPolicy,
    ProbeError,
    bearing,
    direction_error,
    mean_motion_policy,
    mirror_point,
    motion_yaw,
    names_category,
    pearson,
    probe_policy,
    run_probe,
    side_word,
    summarize,
    val_starts,
)

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CKPT = os.path.join(REPO, "lime_sim", "checkpoints", "lime-small")
W, H = 160, 90  # small renders keep the test fast


@pytest.fixture(scope="module")
def starts():
    return val_starts(5, seed=0, width=W, height=H)


# ------------------------------------------------------------------------------------------- math
def test_pearson_on_hand_made_numbers():
    assert pearson([1, 2, 3, 4], [2, 4, 6, 8]) == pytest.approx(1.0)
    assert pearson([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    # deviations (−1.5, −0.5, 0.5, 1.5) and (−1.5, 0.5, −0.5, 1.5): Σdxdy = 4, Σdx² = Σdy² = 5 → r = 0.8
    assert pearson([1, 2, 3, 4], [1, 3, 2, 4]) == pytest.approx(0.8)
    assert pearson([1, 2, 3], [5, 5, 5]) is None  # a constant side has no correlation
    assert pearson([1, 2], [1, 2]) is None  # too few pairs


def test_bearing_yaw_and_mirror_conventions():
    T = camera_pose([0.0, 0.0, 1.5], yaw=0.0)  # looks along world +x; camera right is world −y
    assert np.degrees(bearing(T, np.array([2.0, -2.0, 1.5]))) == pytest.approx(45.0)
    assert np.degrees(bearing(T, np.array([2.0, 2.0, 1.5]))) == pytest.approx(-45.0)
    # a turn of +θ about the camera's y axis (down) points the optical axis to the right: yaw +θ
    assert np.degrees(motion_yaw(make_T(rot_y(np.deg2rad(30))))) == pytest.approx(30.0)
    m = mirror_point(T, np.array([2.0, -2.0, 1.0]))
    assert m == pytest.approx([2.0, 2.0, 1.0])
    assert bearing(T, m) == pytest.approx(-bearing(T, np.array([2.0, -2.0, 1.0])))


def test_direction_error():
    T = camera_pose([0.0, 0.0, 1.5], yaw=0.0)
    tgt = np.array([3.0, 3.0, 0.5])  # 45° to the left
    forward = make_T(t=[0.0, 0.0, 1.0])  # OpenCV z = forward
    assert np.degrees(direction_error(T, forward, tgt)) == pytest.approx(45.0)
    # barely translating: the new viewing direction counts (turn left by 45° about camera y = −45°)
    turn = make_T(rot_y(np.deg2rad(-45)), [0.01, 0.0, 0.0])
    assert np.degrees(direction_error(T, turn, tgt)) == pytest.approx(0.0, abs=1e-6)


def test_summarize_on_hand_made_records():
    recs = []
    for k, b in enumerate([-30.0, -10.0, 5.0, 20.0]):
        x = 0.02 * b
        recs.append({"bearing_deg": b, "yaw_deg": 0.9 * b + 1.0, "t": [x, 0.0, 1.0], "dir_err_deg": float(k),
                     "closer": k != 0, "x_mirror": -x, "yaw_mirror_deg": -0.9 * b, "swap_dt_m": 0.6,
                     "noise_dt_m": 0.2, "gain": "the red chair comes into view on the left" if k < 2 else "the red chair",
                     "gain_swap": None, "gain_names_target": True, "gain_swap_names_swap": False,
                     "gain_side": "left" if k < 2 else None, "target_side": "left" if b < 0 else "right"})
    s = summarize(recs)
    assert s["bearing_yaw_r"] == pytest.approx(1.0)
    assert s["mirror_x_r"] == pytest.approx(-1.0)
    assert s["mirror_yaw_r"] == pytest.approx(-1.0)
    assert s["closer_frac"] == pytest.approx(0.75)
    assert s["dir_err_median_deg"] == pytest.approx(1.5)
    assert s["swap_over_noise"] == pytest.approx(3.0)
    assert s["gain_names_target"] == 1.0 and s["gain_side_words"] == 2 and s["gain_side_correct"] == 2


def test_gain_words():
    assert side_word("the mug comes into view on the left") == "left"
    assert side_word("on the right, the sofa") == "right"
    assert side_word("left of the lamp, right next to the bed") is None
    assert side_word("the brightest lamp") is None  # whole words only
    assert side_word(None) is None
    assert names_category("a closer view of the couch", "sofa")  # synonym
    assert names_category("a closer view of the mug", "scanned mug")  # display name
    assert not names_category("the armchair", "chair")


# ------------------------------------------------------------------------------------------- rows
def test_starts_are_val_and_show_their_target(starts):
    assert len(starts) == 5
    for s in starts:
        assert 5000 <= s.scene_seed < 6000
        assert (s.seg == s.target.instance_id).sum() >= 8
        assert s.swap.instance_id != s.target.instance_id
        assert s.target.color in s.intent and s.swap.color in s.swap_intent
        assert 1.8 <= s.distance <= 6.0
    with pytest.raises(ProbeError, match="bench"):
        val_starts(2, split="bench")


def test_oracle_row_is_grounded(starts):
    from lime_sim.policy import make_policy

    row = probe_policy(make_policy("oracle"), starts, n_samples=5, seed=0)
    assert row["bearing_yaw_r"] > 0.9
    assert row["closer_frac"] >= 0.9
    assert row["dir_err_median_deg"] < 10
    assert row["mirror_x_r"] < -0.9
    assert row["swap_dt_m"] > 3 * row["noise_dt_m"]
    assert row["gain_names_target"] is None


def test_constant_policy_ignores_the_name(starts):
    T = psi(make_T(rot_y(0.2), [0.1, 0.0, 0.8]))
    for pol in (ConstantPolicy(make_T(rot_y(0.2), [0.1, 0.0, 0.8])), mean_motion_policy(T)):
        row = probe_policy(pol, starts, n_samples=3, seed=1)
        assert row["swap_dt_m"] == pytest.approx(0.0, abs=1e-9)
        assert row["noise_dt_m"] == pytest.approx(0.0, abs=1e-9)
        assert row["bearing_yaw_r"] is None and row["mirror_x_r"] is None  # constant: no correlation


def test_run_probe_rows_and_files(starts, tmp_path):
    r = run_probe(CKPT, start_list=starts[:2], n_samples=2, out=tmp_path)
    assert [row["policy"] for row in r["rows"]] == ["lime (lime-small)", "oracle", "mean_motion"]
    lime = r["rows"][0]
    assert lime["gain_names_target"] is not None and len(lime["per_start"]) == 2
    # the mean-motion row proposes the checkpoint's mean ψ: about 0.78 m forward
    with open(os.path.join(CKPT, "config.json")) as f:
        mean = json.load(f)["normalization"]["mean"]
    assert r["rows"][2]["translation_median_m"] == pytest.approx(np.linalg.norm(mean[:3]), abs=1e-3)
    body = json.loads((tmp_path / "probe.json").read_text())
    assert body["n_starts"] == 2 and len(body["starts"]) == 2
    md = (tmp_path / "probe.md").read_text()
    assert "bearing→yaw r" in md and "mean_motion" in md


# -------------------------------------------------------------------------------------------- CLI
def _run(*args):
    from lime_sim.cli.main import app

    r = CliRunner().invoke(app, ["policy", "probe", *args])
    return r, re.sub(r"\s+", " ", re.sub("[│╭╮╰╯─]", " ", r.output))


def test_cli_bad_checkpoint_is_a_usage_error(tmp_path):
    r, text = _run(str(tmp_path / "nope"))
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and "does not exist" in text
    r, text = _run(str(tmp_path))  # a folder without config.json
    assert r.exit_code == 2 and "no config.json" in text


def test_cli_bad_benchmark_file_is_a_usage_error(tmp_path):
    r, text = _run(CKPT, "--benchmark", str(tmp_path / "missing.json"), "--no-progress")
    assert r.exit_code == 2 and "benchmark file not found" in text


def test_cli_prints_the_table(tmp_path):
    r, _ = _run(CKPT, "--starts", "2", "--width", "96", "--height", "54", "--samples", "2", "--out",
                   str(tmp_path), "--no-progress")
    assert r.exit_code == 0, r.output
    assert "| oracle |" in r.output and "| mean_motion |" in r.output
    assert (tmp_path / "probe.json").is_file() and (tmp_path / "probe.md").is_file()


def test_benchmark_starts_keep_the_template():
    from lime_sim.tasks.benchmark.generate import DEFAULT_PATH
    from lime_sim.tasks.benchmark.probe import benchmark_starts

    bs = benchmark_starts(DEFAULT_PATH, n=2, width=W, height=H)
    assert len(bs) == 2
    for s in bs:
        assert s.source.startswith("benchmark:") and 9000 <= s.scene_seed < 10000
        assert (s.seg == s.target.instance_id).sum() >= 8
        verb = s.intent.split(" the ")[0]
        assert s.swap_intent.startswith(verb) and s.swap.color in s.swap_intent
