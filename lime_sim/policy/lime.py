"""The ``lime`` policy: a trained LIME model behind the ``CameraMotionPolicy`` interface.

Without ``checkpoint`` it loads the shipped default ``lime_sim/checkpoints/lime-small/``; if that is
absent it fails and says how to train one. Random weights only with ``allow_random_init=True``
(tests and benchmarks), never silently.
"""

from __future__ import annotations

import math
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

    zoom: the magnification of the pointer's close-ups (:mod:`lime_sim.policy.zoom`; 0 = none; 2, chosen on the
    val benchmark): when the whole image's pointer says "not in view" (probability ≥ ``zoom_below``), zoomed virtual
    views of the same image tile its field of view and, if the pointer sees the target in one (below
    ``zoom_accept``, 0.05), the policy answers from that close-up. zoom_overrule: when the whole image's pointer
    does see the target, the close-ups are looked at too, and a close-up that sees it (below ``zoom_accept``) more
    confidently than the whole image and points more than ``zoom_overrule`` pixels of the camera image away from where
    the whole image points overrules it (0 = never; 40, chosen on the val benchmark: SR 60.5 against 57.4). It reads
    the camera image and its intrinsics only; a model without a target pointer answers from the whole image.
    """

    spec_field: ClassVar[str | None] = "checkpoint"  # lime@CKPT_DIR
    spec_metavar: ClassVar[str] = "CHECKPOINT_DIR"
    #: the model reads only the image; with the verifier (``verify``) a config also reads the depth (``__post_init__``)
    observation_fields: ClassVar[tuple[str, ...]] = ("rgb",)

    checkpoint: str | None = None
    max_gain_tokens: int = 128
    noise_scale: float | None = None
    threads: int | None = None
    device: str = "cpu"  # cpu, cuda, cuda:N or auto (CUDA when present)
    allow_random_init: bool = False
    random_init: dict[str, Any] = field(default_factory=dict)
    zoom: float = 2.0
    zoom_below: float = 0.5
    zoom_accept: float = 0.05
    zoom_overrule: float = 40.0
    #: the category verifier (:mod:`lime_sim.policy.verifier`): when on, the pointer also says how likely the pointed
    #: pixel shows an object of the category the intent names (``pointer["verified"]``, from the camera's RGB and depth
    #: image there; absent when the intent names no category the verifier knows or the pointed pixel has no depth);
    #: ``verifier``: its checkpoint (None: the shipped one)
    verify: bool = False
    verifier: str | None = None

    def __post_init__(self) -> None:
        if self.max_gain_tokens < 1:
            raise ValueError(f"LimePolicyConfig.max_gain_tokens must be ≥ 1, got {self.max_gain_tokens}")
        if self.noise_scale is not None and not 0.0 < float(self.noise_scale) <= 4.0:
            raise ValueError(f"LimePolicyConfig.noise_scale must be in (0, 4], got {self.noise_scale}")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"LimePolicyConfig.threads must be ≥ 1, got {self.threads}")
        if not (self.device in ("cpu", "cuda", "auto") or str(self.device).startswith("cuda:")):
            raise ValueError(f"LimePolicyConfig.device must be cpu, cuda, cuda:N or auto, got {self.device!r}")
        if not (self.zoom == 0 or 1.0 < float(self.zoom) <= 4.0):
            raise ValueError(f"LimePolicyConfig.zoom must be 0 (no close-ups) or in (1, 4], got {self.zoom}")
        if not (0.0 < self.zoom_accept <= self.zoom_below <= 1.0):
            raise ValueError("LimePolicyConfig: need 0 < zoom_accept ≤ zoom_below ≤ 1, got "
                             f"zoom_accept={self.zoom_accept}, zoom_below={self.zoom_below}")
        if not self.zoom_overrule >= 0.0:
            raise ValueError(f"LimePolicyConfig.zoom_overrule must be ≥ 0 pixels (0 = never), got {self.zoom_overrule}")
        if self.verify:  # the verifier's crops are metric: it reads the depth at the pointed pixel
            object.__setattr__(self, "observation_fields", ("rgb", "depth"))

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
        prefix, close = self._look(observation, intent)
        ms_encode = (time.perf_counter() - t0) * 1e3  # the whole image and, when looked at, the close-ups
        image, view = observation.rgb, None
        zinfo: dict[str, Any] = {}
        if close is not None:
            image, view, zinfo = close
            prefix = zinfo["prefix"]  # the close-up, already encoded
        pred = self.model.predict(image, intent, int(n_samples), gen, self.config.max_gain_tokens,
                                  noise_scale=self.config.noise_scale, prefix=prefix)
        if not np.all(np.isfinite(pred.psi)):
            raise ValueError("LIME produced non-finite pose samples; refusing to return them")
        try:
            T = psi_inverse(pred.psi)
        except ValueError as e:  # degenerate rotation columns
            raise ValueError(f"LIME produced a degenerate pose sample: {e}") from e
        if view is not None:
            from lime_sim.policy.zoom import to_camera_poses

            T = to_camera_poses(T, view)
            assert pred.pointer is not None
            pred.pointer.update(_camera_pointer(zinfo))
        if self.config.verify and pred.pointer is not None:
            self._verify(observation, intent, pred.pointer)
        return Proposal(
            T_cam_target=T,
            gain_text=pred.gain_text,
            ms_total=(time.perf_counter() - t0) * 1e3,
            ms_encode=ms_encode + pred.ms_encode,
            ms_gain=pred.ms_gain,
            ms_head=pred.ms_head,
            info={"gain_ids": pred.gain_ids, **({"pointer": pred.pointer} if pred.pointer is not None else {})},
        )

    def _verify(self, observation: Observation, intent: str, pointer: dict) -> None:
        """Add the category verifier's probability at the pointed pixel to ``pointer`` (``verified``)."""
        from lime_sim.policy.verifier import SHIPPED, shipped_verifier

        depth = getattr(observation, "depth", None)
        if depth is None or not {"u", "v"} <= set(pointer):
            return
        v = shipped_verifier(self.config.verifier or SHIPPED)
        p = v.intent_prob(observation.rgb, depth, float(observation.intrinsics.fx), float(pointer["u"]),
                          float(pointer["v"]), intent)
        if p is not None:
            pointer["verified"] = round(p, 4)

    def pointer(self, observation: Observation, intent: str) -> dict | None:
        """Where the policy's target pointer puts the named object in this view (``not_in_view``, ``(u, v)`` over the
        camera image), close-ups included, without generating a gain or samples; None for a model without a pointer."""
        prefix, close = self._look(observation, intent)
        if close is None:
            return self.model.pointer_of(prefix)
        info = close[2]
        return {**info["pointer"], **_camera_pointer(info)}

    def _look(self, observation: Observation, intent: str) -> tuple[Any, tuple[np.ndarray, Any, dict] | None]:
        """The whole image encoded, and the close-up to answer from (None: none looked at or none sees the target)."""
        prefix = self.model.encode(observation.rgb, intent)
        return prefix, (self._close_up(observation, intent, prefix) if self.config.zoom else None)

    def _grid(self) -> tuple[int, int]:
        """(rows, cols) of the pointer's patch grid."""
        rows, cols = self.model.backbone.config.grid
        return int(rows), int(cols)

    def _close_up(self, observation: Observation, intent: str, prefix: Any) -> tuple[np.ndarray, Any, dict] | None:
        """The close-up to answer from (its image, view and a summary), or None: the whole image's pointer sees the
        target, or no close-up does (:mod:`lime_sim.policy.zoom`)."""
        from lime_sim.policy.zoom import close_ups, render, to_camera_uv, uv_to_pixel

        full = self.model.pointer_of(prefix)
        if full is None:
            return None
        sees = full["not_in_view"] < self.config.zoom_below
        if sees and not self.config.zoom_overrule:
            return None
        bc = getattr(self.model.backbone, "config", None)
        intr = observation.intrinsics
        w, h = int(getattr(bc, "image_width", intr.width)), int(getattr(bc, "image_height", intr.height))
        best = None
        for k, view in enumerate(close_ups(intr, float(self.config.zoom), w, h)):
            img = render(observation.rgb, intr, view)
            pre = self.model.encode(img, intent)
            p = self.model.pointer_of(pre)
            if p is not None and p["not_in_view"] < self.config.zoom_accept and (best is None or p["not_in_view"] < best[0]):
                best = (p["not_in_view"], k, img, view, p, pre)
        if best is None:
            return None
        _, k, img, view, p, pre = best
        grid = self._grid()
        uv = to_camera_uv(p["u"], p["v"], intr, view, grid)  # where the close-up points, over the camera image
        if sees:  # the whole image sees the target: a close-up overrules it only more confident and elsewhere
            here = uv_to_pixel(full["u"], full["v"], grid, intr.width, intr.height)
            there = uv_to_pixel(*uv, grid, intr.width, intr.height)
            if not (p["not_in_view"] < full["not_in_view"]
                    and math.dist(here, there) > self.config.zoom_overrule):
                return None
        return img, view, {"view": k, "zoom": float(self.config.zoom), "centre_px": [round(c, 1) for c in view.centre],
                           "not_in_view_whole": round(float(full["not_in_view"]), 4), "pointer": p, "prefix": pre,
                           "camera_uv": uv}


#: the entries of a close-up's summary (:meth:`LimePolicy._close_up`) that are not reported under ``close_up``
_CLOSE_UP_PRIVATE = ("pointer", "prefix", "camera_uv")


def _camera_pointer(info: dict) -> dict:
    """The pointer fields a close-up answer reports: its (u, v) over the camera image and the close-up's summary."""
    u, v = info["camera_uv"]
    return {"u": u, "v": v, "close_up": {k: val for k, val in info.items() if k not in _CLOSE_UP_PRIVATE}}
