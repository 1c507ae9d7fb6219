import json

import numpy as np
import pytest

from lime_sim.tasks.benchmark.generate import DEFAULT_PATH, FAMILIES, generate_benchmark, load_benchmark
from lime_sim.tasks.benchmark.stats import benchmark_stats
from lime_sim.world.splits import SPLITS


def test_shipped_benchmark_is_intact_and_held_out():
    body = load_benchmark()
    assert body["counts"] == {"target_approaching": 152, "exploration": 142, "perspective_shift": 131}
    assert len(body["examples"]) == 425
    assert all(e["scene"]["seed"] in SPLITS["bench"] for e in body["examples"])
    assert len({e["id"] for e in body["examples"]}) == 425
    quick = load_benchmark(subset="quick")["examples"]
    assert len(quick) == 30 and {e["family"] for e in quick} == set(FAMILIES)
    for e in body["examples"]:
        K = e["start"]["intrinsics"]
        assert (K["width"], K["height"]) == (640, 360) and 260 <= K["fx"] <= 350 and K["fx"] == K["fy"]
        assert 1.4 <= e["start"]["T_world_cam"][2][3] <= 1.8
        assert e["intent"].strip()
    rows = {r["family"]: r for r in benchmark_stats(body)}
    assert rows["all"]["examples"] == 425


def _regex(t):
    import re

    return re.compile(re.escape(t).replace(re.escape("{obj}"), "the .+").replace(re.escape("{room}"), "the .+") + "$")


def test_intents_come_from_heldout_phrasings():
    from lime_sim.language.intents import all_templates
    from lime_sim.tasks.benchmark.generate import ABOVE_TEMPLATES

    body = load_benchmark()
    held = [_regex(t) for t in (*all_templates(heldout=True), *ABOVE_TEMPLATES)]
    train = set(all_templates(heldout=False))
    assert not train & set(all_templates(heldout=True))
    for e in body["examples"]:
        assert any(r.match(e["intent"]) for r in held), e["intent"]


def test_tampered_file_is_rejected(tmp_path):
    with open(DEFAULT_PATH) as f:
        body = json.load(f)
    body["examples"][0]["intent"] = "something else"
    p = tmp_path / "b.json"
    p.write_text(json.dumps(body))
    with pytest.raises(ValueError, match="sha256"):
        load_benchmark(str(p))


def _first_difference(a: dict, b: dict) -> str:
    """Where two generated sets part (so that a failure says what changed, not just two hashes)."""
    if len(a["examples"]) != len(b["examples"]):
        return f"{len(a['examples'])} vs {len(b['examples'])} examples"
    for x, y in zip(a["examples"], b["examples"], strict=True):
        if x != y:
            keys = [k for k in x if x[k] != y.get(k)]
            return f"example {x['id']} vs {y['id']}: " + "; ".join(f"{k}: {x[k]!r:.200} ≠ {y.get(k)!r:.200}" for k in keys)
    return "examples equal (hash of something else?)"


@pytest.mark.slow  # about 11 s: the whole benchmark generated again
def test_generation_is_deterministic():
    q = {"target_approaching": 3, "exploration": 3, "perspective_shift": 3}
    a = generate_benchmark(n_scenes=3, quotas=q, progress=False)
    b = generate_benchmark(n_scenes=3, quotas=q, progress=False)
    assert a["renderer"] == b["renderer"]
    assert a["sha256"] == b["sha256"], _first_difference(a, b)
    assert sum(a["counts"].values()) == 9
    for e in a["examples"]:
        T0 = np.array(e["start"]["T_world_cam"])
        np.testing.assert_allclose(T0[:3, :3].T @ T0[:3, :3], np.eye(3), atol=1e-5)
