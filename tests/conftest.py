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
    from lime_sim.world.backend import make_backend

    be = make_backend("pybullet")
    be.load_scene(studio_scene)
    yield be
    be.close()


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
