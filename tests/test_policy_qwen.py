"""The optional qwen3-vl backbone on a tiny randomly initialised Qwen3-VL built here (no download)."""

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
