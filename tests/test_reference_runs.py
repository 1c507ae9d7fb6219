"""Four reference runs whose records are pinned: a benchmark subset, a scan, a navigation table and a team.

Refactors of the loop, the tasks and the embodiments must leave these records unchanged (issue 17). The pinned
records live in ``tests/reference/*.json``; wall-clock fields and run-folder paths are left out, floats are
rounded to 9 significant digits.

After a deliberate behaviour change, rewrite them with ``python tests/test_reference_runs.py --write`` and say
why in the commit message.
"""

from __future__ import annotations

import json
import os
import re
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REF = os.path.join(HERE, "reference")
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)
SMALL = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}


_WALL = re.compile(r"(_ms|_s)(_|$)")  # wall-clock fields: step_ms, integrate_ms_median, wall_s, ...


def _canon(obj, root: str):
    """Records as compared: no timings, no artefact paths, the run folder replaced, floats to 9 significant digits."""
    if isinstance(obj, dict):
        return {k: _canon(v, root) for k, v in sorted(obj.items())
                if k not in ("timing", "artefacts", "created", "seconds") and not _WALL.search(k)}
    if isinstance(obj, list | tuple):
        return [_canon(v, root) for v in obj]
    if isinstance(obj, float):
        return float(f"{obj:.9g}")
    if isinstance(obj, str):
        return obj.replace(root, "<out>").replace(REPO, "<repo>")
    return obj


def _episodes(d: str) -> list[dict]:
    """Every episode record of a run folder with its step records."""
    with open(os.path.join(d, "episodes.jsonl")) as f:
        eps = sorted((json.loads(x) for x in f if x.strip()), key=lambda r: r["episode_id"])
    out = []
    for r in eps:
        p = os.path.join(d, "episodes", f"ep_{r['episode_id']:05d}", "steps.jsonl")
        steps = []
        if os.path.isfile(p):
            with open(p) as f:
                steps = [json.loads(x) for x in f if x.strip()]
        out.append({"episode": r, "steps": steps})
    return out


def run_benchmark(tmp: str) -> list[dict]:
    """Three quick-subset examples (one per family): random and a frozen tiny LIME checkpoint (built by the test,
    seeded, so no new default replaces it) for 2 steps each."""
    from tiny_checkpoints import make_tiny_checkpoint

    from lime_sim.tasks.benchmark.evaluate import evaluate_run_config
    from lime_sim.tasks.runs import RunConfig, run

    frozen = str(make_tiny_checkpoint(os.path.join(tmp, "frozen-lime")))
    # the paper's mean pinned for both, so that a new default strategy of lime's does not rewrite the reference
    rc, _ = evaluate_run_config(["random", f"lime@{frozen}"], runs=1, subset="quick", strategy="mean")
    keep, fams = [], set()
    for ov in rc.overrides:
        fam = ov["labels"]["family"]
        if ov["labels"]["method"] == "random" and fam not in fams:
            fams.add(fam)
            keep.append(ov["labels"]["example"])
    ovs = []
    for ov in rc.overrides:
        if ov["labels"]["example"] in keep:
            ovs.append({**ov, "stop": {**rc.episode.stop.model_dump(), "max_steps": 2}})
    rc = RunConfig.model_validate({**rc.model_dump(mode="json"), "overrides": ovs})
    d = run(rc, out=os.path.join(tmp, "bench"), quiet=True)
    return _canon(_episodes(d), d)


def run_scan(tmp: str) -> list[dict]:
    """The studio teddy bear, nbv, 3 views."""
    from lime_sim.tasks.runs import RunConfig, run
    from lime_sim.tasks.scan import scan_episode_config

    cfg = scan_episode_config("studio", 0, "teddy bear", "nbv", None, "first", views=3, samples=2, gif=False)
    d = run(RunConfig(task="scan", episodes=1, episode=cfg), out=os.path.join(tmp, "scan"), quiet=True)
    with open(os.path.join(d, "episodes", "ep_00000", "recon", "metrics.json")) as f:
        metrics = json.load(f)
    return _canon({"episodes": _episodes(d), "recon": metrics}, d)


def run_navigation(tmp: str) -> list[dict]:
    """A navigation table: 2 held-out episodes, the oracle and random, 2 steps each."""
    from lime_sim.tasks import navigation
    from lime_sim.tasks.nav_task import navigate_table

    navigation._DRAWN.clear()
    root = navigate_table(out=os.path.join(tmp, "nav"), workers=1, episodes=2, policies=["oracle", "random"], seed=3,
                          steps=2, renderer="tiny", quiet=True, camera=SMALL)
    return _canon({p: _episodes(os.path.join(root, p)) for p in ("oracle", "random")}, root)


def run_team_ref(tmp: str) -> dict:
    """A 2-robot cooperative scan of the studio teddy bear with the oracle, 2 rounds."""
    from lime_sim.tasks.multi import run_team, team_scan_config

    tc = team_scan_config("studio", 0, "teddy bear", 2, "oracle", rounds=2, renderer="tiny", camera=SMALL, samples=4,
                          recon=False)
    return _canon(run_team(tc), tmp)


RUNS = {"benchmark": run_benchmark, "scan": run_scan, "navigation": run_navigation, "team": run_team_ref}


def _one_thread(fn, tmp: str):
    """Run a reference with one torch thread, then restore the count: a LIME proposal's floats depend on how many
    threads sum them, and earlier tests of a suite set the count (test_serve sets 1; a fresh process has one per
    core), so the benchmark record in the suite differed from the one --write made in a fresh process."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return fn(tmp)
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("name", list(RUNS))
def test_reference_run_records_are_unchanged(name, tmp_path):
    path = os.path.join(REF, f"{name}.json")
    assert os.path.isfile(path), f"{path} missing: python tests/test_reference_runs.py --write"
    with open(path) as f:
        want = json.load(f)
    got = json.loads(json.dumps(_one_thread(RUNS[name], str(tmp_path))))
    assert got == want, f"the {name} reference run changed (see the module docstring)"


if __name__ == "__main__":  # python tests/test_reference_runs.py --write
    import tempfile

    if "--write" not in sys.argv:
        sys.exit("usage: python tests/test_reference_runs.py --write [NAME ...]   (rewrites tests/reference/*.json, "
                 "or only the named ones)")
    os.makedirs(REF, exist_ok=True)
    names = [a for a in sys.argv[1:] if a != "--write"] or list(RUNS)
    for name, fn in ((n, RUNS[n]) for n in names):
        with tempfile.TemporaryDirectory() as t:
            rec = _one_thread(fn, t)
        with open(os.path.join(REF, f"{name}.json"), "w") as f:
            json.dump(rec, f, indent=1, sort_keys=True)
            f.write("\n")
        print(f"wrote {name}")
