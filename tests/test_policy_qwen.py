"""The optional qwen3-vl backbone on a tiny randomly initialised Qwen3-VL built here (no download)."""

import json

import numpy as np
import pytest
import torch

transformers = pytest.importorskip("transformers", reason="qwen3-vl backbone needs the [qwen] extra (transformers)")
if not hasattr(transformers, "Qwen3VLForConditionalGeneration"):
    pytest.skip(f"transformers {transformers.__version__} has no Qwen3-VL classes", allow_module_level=True)

from lime_sim.policy.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from lime_sim.policy.model import build_qwen_model  # noqa: E402

SPECIALS = ["<|endoftext|>", "<|im_start|>", "<|im_end|>", "<|vision_start|>", "<|vision_end|>", "<|image_pad|>", "<|video_pad|>"]
WORDS = ["user", "assistant", "look", "under", "the", "table", "go", "to", "sofa", "space", "with", "chair", "legs", "red", "lamp", "shelf"]
TINY_HEAD = {"hidden": 32, "depth": 2, "heads": 4, "time_dim": 32}
BACKBONE = {"image_width": 64, "image_height": 64}


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    from tokenizers import Tokenizer, models, pre_tokenizers

    vocab = {w: i for i, w in enumerate(SPECIALS + WORDS)}
    tk = Tokenizer(models.WordLevel(vocab, unk_token="<|endoftext|>"))
    tk.pre_tokenizer = pre_tokenizers.WhitespaceSplit()
    tok = transformers.PreTrainedTokenizerFast(
        tokenizer_object=tk, eos_token="<|im_end|>", pad_token="<|endoftext|>", additional_special_tokens=SPECIALS
    )
    cfg = transformers.Qwen3VLConfig(
        text_config={
            "vocab_size": len(vocab),
            "hidden_size": 64,
            "intermediate_size": 128,
            "num_hidden_layers": 2,
            "num_attention_heads": 4,
            "num_key_value_heads": 2,
            "head_dim": 16,
            "rope_parameters": {"rope_type": "default", "rope_theta": 10000.0, "mrope_section": [2, 3, 3], "mrope_interleaved": True},
        },
        vision_config={
            "depth": 2,
            "hidden_size": 32,
            "intermediate_size": 64,
            "num_heads": 2,
            "out_hidden_size": 64,
            "patch_size": 16,
            "spatial_merge_size": 2,
            "temporal_patch_size": 2,
            "num_position_embeddings": 16,
            "deepstack_visual_indexes": [0],
        },
        image_token_id=vocab["<|image_pad|>"],
        video_token_id=vocab["<|video_pad|>"],
        vision_start_token_id=vocab["<|vision_start|>"],
        vision_end_token_id=vocab["<|vision_end|>"],
    )
    torch.manual_seed(0)
    vlm = transformers.Qwen3VLForConditionalGeneration(cfg)
    with torch.no_grad():  # an untrained LM may emit <|im_end|> at once; keep it from doing so here
        vlm.lm_head.weight[vocab["<|im_end|>"]].zero_()
    d = tmp_path_factory.mktemp("tiny-qwen3-vl")
    vlm.save_pretrained(d)
    tok.save_pretrained(d)
    return d


def batch_inputs(n=2):
    rng = np.random.default_rng(0)
    imgs = rng.integers(0, 256, size=(n, 48, 80, 3), dtype=np.uint8)
    return imgs, ["look under the table", "go to the sofa"][:n], ["space under the table", "sofa"][:n]


