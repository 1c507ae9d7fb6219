"""Views from above and from behind: the look-down / walk-behind clips, their labels, the activity cycle, and
training on several dataset folders."""

from __future__ import annotations

import re

import numpy as np
import pytest

from lime_sim.data.labellers.base import PairContext
from lime_sim.data.labellers.privileged import PrivilegedLabeller
from lime_sim.data.pose import pose_summary
from lime_sim.data.trajectories import (
    DEFAULT_CYCLE,
    INTERACTIONS,
    TrajectoryConfig,
    _Nav,
    look_down,
    walk_behind,
)
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import look_at, relative
from lime_sim.language.intents import TEMPLATES, all_templates

INTR = Intrinsics.from_focal(192, 108, 300 * 192 / 640)


def _label(backend, scene, Ta, Tb, seed=0):
    fa, fb = backend.render(INTR, Ta), backend.render(INTR, Tb)
    ctx = PairContext(fa.rgb, fb.rgb, Ta, Tb, INTR, pose_summary(relative(Ta, Tb)), fa.depth, fb.depth, fa.seg, fb.seg, scene)
    lab = PrivilegedLabeller().label(ctx, np.random.default_rng(seed))
    return lab, ctx.extras["intent_meta"]


def test_labeller_says_from_above_only_when_the_goal_looks_down_on_it(studio_scene, studio_backend):
    table = studio_scene.by_name("coffee table")  # x 2.7–3.3, y 2.65–3.75, top 0.42
    start = look_at([4.8, 3.0, 1.5], table.center)
    over = look_at([3.0, 2.4, 1.2], [3.0, 3.0, 0.42])  # 0.25 m from its footprint, 0.78 m over its top, ~52° down
    lab, meta = _label(studio_backend, studio_scene, start, over)
    above = [m for m in meta if m["situation"] == "above"]
    assert above and above[0]["kind"] == "inspect", meta
    assert above[0]["caption"].startswith(above[0]["anchor"] + " seen from above")
    texts = {i.text for i in lab.intentions if i.anchor == above[0]["anchor"] and i.kind == "inspect"}
    pats = [re.compile(re.escape(t).replace(re.escape("{obj}"), "the .+") + "$") for t in TEMPLATES["inspect"]["above"]]
    assert texts and all(any(p.match(t) for p in pats) for t in texts), texts
    # the reverse pair (from above back to the far view) is not "from above"
    _, meta_r = _label(studio_backend, studio_scene, over, start)
    assert not [m for m in meta_r if m["situation"] == "above"]
    # a goal at the same place but looking ahead, not down, is not either
    level = look_at([3.0, 2.4, 1.2], [3.0, 6.0, 1.0])
    _, meta_l = _label(studio_backend, studio_scene, start, level)
    assert not [m for m in meta_l if m["situation"] == "above"]


def test_labeller_says_back_when_the_goal_is_behind_the_side_it_faces(studio_scene, studio_backend):
    table = studio_scene.by_name("coffee table")  # faces +x
    front = look_at([4.6, 3.1, 1.5], table.center)
    back = look_at([1.7, 2.3, 1.5], table.center)
    _, meta = _label(studio_backend, studio_scene, front, back)
    got = [m for m in meta if m["kind"] == "explore" and m["situation"] == "back"]
    assert got and "coffee table" in got[0]["anchor"], meta
    _, meta_r = _label(studio_backend, studio_scene, back, front)  # walking round to the front is not "behind"
    assert not [m for m in meta_r if m["situation"] == "back" and "coffee table" in m["anchor"]]


def test_look_down_ends_over_the_object_looking_down(studio_scene):
    nav = _Nav(studio_scene)
    cfg = TrajectoryConfig()
    made = 0
    for name in ("coffee table", "dining table"):
        inst = studio_scene.by_name(name)
        lo, hi = inst.aabb
        for seed in range(6):
            Ts = look_down(studio_scene, nav, inst, np.random.default_rng(seed), cfg, 9)
            if Ts is None:
                continue
            made += 1
            c, f = Ts[-1][:3, 3], Ts[-1][:3, 2]
            dxy = np.linalg.norm(np.maximum(0, np.maximum(lo[:2] - c[:2], c[:2] - hi[:2])))
            # the benchmark judge's geometry of "above": 0.4 m over the top, within 0.5 m, ≥ 45° down
            assert c[2] > inst.top_z + 0.4 and dxy <= 0.5 and f[2] < -np.sin(np.deg2rad(45)), (name, seed, c, f)
            c0 = Ts[0][:3, 3]
            d0 = np.linalg.norm(np.maximum(0, np.maximum(lo[:2] - c0[:2], c0[:2] - hi[:2])))
            assert d0 > 1.0  # it starts away from the object
    assert made >= 4
    # an object whose top is too high to look down on from eye height gives no clip
    shelf = studio_scene.by_name("bookshelf")
    assert look_down(studio_scene, nav, shelf, np.random.default_rng(0), cfg, 9) is None


