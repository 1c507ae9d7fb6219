"""Hostile but realistic input to ``lime-sim mine`` (issue 33): values that would mine nothing, hang or blow up
memory are usage errors (exit 2 naming the option) before the dataset folder exists; a run that mines no pair
exits 1. Nothing here renders a scene."""

import re

import pytest
from typer.testing import CliRunner

from lime_sim.cli.main import app

runner = CliRunner()


def invoke(*args: str):
    r = runner.invoke(app, list(args))
    return r, re.sub(r"\s+", " ", re.sub("[│╭╮╰╯─]", " ", r.output))


@pytest.mark.parametrize("args, needles", [
    (["--scenes", "0"], ["--scenes must be ≥ 1, got 0"]),
    (["--workers", "0"], ["--workers must be ≥ 1, got 0"]),
    (["--workers", "100000"], ["--workers must be at most"]),
    (["--scenes-per-shard", "0"], ["--scenes-per-shard must be ≥ 1"]),
    (["--max-translation", "nan"], ["--max-translation must be a positive finite number, got nan"]),
    (["--max-rotation", "inf"], ["--max-rotation must be a positive finite number"]),
    (["--width", "0"], ["--width must be 16–4096 px, got 0"]),
    (["--width", "100000"], ["--width must be 16–4096 px, got 100000"]),
    (["--height", "-5"], ["--height must be"]),
    (["--tours", "-1"], ["--tours and --interactions", "got tours -1"]),
    (["--tours", "0", "--interactions", "0"], ["nothing to mine"]),
    (["--offset", "-3"], ["--offset must be ≥ 0"]),
    (["--scenes", "100000000"], ["split 'train' has only"]),
    (["--keep-fraction", "0"], ["keep_fraction"]),
])
def test_mine_bad_values_exit_2_before_the_dataset_folder(tmp_path, args, needles):
    out = tmp_path / "ds"
    r, text = invoke("mine", "--out", str(out), *args)
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    for n in needles:
        assert n in text, (n, text)
    assert not out.exists()


def test_mine_config_problems_name_every_field():
    from lime_sim.data.mining import MineConfig
    from lime_sim.data.trajectories import TrajectoryConfig

    with pytest.raises(ValueError, match=r"scenes must be ≥ 1.*width must be 16–4096 px"):
        MineConfig(scenes=0, trajectories=TrajectoryConfig(width=0))
    assert MineConfig(scenes=1).problems() == []


def test_an_empty_dataset_exits_1(tmp_path, monkeypatch):
    import lime_sim.data.mining as M

    monkeypatch.setattr(M, "mine", lambda out, cfg, progress=True: {"pairs": 0, "scenes": 1, "examples_balanced": 0,
                                                      "this_run": {"new_pairs": 0, "seconds": 1.0, "pairs_per_s": 0.0}})
    r, text = invoke("mine", "--out", str(tmp_path / "ds"), "--scenes", "1")
    assert r.exit_code == 1, r.output
    assert "the dataset is empty" in text and "Traceback" not in r.output
