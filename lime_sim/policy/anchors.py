"""Room anchors: which furniture tells the robot it is looking into the named object's room, or into another one.

A robot searching for "the white dining table" in another room can read the rooms it sees into: a fridge or a counter
through a door says "the kitchen, where dining tables stand"; a sofa says "the living room, where they do not". The
prior is a table ``weight[target category][anchor category]`` in [-1, 1]: over the scenes of the generator's train
split (never val or test), for every object of the target category, +1 when an anchor of that category stands in the
same room, -1 when the scene has one only in other rooms, 0 when it has none; the mean over those objects. Anchors are
furniture that defines a room (:data:`ANCHOR_CATEGORIES`); pairs below :data:`MIN_WEIGHT` are left out.

LIME's own pointer finds the anchors (``LimePolicyConfig.anchors``: one pointer look per anchor of the intent's target,
"go to the <anchor>", published in ``Proposal.info["anchors"]``), and a search strategy may walk toward the anchors of
the target's room and away from the others (``explore_then_mean``'s ``anchor_weight``). Nothing here reads the scene
the robot is in: the table comes from the train split, the sightings from the robot's own image.

``python -m lime_sim.policy.anchors --scenes 200`` writes the shipped table (``anchor_prior.json`` beside this file).
"""

from __future__ import annotations

import functools
import json
import re
from collections import Counter, defaultdict
from pathlib import Path

#: furniture that defines a room in the generator's apartments (kitchen, bedroom, living room, office)
ANCHOR_CATEGORIES = ("fridge", "oven", "counter", "dining table", "bed", "sofa", "tv stand", "coffee table", "desk")
#: pairs whose weight is smaller in magnitude carry too little evidence to steer by
MIN_WEIGHT = 0.3
PRIOR_FILE = Path(__file__).with_name("anchor_prior.json")


def compute_prior(scenes: list, anchors: tuple[str, ...] = ANCHOR_CATEGORIES, min_weight: float = MIN_WEIGHT) -> dict:
    """``{"weights": {target: {anchor: w}}, "objects": {target: n}}`` from scenes (see the module docstring)."""
    same: dict[str, Counter] = defaultdict(Counter)
    other: dict[str, Counter] = defaultdict(Counter)
    n: Counter = Counter()
    for sc in scenes:
        objs = [i for i in sc.instances if not i.is_structure]
        rooms = defaultdict(set)
        for i in objs:
            rooms[i.category].add(i.room)
        for c in objs:
            n[c.category] += 1
            for a in anchors:
                if a == c.category or not rooms.get(a):
                    continue
                if c.room in rooms[a]:
                    same[c.category][a] += 1
                else:
                    other[c.category][a] += 1
    weights = {}
    for c in sorted(n):
        w = {a: round((same[c][a] - other[c][a]) / n[c], 3) for a in anchors if a != c}
        weights[c] = {a: v for a, v in w.items() if abs(v) >= min_weight}
    return {"weights": weights, "objects": dict(sorted(n.items()))}


@functools.cache
def anchor_prior() -> dict[str, dict[str, float]]:
    """The shipped table: ``{target category: {anchor category: weight}}``."""
    return json.loads(PRIOR_FILE.read_text())["weights"]


def target_category(intent: str, categories: list[str] | None = None) -> str | None:
    """The longest category of ``categories`` (default: the table's) that the intent names as whole words; None when
    it names none."""
    words = " " + re.sub(r"[^a-z]+", " ", intent.lower()) + " "
    found = [c for c in (categories if categories is not None else anchor_prior()) if f" {c} " in words]
    return max(found, key=len) if found else None


def anchors_for(intent: str) -> dict[str, float]:
    """The anchors of the intent's target with their weights (empty when the intent names no known category)."""
    c = target_category(intent)
    return dict(anchor_prior().get(c, {})) if c else {}


def main(argv: list[str] | None = None) -> None:
    import argparse

    from lime_sim.world.catalog import load_scene
    from lime_sim.world.splits import split_seeds

    ap = argparse.ArgumentParser(description="Write the room-anchor prior from the generator's train split.")
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--preset", default="apartment")
    ap.add_argument("--out", default=str(PRIOR_FILE))
    a = ap.parse_args(argv)
    prior = compute_prior([load_scene(a.preset, s) for s in split_seeds("train", a.scenes, 0)])
    prior["source"] = f"{a.scenes} {a.preset!r} scenes of the train split (python -m lime_sim.policy.anchors --scenes {a.scenes})"
    Path(a.out).write_text(json.dumps(prior, indent=1, sort_keys=True) + "\n")
    print(f"wrote {a.out}: {len(prior['weights'])} target categories")


if __name__ == "__main__":
    main()
