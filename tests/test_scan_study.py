"""The scanning study's objects and scenes: six scanned meshes on three supports, kept out of the apartment
generator, and a comparison over several scenes with a per-scene and per-object breakdown."""

from __future__ import annotations

import numpy as np
import pytest

from lime_sim.world.assets import ASSETS
from lime_sim.world.catalog import load_scene

MESHES = ("teddy bear", "rubber duck", "bunny", "scanned mug", "soccer ball", "toy brick")
SCENES = {"scan_table": "dining table", "scan_cabinet": "cabinet", "scan_floor": None}


def test_the_added_meshes_stay_out_of_the_generator():
    from lime_sim.world.generator import SCANNED, SMALL

    for cat in ("soccer ball", "toy brick"):
        a = ASSETS[cat]
        assert a.small
        assert not a.generated and cat not in SMALL and cat not in SCANNED
    # the generator's pools are what they were when lime-bench-v2 was made (15 small categories, 4 scanned meshes)
    assert len(SMALL) == 15 and SCANNED == ["teddy bear", "rubber duck", "bunny", "scanned mug"]


@pytest.mark.parametrize("name", list(SCENES))
def test_every_study_scene_holds_the_six_meshes_on_its_support(name):
    sc = load_scene(name)
    objs = {o.name: o for o in sc.objects}
    for m in MESHES:
        o = objs[m]
        assert o.category == m and o.mesh() is not None
        lo, hi = o.aabb
        assert 0.05 < float((hi - lo).max()) < 0.4  # a small object, normalised mesh scaled to its asset size
        support = SCENES[name]
        if support is None:
            assert lo[2] == pytest.approx(0.0, abs=1e-6) and o.parent is None  # on the floor
        else:
            assert sc.by_name(o.parent).category == support
            assert lo[2] == pytest.approx(ASSETS[support].size[2], abs=0.02)  # standing on its top
    # far enough apart that each has free stances around it
    c = np.array([objs[m].center[:2] for m in MESHES])
    d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(len(MESHES)) * 99
    assert d.min() >= 0.75


def test_compare_over_scenes_pairs_scene_object_seed_and_breaks_down():
    from lime_sim.tasks.compare import breakdown, compare_run_config

    rc = compare_run_config(["novelty"], ["bunny", "toy brick"], [0], ["scan_table", "scan_floor"], anchors=())
    assert len(rc.overrides) == 4
    assert [(o["scene"], o["target"]) for o in rc.overrides] == [
        ("scan_table", "bunny"), ("scan_table", "toy brick"), ("scan_floor", "bunny"), ("scan_floor", "toy brick")]
    assert {o["labels"]["scene"] for o in rc.overrides} == {"scan_table", "scan_floor"}
    one = compare_run_config(["novelty"], ["bunny"], [0], "scan_table", anchors=())
    assert "scene" not in one.overrides[0]  # a one-scene comparison's config is as before
    curve = lambda c: {"curve": [{"view": 1, "coverage@2cm": 0.5}, {"view": 2, "coverage@2cm": c}]}  # noqa: E731
    keyed = {"novelty": [(("a", "x", 0), {}, curve(0.8)), (("a", "y", 0), {}, curve(0.6)), (("b", "x", 0), {}, curve(1.0))]}
    md = breakdown(["novelty"], keyed, 2)
    assert "| novelty | 0.700 (n=2) | 1.000 (n=1) |" in md  # by scene: a = (0.8 + 0.6) / 2
    assert "| novelty | 0.900 (n=2) | 0.600 (n=1) |" in md  # by object: x = (0.8 + 1.0) / 2
