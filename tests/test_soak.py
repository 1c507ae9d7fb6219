"""Soak (slow; `pytest -m slow tests/test_soak.py`): an evaluation killed with SIGKILL at random points and resumed
each time ends with the same episode records as one uninterrupted run (timings aside)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARGS = ["--policies", "random,explorer", "--subset", "quick", "--runs", "1", "--max-steps", "3", "--workers", "2", "--quiet"]
TIMING_KEYS = {"timing", "ms", "seconds", "wall_s", "elapsed_s", "ms_total", "ms_encode", "ms_gain", "ms_head", "planning_s"}


def _strip(o):
    if isinstance(o, dict):
        return {k: _strip(v) for k, v in o.items() if k not in TIMING_KEYS and not k.endswith(("_ms", "_s", "_seconds"))}
    if isinstance(o, list):
        return [_strip(v) for v in o]
    return o


def _records(run_dir: str) -> dict:
    out = {}
    with open(os.path.join(run_dir, "episodes.jsonl")) as f:
        for line in f:
            if line.strip():
                r = json.loads(line)
                out[r["episode_id"]] = _strip({k: v for k, v in r.items() if k not in ("out_dir", "artefacts")})
    return out


def _cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "lime_sim.cli.main", "evaluate", *args], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)


@pytest.mark.slow
def test_killed_and_resumed_evaluation_equals_the_uninterrupted_one(tmp_path):
    ref = tmp_path / "ref"
    p = _cli(*ARGS, "--out", str(ref))
    assert p.wait(timeout=1800) == 0, p.stderr.read()
    want = _records(str(ref))
    assert len(want) == 60

    out = tmp_path / "killed"
    rng = np.random.default_rng(7)
    p = _cli(*ARGS, "--out", str(out))
    kills = 0
    while True:
        try:
            rc = p.wait(timeout=float(rng.uniform(3.0, 12.0)))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)  # the whole group: parent and its workers
            p.wait()
            kills += 1
            time.sleep(0.5)
            p = _cli("--resume", str(out), "--quiet")
            continue
        assert rc == 0, p.stderr.read()
        break
    assert kills >= 1
    got = _records(str(out))
    assert got.keys() == want.keys()
    for k in want:
        assert got[k] == want[k], f"episode {k} differs after {kills} kills"
