"""The flow-matching pose head of LIME and its loss, in one module (paper §3, "pose head").

Notation follows the paper. The head sees the backbone's hidden states of prompt and gain tokens,
H_{x,g} (B, L, D_cond), and predicts the clean, normalised pose parameter y = ψ (9-D):

* training: t ~ U(0, 1), ε ~ N(0, I), z_t = (1 − t)·ε + t·y, loss ‖ŷ(z_t, t, H) − y‖²
  (**x-prediction**: the network outputs ŷ, not a velocity);
* inference: z_0 = ε, then 10 Euler steps from t = 0 with v = (ŷ − z_t)/(1 − t).

Architecture: a single query token per sample, ``in_proj(z_t) + MLP(sinusoidal₂₅₆(t))``, passed
through ``depth`` blocks of (cross-attention over a projection of H_{x,g}, MLP), then a
zero-initialised output projection (so an untrained head predicts ŷ = 0, the target mean).

Samples of one condition are laid out as *query positions* of one batch row: the cross-attention
keys and values of H_{x,g} are projected once per condition (:meth:`FlowHead.condition`) and every
sample and every Euler step reuses them (:func:`sample`). Samples never attend to each other.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn


@dataclass
class FlowHeadConfig:
    """Size and sampling settings of the pose head. Defaults: the paper's (512 hidden, 6 blocks, 8 heads)."""

    cond_dim: int = 2560  # width of the backbone hidden states H_{x,g}
    hidden: int = 512
    depth: int = 6
    heads: int = 8
    mlp_ratio: float = 4.0
    time_dim: int = 256  # sinusoidal time-embedding width
    pose_dim: int = 9  # ψ: translation (3) + two rotation columns (6)
    euler_steps: int = 10
    n_samples: int = 5
    #: std of the starting noise of the sampler, z_0 ~ N(0, noise_scale²·I): 1 is the paper's sampler; < 1 is a
    #: sampling temperature (samples nearer the conditional mode). Stored with the checkpoint, overridable per policy.
    noise_scale: float = 1.0
    #: also condition every query on the *last* condition token through an MLP added to its input (like the
    #: time embedding), not only through cross-attention. Backbones with a target pointer end H_{x,g} with the
    #: pointer token (where the named target is), so the pose is driven directly by it. False in old checkpoints.
    global_last: bool = False

    def __post_init__(self) -> None:
        limits = {"cond_dim": 65536, "hidden": 16384, "depth": 128, "heads": 256, "time_dim": 8192, "pose_dim": 64,
                  "euler_steps": 10000, "n_samples": 4096}
        for name, hi in limits.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
                raise ValueError(f"FlowHeadConfig.{name} must be an integer in [1, {hi}], got {v!r}")
        if isinstance(self.noise_scale, bool) or not isinstance(self.noise_scale, int | float) or not 0.0 < self.noise_scale <= 4.0:
            raise ValueError(f"FlowHeadConfig.noise_scale must be a number in (0, 4], got {self.noise_scale!r}")
        if not isinstance(self.mlp_ratio, int | float) or not 0.25 <= self.mlp_ratio <= 16:
            raise ValueError(f"FlowHeadConfig.mlp_ratio must be a number in [0.25, 16], got {self.mlp_ratio!r}")
        if self.hidden % self.heads:
            raise ValueError(f"FlowHeadConfig: hidden ({self.hidden}) must be divisible by heads ({self.heads})")
        if self.time_dim % 2:
            raise ValueError(f"FlowHeadConfig.time_dim must be even, got {self.time_dim}")

    def to_dict(self) -> dict:
        return asdict(self)


