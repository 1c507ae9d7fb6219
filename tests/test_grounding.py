"""Grounded LIME: per-intent targets from mining, the pointer's training targets and losses, FiLM, legacy configs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lime_sim.data.labellers.privileged import grid_dense, grid_fractions
from lime_sim.policy.backbones.small import SmallBackbone, SmallBackboneConfig
from lime_sim.policy.model import build_small_model, grounding_losses
from lime_sim.policy.tokenizer import WordTokenizer
from lime_sim.train.data import Examples

TINY = {"image_width": 64, "image_height": 32, "patch": 16, "stem_channels": [8, 16], "width": 32, "depth": 1,
        "heads": 2, "max_intent_tokens": 12, "max_gain_tokens": 16}


def test_grid_fractions_hand_computed():
    m = np.zeros((18, 32), bool)  # 9 × 16 grid → 2 × 2 pixel cells
    m[0:2, 0:2] = True  # cell 0 full
    m[2, 2] = True  # cell (1, 1) = 17: one pixel of four
    g = grid_fractions(m)
    assert g == [[0, 1.0], [17, 0.25]]
    d = grid_dense(g)
    assert d.shape == (9, 16) and d[0, 0] == 1.0 and d[1, 1] == 0.25 and d.sum() == 1.25


def _examples(metas: list[list[dict]]) -> Examples:
    recs = [{"intent_meta": m, "label": {"intentions": [], "caption_short": "x"}, "heldout_intentions": []} for m in metas]
    n = len(recs)
    return Examples(np.zeros((n, 2, 2, 3), np.uint8), np.arange(n), np.arange(n), ["navigate"] * n, recs,
                    np.zeros((n, 9), np.float32))


def test_grounding_targets_visible_absent_and_none():
    vis = {"kind": "navigate", "anchor": "the red mug", "caption": "the red mug up close, on the left",
           "target": {"id": 5, "c_start": [-1.0, 0.0, 1.0], "px_frac": 0.01, "visible": True,
                      "grid": [[0, 1.0], [17, 0.25]]}}
    hidden = {"kind": "navigate", "anchor": "the sofa", "caption": "the sofa up close",
              "target": {"id": 6, "c_start": [0.0, 0.0, -3.0], "px_frac": 0.0, "visible": False, "grid": []}}
    room = {"kind": "navigate", "anchor": "the kitchen", "caption": "the kitchen comes into view", "target": None}
    ex = _examples([[vis], [hidden], [room]])
    g = ex.grounding([(0, "the red mug"), (1, "the sofa"), (2, "the kitchen")], (9, 16))
    P = 144
    assert g["ptr_target"].shape == (3, P + 1)
    np.testing.assert_allclose(g["ptr_target"][0, 0], 1.0 / 1.25, rtol=1e-6)
    np.testing.assert_allclose(g["ptr_target"][0, 17], 0.25 / 1.25, rtol=1e-6)
    assert g["ptr_target"][0, P] == 0 and g["ptr_target"][1, P] == 1 and g["ptr_target"][1, :P].sum() == 0
    assert list(g["ptr_mask"]) == [1, 1, 0]
    # bearing of (-1, 0, 1): −45° → sin −0.707, cos 0.707; behind (0, 0, −3): cos −1, log 3
    np.testing.assert_allclose(g["dir_target"][0, :2], [-np.sqrt(0.5), np.sqrt(0.5)], atol=1e-6)
    np.testing.assert_allclose(g["dir_target"][1, [1, 3]], [-1.0, np.log(3.0)], atol=1e-6)
    assert ex.meta(0, "the red mug")["caption"].endswith("on the left") and ex.meta(0, "nothing") is None
    # a coarser model grid keeps the mass where it was
    g2 = ex.grounding([(0, "the red mug")], (3, 4))
    assert g2["ptr_target"].shape == (1, 13) and abs(g2["ptr_target"][0].sum() - 1) < 1e-5 and g2["ptr_target"][0, 0] > 0.5


def test_pointer_min_frac_teaches_small_targets_the_labeller_calls_not_visible():
    small = {"kind": "navigate", "anchor": "the red mug", "caption": "the red mug up close",
             "target": {"id": 5, "c_start": [1.0, 0.0, 2.0], "px_frac": 0.001, "visible": False, "grid": [[40, 0.3]]}}
    tiny = {"kind": "navigate", "anchor": "the cup", "caption": "the cup up close",
            "target": {"id": 7, "c_start": [0.0, 0.0, 2.0], "px_frac": 0.0001, "visible": False, "grid": [[41, 0.03]]}}
    ex = _examples([[small], [tiny]])
    for r, m in zip(ex.records, (small, tiny), strict=True):  # the first phrasing names the target
        r["label"]["intentions"] = [{"kind": "navigate", "anchor": m["anchor"], "text": f"go to {m['anchor']}"}]
    items = [(0, "the red mug"), (1, "the cup")]
    P = 144
    g = ex.grounding(items, (9, 16))  # the labeller's rule: both "not in view"
    assert list(g["ptr_target"][:, P]) == [1.0, 1.0]
    assert list(ex.target_bearings()) == [0.0, 0.0]
    ex.pointer_min_frac = 0.0004
    g = ex.grounding(items, (9, 16))  # 0.1 % ≥ 0.04 %: pointed at, all its mass on its one cell; 0.01 % stays absent
    assert g["ptr_target"][0, 40] == 1.0 and g["ptr_target"][0, P] == 0.0 and g["ptr_target"][1, P] == 1.0
    np.testing.assert_allclose(ex.target_bearings(), [np.arctan2(1.0, 2.0), 0.0])


def test_pointer_min_frac_is_checked():
    from lime_sim.train.loop import TrainConfig

    for bad in (0.0, 1.0, -0.1):
        with pytest.raises(ValueError, match="pointer_min_frac"):
            TrainConfig(data="d", out="o", steps=1, pointer_min_frac=bad)


def test_grounding_losses_prefer_the_right_patch_and_skip_masked_rows():
    tgt = torch.zeros(2, 5)
    tgt[0, 1] = 1.0
    tgt[1, 4] = 1.0
    batch = {"ptr_target": tgt, "ptr_mask": torch.tensor([1.0, 0.0]), "dir_target": torch.zeros(2, 4),
             "dir_mask": torch.tensor([1.0, 0.0])}
    good = torch.full((2, 5), -5.0)
    good[0, 1] = 5.0
    bad = torch.full((2, 5), -5.0)
    bad[0, 3] = 5.0
    lg, dg = grounding_losses({"pointer_logits": good, "target_dir": torch.zeros(2, 4)}, batch)
    lb, _ = grounding_losses({"pointer_logits": bad, "target_dir": torch.zeros(2, 4)}, batch)
    assert lg < 0.01 < 5 < lb and dg == 0
    # row 1 is masked: changing its logits or direction changes nothing
    bad2 = good.clone()
    bad2[1] = torch.tensor([9.0, -9, -9, -9, -9])
    d2 = torch.zeros(2, 4)
    d2[1] = 7.0
    lg2, dg2 = grounding_losses({"pointer_logits": bad2, "target_dir": d2}, batch)
    assert torch.isclose(lg, lg2) and dg2 == 0
    with pytest.raises(ValueError, match="ptr_target"):
        grounding_losses({"pointer_logits": torch.zeros(2, 4), "target_dir": torch.zeros(2, 4)}, batch)


def test_film_makes_patch_tokens_depend_on_the_intent():
    tok = WordTokenizer.build(["go to the red mug", "go to the blue sofa"])
    bb = SmallBackbone(SmallBackboneConfig(**TINY), tok)
    img = torch.rand(1, 3, 32, 64)
    a, b = (torch.tensor([tok.encode(s)]) for s in ("go to the red mug", "go to the blue sofa"))
    assert torch.allclose(bb.patch_tokens(img, a), bb.patch_tokens(img, b))  # zero-initialised FiLM: identity
    torch.nn.init.normal_(bb.film.weight, std=0.5)
    assert not torch.allclose(bb.patch_tokens(img, a), bb.patch_tokens(img, b))
    with pytest.raises(ValueError, match="intent ids"):
        bb.patch_tokens(img)


def test_pointer_token_is_the_same_in_training_and_inference():
    model = build_small_model(["go to the red mug", "the red mug up close"], backbone=TINY,
                              head={"hidden": 32, "depth": 1, "heads": 2, "time_dim": 32})
    model.eval()
    img = (np.random.default_rng(0).random((32, 64, 3)) * 255).astype(np.uint8)
    batch = model.backbone.prepare_batch(img[None], ["go to the red mug"], ["the red mug up close"])
    out = model.backbone.forward_train(batch)
    pre = model.backbone.encode(img, "go to the red mug")
    g = model.backbone.generate(pre, 4)
    assert out.aux["pointer_logits"].shape == (1, 8 + 1)
    torch.testing.assert_close(out.cond[0, -1], g.cond[0, -1], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(pre.pointer_probs, out.aux["pointer_logits"].softmax(-1), atol=1e-5, rtol=1e-4)


def test_configs_saved_before_v3_rebuild_the_old_architecture():
    d = {"type": "small", "config": {"image_width": 160, "image_height": 96, "patch": 16, "stem_channels": [32, 64, 128],
                                     "width": 32, "depth": 1, "heads": 2, "mlp_ratio": 3.0, "max_intent_tokens": 8,
                                     "max_gain_tokens": 8},
         "tokenizer": WordTokenizer.build(["a b"]).to_dict()}
    bb = SmallBackbone.from_json(d)
    assert bb.config.stem == "conv" and not bb.config.film and not bb.config.pointer
    assert not hasattr(bb, "film") and not hasattr(bb, "ptr_patch")
    with pytest.raises(ValueError, match="stem_channels needs 2 entries"):
        SmallBackboneConfig(stem_channels=[32, 64, 128])


def test_prediction_reports_where_the_pointer_looks():
    model = build_small_model(["go to the red mug", "the red mug up close"], backbone=TINY,
                              head={"hidden": 32, "depth": 1, "heads": 2, "time_dim": 32})
    model.eval()
    torch.manual_seed(3)
    with torch.no_grad():
        torch.nn.init.normal_(model.backbone.ptr_patch.weight, std=2.0)
    img = (np.random.default_rng(1).random((32, 64, 3)) * 255).astype(np.uint8)
    pred = model.predict(img, "go to the red mug", 2, torch.Generator().manual_seed(0), 4)
    probs = model.backbone.encode(img, "go to the red mug").pointer_probs[0].detach().double().numpy()
    # the 4 × 2 patch grid, row-major: columns at u = −1, −1/3, 1/3, 1, rows at v = −1, 1
    u = np.tile(np.linspace(-1, 1, 4), 2)
    v = np.repeat([-1.0, 1.0], 4)
    w = probs[:8] / probs[:8].sum()
    assert pred.pointer is not None
    assert abs(pred.pointer["not_in_view"] - probs[8]) < 1e-6
    assert abs(pred.pointer["u"] - (w * u).sum()) < 1e-6 and abs(pred.pointer["v"] - (w * v).sum()) < 1e-6


def test_normalisation_statistics_follow_the_model_device_and_stay_out_of_the_weights():
    """ψ's statistics are buffers: .to(device) moves them (the meta device stands in for a GPU here), and the
    checkpoint's tensors do not hold them (they live in its config)."""
    from lime_sim.policy.model import Normalization

    model = build_small_model(["go to the red mug", "the red mug up close"], backbone=TINY,
                              head={"hidden": 32, "depth": 1, "heads": 2, "time_dim": 32})
    model.set_normalization(Normalization([0.1] * 9, [2.0] * 9))
    assert {"_mean", "_std"} <= set(dict(model.named_buffers()))
    assert not any(k.endswith(("_mean", "_std")) for k in model.checkpoint_state())
    meta = model.to(torch.device("meta"))
    assert meta._mean.device.type == "meta" and meta._std.device.type == "meta"
    meta.set_normalization(Normalization([0.0] * 9, [1.0] * 9))  # a refit keeps the model's device
    assert meta._mean.device.type == "meta"


def test_inference_inputs_go_to_the_model_device():
    """Encoding on the meta device (a stand-in for a GPU on a CPU-only CI) raises on any input left on the CPU."""
    model = build_small_model(["go to the red mug", "the red mug up close"], backbone=TINY,
                              head={"hidden": 32, "depth": 1, "heads": 2, "time_dim": 32}).eval()
    meta = model.to(torch.device("meta"))
    img = (np.random.default_rng(0).random((32, 64, 3)) * 255).astype(np.uint8)
    with torch.no_grad():
        pre = meta.backbone.encode(img, "go to the red mug")
        assert pre.hidden.device.type == "meta" and pre.pointer.device.type == "meta"
        cond = meta.backbone.prefix_condition(pre)
        assert cond.device.type == "meta"
