"""The category verifier (lime_sim/policy/verifier.py): the intent's category, the crops, the labels, a training run
that must learn, the shipped weights, and the own stop's veto."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lime_sim.policy import verifier as V
from lime_sim.tasks.nav_stop import ArrivalRule


@pytest.mark.parametrize("intent, cat", [
    ("take me to the black chair", "chair"),
    ("go to the small plant in the kitchen", "small plant"),  # the longer name wins over "plant"
    ("walk over to the tv stand", "tv stand"),
    ("find the teddy bear", "teddy bear"),
    ("look at it from a different angle", None),
    ("go to the chairman", None),  # whole words only
])
def test_named_category_reads_the_intents_words(intent, cat):
    from lime_sim.data.verifier_crops import category_words

    assert V.named_categories(intent, category_words()) == ([] if cat is None else [cat])


def test_the_verifier_knows_every_category_of_the_asset_library_and_its_words():
    from lime_sim.world.assets import ASSETS

    assert set(V.CATEGORIES) == set(ASSETS)  # a new category needs a new verifier
    ver = V.shipped_verifier()
    assert ver.named_categories("go to the couch") == ["sofa"]  # the words the checkpoint was trained with
    assert sorted(ver.named_categories("find the mug")) == ["mug", "scanned mug"]


def test_crops_are_metric_and_centred():
    # a 640 × 360 frame, f = 300: a white square 0.25 m wide at 2 m depth spans 37.5 px; the 0.5 m crop holds it
    # as half its width, the 1.6 m crop as about a 6th
    H, W, f = 360, 640, 300.0
    rgb = np.zeros((H, W, 3), np.uint8)
    depth = np.full((H, W), 4.0, np.float32)
    half = round(0.5 * f * 0.25 / 2.0)
    rgb[180 - half:180 + half, 320 - half:320 + half] = 255
    depth[180 - half:180 + half, 320 - half:320 + half] = 2.0
    c = V.crops(rgb, depth, f, 320, 180, side=40)
    assert c.shape == (2, 4, 40, 40) and c.dtype == np.float32
    width = [int((c[k, 0, 20] > 0.5).sum()) for k in range(2)]  # white pixels along the centre row
    assert width[0] == pytest.approx(40 * 0.25 / 0.5, abs=2) and width[1] == pytest.approx(40 * 0.25 / 1.6, abs=2)
    assert c[0, 3, 20, 20] == pytest.approx(0.0, abs=1e-6)  # the centre's depth is the reference
    assert c[0, 3, 0, 0] == pytest.approx(1.0)  # 2 m behind, clipped to one crop width
    assert V.crops(rgb, np.zeros_like(depth), f, 320, 180) is None  # no depth at the pixel: no crops


def test_quantise_round_trip():
    rng = np.random.default_rng(0)
    c = np.concatenate([rng.uniform(0, 1, (2, 3, 8, 8)), rng.uniform(-1, 1, (2, 1, 8, 8))], axis=1).astype(np.float32)
    back = V.dequantise(V.quantise(c))
    assert np.abs(back - c).max() <= 1 / 127.5 + 1e-6


def test_centre_labels_count_the_window():
    seg = np.full((20, 20), -1, np.int32)
    seg[:, :10] = 3  # a chair on the left half
    seg[9:11, 10:12] = 5  # a mug's few pixels at the centre
    lab = V.centre_labels(seg, {3: "chair", 5: "mug"}, 10, 10, 2)  # a 5 × 5 window: chair 10 px, mug 4 px of 25
    assert lab[V.CATEGORIES.index("chair")] == 1 and lab[V.CATEGORIES.index("mug")] == 0
    assert lab.sum() == 1
    assert V.centre_labels(seg, {3: "chair"}, 18, 2, 1).sum() == 0  # the wall (−1) is no category


def _toy_set(n: int, seed: int) -> dict[str, np.ndarray]:
    """Red squares are apples, blue ones books, grey crops neither (at random positions near the centre)."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 2, 4, 16, 16), np.float32)
    y = np.zeros((n, len(V.CATEGORIES)), np.uint8)
    for i in range(n):
        k = i % 3
        x[i, :, :3] = rng.uniform(0.3, 0.6)
        a, b = rng.integers(4, 8, 2)
        if k < 2:
            x[i, :, k * 2, a:a + 6, b:b + 6] = 1.0  # red (channel 0) or blue (channel 2)
            y[i, V.CATEGORIES.index("apple" if k == 0 else "book")] = 1
        x[i, :, 3] = rng.uniform(-0.1, 0.1)
    return {"x": V.quantise(x.reshape(-1, 4, 16, 16)).reshape(n, 2, 4, 16, 16), "y": y}


