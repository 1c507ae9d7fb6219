"""``small``: the CPU backbone — a conv patch encoder and a prefix-LM transformer with a word tokenizer.

Sequence layout (one row): ``[image patches (P)] [intent words (Li)] [<bos> g₁ … gₙ]``. Attention is
full over the prefix (image + intent) and causal over the gain tokens; the prefix never sees the gain.
Training is teacher-forced: inputs ``<bos> g₁ … gₙ`` predict ``g₁ … gₙ <eos>``. At inference the
prefix is encoded once into a KV cache and the gain is decoded greedily one token at a time; the
hidden states of the fed tokens (``<bos> g₁ … gₙ``, the same positions as in training) are kept, so
H_{x,g} = [H_x; H_g] needs no second forward pass.

Positions: a learned embedding per image patch, per intent index and per gain index, plus a segment
embedding, so padding between intent and gain (in batches) changes nothing once masked.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from lime_sim.policy.backbones import BackboneOutput, GainResult
from lime_sim.policy.tokenizer import WordTokenizer


@dataclass
class SmallBackboneConfig:
    """Size of the small backbone. Input images are resized to ``image_width × image_height``."""

    image_width: int = 256
    image_height: int = 144
    patch: int = 16  # total stride of the conv stem (a power of two); P = (W/patch)·(H/patch)
    stem_channels: list[int] = field(default_factory=lambda: [48, 96])
    #: "s2d": 4×4 space-to-depth, one stride-1 conv, then one stride-2 conv per remaining channel entry
    #: (cheap at 256 × 144 on a CPU); "conv": stride-2 convs from the pixels (checkpoints before v3)
    stem: str = "s2d"
    film: bool = True  # early fusion: the intent's word embeddings modulate the stem (FiLM), so it can look for the named object
    pointer: bool = True  # a target pointer over the image patches (+ "not in view"), appended to H_{x,g} as one token
    width: int = 192
    depth: int = 4
    heads: int = 6
    mlp_ratio: float = 3.0
    max_intent_tokens: int = 32
    max_gain_tokens: int = 128

    def __post_init__(self) -> None:
        # bounds first, so a damaged or hostile config cannot allocate a giant model
        for name, lo, hi in (("image_width", 16, 4096), ("image_height", 16, 4096), ("patch", 4, 256), ("width", 8, 8192),
                             ("depth", 1, 128), ("heads", 1, 256), ("max_intent_tokens", 1, 4096),
                             ("max_gain_tokens", 1, 4096)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f"SmallBackboneConfig.{name} must be an integer in [{lo}, {hi}], got {v!r}")
        if not isinstance(self.stem_channels, list) or not all(
                isinstance(c, int) and not isinstance(c, bool) and 1 <= c <= 4096 for c in self.stem_channels):
            raise ValueError(f"SmallBackboneConfig.stem_channels must be a list of integers in [1, 4096], got {self.stem_channels!r}")
        if not isinstance(self.mlp_ratio, int | float) or not 0.25 <= self.mlp_ratio <= 16:
            raise ValueError(f"SmallBackboneConfig.mlp_ratio must be a number in [0.25, 16], got {self.mlp_ratio!r}")
        n_down = round(math.log2(self.patch))
        if 2**n_down != self.patch:
            raise ValueError(f"SmallBackboneConfig.patch must be a power of two, got {self.patch}")
        if self.stem not in ("conv", "s2d"):
            raise ValueError(f"SmallBackboneConfig.stem must be 'conv' or 's2d', got {self.stem!r}")
        if self.image_width % self.patch or self.image_height % self.patch:
            raise ValueError(
                f"SmallBackboneConfig: image size {self.image_width}×{self.image_height} must be a multiple "
                f"of patch {self.patch}"
            )
        need = n_down - 1 if self.stem == "conv" else n_down - 2
        if len(self.stem_channels) != need or need < 1:
            raise ValueError(
                f"SmallBackboneConfig.stem_channels needs {need} entries for patch {self.patch} and stem "
                f"{self.stem!r} (conv: log2(patch) − 1, s2d: log2(patch) − 2, at least 1), got {self.stem_channels}"
            )
        if self.width % self.heads:
            raise ValueError(f"SmallBackboneConfig: width ({self.width}) must be divisible by heads ({self.heads})")
        if self.max_intent_tokens < 1 or self.max_gain_tokens < 1:
            raise ValueError("SmallBackboneConfig: max_intent_tokens and max_gain_tokens must be ≥ 1")

    @property
    def n_patches(self) -> int:
        return (self.image_width // self.patch) * (self.image_height // self.patch)

    @property
    def grid(self) -> tuple[int, int]:
        """(rows, cols) of the patch grid."""
        return self.image_height // self.patch, self.image_width // self.patch


#: fields added after the first checkpoints; a saved config without them is the old architecture
_OLD_DEFAULTS = {"stem": "conv", "film": False, "pointer": False}


def images_to_tensor(images: Any, width: int, height: int) -> Tensor:
    """uint8 (B, H, W, 3) or (H, W, 3) array/tensor → float (B, 3, height, width) in [0, 1], resized if needed.

    A float tensor (B, 3, height, width) is taken as already preprocessed. Anything else raises ValueError.
    """
    if isinstance(images, Tensor) and images.is_floating_point():
        if images.dim() != 4 or tuple(images.shape[1:]) != (3, height, width):
            raise ValueError(f"float images must be (B, 3, {height}, {width}) in [0, 1], got {tuple(images.shape)}")
        return images.float()
    x = torch.as_tensor(np.asarray(images) if not isinstance(images, Tensor) else images)
    if x.dtype != torch.uint8:
        raise ValueError(f"images must be uint8 RGB (B, H, W, 3) or (H, W, 3), got dtype {x.dtype}")
    if x.dim() == 3:
        x = x[None]
    if x.dim() != 4 or x.shape[-1] != 3:
        raise ValueError(f"images must be (B, H, W, 3) or (H, W, 3) RGB, got shape {tuple(x.shape)}")
    x = x.permute(0, 3, 1, 2).float().div_(255.0)
    if x.shape[-2:] != (height, width):
        x = F.interpolate(x, size=(height, width), mode="bilinear", antialias=True, align_corners=False)
    return x


class _SelfAttention(nn.Module):
    def __init__(self, width: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(width, 3 * width)
        self.out = nn.Linear(width, width)

    def forward(
        self, x: Tensor, mask: Tensor | None, past: tuple[Tensor, Tensor] | None = None
    ) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        B, T, D = x.shape
        q, k, v = self.qkv(x).view(B, T, 3, self.heads, D // self.heads).permute(2, 0, 3, 1, 4)
        if past is not None:
            k = torch.cat([past[0], k], dim=2)
            v = torch.cat([past[1], v], dim=2)
        a = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        return self.out(a.transpose(1, 2).reshape(B, T, D)), (k, v)


class _Block(nn.Module):
    def __init__(self, width: int, heads: int, mlp_ratio: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(width)
        self.attn = _SelfAttention(width, heads)
        self.norm2 = nn.LayerNorm(width)
        h = int(width * mlp_ratio)
        self.mlp = nn.Sequential(nn.Linear(width, h), nn.GELU(approximate="tanh"), nn.Linear(h, width))

    def forward(
        self, x: Tensor, mask: Tensor | None, past: tuple[Tensor, Tensor] | None = None
    ) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        a, kv = self.attn(self.norm1(x), mask, past)
        x = x + a
        return x + self.mlp(self.norm2(x)), kv


@dataclass
class SmallPrefix:
    """Encoded prefix of one query: H_x (1, Lx, D) and the per-layer KV cache."""

    hidden: Tensor
    past: list[tuple[Tensor, Tensor]]
    pointer: Tensor | None = None  # (1, 1, D) the target-pointer token (``pointer=True``)
    pointer_probs: Tensor | None = None  # (1, P + 1) where the named target is (last entry: not in view)


class SmallBackbone(nn.Module):
    """Conv patch encoder + word embeddings + prefix-LM transformer (tied input/output embeddings)."""

    name = "small"
    ptr_uv: torch.Tensor  # patch-centre (u, v) buffer of the pointer head
    SEG_IMAGE, SEG_INTENT, SEG_GAIN = 0, 1, 2
    pixel_mean: Tensor
    pixel_std: Tensor

    def __init__(self, config: SmallBackboneConfig, tokenizer: WordTokenizer) -> None:
        super().__init__()
        self.config = c = config
        self.tokenizer = tokenizer
        self.hidden_size = c.width
        self.max_gain_tokens = c.max_gain_tokens
        layers: list[nn.Module] = []
        if c.stem == "conv":
            chans = [3, *c.stem_channels, c.width]
            for i in range(len(chans) - 1):
                layers.append(nn.Conv2d(chans[i], chans[i + 1], 3, stride=2, padding=1))
                if i < len(chans) - 2:
                    layers.append(nn.GELU(approximate="tanh"))
        else:
            chans = [48, *c.stem_channels, c.width]
            for i in range(len(chans) - 1):
                layers.append(nn.Conv2d(chans[i], chans[i + 1], 3, stride=1 if i == 0 else 2, padding=1))
                if i < len(chans) - 2:
                    layers.append(nn.GELU(approximate="tanh"))
        self.stem = nn.Sequential(*layers)
        if c.film:  # γ, β per hidden stem stage from the intent; zero-initialised: starts as the plain stem
            self.film = nn.Linear(c.width, 2 * sum(c.stem_channels))
            nn.init.zeros_(self.film.weight)
            nn.init.zeros_(self.film.bias)
        if c.pointer:
            self.ptr_patch = nn.Linear(c.width, 1)
            self.ptr_absent = nn.Linear(c.width, 1)
            self.ptr_feat = nn.Linear(c.width, c.width)
            self.ptr_where = nn.Linear(3, c.width)
            self.ptr_dir = nn.Linear(c.width, 4)  # training-time: (sin, cos) bearing, elevation, log distance
            gh, gw = c.grid
            uu, vv = torch.meshgrid(torch.linspace(-1, 1, gw), torch.linspace(-1, 1, gh), indexing="xy")
            self.register_buffer("ptr_uv", torch.stack([uu.flatten(), vv.flatten()], 1), persistent=False)
        self.register_buffer("pixel_mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("pixel_std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        self.patch_norm = nn.LayerNorm(c.width)
        self.pos_image = nn.Parameter(torch.randn(1, c.n_patches, c.width) * 0.02)
        self.pos_intent = nn.Parameter(torch.randn(c.max_intent_tokens, c.width) * 0.02)
        self.pos_gain = nn.Parameter(torch.randn(c.max_gain_tokens + 1, c.width) * 0.02)
        self.segment = nn.Parameter(torch.randn(3, c.width) * 0.02)
        self.embed = nn.Embedding(len(tokenizer), c.width)
        nn.init.normal_(self.embed.weight, std=0.02)
        self.blocks = nn.ModuleList(_Block(c.width, c.heads, c.mlp_ratio) for _ in range(c.depth))
        self.norm = nn.LayerNorm(c.width)

    # ----------------------------------------------------------------------------------------- inputs
    def tokenize_intent(self, intent: str) -> list[int]:
        """Intent word ids, truncated (with a warning) to ``max_intent_tokens``."""
        ids = self.tokenizer.encode(intent)
        if not ids:
            raise ValueError(f"intent {intent!r} has no words")
        if len(ids) > self.config.max_intent_tokens:
            warnings.warn(
                f"intent has {len(ids)} tokens; truncated to max_intent_tokens={self.config.max_intent_tokens}",
                stacklevel=3,
            )
            ids = ids[: self.config.max_intent_tokens]
        return ids

    def tokenize_gain(self, gain: str) -> list[int]:
        """Gain word ids followed by ``<eos>``, truncated to ``max_gain_tokens`` (the eos always kept)."""
        ids = self.tokenizer.encode(gain)[: self.config.max_gain_tokens]
        return [*ids, WordTokenizer.EOS]

    def prepare_batch(self, images: Any, intents: list[str], gains: list[str] | None = None) -> dict[str, Tensor]:
        """The backbone's part of a training batch (see :meth:`forward_train` for the format)."""
        c = self.config
        x = images_to_tensor(images, c.image_width, c.image_height)
        if len(intents) != x.shape[0] or (gains is not None and len(gains) != x.shape[0]):
            raise ValueError("prepare_batch: images, intents and gains must have the same length")
        batch = {"images": x, "intent_ids": _pad([self.tokenize_intent(s) for s in intents])}
        if gains is not None:
            batch["gain_ids"] = _pad([self.tokenize_gain(g) for g in gains])
        return batch

    def patch_tokens(self, images: Tensor, intent_ids: Tensor | None = None) -> Tensor:
        """float (B, 3, H, W) in [0, 1] → (B, P, D) patch tokens with positions (FiLM-ed by the intent)."""
        x = (images - self.pixel_mean) / self.pixel_std
        if self.config.stem == "s2d":
            x = F.pixel_unshuffle(x, 4)
        if not self.config.film:
            x = self.stem(x)
        else:
            if intent_ids is None:
                raise ValueError("patch_tokens: a FiLM backbone needs the intent ids")
            keep = (intent_ids != WordTokenizer.PAD).float()[..., None]
            e = (self.embed(intent_ids) * keep).sum(1) / keep.sum(1).clamp(min=1.0)
            gb = self.film(e)
            k = 0
            for layer in self.stem:
                x = layer(x)
                if isinstance(layer, nn.GELU):
                    n = x.shape[1]
                    g, b = gb[:, k : k + n], gb[:, k + n : k + 2 * n]
                    x = x * (1 + g[:, :, None, None]) + b[:, :, None, None]
                    k += 2 * n
        x = x.flatten(2).transpose(1, 2)
        return self.patch_norm(x) + self.pos_image + self.segment[self.SEG_IMAGE]

    def pointer_of(self, h: Tensor, n_img: int, intent_valid: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """From the prefix hidden states (B, P + Li, D): pointer logits (B, P + 1) over the patches and "not in
        view", the pointer token (B, 1, D) and the target-direction regression (B, 4)."""
        img, txt = h[:, :n_img], h[:, n_img:]
        keep = intent_valid.float()[..., None]
        q = (txt * keep).sum(1) / keep.sum(1).clamp(min=1.0)
        logits = torch.cat([self.ptr_patch(img)[..., 0], self.ptr_absent(q)], dim=1)
        p = logits.softmax(-1)
        feat = torch.einsum("bp,bpd->bd", p[:, :n_img], img)
        where = torch.cat([p[:, :n_img] @ self.ptr_uv, p[:, n_img:]], dim=1)
        tok = self.ptr_feat(feat) + self.ptr_where(where) + q
        return logits, tok[:, None], self.ptr_dir(q)

    def _text_tokens(self, ids: Tensor, pos: Tensor, seg: int, offset: int = 0) -> Tensor:
        n = ids.shape[1]
        if offset + n > pos.shape[0]:
            raise ValueError(f"text of {offset + n} tokens exceeds the {pos.shape[0]} positions of the model")
        return self.embed(ids) + pos[offset : offset + n] + self.segment[seg]

    # --------------------------------------------------------------------------------------- training
    def forward_train(self, batch: dict[str, Tensor], use_gain: bool = True, gain_noise: float = 0.0,
                      generator: torch.Generator | None = None) -> BackboneOutput:
        """Teacher-forced pass.

        batch: ``images`` uint8 (B, H, W, 3) (resized to the input size) or float (B, 3, h, w) in [0, 1];
        ``intent_ids`` int64 (B, Li), 0 = pad; ``gain_ids`` int64 (B, Lg), each row the gain's word ids
        then ``<eos>`` (id 3), then 0-padding (needed when ``use_gain``).
        """
        c = self.config
        images = images_to_tensor(batch["images"], c.image_width, c.image_height)
        intent_ids = batch["intent_ids"].long()
        B = images.shape[0]
        img = self.patch_tokens(images, intent_ids)
        txt = self._text_tokens(intent_ids, self.pos_intent, self.SEG_INTENT)
        valid = [torch.ones(B, img.shape[1], dtype=torch.bool, device=img.device), intent_ids != WordTokenizer.PAD]
        parts = [img, txt]
        targets = None
        if use_gain:
            if "gain_ids" not in batch:
                raise KeyError("forward_train(use_gain=True) needs batch['gain_ids']")
            targets = batch["gain_ids"].long()
            gain_in = torch.cat([torch.full((B, 1), WordTokenizer.BOS, dtype=torch.long, device=targets.device), targets[:, :-1]], dim=1)
            gain_valid = targets != WordTokenizer.PAD  # positions <bos> g₁ … gₙ
            gain_in = gain_in.masked_fill(~gain_valid, WordTokenizer.PAD)
            if gain_noise > 0 and self.training:  # the head learns not to trust every teacher-forced word
                flip = (torch.rand(gain_in.shape, generator=generator, device=gain_in.device) < gain_noise) & (gain_in > WordTokenizer.EOS)
                rnd = torch.randint(4, len(self.tokenizer), gain_in.shape, generator=generator, device=gain_in.device)
                gain_in = torch.where(flip, rnd, gain_in)
            parts.append(self._text_tokens(gain_in, self.pos_gain, self.SEG_GAIN))
            valid.append(gain_valid)
            targets = targets.masked_fill(~gain_valid, -100)
        x = torch.cat(parts, dim=1)
        key_valid = torch.cat(valid, dim=1)  # (B, T)
        n_prefix = img.shape[1] + txt.shape[1]
        T = x.shape[1]
        is_gain = torch.arange(T, device=x.device) >= n_prefix
        causal = torch.ones(T, T, dtype=torch.bool, device=x.device).tril()
        allowed = ~is_gain[None, :] | (is_gain[:, None] & causal)  # (T, T): prefix full, gain causal
        mask = (allowed[None] & key_valid[:, None, :])[:, None]  # (B, 1, T, T)
        for blk in self.blocks:
            x, _ = blk(x, mask)
        h = self.norm(x)
        logits = None
        if use_gain:
            logits = h[:, n_prefix:] @ self.embed.weight.T
        out = BackboneOutput(cond=h, cond_mask=key_valid, gain_logits=logits, gain_targets=targets)
        if c.pointer:
            ptr_logits, tok, direction = self.pointer_of(h[:, :n_prefix], img.shape[1], intent_ids != WordTokenizer.PAD)
            out.cond = torch.cat([h, tok], dim=1)
            out.cond_mask = torch.cat([key_valid, key_valid.new_ones(B, 1)], dim=1)
            out.aux = {"pointer_logits": ptr_logits, "target_dir": direction}
        return out

    # -------------------------------------------------------------------------------------- inference
    def encode(self, image: Any, intent: str) -> SmallPrefix:
        """Encode one image (H, W, 3) uint8 and intent into H_x and the KV cache."""
        c = self.config
        dev = self.embed.weight.device  # inputs go where the weights are (CPU, CUDA, ...)
        images = images_to_tensor(image, c.image_width, c.image_height).to(dev)
        if images.shape[0] != 1:
            raise ValueError(f"encode takes one image, got a batch of {images.shape[0]}")
        ids = torch.tensor([self.tokenize_intent(intent)], device=dev)
        img = self.patch_tokens(images, ids)
        x = torch.cat([img, self._text_tokens(ids, self.pos_intent, self.SEG_INTENT)], dim=1)
        past = []
        for blk in self.blocks:
            x, kv = blk(x, None)
            past.append(kv)
        h = self.norm(x)
        pre = SmallPrefix(hidden=h, past=past)
        if c.pointer:
            logits, pre.pointer, _ = self.pointer_of(h, img.shape[1], ids != WordTokenizer.PAD)
            pre.pointer_probs = logits.softmax(-1)
        return pre

    def prefix_condition(self, prefix: SmallPrefix) -> Tensor:
        """H_x alone (the "w/o gain" ablation's condition), with the pointer token when there is one."""
        return prefix.hidden if prefix.pointer is None else torch.cat([prefix.hidden, prefix.pointer], dim=1)

    def generate(self, prefix: SmallPrefix, max_new_tokens: int | None = None) -> GainResult:
        """Greedy gain decoding with the KV cache; returns the text and H_{x,g} = [H_x; H(<bos> g₁ … gₙ)]."""
        limit = min(max_new_tokens or self.config.max_gain_tokens, self.config.max_gain_tokens)
        past = list(prefix.past)
        token = WordTokenizer.BOS
        ids: list[int] = []
        hs: list[Tensor] = []
        for j in range(limit):
            x = self._text_tokens(torch.tensor([[token]], device=self.embed.weight.device), self.pos_gain, self.SEG_GAIN,
                                  offset=j)
            for i, blk in enumerate(self.blocks):
                x, past[i] = blk(x, None, past[i])
            h = self.norm(x)
            hs.append(h)
            token = int(torch.argmax(h[0, -1] @ self.embed.weight.T))
            if token == WordTokenizer.EOS:
                break
            ids.append(token)
        cond = torch.cat([prefix.hidden, *hs] + ([prefix.pointer] if prefix.pointer is not None else []), dim=1)
        return GainResult(ids=ids, text=self.tokenizer.decode(ids), cond=cond)

    # ------------------------------------------------------------------------------------- checkpoint
    def to_json(self) -> dict:
        return {"type": self.name, "config": asdict(self.config), "tokenizer": self.tokenizer.to_dict()}

    @classmethod
    def from_json(cls, d: dict) -> SmallBackbone:
        return cls(SmallBackboneConfig(**{**_OLD_DEFAULTS, **d["config"]}), WordTokenizer.from_dict(d["tokenizer"]))


def _pad(rows: list[list[int]]) -> Tensor:
    n = max(len(r) for r in rows)
    out = torch.zeros(len(rows), n, dtype=torch.long)
    for i, r in enumerate(rows):
        out[i, : len(r)] = torch.tensor(r, dtype=torch.long)
    return out
