"""``qwen3-vl``: the paper's backbone (Qwen3-VL through ``transformers``), loaded from a local directory.

Optional (extra ``[qwen]``); ``transformers``/``peft`` are imported only when this backbone is built.
No network: ``model_path`` must hold a saved model and its tokenizer. The vision encoder is frozen;
LoRA on the language model's attention projections through ``peft`` when ``lora_rank > 0``.

Prompt (built token by token, so no chat template is needed)::

    <|im_start|>user\\n<|vision_start|><|image_pad|>×N<|vision_end|>{intent}<|im_end|>\\n<|im_start|>assistant\\n

then the gain tokens, ended by ``<|im_end|>``. The language model is causal throughout. H_{x,g} =
final-norm hidden states of the prompt tokens and of the fed gain tokens; the logits at the last
prompt token and at g₁ … gₙ predict g₁ … gₙ ``<|im_end|>``. Images are resized to a fixed
``image_width × image_height`` (multiples of patch × merge = 32) and patchified exactly as
``Qwen2VLImageProcessor`` does (so no torchvision is needed).

Checkpoints store only what training changes: the head, and the language model (or, with LoRA,
only the adapters); the frozen base weights are re-read from ``model_path``.
"""

from __future__ import annotations

import inspect
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from lime_sim.policy.backbones import BackboneOutput, GainResult
from lime_sim.policy.backbones.small import images_to_tensor


@dataclass
class Qwen3VLBackboneConfig:
    """Where the model lives and how it is adapted."""

    model_path: str
    image_width: int = 448
    image_height: int = 256
    max_intent_tokens: int = 64
    max_gain_tokens: int = 128
    freeze_vision: bool = True
    lora_rank: int = 0  # 0 = fine-tune the language model fully; > 0 = LoRA adapters only
    lora_alpha: int = 32
    lora_dropout: float = 0.0
    #: the language model's own weights differ from ``model_path``'s (a full fine-tune came first, then LoRA
    #: was added by :meth:`Qwen3VLBackbone.add_lora`): checkpoints then store them too, not only the adapters
    lm_finetuned: bool = False
    #: weights' dtype: "auto" = bfloat16 when CUDA is available (a 4 B model then fits one GPU with its optimizer),
    #: float32 on the CPU; or "float32" / "bfloat16" explicitly
    dtype: str = "auto"
    lora_targets: list[str] = field(default_factory=lambda: ["q_proj", "k_proj", "v_proj", "o_proj"])
    image_mean: list[float] = field(default_factory=lambda: [0.5, 0.5, 0.5])
    image_std: list[float] = field(default_factory=lambda: [0.5, 0.5, 0.5])

    def __post_init__(self) -> None:
        if self.image_width % 32 or self.image_height % 32:
            raise ValueError(
                f"Qwen3VLBackboneConfig: image size {self.image_width}×{self.image_height} must be multiples of 32"
            )


@dataclass
class QwenPrefix:
    cache: Any
    hidden: Tensor  # (1, P, D)
    last_logits: Tensor  # (1, V)


def _require_transformers() -> Any:
    try:
        import transformers
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the qwen3-vl backbone needs the optional extra: pip install 'lime_sim[qwen]' (transformers, peft)"
        ) from e
    if not hasattr(transformers, "Qwen3VLForConditionalGeneration"):
        raise ImportError(f"transformers {transformers.__version__} has no Qwen3-VL classes (need ≥ 4.57)")
    return transformers


