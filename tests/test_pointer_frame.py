"""The pointer frame: the pose head predicts ψ in the start camera turned toward the model's own target pointer."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lime_sim.geometry.se3 import psi, rot_y
from lime_sim.policy.model import LimeModelConfig, build_small_model, rotate_psi_yaw

TINY = {"image_width": 64, "image_height": 32, "patch": 16, "stem_channels": [8, 16], "width": 32, "depth": 1, "heads": 2}
HEAD = {"hidden": 16, "depth": 1, "heads": 2}


def _random_T(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=3)
    from lime_sim.geometry.se3 import rotvec_to_R

    T = np.eye(4)
    T[:3, :3] = rotvec_to_R(a)
    T[:3, 3] = rng.normal(size=3)
    return T


def test_rotate_psi_yaw_is_left_multiplication_by_a_turn_about_the_camera_y_axis():
    rng = np.random.default_rng(3)
    for _ in range(20):
        T = _random_T(rng)
        a = float(rng.uniform(-1.5, 1.5))
        Ry = np.eye(4)
        Ry[:3, :3] = rot_y(a)
        got = rotate_psi_yaw(torch.from_numpy(psi(T)), torch.tensor(a, dtype=torch.float64)).numpy()
        np.testing.assert_allclose(got, psi(Ry @ T), atol=1e-12)
        back = rotate_psi_yaw(torch.from_numpy(got), torch.tensor(-a, dtype=torch.float64)).numpy()
        np.testing.assert_allclose(back, psi(T), atol=1e-12)
    # by hand: a 1 m step straight ahead turned 90° toward +x (the image's right) becomes a step to the right
    fwd = psi(np.eye(4))
    fwd[2] = 1.0
    got = rotate_psi_yaw(torch.from_numpy(fwd), torch.tensor(math.pi / 2, dtype=torch.float64)).numpy()
    np.testing.assert_allclose(got[:3], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(got[3:6], [0.0, 0.0, -1.0], atol=1e-12)  # the camera's x axis now points backward


def test_batched_rotation_turns_each_row_by_its_own_angle():
    rng = np.random.default_rng(4)
    P = torch.from_numpy(np.stack([psi(_random_T(rng)) for _ in range(5)]))
    yaw = torch.tensor([0.0, 0.3, -0.7, 1.2, -2.0], dtype=torch.float64)
    got = rotate_psi_yaw(P, yaw)
    for i in range(5):
        torch.testing.assert_close(got[i], rotate_psi_yaw(P[i], yaw[i]))
    torch.testing.assert_close(got[0], P[0])


def _model(pointer_frame: bool, tan: float = 1.0):
    torch.manual_seed(0)
    m = build_small_model(["go to the mug", "a closer view of the mug"], backbone=TINY, head=HEAD,
                          model={"pointer_frame": pointer_frame, "pointer_frame_tan": tan}, min_count=1)
    torch.nn.init.normal_(m.head.out_proj.weight, std=0.5)  # the zero-initialised output would hide the frame
    return m


def test_pointer_yaw_reads_the_pointer_column_and_vanishes_when_the_target_is_not_in_view():
    m = _model(True, tan=1.2)
    gh, gw = m.backbone.config.grid
    P = gh * gw
    probs = torch.zeros(3, P + 1)
    col = gw - 1  # rightmost column: u = +1
    probs[0, [r * gw + col for r in range(gh)]] = 1.0 / gh
    probs[1, P] = 1.0  # "not in view"
    probs[2, 0] = 0.5  # leftmost patch, half the mass "not in view"
    probs[2, P] = 0.5
    yaw = m.pointer_yaw(probs)
    np.testing.assert_allclose(yaw.numpy(), [math.atan(1.2), 0.0, -0.5 * math.atan(1.2)], atol=1e-6)


def test_predict_rotates_the_head_samples_back_by_the_pointer_yaw():
    m = _model(True)
    m.eval()
    img = np.random.default_rng(0).integers(0, 255, (32, 64, 3), dtype=np.uint8)
    pred = m.predict(img, "go to the mug", 4, torch.Generator().manual_seed(7))
    pre = m.backbone.encode(img, "go to the mug")
    yaw = m.prefix_yaw(pre)
    assert yaw != 0.0 and pred.pointer["frame_yaw"] == pytest.approx(yaw)
    raw = m.sample_head(m.backbone.generate(pre, m.config.max_gain_tokens).cond, 4, torch.Generator().manual_seed(7))
    want = rotate_psi_yaw(torch.from_numpy(raw), torch.tensor(yaw, dtype=torch.float64)).numpy()
    np.testing.assert_allclose(pred.psi, want, atol=1e-6)
    assert np.abs(pred.psi - raw).max() > 1e-4  # the frame really turned the samples


def test_training_targets_live_in_the_pointer_frame():
    """A label turned by the model's own θ̂ gives the pointer-frame model the loss the plain model has on the
    unturned label: the frame is exactly the one inference rotates back from."""
    pf, plain = _model(True), _model(False)
    plain.load_state_dict(pf.state_dict())
    img = np.random.default_rng(1).integers(0, 255, (2, 32, 64, 3), dtype=np.uint8)
    psi0 = np.stack([psi(_random_T(np.random.default_rng(s))) for s in (5, 6)]).astype(np.float32)
    intents, gains = ["go to the mug"] * 2, ["a closer view of the mug"] * 2
    b0 = plain.make_batch(img, intents, gains, psi=psi0)
    with torch.no_grad():
        probs = pf.backbone.forward_train(b0).aux["pointer_logits"].softmax(-1)
        yaw = pf.pointer_yaw(probs)
    assert yaw.abs().min() > 1e-4
    turned = rotate_psi_yaw(torch.from_numpy(psi0).double(), yaw.double()).float().numpy()
    b1 = pf.make_batch(img, intents, gains, psi=turned)
    pf.eval()
    plain.eval()
    l_pf = pf.training_loss(b1, generator=torch.Generator().manual_seed(0))["pose"]
    l_plain = plain.training_loss(b0, generator=torch.Generator().manual_seed(0))["pose"]
    torch.testing.assert_close(l_pf, l_plain, atol=1e-5, rtol=1e-5)
    l_wrong = pf.training_loss(b0, generator=torch.Generator().manual_seed(0))["pose"]
    assert abs(float(l_wrong.detach()) - float(l_plain.detach())) > 1e-4


def test_pointer_frame_needs_a_pointer_and_a_sane_tangent():
    with pytest.raises(ValueError, match="no target pointer"):
        build_small_model(["go to the mug"], backbone={**TINY, "pointer": False}, head={**HEAD, "global_last": False},
                          model={"pointer_frame": True}, min_count=1)
    with pytest.raises(ValueError, match="LimeModelConfig"):
        LimeModelConfig(pointer_frame=True, pointer_frame_tan=0.0)
    assert LimeModelConfig().pointer_frame is False  # old checkpoints load as before


def test_noise_scale_is_the_std_of_the_sampler_start_and_defaults_to_the_checkpoint():
    from lime_sim.policy.flow import FlowHeadConfig, sample

    m = _model(True)
    m.eval()
    img = np.random.default_rng(2).integers(0, 255, (32, 64, 3), dtype=np.uint8)
    pre = m.backbone.encode(img, "go to the mug")
    cond = m.backbone.generate(pre, m.config.max_gain_tokens).cond
    eps = 0.4 * torch.randn(1, 6, 9, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        z = sample(m.head, m.head.condition(cond.float()), 6, eps=eps)[0]
    want = (z * m._std + m._mean).double().numpy()
    got = m.sample_head(cond, 6, torch.Generator().manual_seed(3), noise_scale=0.4)
    np.testing.assert_allclose(got, want, atol=1e-6)
    m.head.config.noise_scale = 0.4  # the checkpoint's own setting is the default
    np.testing.assert_allclose(m.sample_head(cond, 6, torch.Generator().manual_seed(3)), want, atol=1e-6)
    with pytest.raises(ValueError, match="noise_scale"):
        FlowHeadConfig(noise_scale=0.0)


def test_lime_policy_noise_scale_must_be_positive():
    from lime_sim.policy.lime import LimePolicyConfig

    with pytest.raises(ValueError, match="noise_scale"):
        LimePolicyConfig(noise_scale=-1.0)
    assert LimePolicyConfig(noise_scale=0.5).noise_scale == 0.5


def test_policy_sampling_command_sets_the_checkpoint_noise_scale_and_records_why(tmp_path):
    import json as _json

    from typer.testing import CliRunner

    from lime_sim.cli.main import app
    from lime_sim.policy.checkpoint import load_checkpoint, save_checkpoint

    src = save_checkpoint(_model(True), tmp_path / "src", provenance={"data": "none"})
    res = CliRunner().invoke(app, ["policy", "sampling", str(src), "--noise-scale", "0.3", "--why", "val set, 1 run",
                                   "--out", str(tmp_path / "dst")])
    assert res.exit_code == 0, res.output
    m = load_checkpoint(tmp_path / "dst")
    assert m.head.config.noise_scale == 0.3
    prov = _json.loads((tmp_path / "dst" / "config.json").read_text())["provenance"]
    assert prov["sampling_changes"] == [{"noise_scale": [1.0, 0.3], "why": "val set, 1 run"}]
    assert load_checkpoint(src).head.config.noise_scale == 1.0  # the source is untouched
    bad = CliRunner().invoke(app, ["policy", "sampling", str(src), "--noise-scale", "0", "--why", "x"])
    assert bad.exit_code == 2 and "noise_scale" in bad.output
