"""The LIME model with the small backbone: shapes, losses, overfitting, checkpoints, bad input."""

import json
import warnings

import numpy as np
import pytest
import torch

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose, geodesic_angle, make_T, psi, rot_x, rot_y
from lime_sim.observation import Observation
from lime_sim.policy import LimePolicy, LimePolicyConfig, MissingCheckpointError, make_policy
from lime_sim.policy.backbones.small import images_to_tensor
from lime_sim.policy.checkpoint import CheckpointError, load_checkpoint, read_config, save_checkpoint
from lime_sim.policy.model import Normalization, build_small_model
from lime_sim.policy.tokenizer import WordTokenizer

TINY_BACKBONE = {
    "image_width": 64,
    "image_height": 32,
    "patch": 16,
    "stem_channels": [8, 16],
    "width": 64,
    "depth": 2,
    "heads": 4,
    "max_intent_tokens": 12,
    "max_gain_tokens": 24,
}
TINY_HEAD = {"hidden": 64, "depth": 2, "heads": 4, "time_dim": 64}

INTENTS = ["look under the table", "go to the sofa", "find the red lamp", "look at the plant from behind"]
GAINS = [
    "the space under the table with the chair legs",
    "the sofa up close, filling the view",
    "the red lamp on the shelf to the left",
    "the back side of the plant and its pot",
]
TARGETS = np.stack(
    [
        make_T(rot_x(np.deg2rad(-25)), [0.0, 0.4, 0.6]),
        make_T(np.eye(3), [0.0, 0.0, 1.8]),
        make_T(rot_y(np.deg2rad(-60)), [-0.3, 0.0, 0.2]),
        make_T(rot_y(np.deg2rad(150)), [1.2, 0.0, 1.5]),
    ]
)


