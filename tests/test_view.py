"""``lime-sim view``: Rerun recordings of run folders (a scan, a benchmark episode, a navigation episode),
read back with Rerun's own chunk reader and compared with the step records they came from."""

import json
import os
import shutil
from collections import defaultdict

import numpy as np
import pytest
from typer.testing import CliRunner

from lime_sim.cli.main import app

rr = pytest.importorskip("rerun")

SMALL = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}
#: Rerun's image_from_camera for SMALL: OpenCV's centred principal point (w − 1) / 2 plus Rerun's half pixel
K_SMALL = np.array([[75.0, 0.0, 80.0], [0.0, 75.0, 45.0], [0.0, 0.0, 1.0]])


# ------------------------------------------------------------------------------------------- helpers
def read_rrd(path: str) -> dict[str, list[tuple[int | None, dict]]]:
    """{entity path: [(step or None for static, {component column: value})]} of a recording."""
    out: dict[str, list] = defaultdict(list)
    for c in rr.chunk.RrdReader(path).stream().collect().stream():
        b = c.to_record_batch()
        steps = b.column("step").to_pylist() if "step" in b.schema.names else [None] * b.num_rows
        cols = {n: b.column(n).to_pylist() for n in b.schema.names if ":" in n}
        for i, s in enumerate(steps):
            out[c.entity_path.lstrip("/")].append((s, {n: v[i] for n, v in cols.items() if v[i] is not None}))
    return out


def latest(rows, column: str) -> dict:
    """{step: value of ``column``} (static rows under None)."""
    return {s: r[column] for s, r in rows if column in r}


def pose_at(rows) -> dict[int | None, np.ndarray]:
    """{step: 4×4 pose} from Transform3D rows (Rerun stores mat3x3 column-major)."""
    t, m = latest(rows, "Transform3D:translation"), latest(rows, "Transform3D:mat3x3")
    out = {}
    for s in t:
        T = np.eye(4)
        T[:3, :3] = np.asarray(m[s][0]).reshape(3, 3, order="F")
        T[:3, 3] = t[s][0]
        out[s] = T
    return out


def steps_of(run_dir: str, ep: int = 0) -> list[dict]:
    with open(os.path.join(run_dir, "episodes", f"ep_{ep:05d}", "steps.jsonl")) as f:
        return [json.loads(x) for x in f if x.strip()]


def view(*args: str):
    return CliRunner().invoke(app, ["view", *args])


def check_camera_and_choices(rec: dict, steps: list[dict]) -> int:
    """The camera's pose at every step and the chosen target's where there is one equal the step records;
    returns how many chosen targets were compared."""
    cam = pose_at(rec["world/camera"])
    assert sorted(s for s in cam if s is not None) == list(range(len(steps) + 1))
    np.testing.assert_allclose(cam[0], steps[0]["T_world_cam_before"], atol=1e-5)
    for st in steps:
        np.testing.assert_allclose(cam[st["step"]], st["T_world_cam"], atol=1e-5)
    chosen = pose_at(rec.get("world/chosen", []))
    cleared = {s for s, r in rec.get("world/chosen", []) if "Clear:is_recursive" in r}
    n = 0
    for st in steps:
        if st["T_world_target"] is None:
            assert st["step"] not in chosen
        else:
            np.testing.assert_allclose(chosen[st["step"]], st["T_world_target"], atol=1e-5)
            assert st["step"] not in cleared
            n += 1
    return n


# ------------------------------------------------------------------------------------------- runs
@pytest.fixture(scope="module")
def scan_run(tmp_path_factory):
    from lime_sim.tasks.runs import RunConfig, run
    from lime_sim.tasks.scan import scan_episode_config

    cfg = scan_episode_config("studio", 0, "teddy bear", "orbit", None, "first", views=3, samples=2, gif=False, replay=True)
    cfg = cfg.model_copy(update={"camera": cfg.camera.model_copy(update=SMALL), "renderer": "tiny"})
    return run(RunConfig(task="scan", episodes=1, episode=cfg), out=str(tmp_path_factory.mktemp("v") / "scan"), quiet=True)


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory):
    from lime_sim.tasks.benchmark.evaluate import evaluate_run_config
    from lime_sim.tasks.runs import run

    rc, _ = evaluate_run_config(["oracle"], runs=1, subset="quick", max_steps=3)
    rc = rc.model_copy(update={"overrides": rc.overrides[:2]})  # two benchmark episodes (examples 0 and 1)
    return run(rc, out=str(tmp_path_factory.mktemp("v") / "bench"), quiet=True)


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory):
    from lime_sim.cli.navigate import navigate_one

    return navigate_one("two_rooms", "silver fridge", policy="oracle", steps=2, out=str(tmp_path_factory.mktemp("v") / "nav"),
                        quiet=True, renderer="tiny", camera=SMALL)