def test_training_learns_a_toy_task_and_the_checkpoint_loads(tmp_path):
    tr, va = _toy_set(120, 0), _toy_set(45, 1)
    info = V.train_verifier(tr, va, tmp_path / "ver", epochs=5, batch=12, lr=3e-3, progress=False, threads=1,
                            config=V.VerifierConfig(side=16, width=4))
    assert info["val"]["top1"] >= 0.95 and info["val"]["false_alarm_rate@0.5"] <= 0.05
    v = V.CategoryVerifier(tmp_path / "ver")
    assert json.loads((tmp_path / "ver" / "config.json").read_text())["train_crops"] == 120
    # the loaded net scores the same crops as the trained one
    again = V.evaluate(v.net, va["x"], va["y"])
    assert again["top1"] == info["val"]["top1"]


def test_a_missing_or_foreign_checkpoint_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"config\.json and model\.safetensors"):
        V.CategoryVerifier(tmp_path)
    V.train_verifier(_toy_set(24, 0), None, tmp_path / "v", epochs=1, batch=8, progress=False,
                     config=V.VerifierConfig(side=16, width=4))
    raw = json.loads((tmp_path / "v" / "config.json").read_text())
    raw["config"]["categories"] = ["apple"]
    (tmp_path / "v" / "config.json").write_text(json.dumps(raw))
    with pytest.raises(ValueError, match="other categories"):
        V.CategoryVerifier(tmp_path / "v")


@pytest.fixture(scope="module")
def chair_view():
    """A hand-made room the verifier never saw: a red chair 1.5 m in front of the camera (frame, intrinsics, chair)."""
    from lime_sim.embodiment.base import default_camera
    from lime_sim.geometry.se3 import look_at
    from lime_sim.world.backend import make_backend
    from lime_sim.world.scene import build_scene
    from lime_sim.world.spec import SceneSpec

    spec = SceneSpec.model_validate({
        "name": "verifier_check",
        "rooms": [{"name": "room", "type": "office", "footprint": [0, 0, 5, 4], "height": 2.6}],
        "objects": [{"name": "red chair", "category": "chair", "color": "red", "position": [2.5, 2.0], "yaw": 0}],
        "robots": [{"name": "r", "robot": "legged_arm", "pose": [1.0, 2.0, 0]}],
    })
    scene = build_scene(spec)
    be = make_backend("pybullet")
    try:
        be.load_scene(scene)
        intr = default_camera()
        chair = scene.by_name("red chair")
        fr = be.render(intr, look_at([1.0, 2.0, 1.4], chair.center))
    finally:
        be.close()
    return fr, intr, chair


def _uv(x, y, W=640, H=360):
    return 2 * x / (W - 1) - 1, 2 * y / (H - 1) - 1


def test_the_shipped_verifier_tells_a_rendered_chair_from_a_wall(chair_view):
    fr, intr, chair = chair_view
    ver = V.shipped_verifier()
    y, x = np.median(np.argwhere(fr.seg == chair.id), axis=0).astype(int)
    p_chair = ver.probs(fr.rgb, fr.depth, intr.fx, int(x), int(y))
    wall = np.argwhere((fr.seg != chair.id) & (fr.depth > 0))
    wy, wx = wall[np.argmin(wall[:, 0])]  # the top row: the far wall
    p_wall = ver.probs(fr.rgb, fr.depth, intr.fx, int(wx), int(wy))
    i = V.CATEGORIES.index("chair")
    assert p_chair[i] > 0.5 > p_wall[i]
    assert p_chair[V.CATEGORIES.index("sofa")] < 0.5  # a chair is not a sofa


