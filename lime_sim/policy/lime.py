"""The ``lime`` policy: a trained LIME model behind the ``CameraMotionPolicy`` interface.

Without ``checkpoint`` it loads the shipped default ``lime_sim/checkpoints/lime-small/``; if that is
absent it fails and says how to train one. Random weights only with ``allow_random_init=True``
(tests and benchmarks), never silently.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from lime_sim.observation import Observation
from lime_sim.policy.base import POLICIES, PolicyConfig, Proposal, check_request

if TYPE_CHECKING:
    import torch

DEFAULT_CHECKPOINT = Path(__file__).resolve().parent.parent / "checkpoints" / "lime-small"


class MissingCheckpointError(FileNotFoundError):
    """No LIME checkpoint was given and no default one ships with the package."""


@POLICIES.register("lime")
@dataclass
class LimePolicyConfig(PolicyConfig):
    """Settings of the LIME policy.

    checkpoint: directory with ``config.json`` + ``model.safetensors`` (default: the shipped one);
    max_gain_tokens: cap on generated gain tokens (≤ the model's own cap); noise_scale: the flow sampler's
    starting-noise std (None = the checkpoint's, itself 1 — the paper's sampler — unless chosen on val); threads: torch threads
    (None = leave torch's setting); allow_random_init: build an *untrained* small model when no
    checkpoint exists (for tests and benchmarks only); random_init: its backbone/head overrides.
    """

    spec_field: ClassVar[str | None] = "checkpoint"  # lime@CKPT_DIR
    spec_metavar: ClassVar[str] = "CHECKPOINT_DIR"
    observation_fields: ClassVar[tuple[str, ...]] = ("rgb",)  # the model reads only the image

    checkpoint: str | None = None
    max_gain_tokens: int = 128
    noise_scale: float | None = None
    threads: int | None = None
    device: str = "cpu"  # cpu, cuda, cuda:N or auto (CUDA when present)
    allow_random_init: bool = False
    random_init: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.max_gain_tokens < 1:
            raise ValueError(f"LimePolicyConfig.max_gain_tokens must be ≥ 1, got {self.max_gain_tokens}")
        if self.noise_scale is not None and not 0.0 < float(self.noise_scale) <= 4.0:
            raise ValueError(f"LimePolicyConfig.noise_scale must be in (0, 4], got {self.noise_scale}")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"LimePolicyConfig.threads must be ≥ 1, got {self.threads}")
        if not (self.device in ("cpu", "cuda", "auto") or str(self.device).startswith("cuda:")):
            raise ValueError(f"LimePolicyConfig.device must be cpu, cuda, cuda:N or auto, got {self.device!r}")

    def build(self) -> LimePolicy:
        return LimePolicy.from_config(self)


#: Vocabulary of the untrained model built by ``allow_random_init`` (any intent still works: unknown
#: words become <unk>).
_RANDOM_INIT_TEXTS = [
    "look under the table",
    "go to the sofa",
    "look at the object from a different angle",
    "find the lamp in the bedroom",
    "explore the kitchen and the hallway",
    "the next view should reveal the space under the table with the chair legs",
]


def _torch_device(name: str) -> torch.device:
    """The torch device of ``LimePolicyConfig.device`` ("auto": CUDA when present, else the CPU)."""
    import torch

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"LimePolicyConfig.device {name!r}: this machine has no CUDA device (use cpu or auto)")
    return torch.device(name)


class LimePolicy:
    name = "lime"

    def __init__(self, model: Any, config: LimePolicyConfig | None = None) -> None:
        self.model = model.eval()
        self.config = config or LimePolicyConfig()

    @classmethod
    def from_config(cls, config: LimePolicyConfig) -> LimePolicy:
        import torch

        from lime_sim.policy.checkpoint import load_checkpoint
        from lime_sim.policy.model import build_small_model

        if config.threads is not None:
            torch.set_num_threads(config.threads)
        ckpt = Path(config.checkpoint) if config.checkpoint else DEFAULT_CHECKPOINT
        if config.checkpoint is None and not (ckpt / "config.json").is_file():
            if not config.allow_random_init:
                raise MissingCheckpointError(
                    f"no LIME checkpoint given and no default one at {ckpt}. Train one with "
                    "`lime-sim mine` (mine start-goal pairs in the sandbox) then `lime-sim train` "
                    "(writes a checkpoint directory), and pass it as checkpoint=DIR / --ckpt DIR. "
                    "For tests only, allow_random_init=True builds an untrained model."
                )
            torch.manual_seed(0)
            rc = config.random_init
            model = build_small_model(
                _RANDOM_INIT_TEXTS, backbone=rc.get("backbone"), head=rc.get("head"), model=rc.get("model")
            )
            return cls(model.to(_torch_device(config.device)), config)
        return cls(load_checkpoint(ckpt).to(_torch_device(config.device)), config)

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        """Encode image + intent, generate the gain (greedy, KV cache), sample n poses from the flow head."""
        import torch

        from lime_sim.geometry.se3 import psi_inverse

        intent = check_request(observation, intent, n_samples, rng)
        t0 = time.perf_counter()
        gen = torch.Generator().manual_seed(int(rng.integers(0, 2**63 - 1)))
        pred = self.model.predict(observation.rgb, intent, int(n_samples), gen, self.config.max_gain_tokens,
                                  noise_scale=self.config.noise_scale)
        if not np.all(np.isfinite(pred.psi)):
            raise ValueError("LIME produced non-finite pose samples; refusing to return them")
        try:
            T = psi_inverse(pred.psi)
        except ValueError as e:  # degenerate rotation columns
            raise ValueError(f"LIME produced a degenerate pose sample: {e}") from e
        return Proposal(
            T_cam_target=T,
            gain_text=pred.gain_text,
            ms_total=(time.perf_counter() - t0) * 1e3,
            ms_encode=pred.ms_encode,
            ms_gain=pred.ms_gain,
            ms_head=pred.ms_head,
            info={"gain_ids": pred.gain_ids, **({"pointer": pred.pointer} if pred.pointer is not None else {})},
        )