def test_walk_behind_starts_in_front_and_walks_round(studio_scene):
    nav = _Nav(studio_scene)
    inst = studio_scene.by_name("coffee table")
    fwd = inst.T_world_obj[:3, 0]
    ctr = inst.center
    made = 0
    for seed in range(10):
        Ts = walk_behind(studio_scene, nav, inst, np.random.default_rng(seed), TrajectoryConfig(), 10)
        if Ts is None:
            continue
        made += 1
        a = Ts[0][:3, 3] - ctr
        b = Ts[-1][:3, 3] - ctr
        assert a[:2] @ fwd[:2] > 0  # in front of it
        ang = np.degrees(np.arccos(np.clip(a[:2] @ b[:2] / np.linalg.norm(a[:2]) / np.linalg.norm(b[:2]), -1, 1)))
        assert ang > 20
        for T in Ts:  # looking at it all the way (within the noise)
            d = ctr - T[:3, 3]
            assert T[:3, 2] @ d / np.linalg.norm(d) > np.cos(np.deg2rad(25))
    assert made >= 3


def test_activity_cycle_default_unchanged_and_checked():
    # the v3 datasets' cycle, written out by hand: walking up to things is the common task
    assert DEFAULT_CYCLE == ("approach", "look_under", "walk_around", "look_up", "turn_to", "step_back", "approach",
                             "approach", "walk_around")
    assert TrajectoryConfig().activities is None
    assert TrajectoryConfig(activities=["look_down"]).activities == ("look_down",)
    assert {"look_down", "walk_behind"} <= set(INTERACTIONS)
    with pytest.raises(ValueError, match="look_sideways"):
        TrajectoryConfig(activities=("look_down", "look_sideways"))


def test_cli_mine_rejects_unknown_activity(tmp_path):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    r = CliRunner().invoke(app, ["mine", "--out", str(tmp_path / "d"), "--scenes", "1", "--activities", "look_down,fly"])
    assert r.exit_code == 2 and "fly" in r.output and "look_down" in r.output
    assert not (tmp_path / "d").exists()


def test_benchmark_above_phrasings_stay_out_of_training():
    from lime_sim.tasks.benchmark.generate import ABOVE_TEMPLATES

    assert not set(ABOVE_TEMPLATES) & set(all_templates())
    assert TEMPLATES["inspect"]["above"]  # training has its own phrasings of the situation


def test_merge_examples_offsets_and_data_folders():
    from lime_sim.train.data import Examples, data_folders, merge_examples
    from lime_sim.train.loop import portable_path

    def ex(n_img, n_rec, tag):
        return Examples(images=np.full((n_img, 2, 2, 3), tag, np.uint8), frame_of=np.arange(n_rec) % n_img,
                        pair_of=np.arange(n_rec), kinds=[f"k{tag}"] * n_rec,
                        records=[{"id": f"{tag}-{i}"} for i in range(n_rec)], psi=np.full((n_rec, 9), tag, np.float32))

    a, b = ex(2, 3, 1), ex(3, 2, 2)
    m = merge_examples([a, b])
    assert len(m) == 5 and m.images.shape[0] == 5
    assert m.frame_of.tolist() == [0, 1, 0, 2, 3] and m.pair_of.tolist() == [0, 1, 2, 3, 4]
    assert [m.records[p]["id"] for p in m.pair_of] == ["1-0", "1-1", "1-2", "2-0", "2-1"]
    assert (m.images[m.frame_of[3:]] == 2).all() and (m.psi[3:] == 2).all()
    assert merge_examples([a]) is a
    assert data_folders(" x , y/z ,") == ["x", "y/z"]
    with pytest.raises(ValueError):
        data_folders(" , ")
    assert portable_path("/somewhere/else/lime-v3/train,/a/b/extra") == "lime-v3/train,b/extra"


def test_balance_keeps_only_the_kinds_asked_for():
    from lime_sim.data.balance import BalanceConfig, balance

    ex = [{"id": f"p{i}", "kind": k, "source": "interaction", "motion_type": "move_forward", "tbin": "1", "rbin": "1"}
          for i in range(20) for k in ("find", "inspect", "navigate")]
    kept, _ = balance(ex, BalanceConfig(keep_fraction=1.0, kinds=("inspect", "navigate")))
    assert len(kept) == 40 and {e["kind"] for e in kept} == {"inspect", "navigate"}
    kept_all, _ = balance(ex, BalanceConfig(keep_fraction=1.0))
    assert len(kept_all) == 60
    with pytest.raises(ValueError, match="hunt"):
        BalanceConfig(kinds=("inspect", "hunt"))