def test_forward_generation_head_and_one_step(model_dir):
    torch.manual_seed(0)
    model = build_qwen_model(str(model_dir), backbone=BACKBONE, head=TINY_HEAD)
    bb = model.backbone
    assert not any(p.requires_grad for p in bb.vlm.model.visual.parameters())  # frozen vision encoder
    imgs, intents, gains = batch_inputs()
    batch = model.make_batch(imgs, intents, gains, psi=np.tile([0.1, 0, 0.5, 1, 0, 0, 0, 1, 0], (2, 1)))
    out = bb.forward_train(batch)
    assert out.cond.shape[:2] == batch["input_ids"].shape and out.cond.shape[-1] == 64
    assert out.gain_logits.shape[-1] == len(SPECIALS) + len(WORDS)

    model.eval()
    with torch.no_grad():
        prefix = bb.encode(imgs[0], intents[0])
        g = bb.generate(prefix, max_new_tokens=4)
    assert len(g.ids) == 4 and g.cond.shape == (1, prefix.hidden.shape[1] + 4, 64)
    # the cached decoding's hidden states equal one full forward over prompt + generated tokens
    with torch.no_grad():
        tf = bb.forward_train(bb.prepare_batch(imgs[:1], intents[:1], [bb.tokenizer.decode(g.ids)]))
    torch.testing.assert_close(g.cond[0], tf.cond[0], atol=1e-4, rtol=1e-4)
    pred = model.predict(imgs[0], intents[0], 5, torch.Generator().manual_seed(0), max_gain_tokens=4)
    assert pred.psi.shape == (5, 9) and np.isfinite(pred.psi).all() and len(pred.gain_ids) == 4

    model.train()
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=1e-3)
    before = model.training_loss(batch, generator=torch.Generator().manual_seed(0))
    opt.zero_grad()
    before["total"].backward()
    opt.step()
    after = model.training_loss(batch, generator=torch.Generator().manual_seed(0))
    assert float(after["total"].detach()) < float(before["total"].detach())


def test_checkpoint_stores_only_trained_tensors_and_round_trips(model_dir, tmp_path):
    torch.manual_seed(0)
    model = build_qwen_model(str(model_dir), backbone={**BACKBONE, "lora_rank": 4}, head=TINY_HEAD).eval()
    lm_trainable = [n for n, p in model.backbone.named_parameters() if p.requires_grad]
    assert lm_trainable and all("lora_" in n for n in lm_trainable)
    d = save_checkpoint(model, tmp_path / "ck", provenance={"data": "none"})
    from safetensors import safe_open

    with safe_open(str(d / "model.safetensors"), "pt") as f:
        keys = list(f.keys())
    assert not any("visual" in k for k in keys) and any("lora_" in k for k in keys) and any(k.startswith("head.") for k in keys)
    loaded = load_checkpoint(d)
    imgs, intents, _ = batch_inputs(1)
    a = model.predict(imgs[0], intents[0], 3, torch.Generator().manual_seed(1), max_gain_tokens=3)
    b = loaded.predict(imgs[0], intents[0], 3, torch.Generator().manual_seed(1), max_gain_tokens=3)
    assert a.gain_ids == b.gain_ids
    np.testing.assert_allclose(a.psi, b.psi, atol=1e-6)


# ------------------------------------------------------------------ training through the CLI, robot adaptation
@pytest.fixture(scope="module")
def mined(tmp_path_factory):
    from lime_sim.data.mining import MineConfig, mine
    from lime_sim.data.trajectories import TrajectoryConfig

    root = tmp_path_factory.mktemp("qwen-data")
    kw = {"scenes": 1, "pairs_per_tour": 8, "pairs_per_interaction": 4}
    mine(root / "ego", MineConfig(split="train", trajectories=TrajectoryConfig(interactions=2, tour_max_frames=12), **kw),
         progress=False)
    hand = TrajectoryConfig.for_camera("hand", interactions=2, tour_max_frames=12)
    mine(root / "hand", MineConfig(split="train", offset=1, trajectories=hand, **kw), progress=False)
    return root


def _cli(*args):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    r = CliRunner().invoke(app, list(args))
    return r.exit_code, r.output + (r.stderr if r.stderr_bytes is not None else "")


def test_hand_camera_data_is_mined_at_robot_heights_with_the_hand_focal(mined):
    from lime_sim.data.dataset import LimeDataset

    recs, _ = LimeDataset(mined / "hand").load()
    assert recs
    fx = {round(r["intrinsics"]["fx"], 3) for r in recs}
    assert fx == {round(300.0 * 192 / 640, 3)}  # the hand camera's f = 300 px at 640 wide, at the mined 192 px
    ego, _ = LimeDataset(mined / "ego").load()
    assert len({round(r["intrinsics"]["fx"], 3) for r in ego}) > 1  # egocentric focal lengths vary
    meta = json.loads((mined / "hand" / "dataset.json").read_text())
    assert meta["config"]["trajectories"]["camera"] == "hand"


