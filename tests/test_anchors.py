"""Room anchors: the prior from scenes (by hand), the intent's target category, the shipped table, the policy's looks,
and the search's lean toward the target's room on a hand-made view."""

from types import SimpleNamespace

import numpy as np
import pytest
from test_frontier import INTR, wall_view

from lime_sim.geometry.se3 import camera_pose
from lime_sim.policy.anchors import PRIOR_FILE, anchor_prior, anchors_for, compute_prior, target_category
from lime_sim.selection import SelectionContext, make_strategy


def _scene(*objs):
    return SimpleNamespace(instances=[SimpleNamespace(category=c, room=r, is_structure=False) for c, r in objs])


def test_the_prior_counts_same_room_minus_other_room_over_the_targets_objects():
    scenes = [
        _scene(("mug", "kitchen"), ("fridge", "kitchen"), ("sofa", "living room")),  # fridge +1, sofa -1
        _scene(("mug", "living room"), ("fridge", "kitchen"), ("sofa", "living room")),  # fridge -1, sofa +1
        _scene(("mug", "kitchen"), ("fridge", "kitchen")),  # fridge +1, no sofa: 0
    ]
    w = compute_prior(scenes, anchors=("fridge", "sofa"), min_weight=0.0)
    assert w["objects"]["mug"] == 3
    assert w["weights"]["mug"] == {"fridge": pytest.approx(1 / 3, abs=1e-3), "sofa": 0.0}
    assert w["weights"]["fridge"] == {"sofa": pytest.approx(-2 / 3, abs=1e-3)}  # not its own anchor; 2 of 3 apart
    assert compute_prior(scenes, anchors=("fridge", "sofa"))["weights"]["mug"] == {"fridge": pytest.approx(1 / 3, abs=1e-3)}


def test_the_target_category_is_the_longest_whole_word_match():
    cats = ["table", "dining table", "tv", "tv stand", "bed"]
    assert target_category("bring the camera to the white dining table", cats) == "dining table"
    assert target_category("Take me to the TV stand, please", cats) == "tv stand"
    assert target_category("go to the bedside lamp", cats) is None  # "bed" only as a part of a word
    assert target_category("look around", cats) is None


def test_the_shipped_table_sends_a_dining_table_to_the_kitchen_and_away_from_the_sofa():
    assert PRIOR_FILE.is_file()
    w = anchors_for("bring the camera to the white dining table")
    assert w["fridge"] > 0.5 and w["counter"] > 0.5 and w["sofa"] < -0.5
    assert anchors_for("look under the table") == {}
    assert all(-1.0 <= v <= 1.0 for t in anchor_prior().values() for v in t.values())


def test_the_policy_publishes_one_pointer_look_per_anchor():
    from lime_sim.geometry.camera import Intrinsics
    from lime_sim.observation import Observation
    from lime_sim.policy.lime import LimePolicyConfig

    intr = Intrinsics(160, 90, 75.0, 75.0, 79.5, 44.5)
    rgb = np.random.default_rng(0).integers(0, 255, (90, 160, 3), dtype=np.uint8)
    obs = Observation(rgb=rgb, depth=np.ones((90, 160), np.float32), seg=np.full((90, 160), -1, np.int32),
                      intrinsics=intr, T_world_cam=np.eye(4))
    intent = "go to the white dining table"
    policy = LimePolicyConfig(anchors=True, zoom=0).build()  # the shipped checkpoint
    looks = policy.propose(obs, intent, 3, np.random.default_rng(0)).info["anchors"]
    assert [a["category"] for a in looks] == list(anchors_for(intent))
    assert [a["weight"] for a in looks] == list(anchors_for(intent).values())
    for a in looks:  # each look is the pointer's answer to "go to the <anchor>" on the same image
        p = policy.pointer(obs, f"go to the {a['category']}")
        assert a["not_in_view"] == pytest.approx(p["not_in_view"]) and a["u"] == pytest.approx(p["u"])
    assert policy.propose(obs, "look under the table", 3, np.random.default_rng(0)).info["anchors"] == []
    assert "anchors" not in LimePolicyConfig(zoom=0).build().propose(obs, intent, 3, np.random.default_rng(0)).info


def test_the_search_leans_toward_the_targets_room_and_remembers_it():
    at = camera_pose([0, 0, 1.0], 0.0)
    # two samples: one walks 0.5 m toward the wall the anchor stands at (+x), one 0.8 m sideways (+y)
    S = np.stack([camera_pose([0.5, 0.0, 1.0], 0.0), camera_pose([0.0, 0.8, 1.0], np.pi / 2)])
    def info(w, p=0.05):
        return {"pointer": {"not_in_view": 0.95, "u": 0, "v": 0},
                "anchors": [{"category": "fridge", "weight": w, "not_in_view": p, "u": 0.0, "v": 0.0}]}
    def ctx(i, visited=None):
        return SelectionContext(at, visited or [at], np.random.default_rng(0), {}, i, depth=wall_view(), intrinsics=INTR)
    plain = make_strategy("explore_then_mean").rank(S, ctx(info(1.0)))
    assert plain[0].index == 1  # the farther walk from visited places first
    toward = make_strategy("explore_then_mean", anchor_weight=1.0)
    r = toward.rank(S, ctx(info(1.0)))
    assert r[0].index == 0 and "+1.00 toward the target's room" in r[0].reason  # 0.5 + 1.0 > 0.8 + 0.0
    assert np.allclose(toward._anchors["fridge"][0], [3.0, 0.0, 1.0], atol=0.05)
    # remembered: a later step without a sighting still leans (the same pose: the same lean)
    assert toward.rank(S, ctx({"pointer": {"not_in_view": 0.95}}, [at, at]))[0].index == 0
    # an anchor of another room pushes away; a look that does not see it (0.5) is not remembered
    assert make_strategy("explore_then_mean", anchor_weight=1.0).rank(S, ctx(info(-1.0)))[0].index == 1
    unseen = make_strategy("explore_then_mean", anchor_weight=1.0)
    assert unseen.rank(S, ctx(info(1.0, p=0.5)))[0].index == 1 and unseen._anchors == {}
