"""Data engine: trajectories, pair mining, labellers (privileged and VLM), balancing, dataset I/O."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fake_openai import FakeChat, serve_fake_chat

from lime_sim.data.balance import BalanceConfig, balance
from lime_sim.data.labellers.base import PairContext
from lime_sim.data.labellers.privileged import PrivilegedLabeller
from lime_sim.data.labellers.vlm import VLMLabeller
from lime_sim.data.mining import label_pairs, select_pairs
from lime_sim.data.pose import DisplacementFilter, RelativeMotion, motion_type, pose_summary
from lime_sim.data.schema import LabelError, validate_label
from lime_sim.data.trajectories import Trajectory, TrajectoryConfig, render_trajectory, scene_trajectories
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose, inv, look_at, make_T, relative, rot_y
from lime_sim.language.intents import HELDOUT_TEMPLATES, TEMPLATES, all_templates

INTR = Intrinsics.from_focal(192, 108, 300 * 192 / 640)


def _ctx(backend, scene, Ta, Tb) -> PairContext:
    fa, fb = backend.render(INTR, Ta), backend.render(INTR, Tb)
    return PairContext(fa.rgb, fb.rgb, Ta, Tb, INTR, pose_summary(relative(Ta, Tb)), fa.depth, fb.depth, fa.seg, fb.seg, scene)


def test_privileged_newly_visible(studio_scene, studio_backend):
    eye = [3.0, 1.2, 1.6]
    Ta, Tb = camera_pose(eye, -np.pi / 2, -0.2), camera_pose(eye, np.pi / 2, -0.3)  # face the south wall, then the table
    ctx = _ctx(studio_backend, studio_scene, Ta, Tb)
    lab = PrivilegedLabeller().label(ctx, np.random.default_rng(0))
    items = [v.item for v in lab.newly_visible]
    assert any("coffee table" in i for i in items), items
    assert lab.info_gain_present and lab.motion_type in ("turn_left", "turn_right", "compound")
    assert {i.kind for i in lab.intentions} >= {"find"}
    # the table was behind the start camera
    v = next(v for v in lab.newly_visible if "coffee table" in v.item)
    assert "behind" in v.where_relative_to_current


def test_privileged_enhanced_when_it_grows(studio_scene, studio_backend):
    c = studio_scene.by_name("coffee table").center
    Ta, Tb = look_at([3.0, 0.5, 1.6], c), look_at([3.0, 2.2, 1.4], c)
    ctx = _ctx(studio_backend, studio_scene, Ta, Tb)
    sa, sb = (ctx.seg_start == studio_scene.by_name("coffee table").id).sum(), (ctx.seg_goal == studio_scene.by_name("coffee table").id).sum()
    assert sb > 1.8 * sa > 0
    lab = PrivilegedLabeller().label(ctx, np.random.default_rng(0))
    assert any("coffee table" in e.item for e in lab.enhanced_views), lab.enhanced_views
    assert not any("coffee table" in v.item for v in lab.newly_visible)
    assert any(i.kind == "inspect" for i in lab.intentions)


def test_static_pair_has_no_gain(studio_scene, studio_backend):
    T = camera_pose([3.0, 1.2, 1.6], np.pi / 2, -0.2)
    lab = PrivilegedLabeller().label(_ctx(studio_backend, studio_scene, T, T.copy()), np.random.default_rng(0))
    assert lab.motion_type == "stay" and not lab.info_gain_present and lab.intentions == []


def test_miner_filter_and_relative_pose(studio_scene, studio_backend):
    rng = np.random.default_rng(3)
    cfg = TrajectoryConfig(interactions=3, tour_max_frames=14)
    trajs = scene_trajectories(studio_scene, rng, cfg)
    assert {t.source for t in trajs} == {"room_tour", "interaction"}
    for t in trajs:
        h = t.T_world_cam[:, 2, 3]
        assert (h > 0.2).all() and (h < 1.95).all()
    tour = next(t for t in trajs if t.source == "room_tour")
    assert (tour.T_world_cam[:, 2, 3] >= 1.38).all() and (tour.T_world_cam[:, 2, 3] <= 1.82).all()
    flt = DisplacementFilter(max_translation=1.5, max_rotation_deg=60.0)
    t = render_trajectory(studio_backend, trajs[0])
    pairs = select_pairs(t, np.ones(len(t), bool), flt, 12, rng)
    assert pairs and all(i < j for i, j in pairs)
    recs, _used = label_pairs(t, pairs, PrivilegedLabeller(), studio_scene, rng, 1, "s0/x", "train")
    assert len(recs) == len(pairs)
    for r in recs:
        Ts, Tg, Tsg = (np.asarray(r[k]) for k in ("T_world_start", "T_world_goal", "T_start_goal"))
        np.testing.assert_allclose(Tsg, inv(Ts) @ Tg, atol=1e-5)
        np.testing.assert_allclose(Ts @ Tsg, Tg, atol=1e-5)
        m = RelativeMotion.of(Tsg)
        assert m.distance <= 1.5 + 1e-6 and np.degrees(m.angle) <= 60 + 1e-6
        assert m.distance >= flt.min_translation or np.degrees(m.angle) >= flt.min_rotation_deg
        validate_label(r["label"])


def test_pose_summary_and_motion_type_conventions():
    fwd = make_T(t=[0, 0, 1.0])
    assert "1.00 m forward" in pose_summary(fwd) and motion_type(fwd) == "move_forward"
    assert motion_type(make_T(t=[-0.8, 0, 0])) == "strafe_left"
    assert motion_type(make_T(t=[0, -0.6, 0])) == "move_up"  # OpenCV: −y is up
    right = make_T(rot_y(np.radians(40)))  # +yaw about the camera's y (down) axis turns right
    assert motion_type(right) == "turn_right" and "turns 40° right" in pose_summary(right)
    assert motion_type(np.eye(4)) == "stay"


GOOD = {
    "motion_type": "turn_left", "info_gain_present": True, "reason": "turns to reveal the mug",
    "newly_visible": [{"item": "red mug", "kind": "object", "where_relative_to_current": "to the left"}],
    "enhanced_views": [], "spatial_anchor": "the mug is on the table", "caption_long": "The red mug appears.",
    "caption_short": "the red mug comes into view on the left",
    "intentions": [{"text": "find the red mug", "kind": "find", "anchor": "red mug"}], "quality_self_score": 4,
}


@pytest.mark.parametrize("bad", [
    "not json at all",
    json.dumps({k: v for k, v in GOOD.items() if k != "intentions"}),
    json.dumps({**GOOD, "motion_type": "teleport"}),
    json.dumps({**GOOD, "quality_self_score": 7}),
    json.dumps({**GOOD, "intentions": [{"text": "find it", "kind": "grab", "anchor": "x"}]}),
    json.dumps({**GOOD, "newly_visible": [{"item": "mug"}]}),
    json.dumps({**GOOD, "extra_field": 1}),
    json.dumps([GOOD]),
])
def test_schema_rejects_malformed(bad):
    with pytest.raises(LabelError):
        validate_label(bad)


def test_schema_accepts_fenced_reply():
    assert validate_label("```json\n" + json.dumps(GOOD) + "\n```").motion_type == "turn_left"


@pytest.fixture()
def fake_vlm():
    with serve_fake_chat() as url:
        yield url


def _img_ctx():
    rgb = np.zeros((24, 32, 3), np.uint8)
    T = np.eye(4)
    return PairContext(rgb, rgb, T, make_T(t=[0, 0, 1.0]), Intrinsics.from_focal(32, 24, 20), pose_summary(make_T(t=[0, 0, 1.0])))


def test_vlm_labeller_retries_then_validates(fake_vlm):
    FakeChat.replies = ['{"motion_type": "nope"}', json.dumps(GOOD)]
    lab = VLMLabeller(base_url=fake_vlm, model="m", backoff_s=0.0)
    out = lab.label(_img_ctx(), np.random.default_rng(0))
    assert out is not None and out.caption_short == GOOD["caption_short"]
    assert lab.stats["invalid"] == 1 and lab.stats["ok"] == 1
    body = FakeChat.bodies[0]
    user = body["messages"][1]["content"]
    assert body["model"] == "m" and body["messages"][0]["role"] == "system"
    assert sum(p["type"] == "image_url" for p in user) == 2
    assert any("1.00 m" in p.get("text", "") and "OpenCV" in p.get("text", "") for p in user)


def test_vlm_labeller_drops_after_retries(fake_vlm):
    FakeChat.replies = ["garbage", "still garbage", "{}"]
    lab = VLMLabeller(base_url=fake_vlm, retries=2, backoff_s=0.0)
    assert lab.label(_img_ctx(), np.random.default_rng(0)) is None
    assert lab.stats["dropped"] == 1 and lab.stats["requests"] == 3


def test_balancing_keeps_bins_within_quota():
    rng = np.random.default_rng(0)
    ex = [{"id": str(i), "kind": str(rng.choice(["find", "explore", "inspect", "navigate"], p=[0.6, 0.2, 0.1, 0.1])),
           "source": str(rng.choice(["room_tour", "interaction"])), "motion_type": str(rng.choice(["a", "b", "c"], p=[0.8, 0.1, 0.1])),
           "tbin": str(rng.integers(3)), "rbin": str(rng.integers(2))} for i in range(3000)]
    for cfg in (BalanceConfig(keep_fraction=0.6), BalanceConfig(quota=20)):
        kept, q = balance(ex, cfg)
        counts: dict = {}
        for e in kept:
            k = (e["source"], e["kind"], e["motion_type"], e["tbin"], e["rbin"])
            counts[k] = counts.get(k, 0) + 1
        assert max(counts.values()) <= q
        allc: dict = {}
        for e in ex:
            k = (e["source"], e["kind"], e["motion_type"], e["tbin"], e["rbin"])
            allc[k] = allc.get(k, 0) + 1
        assert all(counts.get(k, 0) == min(n, q) for k, n in allc.items())  # rare bins kept whole
    kept, _ = balance(ex, BalanceConfig(keep_fraction=0.6))
    assert 0.6 * len(ex) <= len(kept) < 0.7 * len(ex)


def test_heldout_templates_disjoint_and_complete():
    assert not set(all_templates()) & set(all_templates(heldout=True))
    for kind, by in TEMPLATES.items():
        assert set(HELDOUT_TEMPLATES[kind]) == set(by)



def test_paraphrases_keep_the_object_and_never_say_a_heldout_phrasing():
    from lime_sim.language.intents import PARAPHRASES, fill, rephrase

    held = all_templates(heldout=True)
    for kind, by in PARAPHRASES.items():
        for situation, temps in by.items():
            assert not set(temps) & set(held)
            assert not set(temps) & set(TEMPLATES[kind][situation])
            for t in temps:  # no paraphrase begins like a held-out phrasing ("take me …", "head over …")
                assert all(t.split()[:2] != h.split()[:2] for h in held), t
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(400):
        out = rephrase("walk over to the black fridge", "navigate", "route", rng)
        assert out.endswith("the black fridge") or out.endswith("the black fridge?")
        assert out not in {fill(h, obj="the black fridge", room="the kitchen", side="left") for h in held}
        seen.add(out)
    assert len(seen) > 15  # both the mined phrasings and the paraphrases are drawn
    assert "go to the black fridge" in seen and "navigate to the black fridge" in seen
    # not an object phrasing of the kind, or a kind without paraphrases: unchanged
    assert rephrase("go to the kitchen", "navigate", "room", rng) == "go to the kitchen"
    assert rephrase("look under the table", "explore", "under", rng) == "look under the table"
    assert rephrase("something else entirely", "navigate", "object", rng) == "something else entirely"

def test_dataset_roundtrip_and_external(tmp_path, studio_scene, studio_backend):
    from lime_sim.data.dataset import LimeDataset
    from lime_sim.data.mining import MineConfig, load_external, mine_external

    # an external recording: rgb/ + poses.txt + intrinsics.json, labelled through the fake-free path
    ext = tmp_path / "rec"
    (ext / "rgb").mkdir(parents=True)
    from PIL import Image

    Ts = [camera_pose([3.0, 1.2 + 0.4 * k, 1.6], np.pi / 2 - 0.3 * k, -0.2) for k in range(4)]
    for k, T in enumerate(Ts):
        Image.fromarray(studio_backend.render(INTR, T).rgb).save(ext / "rgb" / f"{k:04d}.png")
    np.savetxt(ext / "poses.txt", np.stack(Ts).reshape(4, 16))
    (ext / "intrinsics.json").write_text(json.dumps(INTR.to_dict()))
    traj = load_external(ext)
    assert isinstance(traj, Trajectory) and len(traj) == 4 and traj.frames[0].rgb.shape == (108, 192, 3)

    class Fixed:
        name = "fixed"

        def label(self, ctx, rng):
            return validate_label(GOOD)

    stats = mine_external(ext, tmp_path / "ds", MineConfig(scenes=1), labeller=Fixed())
    assert stats["pairs"] > 0
    ds = LimeDataset(tmp_path / "ds")
    rec, a, _b = ds.record(0)
    assert a.shape == (108, 192, 3) and rec["source"] == "external"
    np.testing.assert_allclose(np.asarray(rec["T_start_goal"]), relative(np.asarray(rec["T_world_start"]), np.asarray(rec["T_world_goal"])), atol=1e-5)
    assert (tmp_path / "ds" / "index.json").is_file() and (tmp_path / "ds" / "plots" / "balance.png").is_file()


def test_cli_mine_stats_show(tmp_path):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    r = CliRunner()
    out = tmp_path / "ds"
    res = r.invoke(app, ["mine", "--scenes", "1", "--out", str(out), "--interactions", "2", "--split", "val"])
    assert res.exit_code == 0, res.output
    assert "pairs/s" in res.output
    res2 = r.invoke(app, ["mine", "--scenes", "1", "--out", str(out), "--interactions", "2", "--split", "val"])
    assert res2.exit_code == 0 and "this run: 0 pairs" in res2.output  # resumed: nothing to redo
    assert r.invoke(app, ["data", "stats", str(out)]).exit_code == 0
    res3 = r.invoke(app, ["data", "show", str(out), "--index", "0"])
    assert res3.exit_code == 0 and res3.output.strip().endswith(".png")
    assert r.invoke(app, ["mine", "--scenes", "1", "--out", str(tmp_path / "b"), "--split", "bench"]).exit_code == 2


# ------------------------------------------------------------------------------------ --backend (issue 9)
def test_mine_config_backend_roundtrip_and_resume(tmp_path):
    from lime_sim.data.mining import MineConfig, _cfg_dict, check_resume

    cfg = MineConfig(scenes=1, backend="sapien")
    d = _cfg_dict(cfg)
    assert d["backend"] == "sapien" and MineConfig(**json.loads(json.dumps(d))).backend == "sapien"
    old = dict(_cfg_dict(MineConfig(scenes=1)))
    del old["backend"]  # a dataset.json written before the field existed
    assert MineConfig(**old).backend == "pybullet"
    with pytest.raises(ValueError, match=r"unknown backend 'bullet'; did you mean 'pybullet'"):
        MineConfig(backend="bullet")
    # resuming: an old dataset (no backend recorded) counts as PyBullet; another backend may not add shards to it
    (tmp_path / "shards").mkdir()
    (tmp_path / "dataset.json").write_text(json.dumps({"config": old}))
    check_resume(tmp_path, MineConfig(scenes=1))
    check_resume(tmp_path, MineConfig(scenes=1, backend="sapien"))  # nothing mined yet: fine
    (tmp_path / "shards" / "shard-00000.json").write_text("{}")
    check_resume(tmp_path, MineConfig(scenes=1))
    with pytest.raises(ValueError, match="'pybullet' backend"):
        check_resume(tmp_path, MineConfig(scenes=1, backend="sapien"))


def test_cli_mine_unknown_backend_is_a_usage_error(tmp_path):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    res = CliRunner().invoke(app, ["mine", "--scenes", "1", "--out", str(tmp_path / "ds"), "--backend", "bullet"])
    assert res.exit_code == 2, res.output
    msg = " ".join(res.output.replace("│", " ").split())  # the error panel wraps long lines
    assert "unknown backend 'bullet'; did you mean 'pybullet'?" in msg, res.output
    assert not (tmp_path / "ds").exists()


def test_sapien_mine_one_scene(tmp_path):
    from sapien_guard import REASON

    if REASON is not None:
        pytest.skip(f"SAPIEN unavailable: {REASON}")
    from lime_sim.data.dataset import LimeDataset
    from lime_sim.data.mining import MineConfig, mine
    from lime_sim.tasks.worker import Worker

    cfg = MineConfig(scenes=1, split="val", backend="sapien",
                     trajectories=TrajectoryConfig(interactions=1, tour_max_frames=12))
    stats = mine(tmp_path / "ds", cfg, progress=False)
    assert Worker.default().backend_name == "sapien"
    assert stats["pairs"] > 0
    ds = LimeDataset(tmp_path / "ds")
    assert ds.meta["config"]["backend"] == "sapien"
    _rec, a, _b = ds.record(0)
    assert a.shape == (108, 192, 3) and a.std() > 1.0  # a real picture, not a blank frame


def test_training_examples_are_rephrased_only_when_asked():
    from lime_sim.train.data import Examples

    rec = {"label": {"intentions": [{"kind": "navigate", "text": "go to the red sofa", "anchor": "red sofa"}],
                     "caption_short": "sofa"},
           "heldout_intentions": [{"kind": "navigate", "text": "take me to the red sofa", "anchor": "red sofa"}],
           "intent_meta": [{"kind": "navigate", "situation": "route", "anchor": "red sofa", "caption": "the way to the red sofa"}]}
    ex = Examples(np.zeros((1, 2, 2, 3), np.uint8), np.zeros(1, int), np.zeros(1, int), ["navigate"], [rec], np.zeros((1, 9)))
    rng = np.random.default_rng(0)
    assert {ex.texts(0, rng)[0] for _ in range(50)} == {"go to the red sofa"}  # off by default
    ex.paraphrase = 1.0
    said = {ex.texts(0, rng) for _ in range(200)}
    assert len({s[0] for s in said}) > 10 and all(s[0].rstrip("?").endswith("the red sofa") for s in said)
    assert {s[1:] for s in said} == {("the way to the red sofa", "red sofa")}  # caption and anchor kept
    assert ex.texts(0, rng, heldout=True)[0] == "take me to the red sofa"  # held-out evaluation is never rephrased
    with pytest.raises(ValueError, match="paraphrase"):
        from lime_sim.train.loop import TrainConfig

        TrainConfig(data="d", out="o", steps=1, paraphrase=1.5)
