"""Mirror augmentation (image, ψ, left/right words, grounding targets) and the head's global pointer condition."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lime_sim.geometry.se3 import psi, psi_inverse
from lime_sim.policy.flow import FlowHead, FlowHeadConfig, flow_matching_loss, sample
from lime_sim.policy.model import build_small_model
from lime_sim.train.data import MIRROR_PSI_SIGN, mirror_examples, mirror_grounding, mirror_text


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def test_mirror_sign_is_the_conjugation_by_a_lateral_reflection():
    rng = np.random.default_rng(0)
    M = np.diag([-1.0, 1.0, 1.0, 1.0])
    for _ in range(20):
        T = np.eye(4)
        T[:3, :3] = _rot(0, rng.normal()) @ _rot(1, rng.normal()) @ _rot(2, rng.normal())
        T[:3, 3] = rng.normal(size=3)
        np.testing.assert_allclose(psi(T) * MIRROR_PSI_SIGN, psi(M @ T @ M), atol=1e-12)
        # the mirrored motion is a proper rigid motion and mirroring twice gives it back
        Tm = psi_inverse(psi(T) * MIRROR_PSI_SIGN)
        assert np.linalg.det(Tm[:3, :3]) == pytest.approx(1.0)
    # hand-computed: a step to the right while yawing right (y down: +ψ about y turns toward +x) mirrors to
    # a step to the left while yawing left
    T = np.eye(4)
    T[:3, :3] = _rot(1, 0.3)
    T[:3, 3] = [0.5, 0.0, 1.0]
    Tm = psi_inverse(psi(T) * MIRROR_PSI_SIGN)
    np.testing.assert_allclose(Tm[:3, 3], [-0.5, 0.0, 1.0])
    np.testing.assert_allclose(Tm[:3, :3], _rot(1, -0.3), atol=1e-12)


def test_mirror_text_swaps_only_whole_side_words():
    assert mirror_text("the mug on the left, then turn right") == "the mug on the right, then turn left"
    assert mirror_text("Left of the sofa") == "Right of the sofa"
    assert mirror_text("upright lamp, bright leftover") == "upright lamp, bright leftover"
    assert mirror_text("look under the table") == "look under the table"


def test_mirror_examples_flip_only_the_chosen_rows_and_leave_inputs_alone():
    imgs = np.arange(2 * 2 * 3 * 3, dtype=np.uint8).reshape(2, 2, 3, 3)
    p = np.tile(np.arange(1, 10, dtype=np.float32), (2, 1))
    texts = [("go left", "the mug on the left", "the mug"), ("go left", "x", None)]
    flip = np.array([True, False])
    i2, p2, t2 = mirror_examples(imgs, p, texts, flip)
    np.testing.assert_array_equal(i2[0], imgs[0][:, ::-1])
    np.testing.assert_array_equal(i2[1], imgs[1])
    np.testing.assert_array_equal(p2[0], p[0] * MIRROR_PSI_SIGN)
    np.testing.assert_array_equal(p2[1], p[1])
    assert t2[0] == ("go right", "the mug on the right", "the mug") and t2[1] == texts[1]
    assert texts[0][0] == "go left" and p[0, 0] == 1 and imgs[0, 0, 0, 0] == 0  # inputs untouched


def test_mirror_grounding_reverses_columns_and_the_bearing():
    gh, gw = 2, 3
    ptr = np.zeros((2, gh * gw + 1), np.float32)
    ptr[0, 0] = 1.0  # top-left patch
    ptr[1, -1] = 1.0  # not in view
    dt = np.array([[0.5, 0.8, 0.1, 1.0], [0.2, 0.9, 0.0, 0.5]], np.float32)
    g = {"ptr_target": ptr, "ptr_mask": np.ones(2, np.float32), "dir_target": dt, "dir_mask": np.ones(2, np.float32)}
    m = mirror_grounding(g, (gh, gw), np.array([True, True]))
    assert m["ptr_target"][0, 2] == 1.0 and m["ptr_target"][0, 0] == 0.0  # top-right now
    assert m["ptr_target"][1, -1] == 1.0
    np.testing.assert_allclose(m["dir_target"][:, 0], [-0.5, -0.2])
    np.testing.assert_allclose(m["dir_target"][:, 1:], dt[:, 1:])
    assert g["ptr_target"][0, 0] == 1.0  # input untouched


def test_global_last_makes_the_pose_depend_on_the_last_token():
    torch.manual_seed(0)
    c = FlowHeadConfig(cond_dim=8, hidden=16, depth=1, heads=2, global_last=True)
    head = FlowHead(c)
    torch.nn.init.normal_(head.out_proj.weight)  # the zero-initialised output would hide any difference
    cond = torch.randn(1, 4, 8)
    other = cond.clone()
    other[:, -1] += 3.0
    eps = torch.randn(1, 3, 9)
    hide = torch.tensor([[True, True, True, False]])  # cross-attention cannot see the last token
    a = sample(head, head.condition(cond, hide), 3, eps=eps)
    b = sample(head, head.condition(other, hide), 3, eps=eps)
    assert (a - b).abs().max() > 1e-3  # the global path still carries it
    head.config.global_last = False
    a0 = sample(head, head.condition(cond, hide), 3, eps=eps)
    b0 = sample(head, head.condition(other, hide), 3, eps=eps)
    torch.testing.assert_close(a0, b0)  # without it, a hidden last token changes nothing
    head.config.global_last = True
    loss = flow_matching_loss(head, torch.zeros(2, 9), head.condition(torch.randn(2, 4, 8)), draws=2)
    loss.backward()
    assert head.glob_mlp[0].weight.grad is not None and head.glob_mlp[0].weight.grad.abs().sum() > 0


def test_global_last_needs_a_pointer_backbone():
    tiny = {"image_width": 64, "image_height": 32, "patch": 16, "stem_channels": [8, 16], "width": 32, "depth": 1, "heads": 2}
    m = build_small_model(["go to the mug"], backbone=tiny, head={"hidden": 16, "depth": 1, "heads": 2}, min_count=1)
    assert m.head.config.global_last  # pointer backbones read their pointer globally by default
    with pytest.raises(ValueError, match="no target pointer"):
        build_small_model(["go to the mug"], backbone={**tiny, "pointer": False}, head={"hidden": 16, "depth": 1, "heads": 2,
                                                                                      "global_last": True}, min_count=1)