def test_train_cli_qwen_then_lora_robot_adaptation(model_dir, mined, tmp_path):
    from safetensors import safe_open

    # stage 1: the full-size path on egocentric data (language model fine-tuned, vision frozen)
    code, out = _cli("train", "--backbone", "qwen3-vl", "--model-path", str(model_dir), "--data", str(mined / "ego"),
                     "--out", str(tmp_path / "q1"), "--steps", "2", "--batch-size", "2", "--no-eval", "--device", "cpu",
                     "--threads", "1")
    assert code == 0, out
    q1 = load_checkpoint(tmp_path / "q1")
    assert q1.backbone.name == "qwen3-vl" and q1.backbone.config.lora_rank == 0
    # stage 2: the paper's robot adaptation — LoRA (64, 128, 0) on the backbone, the head fine-tuned, hand-camera data
    code, out = _cli("train", "--init-from", str(tmp_path / "q1"), "--lora", "64", "--data", str(mined / "hand"),
                     "--out", str(tmp_path / "q2"), "--steps", "2", "--batch-size", "2", "--no-eval", "--threads", "1")
    assert code == 0, out
    q2 = load_checkpoint(tmp_path / "q2")
    c = q2.backbone.config
    assert (c.lora_rank, c.lora_alpha, c.lora_dropout, c.lm_finetuned) == (64, 128, 0.0, True)
    trainable = [n for n, p in q2.named_parameters() if p.requires_grad]
    assert any(n.startswith("head.") for n in trainable)
    assert all(n.startswith("head.") or "lora_" in n for n in trainable)
    with safe_open(str(tmp_path / "q2" / "model.safetensors"), "pt") as f:
        keys = list(f.keys())
    # the adapters, the head and the stage-1 language model (the frozen LoRA base), never the vision encoder
    assert any("lora_" in k for k in keys) and any("base_layer" in k for k in keys) and not any("visual" in k for k in keys)
    # the stage-1 weights are the base under the adapters: a zero-initialised LoRA B means the same LM output
    n1 = dict(q1.backbone.named_parameters())
    n2 = dict(q2.backbone.named_parameters())
    k1 = next(k for k in n1 if k.endswith("layers.0.mlp.up_proj.weight"))
    k2 = next(k for k in n2 if k.endswith("layers.0.mlp.up_proj.weight"))
    torch.testing.assert_close(n1[k1], n2[k2])
    imgs, intents, _ = batch_inputs(1)
    p = q2.predict(imgs[0], intents[0], 3, torch.Generator().manual_seed(0), max_gain_tokens=3)
    assert p.psi.shape == (3, 9) and np.isfinite(p.psi).all()


def test_train_cli_qwen_bad_input_is_named(model_dir, tmp_path):
    code, out = _cli("train", "--backbone", "qwen3-vl", "--data", "x", "--out", str(tmp_path / "a"), "--steps", "1")
    assert code == 2 and "--model-path" in out
    code, out = _cli("train", "--backbone", "qwen3-vl", "--model-path", str(tmp_path), "--data", "x",
                     "--out", str(tmp_path / "b"), "--steps", "1")
    assert code == 2 and "config.json" in out
    code, out = _cli("train", "--backbone", "tiny", "--data", "x", "--out", str(tmp_path / "c"), "--steps", "1")
    assert code == 2 and "small or qwen3-vl" in out


def test_device_plumbing_on_cpu(model_dir):
    from lime_sim.train.loop import _device

    assert _device("cpu") == "cpu"
    assert _device("auto") == ("cuda" if torch.cuda.is_available() else "cpu")
    model = build_qwen_model(str(model_dir), backbone=BACKBONE, head=TINY_HEAD).eval()
    model.to(_device("auto"))
    imgs, intents, _ = batch_inputs(1)
    a = model.predict(imgs[0], intents[0], 2, torch.Generator().manual_seed(5), max_gain_tokens=2)
    # the ε of the flow head comes from the CPU generator whatever the device: same seed, same samples
    b = model.predict(imgs[0], intents[0], 2, torch.Generator().manual_seed(5), max_gain_tokens=2)
    np.testing.assert_array_equal(a.psi, b.psi)