# ------------------------------------------------------------------------------------------- tests
def test_scan_recording_matches_its_records(scan_run):
    r = view(scan_run)
    assert r.exit_code == 0, r.output
    out = os.path.join(scan_run, "recording.rrd")  # one-episode run: the default is RUN_DIR/recording.rrd
    assert out in r.output and os.path.isfile(out)
    rec = read_rrd(out)
    steps = steps_of(scan_run)
    assert len(steps) == 2  # views=3: the start view and two steps
    for ent in ("world/scene/floor", "world/scene/walls", "world/scene/objects", "world/target", "world/target/surface",
                "world/camera", "world/camera/image", "world/camera/depth", "world/view_points", "world/samples", "world/trail",
                "world/recon",
                "world/robot/base", "text/gain", "text/step", "text/episode", "metrics/cost/cumulative", "metrics/judge/coverage_2cm"):
        assert ent in rec, ent
    from lime_sim.viz import ENTITIES

    known = set(ENTITIES.values()) | {"world", "__properties"}
    assert all(e in known or e.startswith("metrics/") for e in rec), sorted(set(rec) - known)
    assert check_camera_and_choices(rec, steps) == sum(s["T_world_target"] is not None for s in steps)
    # every sample as a frustum of 5 strips (rectangle + 4 edges): 2 samples → 10 strips per step
    strips = latest(rec["world/samples"], "LineStrips3D:strips")
    assert {s: len(v) for s, v in strips.items()} == {1: 10, 2: 10}
    # the hand camera's intrinsics and frames are the recorded ones, byte for byte
    assert [np.asarray(v[0]).reshape(3, 3, order="F").tolist() for v in
            latest(rec["world/camera"], "Pinhole:image_from_camera").values()] == [K_SMALL.tolist()]
    blobs = latest(rec["world/camera/image"], "EncodedImage:blob")
    frames = os.path.join(scan_run, "episodes", "ep_00000", "frames")
    assert sorted(blobs) == [0, 1, 2]
    for k, b in blobs.items():
        with open(os.path.join(frames, f"step_{k:03d}.png"), "rb") as f:
            assert bytes(b[0]) == f.read()
    assert sorted(latest(rec["world/camera/depth"], "EncodedDepthImage:blob")) == [0, 1, 2]
    # each view's depth back-projected into the world: one point per pixel with a return (160 × 90 < the cap),
    # the first one that of the first such pixel in row-major order, computed here from K and the pose by hand
    import imageio.v3 as iio

    cam = pose_at(rec["world/camera"])
    for k, p in latest(rec["world/view_points"], "Points3D:positions").items():
        d = iio.imread(os.path.join(frames, f"depth_{k:03d}.png")).astype(np.float64) / 1000.0
        assert len(p) == int((d > 0).sum()) > 0
        v, u = np.argwhere(d > 0)[0]
        z = d[v, u]
        xyz = np.array([(u - 79.5) / 75.0 * z, (v - 44.5) / 75.0 * z, z])
        np.testing.assert_allclose(p[0], cam[k][:3, :3] @ xyz + cam[k][:3, 3], atol=1e-4)
    # the growing reconstruction: the cloud after each step, as many points as its file
    from lime_sim.recon import read_point_cloud

    pts = latest(rec["world/recon"], "Points3D:positions")
    assert sorted(pts) == [1, 2]
    for k, p in pts.items():
        n = len(read_point_cloud(os.path.join(scan_run, "episodes", "ep_00000", "recon", "views", f"cloud_{k:03d}.ply"))[0])
        assert len(p) == n > 0
    assert len(pts[2]) >= len(pts[1])  # it grows
    # the new step field: the executed camera path starts where the camera was
    for st in steps:
        if st["moved"]:
            assert len(st["camera_path"]) >= 2
            np.testing.assert_allclose(st["camera_path"][0], np.asarray(st["T_world_cam_before"])[:3, 3], atol=1e-4)
            path = latest(rec["world/camera_path"], "LineStrips3D:strips")[st["step"]][0]
            np.testing.assert_allclose(path, st["camera_path"], atol=1e-5)
    cum = latest(rec["metrics/cost/cumulative"], "Scalars:scalars")
    assert {k: v[0] for k, v in cum.items()} == pytest.approx({st["step"]: st["cum_cost"] for st in steps})
    gains = latest(rec["text/gain"], "TextDocument:text")
    assert sorted(gains) == [0, 1, 2] and "look at the object from a different angle" in gains[1][0]


