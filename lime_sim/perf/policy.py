"""``lime-sim perf policy``: time LIME's ``propose`` (encode + gain + 5 samples × 10 Euler steps) on CPU."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

#: Gain length forced on an *untrained* model (it never emits <eos>); about a short caption's length.
UNTRAINED_GAIN_TOKENS = 24


def bench_observation(rng: np.random.Generator, extras: dict | None = None):
    """The benchmarks' fixed 640×360 observation: RGB drawn from ``rng``, 2 m depth, empty segmentation, f = 300 px."""
    from lime_sim.geometry.camera import Intrinsics
    from lime_sim.geometry.se3 import camera_pose
    from lime_sim.observation import Observation

    H, W = 360, 640
    return Observation(rgb=rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8), depth=np.full((H, W), 2.0, np.float32),
                       seg=np.zeros((H, W), np.int32), intrinsics=Intrinsics.from_focal(W, H, 300.0),
                       T_world_cam=camera_pose([0.0, 0.0, 1.5], 0.0), extras=extras or {})


def perf_policy(
    ckpt: str | None = None,
    repeats: int = 30,
    threads: int = 2,
    n_samples: int = 5,
    warmup: int = 5,
    intent: str = "look under the table next to the sofa",
) -> dict:
    """Median / p90 ms per propose, the stages' medians, the head's sampling alone, and model sizes.

    The same policy without close-ups is timed in the same loop, alternately (``propose_ms_median_no_close_ups``),
    and the close-up search alone (:mod:`lime_sim.policy.zoom`: every close-up warped, encoded and its pointer read,
    what a propose adds whenever the close-ups are looked at: the whole image's pointer says "not in view" or, with
    ``zoom_overrule`` on, that it sees the target) as ``close_up_search_ms_median``.

    Without a checkpoint (and none shipped), an untrained small model is timed with its gain capped at
    :data:`UNTRAINED_GAIN_TOKENS` tokens; the result says so under ``"checkpoint"``.
    """
    import torch

    from lime_sim.policy.lime import DEFAULT_CHECKPOINT, LimePolicy, LimePolicyConfig
    from lime_sim.policy.model import count_parameters

    torch.set_num_threads(threads)
    trained = bool(ckpt) or (DEFAULT_CHECKPOINT / "config.json").is_file()
    cfg = LimePolicyConfig(
        checkpoint=ckpt,
        allow_random_init=not trained,
        max_gain_tokens=128 if trained else UNTRAINED_GAIN_TOKENS,
    )
    policy = LimePolicy.from_config(cfg)
    model = policy.model
    plain = LimePolicy(model, LimePolicyConfig(checkpoint=ckpt, allow_random_init=not trained,
                                               max_gain_tokens=cfg.max_gain_tokens, zoom=0.0))
    rng = np.random.default_rng(0)
    obs = bench_observation(rng)
    rows = []
    plain_ms = []
    gain_lens = []
    for i in range(warmup + repeats):
        p = policy.propose(obs, intent, n_samples, rng)
        q = plain.propose(obs, intent, n_samples, rng)
        if i >= warmup:
            rows.append((p.ms_total, p.ms_encode, p.ms_gain, p.ms_head))
            plain_ms.append(q.ms_total)
            gain_lens.append(len(p.info["gain_ids"]))
    a = np.array(rows)

    from lime_sim.policy.zoom import close_ups, render

    bc = model.backbone.config
    views = close_ups(obs.intrinsics, float(cfg.zoom or 2.0), int(getattr(bc, "image_width", 640)),
                      int(getattr(bc, "image_height", 360)))
    search_ms = []
    for i in range(warmup + repeats):
        t0 = time.perf_counter()
        for view in views:
            model.pointer_of(model.encode(render(obs.rgb, obs.intrinsics, view), intent))
        if i >= warmup:
            search_ms.append((time.perf_counter() - t0) * 1e3)

    # the head's sampling alone, on a condition of the length a propose produces
    with torch.inference_mode():
        prefix = model.backbone.encode(obs.rgb, intent)
        cond = model.backbone.generate(prefix, cfg.max_gain_tokens).cond if model.config.use_gain else prefix.hidden
    gen = torch.Generator().manual_seed(0)
    head_ms = []
    for i in range(warmup + repeats):
        t0 = time.perf_counter()
        model.sample_head(cond, n_samples, gen)
        if i >= warmup:
            head_ms.append((time.perf_counter() - t0) * 1e3)
    med = float(np.median(a[:, 0]))
    head_med = float(np.median(head_ms))
    return {
        "bench": "policy",
        "checkpoint": str(Path(ckpt).resolve()) if ckpt else (str(DEFAULT_CHECKPOINT) if trained else "random-init"),
        "threads": threads,
        "repeats": repeats,
        "n_samples": n_samples,
        "euler_steps": model.head.config.euler_steps,
        "gain_tokens_median": float(np.median(gain_lens)),
        "condition_tokens": int(cond.shape[1]),
        "propose_ms_median": round(med, 3),
        "propose_ms_p90": round(float(np.percentile(a[:, 0], 90)), 3),
        "close_ups_zoom": cfg.zoom,
        "propose_ms_median_no_close_ups": round(float(np.median(plain_ms)), 3),
        "close_ups": len(views),
        "close_up_search_ms_median": round(float(np.median(search_ms)), 3),
        "encode_ms_median": round(float(np.median(a[:, 1])), 3),
        "gain_ms_median": round(float(np.median(a[:, 2])), 3),
        "head_ms_median_in_propose": round(float(np.median(a[:, 3])), 3),
        "head_sampling_ms_median": round(head_med, 3),
        "head_share": round(head_med / med, 3) if med > 0 else None,
        "params_total": count_parameters(model),
        "params_backbone": count_parameters(model.backbone),
        "params_head": count_parameters(model.head),
    }
