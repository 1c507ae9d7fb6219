"""The package is self-contained: a wheel built from this tree, installed elsewhere, runs the demo from another
directory (robots, scenes, the benchmark and the default checkpoint come from package data, not the checkout)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # about 30 s; .ci/run runs it after `make test`
def test_wheel_installs_and_runs_the_demo_from_another_directory(tmp_path):
    wheels, target, elsewhere = tmp_path / "wheels", tmp_path / "site", tmp_path / "elsewhere"
    elsewhere.mkdir()
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels), str(REPO)],
                   check=True, capture_output=True, timeout=300)
    (whl,) = wheels.glob("lime_sim-*.whl")
    # the package ships what its commands use: the default checkpoint, its w/o-gain partner and the category verifier
    # (LIME's option), ≤ 40 MB in all
    import zipfile

    with zipfile.ZipFile(whl) as z:
        ckpts = {n.split("/")[2] for n in z.namelist() if n.startswith("lime_sim/checkpoints/") and n.count("/") >= 3}
    assert ckpts == {"lime-small", "lime-small-nogain", "verifier"}, ckpts
    assert whl.stat().st_size <= 40e6, f"the wheel is {whl.stat().st_size / 1e6:.1f} MB (at most 40 MB)"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(whl)],
                   check=True, capture_output=True, timeout=300)
    # only the installed copy is importable as lime_sim (dependencies still come from this environment)
    env = {**os.environ, "PYTHONPATH": str(target), "MPLBACKEND": "Agg"}
    env.pop("LIME_SIM_SCENES", None)
    where = subprocess.run([sys.executable, "-c", "import lime_sim, lime_sim.tasks.benchmark.generate as g, "
                            "lime_sim.embodiment.legged_arm as r, os; print(lime_sim.__file__); "
                            "print(os.path.exists(g.DEFAULT_PATH), os.path.exists(r.URDF_PATH))"],
                           cwd=elsewhere, env=env, capture_output=True, text=True, timeout=120, check=True).stdout.split()
    assert where[0].startswith(str(target)), where
    assert where[1:] == ["True", "True"], where
    out = elsewhere / "demo"
    res = subprocess.run([sys.executable, "-m", "lime_sim.cli.main", "demo", "--out", str(out), "--quiet"],
                         cwd=elsewhere, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    metrics = list(out.rglob("metrics.json"))
    assert metrics, sorted(str(p.relative_to(out)) for p in out.rglob("*"))[:40]
    m = json.loads(metrics[0].read_text())
    assert m, m
    assert not (elsewhere / "scenes").exists() and not (elsewhere / "robots").exists()