def images(n: int, H: int = 90, W: int = 160) -> np.ndarray:
    """Distinct synthetic frames: one colour block at a different place per image."""
    out = np.full((n, H, W, 3), 40, np.uint8)
    for i in range(n):
        x0 = (i * W) // n
        out[i, :, x0 : x0 + W // n] = [(70 * i) % 256, 200 - 40 * i, 60 + 50 * i]
    return out


def tiny_model(**model_kw):
    torch.manual_seed(0)
    return build_small_model(INTENTS + GAINS, backbone=TINY_BACKBONE, head=TINY_HEAD, model=model_kw)


def observation(rgb: np.ndarray) -> Observation:
    H, W = rgb.shape[:2]
    return Observation(
        rgb=rgb,
        depth=np.full((H, W), 2.0, np.float32),
        seg=np.zeros((H, W), np.int32),
        intrinsics=Intrinsics.from_focal(W, H, 0.47 * W),
        T_world_cam=camera_pose([0.0, 0.0, 1.5], 0.0),
    )


@pytest.fixture(scope="module")
def trained():
    """A tiny model overfit on four examples (shared by several tests)."""
    model = tiny_model(noise_draws=8)
    model.set_normalization(Normalization.fit(psi(TARGETS)))
    batch = model.make_batch(images(4), INTENTS, GAINS, T_cam_target=TARGETS)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
    g = torch.Generator().manual_seed(0)
    model.train()
    losses = []
    for _ in range(300):
        out = model.training_loss(batch, generator=g)
        opt.zero_grad()
        out["total"].backward()
        opt.step()
        losses.append({k: float(v.detach()) for k, v in out.items()})
    model.eval()
    return model, losses


# ------------------------------------------------------------------------------------------ pieces
def test_tokenizer_roundtrip_unknown_words_and_serialisation():
    tok = WordTokenizer.build(["Look under the table.", "go to the sofa"])
    ids = tok.encode("look under the zebra.")
    assert ids[-2] == WordTokenizer.UNK and tok.decode(ids) == "look under the <unk>."
    assert tok.normalize("Look UNDER the table.") == "look under the table."
    assert WordTokenizer.from_dict(json.loads(json.dumps(tok.to_dict()))).itos == tok.itos
    assert tok.decode([*tok.encode("go to"), WordTokenizer.EOS, *tok.encode("sofa")]) == "go to"


def test_images_are_resized_and_bad_ones_rejected():
    x = images_to_tensor(images(2, 360, 640), 64, 32)
    assert x.shape == (2, 3, 32, 64) and x.dtype == torch.float32 and x.min() >= 0 and x.max() <= 1
    with pytest.raises(ValueError, match="uint8"):
        images_to_tensor(images(1).astype(np.float64), 64, 32)
    with pytest.raises(ValueError, match="RGB"):
        images_to_tensor(np.zeros((2, 32, 64, 4), np.uint8), 64, 32)


def test_training_loss_terms_and_detached_pose_loss():
    model = tiny_model()
    batch = model.make_batch(images(2), INTENTS[:2], GAINS[:2], T_cam_target=TARGETS[:2])
    assert batch["images"].shape == (2, 3, 32, 64) and batch["psi"].shape == (2, 9)
    assert batch["intent_ids"].dtype == torch.long and batch["gain_ids"][0, -1] in (0, WordTokenizer.EOS)
    out = model.training_loss(batch)
    assert set(out) == {"gain", "pose", "total"}
    torch.testing.assert_close(out["total"], out["gain"] + out["pose"])
    assert out["gain"] > 1.0  # near log(vocab) untrained
    out["pose"].backward()
    assert all(p.grad is None or torch.all(p.grad == 0) for p in model.backbone.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.head.parameters())
    model.zero_grad()
    model.training_loss(batch)["gain"].backward()
    assert all(p.grad is None or torch.all(p.grad == 0) for p in model.head.parameters())


def test_padding_in_a_batch_does_not_change_an_examples_loss():
    model = tiny_model(hidden_noise=0.0)
    model.eval()  # no hidden-state noise; same generator draws for the same example
    one = model.make_batch(images(2)[:1], INTENTS[:1], GAINS[:1], T_cam_target=TARGETS[:1])
    two = model.make_batch(images(2)[[0, 0]], [INTENTS[0], INTENTS[3]], [GAINS[0], GAINS[1]], T_cam_target=TARGETS[:2])
    out1 = model.backbone.forward_train(one)
    out2 = model.backbone.forward_train(two)
    n = int(out1.cond_mask[0].sum())
    torch.testing.assert_close(out2.cond[0][out2.cond_mask[0]][:n], out1.cond[0][out1.cond_mask[0]], atol=1e-5, rtol=1e-4)


def test_generation_with_cache_matches_the_teacher_forced_pass(trained):
    """H_{x,g} from cached greedy decoding equals a full forward over the decoded gain (no second pass needed)."""
    model, _ = trained
    with torch.no_grad():
        pre = model.backbone.encode(images(4)[1], INTENTS[1])
        g = model.backbone.generate(pre)
        batch = model.backbone.prepare_batch(images(4)[1:2], INTENTS[1:2], [g.text])
        full = model.backbone.forward_train(batch)
    torch.testing.assert_close(g.cond[0], full.cond[0], atol=1e-4, rtol=1e-4)


def test_without_gain_ablation():
    model = tiny_model(use_gain=False)
    batch = model.make_batch(images(2), INTENTS[:2], GAINS[:2], T_cam_target=TARGETS[:2])
    assert "gain_ids" not in batch
    out = model.training_loss(batch)
    assert float(out["gain"]) == 0.0 and out["pose"] > 0
    pred = model.predict(images(1)[0], INTENTS[0], 3, torch.Generator().manual_seed(0))
    assert pred.gain_text is None and pred.psi.shape == (3, 9)


# ----------------------------------------------------------------------------------------- overfit
def test_overfit_reaches_low_pose_error_and_reproduces_the_gain_text(trained):
    model, losses = trained
    assert losses[-1]["gain"] < 0.05, losses[-1]
    tok = model.backbone.tokenizer
    policy = LimePolicy(model)
    for i in range(4):
        p = policy.propose(observation(images(4)[i]), INTENTS[i], 5, np.random.default_rng(i))
        assert p.gain_text == tok.normalize(GAINS[i])
        dt = np.linalg.norm(p.T_cam_target[:, :3, 3] - TARGETS[i][:3, 3], axis=1)
        dr = [np.rad2deg(geodesic_angle(T[:3, :3], TARGETS[i][:3, :3])) for T in p.T_cam_target]
        assert np.median(dt) < 0.05, (i, dt)
        assert np.median(dr) < 3.0, (i, dr)


# ------------------------------------------------------------------------------------- checkpoints
def test_checkpoint_roundtrip_gives_identical_outputs(trained, tmp_path):
    model, _ = trained
    d = save_checkpoint(model, tmp_path / "ck", provenance={"data": "unit-test", "steps": 300})
    meta = read_config(d)
    assert meta["provenance"]["steps"] == 300 and "commit" in meta["provenance"]
    assert meta["normalization"]["mean"] == model.normalization.mean
    assert not list(d.glob("*.pt")) and not list(d.glob("*.pkl"))
    loaded = load_checkpoint(d)
    obs = observation(images(4)[2])
    a = LimePolicy(model).propose(obs, INTENTS[2], 5, np.random.default_rng(7))
    b = make_policy("lime", checkpoint=str(d)).propose(obs, INTENTS[2], 5, np.random.default_rng(7))
    assert a.gain_text == b.gain_text
    np.testing.assert_array_equal(a.T_cam_target, b.T_cam_target)
    for k, v in model.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[k], v, atol=0, rtol=0)


