"""Backbones of the LIME model: encode (image, intent) → H_x, generate the gain, return H_{x,g}.

A backbone is one module plus one ``BACKBONES.register`` line; heavy ones (``qwen3-vl``) are
imported only when asked for by name (see :func:`get_backbone_class`).

Every backbone offers the same five calls (see :class:`Backbone`):

* ``prepare_batch(images, intents, gains)`` → a dict of tensors (the backbone's part of a batch);
* ``forward_train(batch, use_gain)`` → :class:`BackboneOutput` (teacher-forced gain logits and
  the condition H_{x,g} with its validity mask);
* ``encode(image, intent)`` → an opaque prefix state (H_x and the KV cache);
* ``generate(prefix, max_new_tokens)`` → :class:`GainResult` (greedy gain text and H_{x,g},
  built from the cache: no second forward pass);
* ``to_json()`` / ``from_json(d)`` (config + tokenizer for the checkpoint).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from torch import Tensor

from lime_sim.registry import Registry

#: name → "module:Class"; the module is imported on first use.
BACKBONES: Registry[str] = Registry("backbone")
BACKBONES.register("small")("lime_sim.policy.backbones.small:SmallBackbone")
BACKBONES.register("qwen3-vl")("lime_sim.policy.backbones.qwen3vl:Qwen3VLBackbone")


def get_backbone_class(name: str) -> Any:
    """The backbone class registered as ``name`` (imports its module lazily)."""
    module, cls = BACKBONES.get(name).split(":")
    return getattr(importlib.import_module(module), cls)


@dataclass
class BackboneOutput:
    """Teacher-forced backbone pass over a batch.

    cond: (B, L, D) final hidden states of prompt (+ gain) tokens, H_{x,g}; cond_mask: (B, L) bool,
    True where a real token; gain_logits: (B, Lg, V) or None; gain_targets: (B, Lg) int64, −100 = ignore.
    """

    cond: Tensor
    cond_mask: Tensor
    gain_logits: Tensor | None
    gain_targets: Tensor | None
    #: training-time auxiliary outputs of backbones that have them (``small`` with ``pointer``):
    #: "pointer_logits" (B, P + 1), "target_dir" (B, 4)
    aux: dict | None = None


@dataclass
class GainResult:
    """Greedy gain generation for one query: token ids, decoded text and H_{x,g} (1, L, D)."""

    ids: list[int]
    text: str
    cond: Tensor


class Backbone(Protocol):
    name: str
    hidden_size: int
    max_gain_tokens: int

    def prepare_batch(
        self, images: Any, intents: list[str], gains: list[str] | None = None
    ) -> dict[str, Tensor]: ...

    def forward_train(self, batch: dict[str, Tensor], use_gain: bool = True) -> BackboneOutput: ...

    def encode(self, image: np.ndarray, intent: str) -> Any: ...

    def generate(self, prefix: Any, max_new_tokens: int) -> GainResult: ...

    def prefix_condition(self, prefix: Any) -> Tensor: ...

    def to_json(self) -> dict: ...
