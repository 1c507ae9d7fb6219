"""``lime-sim perf serve``: what serving a policy costs over calling it in-process, at 640×360."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

#: The overhead per propose the issue asks for on loopback (ms).
TARGET_OVERHEAD_MS = 10.0


def perf_serve(policy: str = "lime", repeats: int = 30, warmup: int = 3, threads: int = 1, n_samples: int = 5,
               intent: str = "look under the table next to the sofa") -> dict:
    """Median ms of a local and a remote propose of the same policy, interleaved, on the same 640×360 frame.

    The server is ``lime-sim serve`` in a child process on loopback with the same torch thread count.
    ``overhead_ms_*`` is per request: the client's round trip minus the server's own propose time
    (encode, send, decode, validate, reply); ``remote_minus_local_ms`` is the difference of the two
    medians (noisier: it also holds the two processes' run-to-run variation). ``bit_equal``: every
    remote proposal and the generator after it equal the local ones.
    """
    import os

    from lime_sim.perf.policy import bench_observation
    from lime_sim.policy.base import make_policy, parse_policy_spec
    from lime_sim.serve import wire
    from lime_sim.serve.client import encode_observation
    from lime_sim.serve.server import spawn_server

    name, _ = parse_policy_spec(policy)
    if name == "remote":
        raise ValueError("perf serve starts its own server: give the policy to serve (e.g. lime, lime@CKPT, random)")
    try:
        import torch

        torch.set_num_threads(threads)
    except ModuleNotFoundError:  # pragma: no cover - torch is a core dependency
        pass
    local = make_policy(policy, **({"threads": threads} if name == "lime" else {}))
    rng = np.random.default_rng(0)
    obs = bench_observation(rng, {"target": {"center": np.array([2.0, 0.5, 0.8]), "standoff_m": 0.8, "instance_id": 0, "size": 1.0}})
    H, W = obs.rgb.shape[:2]
    env = {"OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    with spawn_server(policy, args=("--threads", str(threads)), env=env) as proc:
        remote: Any = make_policy(f"remote@{proc.address}")  # a RemotePolicy: its fields and client are read below
        req = {"type": "propose", "obs": encode_observation(obs, remote.fields), "intent": intent, "n": n_samples,
               "rng": wire.rng_state(rng), "id": 1}
        loc, rem, over, dec = [], [], [], []
        equal = True
        for i in range(warmup + repeats):
            seed = 1000 + i
            la, ra = np.random.default_rng(seed), np.random.default_rng(seed)
            t0 = time.perf_counter()
            a = local.propose(obs, intent, n_samples, la)
            t1 = time.perf_counter()
            b = remote.propose(obs, intent, n_samples, ra)
            t2 = time.perf_counter()
            equal &= bool(np.array_equal(a.T_cam_target, b.T_cam_target) and a.gain_text == b.gain_text
                          and repr(la.bit_generator.state) == repr(ra.bit_generator.state))
            if i >= warmup:
                sm = b.info["remote"]["server_ms"]
                loc.append((t1 - t0) * 1e3)
                rem.append((t2 - t1) * 1e3)
                over.append((t2 - t1) * 1e3 - sm["propose"])
                dec.append(sm["decode"])
        remote.client.close()
    med = float(np.median(over))
    return {
        "bench": "serve",
        "policy": policy,
        "served_name": remote.name,
        "resolution": f"{W}x{H}",
        "fields_sent": ["intrinsics", "T_world_cam", *remote.fields],
        "request_bytes": len(wire.pack(req)),
        "threads": threads,
        "repeats": repeats,
        "n_samples": n_samples,
        "cpu_count": os.cpu_count(),
        "local_ms_median": round(float(np.median(loc)), 3),
        "remote_ms_median": round(float(np.median(rem)), 3),
        "remote_minus_local_ms": round(float(np.median(rem) - np.median(loc)), 3),
        "overhead_ms_median": round(med, 3),
        "overhead_ms_p90": round(float(np.percentile(over, 90)), 3),
        "server_decode_ms_median": round(float(np.median(dec)), 3),
        "target_overhead_ms": TARGET_OVERHEAD_MS,
        "within_target": med <= TARGET_OVERHEAD_MS,
        "bit_equal": equal,
    }
