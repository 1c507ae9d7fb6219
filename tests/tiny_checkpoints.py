"""Tiny LIME checkpoints built by the tests themselves (seeded, a few training steps, one torch thread).

The package ships only the checkpoints its commands use; a test that needs a fixed, small, frozen model (the
pinned reference runs) or an old format (a tokenizer without the subword fallback) builds one here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

INTENTS = ["look under the table", "go to the sofa", "find the red lamp", "look at the teddy bear from behind",
           "look at the sofa from above", "look around the room"]
GAINS = ["the space under the table with the chair legs", "the sofa up close, filling the view",
         "the red lamp on the shelf to the left", "the back side of the teddy bear", "the sofa seen from above",
         "the rest of the room to the left"]
BACKBONE = {"image_width": 64, "image_height": 32, "patch": 16, "stem_channels": [8, 16], "width": 64, "depth": 2,
            "heads": 4, "max_intent_tokens": 16, "max_gain_tokens": 24}
HEAD = {"hidden": 64, "depth": 2, "heads": 4, "time_dim": 64}


def _images(n: int, H: int = 90, W: int = 160) -> np.ndarray:
    out = np.full((n, H, W, 3), 40, np.uint8)
    for i in range(n):
        x0 = (i * W) // n
        out[i, :, x0 : x0 + W // n] = [(70 * i) % 256, 200 - 30 * i, 60 + 30 * i]
    return out


def _targets(n: int) -> np.ndarray:
    from lime_sim.geometry.se3 import make_T, rot_y

    return np.stack([make_T(rot_y(np.deg2rad(-40 + 20 * i)), [0.2 * i - 0.4, 0.0, 0.4 + 0.3 * i]) for i in range(n)])


def make_tiny_checkpoint(directory: str | Path, steps: int = 10, subwords: bool = True, seed: int = 0) -> Path:
    """Train a tiny LIME for ``steps`` steps on six synthetic examples and save it to ``directory``.

    ``subwords=False`` gives the tokenizer format of checkpoints saved before the subword fallback."""
    import torch

    from lime_sim.geometry.se3 import psi
    from lime_sim.policy.checkpoint import save_checkpoint
    from lime_sim.policy.model import Normalization, build_small_model

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(seed)
        model = build_small_model(INTENTS + GAINS, backbone=BACKBONE, head=HEAD, model={"noise_draws": 2},
                                  subwords=subwords)
        T = _targets(len(INTENTS))
        model.set_normalization(Normalization.fit(psi(T)))
        batch = model.make_batch(_images(len(INTENTS)), INTENTS, GAINS, T_cam_target=T)
        opt = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
        g = torch.Generator().manual_seed(seed)
        model.train()
        for _ in range(steps):
            out = model.training_loss(batch, generator=g)
            opt.zero_grad()
            out["total"].backward()
            opt.step()
        model.eval()
        return Path(save_checkpoint(model, directory, provenance={"data": "tests/tiny_checkpoints.py", "steps": steps,
                                                                  "version": f"tiny-{seed}"}))
    finally:
        torch.set_num_threads(before)
