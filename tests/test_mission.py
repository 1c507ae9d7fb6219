"""The mission: walk to a named object with the robot's own stop, scan it from there with its own region, export."""

import json
import os

import numpy as np
import pytest
from test_scan_region import _poisoned  # a scene instance whose box, pose and size lie

TINY_CAMERA = {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    from tiny_checkpoints import make_tiny_checkpoint

    return str(make_tiny_checkpoint(tmp_path_factory.mktemp("mission_ckpt") / "tiny"))


def _mission(ckpt: str, **kw):
    from lime_sim.tasks.mission import MissionConfig

    opts = {"scene": "two_rooms", "target": "bunny", "checkpoint": ckpt, "nav_steps": 2, "nav_samples": 2,
            "scan_views": 2, "scan_samples": 2, "camera": TINY_CAMERA, "renderer": "tiny", "gif": False, **kw}
    return MissionConfig(**opts)


def _json(path):
    with open(path) as f:
        return json.load(f)


def _text(path) -> str:
    with open(path) as f:
        return f.read()


def _lines(path) -> list[dict]:
    with open(path) as f:
        return [json.loads(x) for x in f if x.strip()]


def _cli(args):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    return CliRunner().invoke(app, args)


def _headers(capsys) -> list[str]:
    return [x for x in capsys.readouterr().out.splitlines() if x.startswith("[mission] ")]


def test_a_short_mission_walks_scans_exports_and_resumes(tiny_ckpt, tmp_path, capsys):
    from lime_sim.recon.export import read_point_cloud
    from lime_sim.tasks.mission import MISSION_FILE, read_mission_file, run_mission
    from lime_sim.tasks.runs import load_run_config

    m = _mission(tiny_ckpt)
    d = run_mission(m, out=str(tmp_path / "m"), quiet=True, echo=lambda *a: None)
    heads = _headers(capsys)  # each phase's line once: the scan's run (a resume of both) does not repeat the walk's
    assert len(heads) == 2 and "stop nav_own" in heads[0] and "stop scan" in heads[1], heads
    for rel in (MISSION_FILE, "config.yaml", "episodes.jsonl", "report.md", "mission.json", "cloud.ply",
                "episodes/ep_00000/steps.jsonl", "episodes/ep_00000/arrival.json", "episodes/ep_00000/frames/depth_000.png",
                "episodes/ep_00001/steps.jsonl", "episodes/ep_00001/recon/cloud.ply"):
        assert os.path.isfile(os.path.join(d, rel)), rel
    assert read_mission_file(d) == m
    recs = _lines(os.path.join(d, "episodes.jsonl"))
    assert [r["episode_id"] for r in recs] == [0, 1] and all(r["status"] == "ok" for r in recs), recs
    rc = load_run_config(d)
    assert [o["labels"]["phase"] for o in rc.overrides] == ["navigate", "scan"]
    assert [p["stop"] for p in rc.provenance] == ["nav_own", "scan"]

    # the hand-over: the scan starts where the walk ended, aimed at the robot's own estimate of the target
    arrival = _json(os.path.join(d, "episodes", "ep_00000", "arrival.json"))
    last = _lines(os.path.join(d, "episodes", "ep_00000", "steps.jsonl"))[-1]
    assert arrival["base_xy_yaw"] == pytest.approx(last["base_xy_yaw"])
    assert np.allclose(arrival["T_world_cam"], last["T_world_cam"], atol=1e-6)
    scan = rc.episode_configs(d)[1]
    assert scan.start[:2] == pytest.approx(last["base_xy_yaw"][:2])
    assert scan.start[2] == pytest.approx(np.rad2deg(last["base_xy_yaw"][2]))
    if arrival["target_point"] is not None:
        assert scan.start_look_at == pytest.approx(tuple(arrival["target_point"]))
    else:
        assert scan.start_look_at is None and scan.start_T_world_cam is not None
    assert scan.judge.params.get("region") == "own" and "setup_error" not in scan.judge.params

    s = _json(os.path.join(d, "mission.json"))
    nav, sc = s["navigation"], s["scan"]
    assert nav["steps"] == recs[0]["steps"] and nav["stopped_by"] == recs[0]["stopped_by"]
    assert nav["distance_to_target_m"] == pytest.approx(recs[0]["judge"]["final"]["distance_m"])
    assert nav["path_m"] > 0 and sc["views"] == 2 and sc["coverage@2cm"] == recs[1]["metrics"]["coverage@2cm"]
    pts, _ = read_point_cloud(os.path.join(d, "cloud.ply"))
    assert len(pts) > 0 and s["export"]["points"] == len(pts)
    report = _text(os.path.join(d, "report.md"))
    for field in ("Navigation", "distance to target at the stop", "judge's verdict", "path (m)", "coverage@2cm", "views",
                  "cloud.ply", f"{len(pts)} points", "stop nav_own", "lime-sim view"):
        assert field in report, field
    assert f"| {sc['coverage@2cm']:.2f} |" in report and f"| {nav['distance_to_target_m']:.2f} |" in report
    _check_recording(d)

    # interrupted during the scan: resume runs the scan again, the walk stays as it was
    before = _text(os.path.join(d, "episodes", "ep_00000", "steps.jsonl"))
    with open(os.path.join(d, "episodes.jsonl"), "w") as f:
        f.write(json.dumps(recs[0]) + "\n" + '{"episode_id": 1, "sta')  # the scan's line torn by a kill
    os.remove(os.path.join(d, "cloud.ply"))
    capsys.readouterr()
    run_mission(resume=d, quiet=True, echo=lambda *a: None)
    assert [h.split(", stop ")[1].split(",")[0] for h in _headers(capsys)] == ["scan"]  # only the scan ran
    again = _lines(os.path.join(d, "episodes.jsonl"))
    assert [r["episode_id"] for r in again] == [0, 1] and again[1]["status"] == "ok"
    assert _text(os.path.join(d, "episodes", "ep_00000", "steps.jsonl")) == before
    assert again[1]["metrics"]["coverage@2cm"] == recs[1]["metrics"]["coverage@2cm"]  # the same scan, from the same start
    assert os.path.isfile(os.path.join(d, "cloud.ply"))


def _check_recording(d: str) -> None:
    """recording.rrd: the walk's camera poses at steps 0 … n, then the scan's at n + 1 …, as the step records say."""
    rr = pytest.importorskip("rerun")
    walk, scan = (_lines(os.path.join(d, "episodes", f"ep_{i:05d}", "steps.jsonl")) for i in (0, 1))
    want = {0: walk[0]["T_world_cam_before"], **{k + 1: s["T_world_cam"] for k, s in enumerate(walk)},
            len(walk) + 1: scan[0]["T_world_cam_before"], **{len(walk) + 2 + k: s["T_world_cam"] for k, s in enumerate(scan)}}
    got = {}
    for c in rr.chunk.RrdReader(os.path.join(d, "recording.rrd")).stream().collect().stream():
        if c.entity_path.lstrip("/") != "world/camera":
            continue
        b = c.to_record_batch()
        if "step" not in b.schema.names or "Transform3D:translation" not in b.schema.names:
            continue
        for s, t in zip(b.column("step").to_pylist(), b.column("Transform3D:translation").to_pylist(), strict=True):
            if t is not None:
                got[s] = t[0]
    assert sorted(got) == sorted(want)
    for s, T in want.items():
        assert np.allclose(got[s], np.asarray(T)[:3, 3], atol=1e-4), s


@pytest.mark.parametrize("args, hint, msg", [
    (["--scene", "two_rooms", "--target", "bunnny"], "--target", "did you mean 'bunny'"),
    (["--scene", "two_romos", "--target", "bunny"], "--scene", "two_rooms"),
    (["--scene", "two_rooms", "--target", "bunny", "--scan-strategy", "infogain_nera"], "--scan-strategy",
     "did you mean 'infogain_near'"),
    (["--scene", "two_rooms", "--target", "bunny", "--start", "20,2,0"], "--start", "outside every room"),
])
def test_cli_bad_input_is_a_usage_error_before_any_folder(args, hint, msg, tmp_path):
    out = tmp_path / "never"
    res = _cli(["mission", *args, "--out", str(out), "--quiet"])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert hint in flat and msg in flat, res.output
    assert not out.exists()


def test_cli_help_and_demo_are_registered():
    flat = " ".join(_cli(["mission", "--help"]).output.split())
    for opt in ("--scene", "--target", "--start", "--resume", "own stop", "own region"):
        assert opt in flat, opt
    assert "mission" in _cli(["demo", "--help"]).output
    res = _cli(["demo", "mission", "--policy", "lmie"])
    assert res.exit_code == 2 and "did you mean 'lime'" in " ".join(res.output.split())


def _choices(d: str) -> dict:
    steps = [_lines(os.path.join(d, "episodes", f"ep_{i:05d}", "steps.jsonl")) for i in (0, 1)]
    arrival = _json(os.path.join(d, "episodes", "ep_00000", "arrival.json"))
    return {"poses": [[s["T_world_cam"] for s in ph] for ph in steps], "chosen": [[s["chosen_index"] for s in ph] for ph in steps],
            "arrival": (arrival["base_xy_yaw"], arrival["target_point"], arrival["look"])}


@pytest.mark.slow
def test_the_missions_choices_do_not_read_the_target_box(tiny_ckpt, tmp_path, monkeypatch):
    """A lying target box, pose and size (every scene's lookup of the target) and a segmentation that says every
    pixel is the target: the walk, the hand-over and the scan choose the same; only the scores change."""
    from lime_sim.tasks.mission import run_mission
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.pybullet_backend import PyBulletBackend
    from lime_sim.world.scene import Scene

    m = _mission(tiny_ckpt)
    a = run_mission(m, out=str(tmp_path / "a"), quiet=True, echo=lambda *x: None)
    real_by_name, real_render = Scene.by_name, PyBulletBackend.render
    target_id = load_scene(m.scene).by_name(m.target).id
    with monkeypatch.context() as mp:
        mp.setattr(Scene, "by_name", lambda self, name: _poisoned(real_by_name(self, name)) if name == m.target
                   else real_by_name(self, name))

        def render_wrong_seg(self, *args, **kw):  # the segmentation says every pixel is the target
            o = real_render(self, *args, **kw)
            o.seg = np.full_like(o.seg, target_id)
            return o

        mp.setattr(PyBulletBackend, "render", render_wrong_seg)
        b = run_mission(m, out=str(tmp_path / "b"), quiet=True, echo=lambda *x: None)
    assert _choices(a) == _choices(b)
    sa, sb = (_json(os.path.join(d, "mission.json")) for d in (a, b))
    # the poison reached what reads the box: the judge's distance and the scan's ground-truth surface
    assert sa["navigation"]["distance_to_target_m"] != sb["navigation"]["distance_to_target_m"]
    assert sa["scan"]["coverage@2cm"] != sb["scan"]["coverage@2cm"] or sa["scan"]["chamfer_l1_m"] != sb["scan"]["chamfer_l1_m"]