def sinusoidal_embedding(t: Tensor, dim: int, max_period: float = 10_000.0) -> Tensor:
    """Transformer-style sinusoidal embedding of t ∈ [0, 1] (scaled by 1000 as in DDPM/DiT). (N,) → (N, dim)."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32, device=t.device) / half)
    args = (t.float() * 1000.0)[:, None] * freqs[None, :]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=-1)


class ConditionCache:
    """Per-block cross-attention keys/values of one batch of conditions, projected once.

    keys[i], values[i]: (B, heads, L, head_dim); mask: (B, 1, 1, L) bool (True = attend) or None.
    """

    def __init__(self, keys: list[Tensor], values: list[Tensor], mask: Tensor | None, glob: Tensor | None = None) -> None:
        self.keys = keys
        self.values = values
        self.mask = mask
        self.glob = glob  # (B, hidden) global conditioning (``global_last``) or None


class _Block(nn.Module):
    def __init__(self, c: FlowHeadConfig) -> None:
        super().__init__()
        self.heads = c.heads
        self.norm_q = nn.LayerNorm(c.hidden)
        self.q = nn.Linear(c.hidden, c.hidden)
        self.kv = nn.Linear(c.hidden, 2 * c.hidden)  # applied to the projected condition, once per query
        self.out = nn.Linear(c.hidden, c.hidden)
        self.norm_mlp = nn.LayerNorm(c.hidden)
        h = int(c.hidden * c.mlp_ratio)
        self.mlp = nn.Sequential(nn.Linear(c.hidden, h), nn.GELU(approximate="tanh"), nn.Linear(h, c.hidden))

    def project_kv(self, cond: Tensor) -> tuple[Tensor, Tensor]:
        B, L, D = cond.shape
        k, v = self.kv(cond).view(B, L, 2, self.heads, D // self.heads).permute(2, 0, 3, 1, 4)
        return k, v

    def forward(self, x: Tensor, k: Tensor, v: Tensor, mask: Tensor | None) -> Tensor:
        B, S, D = x.shape  # S samples of each condition are query positions
        q = self.q(self.norm_q(x)).view(B, S, self.heads, D // self.heads).transpose(1, 2)
        a = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        x = x + self.out(a.transpose(1, 2).reshape(B, S, D))
        return x + self.mlp(self.norm_mlp(x))


class FlowHead(nn.Module):
    """x-prediction flow-matching head: ŷ = f(z_t, t, H_{x,g})."""

    def __init__(self, config: FlowHeadConfig) -> None:
        super().__init__()
        self.config = c = config
        self.cond_proj = nn.Sequential(nn.Linear(c.cond_dim, c.hidden), nn.LayerNorm(c.hidden))
        self.in_proj = nn.Linear(c.pose_dim, c.hidden)
        self.time_mlp = nn.Sequential(nn.Linear(c.time_dim, c.hidden), nn.SiLU(), nn.Linear(c.hidden, c.hidden))
        self.blocks = nn.ModuleList(_Block(c) for _ in range(c.depth))
        self.norm_out = nn.LayerNorm(c.hidden)
        self.out_proj = nn.Linear(c.hidden, c.pose_dim)
        if c.global_last:
            self.glob_mlp = nn.Sequential(nn.Linear(c.hidden, c.hidden), nn.SiLU(), nn.Linear(c.hidden, c.hidden))
        nn.init.zeros_(self.out_proj.weight)  # zero-initialised output: ŷ = 0 before training
        nn.init.zeros_(self.out_proj.bias)

    def condition(self, cond: Tensor, cond_mask: Tensor | None = None) -> ConditionCache:
        """Project H_{x,g} (B, L, cond_dim) into every block's keys/values. cond_mask (B, L) bool, True = valid."""
        if cond.dim() != 3 or cond.shape[-1] != self.config.cond_dim:
            raise ValueError(f"FlowHead.condition expects (B, L, {self.config.cond_dim}), got {tuple(cond.shape)}")
        h = self.cond_proj(cond)
        kvs = [blk.project_kv(h) for blk in self.blocks if isinstance(blk, _Block)]
        mask = None if cond_mask is None else cond_mask[:, None, None, :].bool()
        glob = self.glob_mlp(h[:, -1]) if self.config.global_last else None
        return ConditionCache([k for k, _ in kvs], [v for _, v in kvs], mask, glob)

    def time_embedding(self, t: Tensor) -> Tensor:
        """MLP(sinusoidal(t)): (N,) → (N, hidden)."""
        return self.time_mlp(sinusoidal_embedding(t, self.config.time_dim))

    def forward(self, z_t: Tensor, temb: Tensor, cache: ConditionCache) -> Tensor:
        """ŷ for z_t (B, S, 9) with time embeddings temb broadcastable to (B, S, hidden)."""
        x = self.in_proj(z_t) + temb
        if cache.glob is not None:
            x = x + cache.glob[:, None, :]
        for blk, k, v in zip(self.blocks, cache.keys, cache.values, strict=True):
            x = blk(x, k, v, cache.mask)
        return self.out_proj(self.norm_out(x))


def flow_matching_loss(
    head: FlowHead,
    y: Tensor,
    cache: ConditionCache,
    generator: torch.Generator | None = None,
    draws: int = 1,
) -> Tensor:
    """Paper's pose loss: mean over batch, draws and ψ dims of ‖ŷ − y‖², z_t = (1 − t)ε + t·y, t ~ U(0, 1).

    y: (B, 9) normalised targets; ``draws`` independent (t, ε) pairs per example share one condition.
    """
    B, P = y.shape
    t = torch.rand(B, draws, 1, generator=generator, device=y.device)
    eps = torch.randn(B, draws, P, generator=generator, device=y.device)
    y_ = y[:, None, :].expand(B, draws, P)
    z_t = (1.0 - t) * eps + t * y_
    temb = head.time_embedding(t.reshape(-1)).view(B, draws, -1)
    y_hat = head(z_t, temb, cache)
    return ((y_hat - y_) ** 2).mean()


def euler_times(steps: int) -> list[float]:
    """t_k = k / steps, k = 0 … steps − 1: the times at which the velocity is evaluated."""
    return [k / steps for k in range(steps)]


def sample(
    head: FlowHead,
    cache: ConditionCache,
    n_samples: int,
    generator: torch.Generator | None = None,
    steps: int | None = None,
    eps: Tensor | None = None,
) -> Tensor:
    """Draw ``n_samples`` normalised ψ per condition by Euler integration from t = 0 to 1. → (B, n, 9).

    With x-prediction, v = (ŷ − z_t)/(1 − t); 1 − t is at least 1/steps on this grid and guarded anyway.
    All samples go through the head in one batch; the condition cache is shared by samples and steps.
    """
    steps = steps or head.config.euler_steps
    B = cache.keys[0].shape[0]
    dev = cache.keys[0].device
    # the noise is drawn on the CPU generator and moved, so a CUDA model samples the same ε as a CPU one
    z = (eps if eps is not None else torch.randn(B, n_samples, head.config.pose_dim, generator=generator)).to(dev)
    ts = euler_times(steps)
    temb_all = head.time_embedding(torch.tensor(ts, device=dev))  # all steps' time embeddings in one call
    dt = 1.0 / steps
    for k, t in enumerate(ts):
        y_hat = head(z, temb_all[k], cache)
        z = z + dt * (y_hat - z) / max(1.0 - t, 1e-4)
    return z