class Qwen3VLBackbone(nn.Module):
    name = "qwen3-vl"
    pixel_mean: Tensor
    pixel_std: Tensor

    def __init__(self, config: Qwen3VLBackboneConfig) -> None:
        super().__init__()
        tf = _require_transformers()
        self.config = c = config
        path = Path(c.model_path)
        if not (path / "config.json").is_file():
            raise FileNotFoundError(f"qwen3-vl: no model at {path} (expected a saved model directory, no download)")
        self.tokenizer = tf.AutoTokenizer.from_pretrained(str(path), local_files_only=True)
        self.vlm = tf.Qwen3VLForConditionalGeneration.from_pretrained(
            str(path), local_files_only=True, dtype=self.torch_dtype()
        )
        mc = self.vlm.config
        self.hidden_size = mc.text_config.hidden_size
        self.max_gain_tokens = c.max_gain_tokens
        vc = mc.vision_config
        self.patch, self.merge, self.temporal = vc.patch_size, vc.spatial_merge_size, vc.temporal_patch_size
        tid = self.tokenizer.convert_tokens_to_ids
        self.image_token_id = mc.image_token_id
        self.eos_id = tid("<|im_end|>")
        self.head_ids = [tid("<|im_start|>"), *self._text("user\n"), mc.vision_start_token_id]
        self.mid_ids = [mc.vision_end_token_id]
        self.tail_ids = [self.eos_id, *self._text("\n"), tid("<|im_start|>"), *self._text("assistant\n")]
        if c.freeze_vision:
            for p in self.vlm.model.visual.parameters():
                p.requires_grad_(False)
        if c.lora_rank > 0:
            self._wrap_lora()
        self.register_buffer("pixel_mean", torch.tensor(c.image_mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("pixel_std", torch.tensor(c.image_std).view(1, 3, 1, 1), persistent=False)
        params = inspect.signature(type(self.vlm.model).forward).parameters
        self._cache_kw = "cache" if "cache" in params else "past_key_values"

    def torch_dtype(self) -> torch.dtype:
        d = self.config.dtype
        if d == "auto":
            return torch.bfloat16 if torch.cuda.is_available() else torch.float32
        if d not in ("float32", "bfloat16"):
            raise ValueError(f"Qwen3VLBackboneConfig.dtype must be auto, float32 or bfloat16, got {d!r}")
        return getattr(torch, d)

    def _wrap_lora(self) -> None:
        import peft

        c = self.config
        lcfg = peft.LoraConfig(r=c.lora_rank, lora_alpha=c.lora_alpha, lora_dropout=c.lora_dropout,
                               target_modules=list(c.lora_targets))
        self.vlm.model.language_model = peft.get_peft_model(self.vlm.model.language_model, lcfg)
        for p in self.vlm.lm_head.parameters():  # with LoRA only the adapters train
            p.requires_grad_(False)

    def add_lora(self, rank: int, alpha: int, dropout: float = 0.0) -> None:
        """LoRA adapters on a backbone that was built (or fine-tuned) without them: the paper's robot-adaptation
        recipe (rank 64, alpha 128, dropout 0) on top of a trained LIME. The current language-model weights stay
        as the frozen base, and checkpoints keep them (``lm_finetuned``)."""
        c = self.config
        if c.lora_rank > 0:
            raise ValueError(f"this qwen3-vl backbone already has LoRA adapters (rank {c.lora_rank})")
        if rank < 1 or alpha < 1 or not 0.0 <= dropout < 1.0:
            raise ValueError(f"add_lora: rank and alpha must be ≥ 1 and dropout in [0, 1), got {rank}, {alpha}, {dropout}")
        c.lora_rank, c.lora_alpha, c.lora_dropout, c.lm_finetuned = int(rank), int(alpha), float(dropout), True
        self._wrap_lora()

    # ----------------------------------------------------------------------------------------- inputs
    def _text(self, s: str) -> list[int]:
        return list(self.tokenizer(s, add_special_tokens=False)["input_ids"])

    @property
    def n_image_tokens(self) -> int:
        c = self.config
        return (c.image_height // self.patch) * (c.image_width // self.patch) // self.merge**2

    def pixel_patches(self, images: Any) -> tuple[Tensor, Tensor]:
        """uint8 images → (B·h·w, C·T·p·p) patches and image_grid_thw (B, 3), as Qwen2VLImageProcessor."""
        c = self.config
        x = images_to_tensor(images, c.image_width, c.image_height)
        x = (x - self.pixel_mean) / self.pixel_std
        B, C, H, W = x.shape
        p, m, tp = self.patch, self.merge, self.temporal
        gh, gw = H // p, W // p
        x = x.reshape(B, C, gh // m, m, p, gw // m, m, p).permute(0, 2, 5, 3, 6, 1, 4, 7)
        x = x.unsqueeze(6).expand(-1, -1, -1, -1, -1, -1, tp, -1, -1).reshape(B * gh * gw, C * tp * p * p)
        grid = torch.tensor([[1, gh, gw]] * B, dtype=torch.long)
        return x, grid

    def prompt_ids(self, intent: str) -> list[int]:
        ids = self._text(intent)
        if not ids:
            raise ValueError(f"intent {intent!r} has no tokens")
        if len(ids) > self.config.max_intent_tokens:
            warnings.warn(f"intent truncated to max_intent_tokens={self.config.max_intent_tokens}", stacklevel=3)
            ids = ids[: self.config.max_intent_tokens]
        return [*self.head_ids, *([self.image_token_id] * self.n_image_tokens), *self.mid_ids, *ids, *self.tail_ids]

    def prepare_batch(self, images: Any, intents: list[str], gains: list[str] | None = None) -> dict[str, Tensor]:
        """``pixel_values``, ``image_grid_thw``, right-padded ``input_ids``/``attention_mask``, ``prompt_len``,
        ``gain_len`` (gain tokens without eos; 0 without gains)."""
        pix, grid = self.pixel_patches(images)
        B = grid.shape[0]
        if len(intents) != B or (gains is not None and len(gains) != B):
            raise ValueError("prepare_batch: images, intents and gains must have the same length")
        rows, plen, glen = [], [], []
        for i in range(B):
            pr = self.prompt_ids(intents[i])
            g = self._text(gains[i])[: self.config.max_gain_tokens] if gains is not None else []
            rows.append(pr + g)
            plen.append(len(pr))
            glen.append(len(g))
        T = max(len(r) for r in rows)
        pad = self.tokenizer.pad_token_id or 0
        ids = torch.full((B, T), pad, dtype=torch.long)
        mask = torch.zeros(B, T, dtype=torch.long)
        for i, r in enumerate(rows):
            ids[i, : len(r)] = torch.tensor(r)
            mask[i, : len(r)] = 1
        return {
            "pixel_values": pix,
            "image_grid_thw": grid,
            "input_ids": ids,
            "attention_mask": mask,
            "prompt_len": torch.tensor(plen),
            "gain_len": torch.tensor(glen),
        }

    def _lm(self, **kw: Any) -> Any:
        if "cache" in kw:
            kw[self._cache_kw] = kw.pop("cache")
        return self.vlm.model(**kw)

    # --------------------------------------------------------------------------------------- training
    def forward_train(self, batch: dict[str, Tensor], use_gain: bool = True) -> BackboneOutput:
        ids, mask = batch["input_ids"], batch["attention_mask"]
        mm = (ids == self.image_token_id).int()
        out = self._lm(
            input_ids=ids,
            attention_mask=mask,
            pixel_values=batch["pixel_values"],
            image_grid_thw=batch["image_grid_thw"],
            mm_token_type_ids=mm,
            use_cache=False,
        )
        h = out.last_hidden_state
        valid = mask.bool()
        if not use_gain:
            valid = valid & (torch.arange(ids.shape[1], device=ids.device)[None] < batch["prompt_len"][:, None])
            return BackboneOutput(cond=h, cond_mask=valid, gain_logits=None, gain_targets=None)
        sel_b, sel_t, tgt = [], [], []
        for b in range(ids.shape[0]):
            P, n = int(batch["prompt_len"][b]), int(batch["gain_len"][b])
            for j in range(n + 1):  # the position P−1+j predicts g_{j+1}, the last one <|im_end|>
                sel_b.append(b)
                sel_t.append(P - 1 + j)
                tgt.append(int(ids[b, P + j]) if j < n else self.eos_id)
        dev = h.device
        logits = self.vlm.lm_head(h[torch.tensor(sel_b, device=dev), torch.tensor(sel_t, device=dev)])
        return BackboneOutput(cond=h, cond_mask=valid, gain_logits=logits[None], gain_targets=torch.tensor([tgt], device=dev))

    # -------------------------------------------------------------------------------------- inference
    def encode(self, image: Any, intent: str) -> QwenPrefix:
        dev = self.pixel_mean.device  # inputs follow the model (CUDA when it was moved there)
        b = {k: v.to(dev) for k, v in self.prepare_batch(image, [intent]).items()}
        ids = b["input_ids"]
        out = self._lm(
            input_ids=ids,
            pixel_values=b["pixel_values"],
            image_grid_thw=b["image_grid_thw"],
            mm_token_type_ids=(ids == self.image_token_id).int(),
            use_cache=True,
        )
        h = out.last_hidden_state
        return QwenPrefix(cache=out.past_key_values, hidden=h, last_logits=self.vlm.lm_head(h[:, -1]))

    def prefix_condition(self, prefix: QwenPrefix) -> Tensor:
        return prefix.hidden

    def generate(self, prefix: QwenPrefix, max_new_tokens: int | None = None) -> GainResult:
        """Greedy decoding through the KV cache; H_{x,g} = [H_prompt; H(g₁ … gₙ)]."""
        limit = min(max_new_tokens or self.max_gain_tokens, self.max_gain_tokens)
        cache, logits = prefix.cache, prefix.last_logits
        ids: list[int] = []
        hs = [prefix.hidden]
        for _ in range(limit):
            token = int(torch.argmax(logits[0]))
            if token == self.eos_id:
                break
            ids.append(token)
            out = self._lm(input_ids=torch.tensor([[token]], device=logits.device), cache=cache, use_cache=True)
            cache = out.past_key_values
            hs.append(out.last_hidden_state)
            logits = self.vlm.lm_head(out.last_hidden_state[:, -1])
        text = self.tokenizer.decode(ids, skip_special_tokens=True)
        return GainResult(ids=ids, text=text, cond=torch.cat(hs, dim=1))

    # ------------------------------------------------------------------------------------- checkpoint
    def saved_key(self, key: str) -> bool:
        """Whether a state-dict key (relative to this module) goes into a LIME checkpoint."""
        if self.config.lora_rank > 0:
            return "lora_" in key or (self.config.lm_finetuned and not key.startswith("vlm.model.visual."))
        return not key.startswith("vlm.model.visual.") or not self.config.freeze_vision

    def to_json(self) -> dict:
        return {"type": self.name, "config": asdict(self.config)}

    @classmethod
    def from_json(cls, d: dict) -> Qwen3VLBackbone:
        return cls(Qwen3VLBackboneConfig(**d["config"]))
