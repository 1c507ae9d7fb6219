"""The LIME model: backbone (encode + gain decoder) + flow-matching pose head (paper §3).

Training batch (built by :meth:`LimeModel.make_batch`, or by hand for the ``small`` backbone):

=============== ============================== ==================================================
key             type / shape                   meaning
=============== ============================== ==================================================
``images``      uint8 (B, H, W, 3)             RGB start frames (any size: resized to the
                or float (B, 3, h, w) in [0,1] backbone's input size ``h × w``)
``intent_ids``  int64 (B, Li), 0 = pad         intent word ids (``backbone.tokenize_intent``)
``gain_ids``    int64 (B, Lg), 0 = pad         gain word ids then ``<eos>`` (``tokenize_gain``);
                                               unused when ``use_gain=False``
``psi``         float (B, 9)                   ψ(T_cam_target), *raw* (the model normalises it
                                               with the statistics stored in the checkpoint)
=============== ============================== ==================================================

Loss: L = L_gain + λ_pose·L_pose with λ_pose = 1, L_gain the teacher-forced token cross-entropy and
L_pose the flow-matching loss on **detached** H_{x,g} plus N(0, 0.01²) noise, so the pose loss trains
only the head (its condition projection included). ``pose_grad=True`` (not the paper's recipe) lets the
pose loss reach the backbone too: the paper's backbone is a pretrained VLM whose features already
encode where things are, while the small backbone is trained from scratch and, with detached states,
learns its features from the gain captions alone. ``use_gain=False`` is the paper's "w/o gain"
ablation: no gain tokens, no gain loss, the head sees H_x alone.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from lime_sim.geometry.se3 import psi as psi_of
from lime_sim.policy.backbones import get_backbone_class
from lime_sim.policy.flow import FlowHead, FlowHeadConfig, flow_matching_loss, sample


@dataclass
class LimeModelConfig:
    """Training-time switches of the LIME model (the architecture lives in the backbone and head configs)."""

    use_gain: bool = True
    lambda_pose: float = 1.0
    hidden_noise: float = 0.01  # std of the noise added to the detached H_{x,g} in training
    noise_draws: int = 1  # (t, ε) draws per example and step; the head is cheap, the backbone is not
    max_gain_tokens: int = 128
    pose_grad: bool = False  # True: the pose loss also trains the backbone (H_{x,g} not detached)
    #: weight of the training-time grounding losses (backbones with a target pointer, batches with
    #: ``ptr_target``): cross-entropy of the pointer against the named target's patch mask (or "not in
    #: view") plus half the squared error of the predicted target direction. Inference stays RGB + intent.
    lambda_aux: float = 0.5
    #: teacher-forced gain *inputs* replaced by random words with this probability (training only), so the
    #: pose head cannot lean on a word the model may not generate at inference (cheap scheduled sampling)
    gain_input_noise: float = 0.0
    #: the head predicts ψ in the *pointer frame*: the start camera turned about its vertical axis toward the
    #: bearing where the model's own target pointer says the named object is, θ̂ = (1 − p_absent)·atan(k·u)
    #: (u the pointer's expected column in [−1, 1], k = ``pointer_frame_tan``). Training rotates the labels into
    #: that frame with the (detached) predicted θ̂, inference rotates the samples back, so "walk up to it" is
    #: the same canonical motion wherever the object is in the image. Needs a backbone with a pointer.
    pointer_frame: bool = False
    pointer_frame_tan: float = 1.0  # ≈ tan(hfov/2) of the training cameras times the patch-centre span

    def __post_init__(self) -> None:
        if (self.lambda_pose < 0 or self.hidden_noise < 0 or self.noise_draws < 1 or self.max_gain_tokens < 1
                or self.lambda_aux < 0 or not 0 <= self.gain_input_noise < 1
                or not 0.05 <= self.pointer_frame_tan <= 20):
            raise ValueError(f"invalid LimeModelConfig: {self}")


@dataclass
class Normalization:
    """Per-dimension mean/std of the ψ targets (stored in the checkpoint JSON).

    The default mean is ψ(I), so an untrained head (zero output projection) proposes "stay".
    """

    mean: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    std: list[float] = field(default_factory=lambda: [1.0] * 9)

    def __post_init__(self) -> None:
        if len(self.mean) != 9 or len(self.std) != 9:
            raise ValueError("Normalization needs 9 means and 9 stds")
        if not all(np.isfinite(self.mean)) or not all(s > 0 and np.isfinite(s) for s in self.std):
            raise ValueError(f"Normalization must be finite with positive std, got {self}")

    @classmethod
    def fit(cls, psi: Any, min_std: float = 1e-3) -> Normalization:
        p = np.asarray(psi, dtype=np.float64).reshape(-1, 9)
        return cls(p.mean(0).tolist(), np.maximum(p.std(0), min_std).tolist())


@dataclass
class Prediction:
    """One inference: gain text (None w/o gain), raw ψ samples (n, 9) float64 and the stage timings (ms)."""

    gain_text: str | None
    gain_ids: list[int]
    psi: np.ndarray
    ms_encode: float
    ms_gain: float
    ms_head: float
    #: backbones with a target pointer: where the model believes the named target is in the input image —
    #: {"not_in_view": p, "u": …, "v": …} with (u, v) the expected patch centre in [−1, 1] (x right, y down)
    pointer: dict | None = None


class LimeModel(nn.Module):
    """Backbone + flow head. ``training_loss(batch)`` for training, ``predict(...)`` for inference."""

    backbone: Any  # a Backbone (lime_sim.policy.backbones), an nn.Module
    _mean: torch.Tensor  # ψ's normalisation statistics (buffers, see set_normalization)
    _std: torch.Tensor

    def __init__(
        self,
        backbone: nn.Module,
        head_config: FlowHeadConfig,
        config: LimeModelConfig | None = None,
        normalization: Normalization | None = None,
    ) -> None:
        super().__init__()
        self.config = config or LimeModelConfig()
        self.backbone = backbone
        if head_config.cond_dim != backbone.hidden_size:
            raise ValueError(
                f"head cond_dim {head_config.cond_dim} ≠ backbone hidden size {backbone.hidden_size}"
            )
        if head_config.global_last and not getattr(getattr(backbone, "config", None), "pointer", False):
            raise ValueError("head global_last=True reads the last condition token as the target pointer, but the "
                             f"backbone {type(backbone).__name__} has no target pointer (pointer=False)")
        if self.config.pointer_frame and not getattr(getattr(backbone, "config", None), "pointer", False):
            raise ValueError("LimeModelConfig.pointer_frame=True turns the pose frame toward the target pointer, but the "
                             f"backbone {type(backbone).__name__} has no target pointer (pointer=False)")
        self.head = FlowHead(head_config)
        self.set_normalization(normalization or Normalization())

    def set_normalization(self, normalization: Normalization) -> None:
        """ψ's normalisation statistics, kept as (non-persistent) buffers: ``model.to(device)`` moves them with the
        weights, and the checkpoint stores them in its config, not its tensors."""
        self.normalization = normalization
        dev = self._mean.device if "_mean" in self._buffers else None
        self.register_buffer("_mean", torch.tensor(normalization.mean, dtype=torch.float32, device=dev), persistent=False)
        self.register_buffer("_std", torch.tensor(normalization.std, dtype=torch.float32, device=dev), persistent=False)

    # --------------------------------------------------------------------------------------- training
    def make_batch(
        self,
        images: Any,
        intents: list[str],
        gains: list[str] | None,
        psi: Any = None,
        T_cam_target: Any = None,
    ) -> dict[str, Tensor]:
        """A training batch from raw examples; give ``psi`` (B, 9) or ``T_cam_target`` (B, 4, 4)."""
        if (psi is None) == (T_cam_target is None):
            raise ValueError("make_batch: give exactly one of psi or T_cam_target")
        p = np.asarray(psi if psi is not None else psi_of(np.asarray(T_cam_target)), dtype=np.float32)
        batch = self.backbone.prepare_batch(images, intents, gains if self.config.use_gain else None)
        batch["psi"] = torch.from_numpy(p.reshape(-1, 9))
        return batch

    def training_loss(self, batch: dict[str, Tensor], generator: torch.Generator | None = None) -> dict[str, Tensor]:
        """{"gain": CE, "pose": flow-matching loss on (detached unless ``pose_grad``) hidden states, "total": gain + λ·pose}."""
        c = self.config
        kw = {"gain_noise": c.gain_input_noise, "generator": generator} if c.gain_input_noise > 0 and c.use_gain else {}
        out = self.backbone.forward_train(batch, use_gain=c.use_gain, **kw)
        if c.use_gain:
            assert out.gain_logits is not None and out.gain_targets is not None
            gain = F.cross_entropy(out.gain_logits.flatten(0, 1), out.gain_targets.flatten(), ignore_index=-100)
        else:
            gain = out.cond.new_zeros(())
        cond = out.cond if c.pose_grad else out.cond.detach()
        if self.training and c.hidden_noise > 0:
            noise = torch.randn(cond.shape, generator=generator, dtype=cond.dtype, device=cond.device)
            cond = cond + c.hidden_noise * noise
        psi_t = batch["psi"].float()
        if c.pointer_frame:  # labels in the frame turned toward the model's own (detached) pointer bearing
            assert out.aux is not None
            psi_t = rotate_psi_yaw(psi_t, -self.pointer_yaw(out.aux["pointer_logits"].detach().float().softmax(-1)))
        y = (psi_t - self._mean) / self._std
        cache = self.head.condition(cond, out.cond_mask)
        pose = flow_matching_loss(self.head, y, cache, generator=generator, draws=c.noise_draws)
        res = {"gain": gain, "pose": pose, "total": gain + c.lambda_pose * pose}
        if out.aux is not None and "ptr_target" in batch:
            ptr, dirl = grounding_losses(out.aux, batch)
            res.update(pointer=ptr, direction=dirl)
            res["total"] = res["total"] + c.lambda_aux * (ptr + 0.5 * dirl)
        return res

    # -------------------------------------------------------------------------------------- inference
    @torch.inference_mode()
    def predict(
        self, image: Any, intent: str, n_samples: int, generator: torch.Generator, max_gain_tokens: int | None = None,
        noise_scale: float | None = None, prefix: Any = None,
    ) -> Prediction:
        """Encode, generate the gain greedily (KV cache), draw ``n_samples`` ψ in one batch. Raw ψ (n, 9).

        ``noise_scale``: the sampler's starting-noise std (default: the head config's, 1 = the paper's);
        ``prefix``: the image and intent already encoded (:meth:`encode`), so they are not encoded twice."""
        import time

        t0 = time.perf_counter()
        prefix = self.backbone.encode(image, intent) if prefix is None else prefix
        t1 = time.perf_counter()
        if self.config.use_gain:
            g = self.backbone.generate(prefix, max_gain_tokens or self.config.max_gain_tokens)
            cond, text, ids = g.cond, g.text, g.ids
        else:
            cond, text, ids = self.backbone.prefix_condition(prefix), None, []
        t2 = time.perf_counter()
        yaw = self.prefix_yaw(prefix)
        psi_n = self.sample_head(cond, n_samples, generator, yaw=yaw, noise_scale=noise_scale)
        t3 = time.perf_counter()
        pointer = self.pointer_of(prefix)
        if pointer is not None and self.config.pointer_frame:
            pointer["frame_yaw"] = yaw
        return Prediction(
            pointer=pointer,
            gain_text=text,
            gain_ids=ids,
            psi=psi_n,
            ms_encode=(t1 - t0) * 1e3,
            ms_gain=(t2 - t1) * 1e3,
            ms_head=(t3 - t2) * 1e3,
        )

    @torch.inference_mode()
    def encode(self, image: Any, intent: str) -> Any:
        """The encoded image and intent (the backbone's prefix: H_x, the KV cache, the pointer if it has one)."""
        return self.backbone.encode(image, intent)

    def pointer_of(self, prefix: Any) -> dict | None:
        """The target pointer of an encoded prefix: ``not_in_view`` and the expected patch centre ``(u, v)`` in
        [−1, 1]; None for a backbone without a pointer."""
        probs = getattr(prefix, "pointer_probs", None)
        if probs is None:
            return None
        p = probs[0].double()
        uv = (p[:-1, None] * self.backbone.ptr_uv.double()).sum(0) / p[:-1].sum().clamp(min=1e-9)
        return {"not_in_view": float(p[-1]), "u": float(uv[0]), "v": float(uv[1])}

    def pointer_yaw(self, probs: Tensor) -> Tensor:
        """θ̂ (B,) of the pointer frame from pointer probabilities (B, P + 1): (1 − p_absent)·atan(k·u)."""
        pv = probs[:, :-1]
        u = (pv @ self.backbone.ptr_uv[:, 0].to(pv)) / pv.sum(-1).clamp(min=1e-9)
        return (1.0 - probs[:, -1]) * torch.atan(self.config.pointer_frame_tan * u)

    def prefix_yaw(self, prefix: Any) -> float:
        """The pointer-frame yaw of one encoded prefix (0 when the model has no pointer frame)."""
        if not self.config.pointer_frame:
            return 0.0
        return float(self.pointer_yaw(prefix.pointer_probs.detach().float())[0])

    @torch.inference_mode()
    def sample_head(self, cond: Tensor, n_samples: int, generator: torch.Generator, yaw: float = 0.0,
                    noise_scale: float | None = None) -> np.ndarray:
        """Raw ψ samples (n, 9) float64 for one condition H_{x,g} (1, L, D): project K/V once, then Euler.

        ``yaw``: the pointer-frame angle the head's samples are rotated back from (:meth:`prefix_yaw`);
        ``noise_scale`` < 1 starts the integration from N(0, noise_scale²) (a sampling temperature; default: the
        head config's)."""
        if noise_scale is None:
            noise_scale = self.head.config.noise_scale
        cache = self.head.condition(cond.float())
        eps = None if noise_scale == 1.0 else noise_scale * torch.randn(1, n_samples, self.head.config.pose_dim, generator=generator)
        z = sample(self.head, cache, n_samples, generator=generator, eps=eps)[0].float().cpu()
        p = (z * self._std.cpu() + self._mean.cpu()).double()
        if yaw:
            p = rotate_psi_yaw(p, torch.tensor(yaw, dtype=torch.float64))
        return p.numpy()

    # ------------------------------------------------------------------------------------- checkpoint
    def checkpoint_state(self) -> dict[str, Tensor]:
        """The tensors a checkpoint stores: everything, except frozen base weights a backbone re-reads
        from its own files (``backbone.saved_key``)."""
        keep = getattr(self.backbone, "saved_key", None)
        return {
            k: v
            for k, v in self.state_dict().items()
            if keep is None or not k.startswith("backbone.") or keep(k[len("backbone.") :])
        }

    def architecture(self) -> dict:
        """Everything needed to rebuild this model without weights (saved in the checkpoint JSON)."""
        return {
            "type": type(self).__name__,
            "backbone": self.backbone.to_json(),
            "head": self.head.config.to_dict(),
            "model": asdict(self.config),
        }

    @classmethod
    def from_architecture(cls, arch: dict, normalization: Normalization | None = None) -> LimeModel:
        if arch.get("type") != cls.__name__:
            raise ValueError(f"checkpoint model type {arch.get('type')!r} is not {cls.__name__!r}")
        bb = get_backbone_class(arch["backbone"]["type"]).from_json(arch["backbone"])
        return cls(bb, FlowHeadConfig(**arch["head"]), LimeModelConfig(**arch["model"]), normalization)


def rotate_psi_yaw(psi: Tensor, yaw: Tensor) -> Tensor:
    """ψ of R_y(yaw)·T: translation and both rotation columns turned about the camera's y axis (down) by ``yaw``
    (positive = toward +x, the image's right). psi (..., 9), yaw broadcastable to psi's leading dims."""
    c, s = torch.cos(yaw).to(psi)[..., None], torch.sin(yaw).to(psi)[..., None]
    v = psi.unflatten(-1, (3, 3))  # (..., 3 vectors, xyz)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return torch.stack([c * x + s * z, y, -s * x + c * z], dim=-1).flatten(-2)


def grounding_losses(aux: dict, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
    """Pointer cross-entropy against the soft target ``ptr_target`` (B, P + 1) on rows with ``ptr_mask``,
    and the squared error of ``target_dir`` against ``dir_target`` (B, 4) on rows with ``dir_mask``."""
    logits = aux["pointer_logits"].float()
    tgt = batch["ptr_target"].float()
    if tgt.shape != logits.shape:
        raise ValueError(f"ptr_target {tuple(tgt.shape)} does not match the pointer logits {tuple(logits.shape)}")
    m = batch["ptr_mask"].float()
    ce = -(tgt * logits.log_softmax(-1)).sum(-1)
    ptr = (ce * m).sum() / m.sum().clamp(min=1.0)
    dm = batch["dir_mask"].float()
    se = ((aux["target_dir"].float() - batch["dir_target"].float()) ** 2).sum(-1)
    return ptr, (se * dm).sum() / dm.sum().clamp(min=1.0)


def default_head_config(backbone_hidden: int, small: bool = True) -> FlowHeadConfig:
    """The head for a backbone: the paper's size for full backbones, scaled down for the small one."""
    if not small:
        return FlowHeadConfig(cond_dim=backbone_hidden)
    return FlowHeadConfig(cond_dim=backbone_hidden, hidden=128, depth=3, heads=4, time_dim=256)


def build_small_model(
    texts: list[str],
    backbone: dict | None = None,
    head: dict | None = None,
    model: dict | None = None,
    normalization: Normalization | None = None,
    min_count: int = 1,
    subwords: bool = True,
) -> LimeModel:
    """A freshly initialised small LIME model with a vocabulary built from ``texts`` (intents and gains);
    ``subwords=False``: the tokenizer without the subword fallback (the format of the earliest checkpoints)."""
    from lime_sim.policy.backbones.small import SmallBackbone, SmallBackboneConfig
    from lime_sim.policy.tokenizer import WordTokenizer

    bb = SmallBackbone(SmallBackboneConfig(**(backbone or {})), WordTokenizer.build(texts, min_count=min_count, subwords=subwords))
    hc = default_head_config(bb.hidden_size)
    # a pointer backbone ends H_{x,g} with its target-pointer token: the head reads it globally too
    hc = FlowHeadConfig(**{**hc.to_dict(), "global_last": bool(bb.config.pointer), **(head or {}), "cond_dim": bb.hidden_size})
    return LimeModel(bb, hc, LimeModelConfig(**(model or {})), normalization)


def build_qwen_model(model_path: str, backbone: dict | None = None, head: dict | None = None, model: dict | None = None) -> LimeModel:
    """A LIME model on a local Qwen3-VL (paper-size head by default). Needs the ``[qwen]`` extra."""
    from lime_sim.policy.backbones.qwen3vl import Qwen3VLBackbone, Qwen3VLBackboneConfig

    bb = Qwen3VLBackbone(Qwen3VLBackboneConfig(model_path=model_path, **(backbone or {})))
    hc = FlowHeadConfig(**{**default_head_config(bb.hidden_size, small=False).to_dict(), **(head or {})})
    return LimeModel(bb, hc, LimeModelConfig(**(model or {})))


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