def test_corrupted_checkpoints_give_clear_errors(trained, tmp_path):
    model, _ = trained
    d = save_checkpoint(model, tmp_path / "ck")
    w = d / "model.safetensors"
    raw = bytearray(w.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    w.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="corrupted"):
        load_checkpoint(d)
    # without the recorded hash, the safetensors reader itself must fail cleanly
    meta = json.loads((d / "config.json").read_text())
    meta.pop("weights_sha256")
    (d / "config.json").write_text(json.dumps(meta))
    w.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_checkpoint(d)
    (d / "config.json").write_text("{ truncated")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        load_checkpoint(d)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nowhere")


def test_mismatched_checkpoint_names_what_differs(trained, tmp_path):
    from safetensors.torch import load_file, save_file

    model, _ = trained
    d = save_checkpoint(model, tmp_path / "ck")
    meta = json.loads((d / "config.json").read_text())
    meta["architecture"]["head"]["hidden"] = 32  # the JSON now describes a narrower head
    (d / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(d)
    assert "head.in_proj.weight" in str(e.value) and "expected [32, 9]" in str(e.value)

    d2 = save_checkpoint(model, tmp_path / "ck2")
    state = load_file(str(d2 / "model.safetensors"))
    state.pop("head.out_proj.bias")
    state["extra.weight"] = torch.zeros(2)
    save_file(state, str(d2 / "model.safetensors"))
    meta = json.loads((d2 / "config.json").read_text())
    meta.pop("weights_sha256")
    (d2 / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(d2)
    msg = str(e.value)
    assert "missing tensor 'head.out_proj.bias'" in msg and "unexpected tensor 'extra.weight'" in msg


def test_lime_without_checkpoint_fails_with_training_instructions(monkeypatch, tmp_path):
    import lime_sim.policy.lime as lime_mod

    monkeypatch.setattr(lime_mod, "DEFAULT_CHECKPOINT", tmp_path / "lime-small")  # as if none shipped
    with pytest.raises(MissingCheckpointError, match=r"lime-sim mine.*lime-sim train"):
        make_policy("lime")


# ------------------------------------------------------------------------------------- bad inputs
def test_lime_bad_inputs(trained):
    model, _ = trained
    policy = LimePolicy(model)
    rng = np.random.default_rng(0)
    obs = observation(images(1, 180, 320)[0])  # another size: resized
    assert policy.propose(obs, "go to the sofa", 2, rng).T_cam_target.shape == (2, 4, 4)
    with pytest.raises(ValueError, match="empty"):
        policy.propose(obs, "   ", 2, rng)
    with pytest.raises(ValueError, match="n_samples"):
        policy.propose(obs, "go", 0, rng)
    with pytest.warns(UserWarning, match="truncated"):
        policy.propose(obs, " ".join(["sofa"] * 40), 2, rng)
    obs.rgb = obs.rgb.astype(np.float32)  # mutated after construction
    with pytest.raises(ValueError, match="uint8"):
        policy.propose(obs, "go", 2, rng)


def test_non_finite_output_raises_before_returning():
    model = tiny_model()
    with torch.no_grad():
        model.head.out_proj.bias.fill_(float("nan"))
    with warnings.catch_warnings(), pytest.raises(ValueError, match="non-finite"):
        LimePolicy(model, LimePolicyConfig(max_gain_tokens=3)).propose(
            observation(images(1)[0]), "go", 2, np.random.default_rng(0)
        )