def test_old_records_still_view(scan_run, tmp_path):
    # a run folder from before the replay fields: no camera_path in the steps, no frames, no per-view clouds
    old = str(tmp_path / "old")
    shutil.copytree(scan_run, old, ignore=shutil.ignore_patterns("recording.rrd"))
    ep = os.path.join(old, "episodes", "ep_00000")
    shutil.rmtree(os.path.join(ep, "frames"))
    shutil.rmtree(os.path.join(ep, "recon", "views"))
    steps = steps_of(old)
    with open(os.path.join(ep, "steps.jsonl"), "w") as f:
        for st in steps:
            st.pop("camera_path")
            f.write(json.dumps(st) + "\n")
    r = view(old, "--out", str(tmp_path / "old.rrd"))
    assert r.exit_code == 0, r.output
    rec = read_rrd(str(tmp_path / "old.rrd"))
    assert not {"world/camera/image", "world/camera/depth", "world/view_points"} & set(rec)
    check_camera_and_choices(rec, steps)
    assert sorted(latest(rec["world/recon"], "Points3D:positions")) == [2]  # the final cloud, at the last step
    for st in steps:  # the move drawn straight, from view to view
        if st["moved"]:
            seg = latest(rec["world/camera_path"], "LineStrips3D:strips")[st["step"]][0]
            np.testing.assert_allclose(seg, [np.asarray(st["T_world_cam_before"])[:3, 3], np.asarray(st["T_world_cam"])[:3, 3]],
                                       atol=1e-5)


def test_benchmark_episode_recording(bench_run):
    r = view(bench_run, "--episode", "1")
    assert r.exit_code == 0, r.output
    out = os.path.join(bench_run, "episodes", "ep_00001", "recording.rrd")  # several episodes: in the episode's folder
    assert os.path.isfile(out)
    rec = read_rrd(out)
    steps = steps_of(bench_run, 1)
    # teleporting free camera: every step has a chosen target, so every one is compared
    assert check_camera_and_choices(rec, steps) == len(steps) == 3
    assert "world/robot/base" not in rec  # no base to draw
    from lime_sim.tasks.runs import load_run_config

    ov = load_run_config(bench_run).overrides[1]
    np.testing.assert_allclose(pose_at(rec["world/goal"])[None], ov["extras"]["target"]["T_world_goal"], atol=1e-5)
    # the benchmark keeps the start view and the first successful (else the last) view, at 320 px: the camera's
    # pinhole is the full camera's subsampled by 2 (OpenCV centre (w − 1) / 2 / 2, plus Rerun's half pixel)
    f = ov["camera"]["f"]
    K = np.asarray(latest(rec["world/camera"], "Pinhole:image_from_camera")[None][0]).reshape(3, 3, order="F")
    np.testing.assert_allclose(K, [[f / 2, 0, 160.25], [0, f / 2, 90.25], [0, 0, 1]], atol=1e-4)
    assert latest(rec["world/camera"], "Pinhole:resolution")[None] == [[320.0, 180.0]]
    with open(os.path.join(bench_run, "episodes.jsonl")) as fh:
        res = next(x for x in map(json.loads, fh) if x["episode_id"] == 1)
    final = res["success_step"] if res["success"] else len(steps)
    blobs = latest(rec["world/camera/image"], "EncodedImage:blob")
    assert sorted(blobs) == sorted({0, final})
    with open(os.path.join(bench_run, "episodes", "ep_00001", "start.png"), "rb") as fh:
        assert bytes(blobs[0][0]) == fh.read()
    # a view without a frame clears the image (an old frame must not ride along on the moved camera)
    cleared = {s for s, row in rec["world/camera/image"] if "Clear:is_recursive" in row}
    assert cleared == ({1} if final > 1 else set()) | ({final + 1} if final < len(steps) else set())
    bad = view(bench_run, "--episode", "2")
    assert bad.exit_code == 2 and "episode 2 is out of range" in bad.output and "2 episodes (0–1)" in bad.output
    assert view(bench_run, "--episode", "-1").exit_code == 2


@pytest.mark.slow  # its navigation run takes about 20 s; the scan and benchmark recordings stay in the default suite
def test_navigation_episode_recording(nav_run):
    r = view(nav_run, "--out", os.path.join(nav_run, "nav.rrd"))
    assert r.exit_code == 0, r.output
    rec = read_rrd(os.path.join(nav_run, "nav.rrd"))
    steps = steps_of(nav_run)
    assert len(steps) >= 1
    check_camera_and_choices(rec, steps)
    for ent in ("world/goal", "world/target", "world/camera/image", "world/camera/depth", "world/robot/base", "world/samples"):
        assert ent in rec, ent
    # the base footprint at the recorded base pose: the legged robot's 1.2 × 0.62 m body
    boxes = latest(rec["world/robot/base"], "Boxes3D:centers")
    halves = latest(rec["world/robot/base"], "Boxes3D:half_sizes")
    for st in steps:
        np.testing.assert_allclose(boxes[st["step"]][0][:2], st["base_xy_yaw"][:2], atol=1e-5)
        np.testing.assert_allclose(halves[st["step"]][0], [0.6, 0.31, 0.25], atol=1e-6)
    assert "silver fridge" in latest(rec["world/target"], "Boxes3D:labels")[None][0]


