import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def studio_scene():
    from lime_sim.world.catalog import load_scene

    return load_scene(os.path.join(REPO, "scenes", "studio.yaml"))


@pytest.fixture(scope="session")
def studio_backend(studio_scene):
    """A TinyRenderer backend: a session-long backend must not hold the process's one EGL renderer, or episodes that
    ask for "auto" later in the session would silently render with TinyRenderer (and differ from a fresh process)."""
    from lime_sim.world.backend import make_backend

    be = make_backend("pybullet", renderer="tiny")
    be.load_scene(studio_scene)
    yield be
    be.close()


#: one room and one box on its floor: the scene the scanning-volume tests look at
BOX_ROOM = {"name": "r", "footprint": [0, 0, 5, 4], "height": 2.6}


@pytest.fixture(scope="module")
def box_scene():
    """(scene, loaded pybullet backend) of a 5 × 4 m room with a brown box at (2.5, 2.0)."""
    from lime_sim.world import build_scene, make_backend, parse_scene

    scene = build_scene(parse_scene({"name": "t", "rooms": [BOX_ROOM], "objects": [
        {"name": "box", "category": "box", "color": "brown", "position": [2.5, 2.0]}]}))
    be = make_backend("pybullet", renderer="tiny")  # not the process's EGL renderer (see studio_backend)
    be.load_scene(scene)
    yield scene, be
    be.close()


def run_scan_episode(cfg, out: str) -> tuple[str, dict, dict]:
    """Run one scan episode config into ``out``; (the run folder, its record (asserted ok), its ``recon/metrics.json``)."""
    import json

    from lime_sim.tasks.runs import RunConfig, run

    d = run(RunConfig(task="scan", episodes=1, episode=cfg), out=out, quiet=True)
    with open(os.path.join(d, "episodes.jsonl")) as f:
        rec = json.loads(f.readline())
    assert rec["status"] == "ok", rec.get("error")
    with open(os.path.join(d, "episodes", "ep_00000", "recon", "metrics.json")) as f:
        return d, rec, json.load(f)


#: test files whose run (not skip) CI logs should show in one line each (issue 18: the qwen3-vl path is tested)
_REPORTED = {"test_policy_qwen.py": "qwen3-vl backbone (transformers)", "test_view.py": "Rerun viewer",
             "test_serve.py": "policy server", "test_fuzz.py": "fuzz suite"}


def pytest_terminal_summary(terminalreporter):
    counts: dict[str, dict[str, int]] = {}
    for outcome in ("passed", "failed", "skipped", "error"):
        for rep in terminalreporter.stats.get(outcome, []):
            f = os.path.basename(getattr(rep, "fspath", "") or rep.nodeid.split("::")[0])
            if f in _REPORTED and (rep.when == "call" or outcome == "skipped"):
                counts.setdefault(f, {}).setdefault(outcome, 0)
                counts[f][outcome] += 1
    for f, label in _REPORTED.items():
        c = counts.get(f, {})
        if c:
            terminalreporter.write_line(f"{label} tests ({f}): " + ", ".join(f"{n} {k}" for k, n in sorted(c.items())))
