"""The ``apartment-varied`` preset: layouts the grid generator does not make (a hallway with rooms off it, an
L-shaped lounge joined by a wide opening, crowded rooms), each valid, walkable and deterministic; the default preset
is untouched by it."""

from __future__ import annotations

import hashlib
from collections import Counter

import numpy as np
import pytest

from lime_sim.world.generator import VARIED_LAYOUTS, _varied_layout, generate_apartment, walkway_ok
from lime_sim.world.scene import build_scene

SEEDS = range(1000, 1024)  # train-split seeds


def _layout_of(seed: int) -> str:
    root = np.random.default_rng([seed, 7919])
    root.choice((1, 2, 3, 4, 5))
    return str(root.choice(VARIED_LAYOUTS))


@pytest.fixture(scope="module")
def specs():
    return {s: generate_apartment(s, "apartment-varied") for s in SEEDS}


def test_every_layout_is_drawn_and_every_scene_is_walkable(specs):
    kinds = Counter(_layout_of(s) for s in SEEDS)
    assert set(kinds) == set(VARIED_LAYOUTS)
    for s, spec in specs.items():
        scene = build_scene(spec)
        assert walkway_ok(scene), s
        assert spec.robots and len({r.name for r in spec.rooms}) == len(spec.rooms)


def test_hallway_rooms_open_off_the_hallway_only(specs):
    for s, spec in specs.items():
        if _layout_of(s) != "hallway":
            continue
        types = [r.type for r in spec.rooms]
        assert types.count("hallway") == 1 and 3 <= len(types) <= 5
        hall = next(r for r in spec.rooms if r.type == "hallway")
        x0, y0, x1, y1 = hall.footprint
        assert 1.8 <= y1 - y0 <= 2.4 and 7.0 <= x1 - x0 <= 10.0  # long and narrow
        assert len(spec.doors) == len(spec.rooms) - 1
        assert all(hall.name in d.rooms and d.width <= 1.2 for d in spec.doors)


def test_lshape_arms_share_a_wide_opening_and_a_corner(specs):
    seen = 0
    for s, spec in specs.items():
        if _layout_of(s) != "lshape":
            continue
        seen += 1
        liv = next(r for r in spec.rooms if r.type == "living_room")
        kit = next(r for r in spec.rooms if r.type == "kitchen")
        wide = [d for d in spec.doors if set(d.rooms) == {liv.name, kit.name}]
        assert len(wide) == 1 and 2.0 <= wide[0].width <= 3.0
        assert kit.footprint[2] < liv.footprint[2] - 1.0  # the kitchen arm is narrower: the union is an L
        assert all(d.width <= 1.2 for d in spec.doors if d is not wide[0])
    assert seen


def test_crowded_rooms_hold_floor_lamps_and_chairs(specs):
    seen = 0
    for s, spec in specs.items():
        if _layout_of(s) != "crowded":
            continue
        for room in spec.rooms:
            if room.type == "kitchen":
                continue
            cats = Counter(o.category for o in spec.objects if o.room == room.name and o.placement == "floor")
            assert cats["floor lamp"] >= 1 and cats["floor lamp"] + cats["chair"] + cats["armchair"] >= 3, (s, room.name)
            seen += 1
    assert seen


def test_same_seed_same_scene_and_bad_layout_names_are_refused():
    a, b = generate_apartment(1003, "apartment-varied"), generate_apartment(1003, "apartment-varied")
    assert a.model_dump_json() == b.model_dump_json()
    with pytest.raises(ValueError, match="unknown varied layout 'tower'"):
        _varied_layout(np.random.default_rng(0), "tower")


def test_the_default_preset_is_unchanged():
    """The benchmark's scenes come from the default preset: its scenes for these seeds hash as they did before the
    varied preset existed."""
    blob = "".join(generate_apartment(s).model_dump_json() for s in list(range(9000, 9010)) + list(range(1000, 1005)))
    assert hashlib.sha256(blob.encode()).hexdigest() == EXPECTED_DEFAULT


EXPECTED_DEFAULT = "84a070e317b40a9a0eb59d7fa68f734c86bb7ac3e56026a4944bb5576853f22c"  # computed with the generator of 0d7f897