def test_lime_with_the_verifier_adds_it_to_its_pointer(chair_view):
    from lime_sim.observation import Observation
    from lime_sim.policy.lime import LimePolicy, LimePolicyConfig

    fr, intr, chair = chair_view
    obs = Observation(fr.rgb, fr.depth, fr.seg, intr, np.eye(4))
    pol = LimePolicy.__new__(LimePolicy)  # _verify reads the config only (no model needed)
    pol.config = LimePolicyConfig(verify=True)
    y, x = np.median(np.argwhere(fr.seg == chair.id), axis=0).astype(int)
    u, v = _uv(x, y)
    ptr = {"not_in_view": 0.0, "u": u, "v": v}
    pol._verify(obs, "take me to the red chair", ptr)
    assert ptr["verified"] > 0.5
    # it reads no ground truth: a poisoned segmentation and a privileged target in the extras change nothing
    bad = Observation(fr.rgb, fr.depth, np.random.default_rng(0).integers(-1, 50, fr.seg.shape).astype(np.int32), intr,
                      np.eye(4), extras={"target": {"T_world_goal": np.eye(4).tolist(), "name": "grey sofa"}})
    again = {"not_in_view": 0.0, "u": u, "v": v}
    pol._verify(bad, "take me to the red chair", again)
    assert again["verified"] == ptr["verified"]
    ptr = {"not_in_view": 0.0, "u": u, "v": v}
    pol._verify(obs, "take me to the grey sofa", ptr)
    assert ptr["verified"] < 0.5
    ptr = {"not_in_view": 0.0, "u": u, "v": v}
    pol._verify(obs, "look around", ptr)  # no category named: no verdict
    assert "verified" not in ptr


def test_the_arrival_rule_honours_the_verifier():
    sig = {"not_in_view": 0.01, "u": 0.0, "v": 0.0, "depth_m": 1.0, "move_m": 0.3}
    rule = ArrivalRule(max_not_in_view=0.2, max_depth_m=1.3, min_verified=0.3)
    assert rule.arrived({**sig, "verified": 0.31})
    assert not rule.arrived({**sig, "verified": 0.29})  # the verifier holds the stop back
    assert rule.arrived({**sig, "verified": None})  # no verdict (no category named): not held back
    assert rule.arrived(sig)
    assert ArrivalRule(max_not_in_view=0.2, max_depth_m=1.3).arrived({**sig, "verified": 0.0})  # no threshold
    with pytest.raises(ValueError, match="min_verified"):
        ArrivalRule(min_verified=1.5)


def test_cli_verifier_refuses_bad_input(tmp_path):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    r = CliRunner().invoke(app, ["verifier", "mine", "--split", "bench", "--out", str(tmp_path / "c")])
    assert r.exit_code == 2 and "train or val" in r.output
    r = CliRunner().invoke(app, ["verifier", "mine", "--split", "val", "--offset", "990", "--scenes", "20",
                                 "--out", str(tmp_path / "c")])
    assert r.exit_code == 2 and "runs past" in r.output
    r = CliRunner().invoke(app, ["verifier", "train", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "v")])
    assert r.exit_code == 2 and "no crops" in r.output


def test_mined_crops_resume_by_part_and_repeat_themselves(tmp_path):
    from lime_sim.data.verifier_crops import load_crops, mine_parts

    out = tmp_path / "crops"
    mine_parts(out, "train", scenes=2, part=1, progress=False, views=2, pixels=4)
    first = load_crops(out)
    assert first["x"].dtype == np.uint8 and first["x"].shape[1:] == (2, 4, 40, 40) and len(first["y"]) == len(first["x"])
    keep = (out / "part-0000.npz").stat().st_mtime_ns
    (out / "part-0001.npz").unlink()  # an interrupted run: the second part is missing
    mine_parts(out, "train", scenes=2, part=1, progress=False, views=2, pixels=4)
    again = load_crops(out)
    assert (out / "part-0000.npz").stat().st_mtime_ns == keep  # a finished part is not mined again
    assert np.array_equal(first["x"], again["x"]) and np.array_equal(first["y"], again["y"])  # same seed, same crops
    with pytest.raises(ValueError, match="other settings"):
        mine_parts(out, "train", scenes=2, part=1, progress=False, views=3, pixels=4)


def test_a_lime_config_with_the_verifier_reads_the_depth_too():
    from lime_sim.policy.lime import LimePolicyConfig

    assert LimePolicyConfig().observation_fields == ("rgb",)
    assert LimePolicyConfig(verify=True).observation_fields == ("rgb", "depth")
    assert LimePolicyConfig.observation_fields == ("rgb",)  # the class is untouched
