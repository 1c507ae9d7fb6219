"""The flow-matching head on its own: Euler closed form, K/V cache sharing, multimodality."""

import numpy as np
import pytest
import torch

from lime_sim.policy.flow import (
    FlowHead,
    FlowHeadConfig,
    euler_times,
    flow_matching_loss,
    sample,
    sinusoidal_embedding,
)


def tiny_head(**kw) -> FlowHead:
    torch.manual_seed(0)
    return FlowHead(FlowHeadConfig(**{"cond_dim": 16, "hidden": 32, "depth": 2, "heads": 4, "time_dim": 32, **kw}))


def test_config_defaults_are_the_papers_and_validate():
    c = FlowHeadConfig()
    assert (c.hidden, c.depth, c.heads, c.time_dim, c.euler_steps, c.n_samples) == (512, 6, 8, 256, 10, 5)
    with pytest.raises(ValueError, match="divisible"):
        FlowHeadConfig(hidden=30, heads=4)
    with pytest.raises(ValueError, match="depth"):
        FlowHeadConfig(depth=0)


def test_paper_size_head_has_about_25M_parameters():
    head = FlowHead(FlowHeadConfig())
    n = sum(p.numel() for p in head.parameters())
    assert 15e6 < n < 30e6


def test_zero_initialised_output_and_shapes():
    head = tiny_head()
    cache = head.condition(torch.randn(3, 7, 16))
    z = torch.randn(3, 5, 9)
    y = head(z, head.time_embedding(torch.full((1,), 0.3)), cache)
    assert y.shape == (3, 5, 9) and torch.all(y == 0)
    s = sample(head, cache, 5, generator=torch.Generator().manual_seed(0))
    assert s.shape == (3, 5, 9) and s.dtype == torch.float32
    with pytest.raises(ValueError, match="expects"):
        head.condition(torch.randn(3, 7, 15))


def test_sinusoidal_embedding():
    e = sinusoidal_embedding(torch.tensor([0.0, 0.5, 1.0]), 256)
    assert e.shape == (3, 256)
    assert torch.allclose(e[0, :128], torch.ones(128)) and torch.allclose(e[0, 128:], torch.zeros(128))


class FixedHead(FlowHead):
    """Returns a fixed ŷ and records the z_t it is evaluated at."""

    def __init__(self, y: torch.Tensor) -> None:
        super().__init__(FlowHeadConfig(cond_dim=4, hidden=8, depth=1, heads=1, time_dim=8))
        self.y = y
        self.seen: list[torch.Tensor] = []

    def forward(self, z_t, temb, cache):
        self.seen.append(z_t.clone())
        return self.y.expand_as(z_t)


def test_euler_reproduces_the_closed_form_for_a_fixed_prediction():
    # With ŷ ≡ y and v = (y − z)/(1 − t): z_{k+1} = z_k + dt·(y − z_k)/(1 − t_k). If z_k = (1 − t_k)ε + t_k·y
    # then y − z_k = (1 − t_k)(y − ε), so z_{k+1} = z_k + dt·(y − ε) = (1 − t_{k+1})ε + t_{k+1}·y: the
    # straight path, and after 10 steps (t = 1) z = y exactly.
    torch.manual_seed(1)
    y = torch.randn(1, 1, 9, dtype=torch.float64).float()
    eps = torch.randn(1, 5, 9)
    head = FixedHead(y)
    cache = head.condition(torch.zeros(1, 2, 4))
    out = sample(head, cache, 5, eps=eps)
    ts = euler_times(10)
    assert len(head.seen) == 10
    for t, z in zip(ts, head.seen, strict=True):
        torch.testing.assert_close(z, (1 - t) * eps + t * y, atol=1e-5, rtol=0)
    torch.testing.assert_close(out, y.expand(1, 5, 9), atol=1e-5, rtol=0)


def test_condition_keys_values_are_projected_once_and_samples_are_independent():
    head = tiny_head()
    for p in head.parameters():  # make the output non-trivial
        torch.nn.init.normal_(p, std=0.2)
    calls = []
    for blk in head.blocks:
        blk.kv.register_forward_hook(lambda m, i, o: calls.append(1))
    cond = torch.randn(1, 6, 16)
    eps = torch.randn(1, 5, 9)
    cache = head.condition(cond)
    together = sample(head, cache, 5, eps=eps)
    assert len(calls) == head.config.depth  # once per block, not per sample or step
    # the same samples drawn one at a time: identical (no interaction between samples)
    alone = torch.cat([sample(head, cache, 1, eps=eps[:, i : i + 1]) for i in range(5)], dim=1)
    torch.testing.assert_close(together, alone, atol=1e-5, rtol=1e-5)
    assert len(calls) == head.config.depth


def test_padding_mask_hides_padded_condition_tokens():
    head = tiny_head()
    for p in head.parameters():
        torch.nn.init.normal_(p, std=0.2)
    cond = torch.randn(1, 6, 16)
    padded = torch.cat([cond, 100 * torch.randn(1, 3, 16)], dim=1)
    mask = torch.tensor([[True] * 6 + [False] * 3])
    eps = torch.randn(1, 4, 9)
    a = sample(head, head.condition(cond), 4, eps=eps)
    b = sample(head, head.condition(padded, mask), 4, eps=eps)
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


def test_multimodal_targets_are_both_reached_not_averaged():
    """One condition, two equally likely targets y = ±a: samples must land near both, not at 0."""
    torch.manual_seed(0)
    head = FlowHead(FlowHeadConfig(cond_dim=16, hidden=64, depth=2, heads=4, time_dim=64))
    cond = torch.randn(1, 4, 16)
    a = torch.tensor([1.5, -1.0, 0.5, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    opt = torch.optim.Adam(head.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(0)
    B = 128
    for _ in range(400):
        sign = torch.randint(0, 2, (B, 1), generator=g).float() * 2 - 1
        loss = flow_matching_loss(head, sign * a, head.condition(cond.expand(B, -1, -1)), generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        s = sample(head, head.condition(cond), 400, generator=torch.Generator().manual_seed(1))[0]
    d_pos = (s - a).norm(dim=1)
    d_neg = (s + a).norm(dim=1)
    near_pos = (d_pos < 0.5 * a.norm()).float().mean().item()
    near_neg = (d_neg < 0.5 * a.norm()).float().mean().item()
    near_mean = (s.norm(dim=1) < 0.3 * a.norm()).float().mean().item()
    assert near_pos > 0.3 and near_neg > 0.3, (near_pos, near_neg)
    assert near_mean < 0.1, near_mean
    assert np.isfinite(s.numpy()).all()