def test_bad_input_is_a_usage_error(bench_run, tmp_path, monkeypatch):
    missing = str(tmp_path / "nope")
    r = view(missing)
    assert r.exit_code == 2 and f"{missing}: no such folder" in r.output
    (tmp_path / "empty").mkdir()
    r = view(str(tmp_path / "empty"))
    assert r.exit_code == 2 and "is not a run folder (it has no config.yaml)" in r.output
    table = tmp_path / "table"
    (table / "oracle").mkdir(parents=True)
    (table / "navigation_table.yaml").write_text("episodes: 1\n")
    (table / "oracle" / "config.yaml").write_text("task: navigate\n")
    r = view(str(table))
    assert r.exit_code == 2 and "navigation table" in r.output and str(table / "oracle") in r.output
    # an episode the config has but the folder has not run yet
    half = tmp_path / "half"
    half.mkdir()
    shutil.copy(os.path.join(bench_run, "config.yaml"), half / "config.yaml")
    r = view(str(half), "--episode", "1")
    assert r.exit_code == 2 and "episode 1" in r.output and "has no step records" in r.output
    r = view(bench_run, "--out", str(tmp_path / "x.txt"))
    assert r.exit_code == 2 and ".rrd" in r.output
    # --spawn with no display: the file is still written, then a clear error (exit 1)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = str(tmp_path / "s.rrd")
    r = view(bench_run, "--episode", "0", "--out", out, "--spawn")
    assert r.exit_code == 1 and "no display" in r.output and out in r.output
    assert os.path.getsize(out) > 0 and "world/camera" in read_rrd(out)


def test_depth_and_frustum_helpers():
    from lime_sim.tasks.recorders import depth_mm
    from lime_sim.viz.rerun_view import frustum_strips

    d = np.array([[0.0, 1.2346, np.inf], [np.nan, 70.0, 0.0004]], dtype=np.float32)
    assert depth_mm(d).tolist() == [[0, 1235, 0], [0, 0, 0]] and depth_mm(d).dtype == np.uint16
    # a 2×2 camera with f = 1 at the origin: the image corners (−0.5, −0.5) … (1.5, 1.5) about the centre (0.5, 0.5)
    # are rays (±1, ±1, 1); 2 m deep they end at (±2, ±2, 2)
    K = np.array([[1.0, 0, 0.5], [0, 1.0, 0.5], [0, 0, 1]])
    T = np.eye(4)
    T[:3, 3] = [1.0, 0.0, 0.0]
    s = frustum_strips(T, K, 2, 2, 2.0)
    assert len(s) == 5
    np.testing.assert_allclose(s[0], [[-1, -2, 2], [3, -2, 2], [3, 2, 2], [-1, 2, 2], [-1, -2, 2]])
    np.testing.assert_allclose(s[1], [[1, 0, 0], [-1, -2, 2]])


def test_live_recording_of_a_run(tmp_path):
    """``lime-sim run --rerun``: EPISODE/live.rrd is written while the episode runs; its camera poses, samples and
    chosen targets equal the step records."""
    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["run", "--policy", "random", "--scene", "studio", "--steps", "3", "--samples", "4",
                                 "--renderer", "tiny", "--rerun", "--quiet", "--out", str(out)])
    assert r.exit_code == 0, r.output
    live = out / "episodes" / "ep_00000" / "live.rrd"
    assert live.is_file()
    rec = read_rrd(str(live))
    steps = steps_of(str(out))
    assert steps
    cam = pose_at(rec["world/camera"])
    assert sorted(s for s in cam if s is not None) == list(range(len(steps) + 1))
    np.testing.assert_allclose(cam[0], steps[0]["T_world_cam_before"], atol=1e-5)
    for st in steps:
        np.testing.assert_allclose(cam[st["step"]], st["T_world_cam"], atol=1e-5)
    origins = latest(rec["world/samples"], "Arrows3D:origins")
    for st in steps:
        np.testing.assert_allclose(np.asarray(origins[st["step"]]), np.asarray(st["T_world_samples"])[:, :3, 3], atol=1e-5)
    images = {s for s, row in rec["world/camera/image"] if any(k.startswith("Image:") for k in row)}
    assert images == set(range(len(steps) + 1))
