"""Weight-space interpolation of two checkpoints (``lime-sim policy interpolate``, WiSE-FT)."""

from __future__ import annotations

import json

import pytest
from safetensors.torch import load_file
from tiny_checkpoints import make_tiny_checkpoint
from typer.testing import CliRunner

from lime_sim.cli.main import app
from lime_sim.policy.checkpoint import CheckpointError, interpolate_checkpoints, load_checkpoint, read_config


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("interp")
    return str(make_tiny_checkpoint(d / "a", steps=3, seed=0)), str(make_tiny_checkpoint(d / "b", steps=3, seed=1)), d


def test_interpolation_mixes_every_tensor_and_records_both_parents(pair, tmp_path):
    a, b, _ = pair
    wa, wb = load_file(f"{a}/model.safetensors"), load_file(f"{b}/model.safetensors")
    assert any(not (wa[k] == wb[k]).all() for k in wa)  # two different parents
    for alpha in (0.0, 0.25, 1.0):
        out = interpolate_checkpoints(a, b, alpha, tmp_path / f"m{alpha}")
        w = load_file(f"{out}/model.safetensors")
        assert set(w) == set(wa)
        for k in wa:
            want = (wa[k].double() * (1 - alpha) + wb[k].double() * alpha).to(wa[k].dtype)
            assert (w[k] == want).all(), k
        cfg = read_config(out)
        it = cfg["provenance"]["interpolation"]
        assert it["alpha"] == alpha and it["a_sha256"] == read_config(a)["weights_sha256"]
        assert it["b_sha256"] == read_config(b)["weights_sha256"]
        assert cfg["architecture"] == read_config(a)["architecture"]
        load_checkpoint(out)  # loads as any checkpoint (its recorded hash matches)
    assert (load_file(f"{tmp_path}/m0.0/model.safetensors")["head.out_proj.weight"] == wa["head.out_proj.weight"]).all()


def test_interpolation_refuses_bad_alpha_and_other_architectures(pair, tmp_path):
    a, b, d = pair
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(CheckpointError, match="alpha"):
            interpolate_checkpoints(a, b, bad, tmp_path / "x")
    old = str(make_tiny_checkpoint(d / "old", steps=1, subwords=False))  # another tokenizer: another architecture
    with pytest.raises(CheckpointError, match="architecture"):
        interpolate_checkpoints(a, old, 0.5, tmp_path / "y")


def test_cli_interpolate_writes_a_new_folder_and_refuses_a_used_one(pair, tmp_path):
    a, b, _ = pair
    r = CliRunner().invoke(app, ["policy", "interpolate", a, b, "--alpha", "0.5", "--out", str(tmp_path / "m")])
    assert r.exit_code == 0, r.output
    assert "weights sha256" in r.output
    assert json.loads((tmp_path / "m" / "config.json").read_text())["provenance"]["interpolation"]["alpha"] == 0.5
    again = CliRunner().invoke(app, ["policy", "interpolate", a, b, "--alpha", "0.5", "--out", str(tmp_path / "m")])
    assert again.exit_code != 0 and "not empty" in again.output
    bad = CliRunner().invoke(app, ["policy", "interpolate", a, str(tmp_path / "nowhere"), "--alpha", "0.5",
                                   "--out", str(tmp_path / "n")])
    assert bad.exit_code != 0 and "nowhere" in bad.output
