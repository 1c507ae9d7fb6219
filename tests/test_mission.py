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
    (["--scene", "two_rooms", "--target", "the table"], "--target", "coffee table, dining table; give the full name"),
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


# ------------------------------------------------------------------------------------------- team missions
def test_scan_order_and_rounds_by_hand():
    from lime_sim.tasks.mission_team import scan_order, scan_rounds

    a = {"base_xy_yaw": [0, 0, 0], "target_point": None}
    b = {"base_xy_yaw": [1, 0, 0], "target_point": [1, 1, 0.5]}
    # robots whose pointer saw the target scan first (the first one's start view seeds the region); no arrival: no scan
    assert scan_order([a, b, None, dict(b)]) == [1, 3, 0]
    assert scan_order([None, {"base_xy_yaw": None}]) == []
    far, near = dict(b, look={"depth_m": 1.2}), dict(b, look={"depth_m": 0.8})
    assert scan_order([far, a, near]) == [2, 0, 1]  # the nearest sighting seeds the region
    # views in all, the start views included: 2 robots, 12 views = 2 + 2 × 5
    assert scan_rounds(12, 2) == 5 and scan_rounds(13, 2) == 6 and scan_rounds(3, 2) == 1 and scan_rounds(12, 1) == 11


def test_team_starts_keep_the_given_ones_and_draw_free_others():
    from lime_sim.planning.obstacles import oriented_rect, rects_overlap
    from lime_sim.tasks.multi import team_starts
    from lime_sim.world.catalog import load_scene

    sc = load_scene("two_rooms")
    got = team_starts(sc, 3, seed=4, given=[(1.0, 1.5, 90.0)])
    assert got[0] == (1.0, 1.5, 90.0) and len(got) == 3
    assert got == team_starts(sc, 3, seed=4, given=[(1.0, 1.5, 90.0)])  # seeded
    rects = [oriented_rect(x, y, np.deg2rad(yw), -0.7, 1.0, -0.4, 0.4) for x, y, yw in got]
    for i in range(3):
        assert sc.room_of(got[i][:2]) is not None
        for j in range(i + 1, 3):
            assert not rects_overlap(rects[i], np.stack([rects[j]])).any(), (got[i], got[j])


def test_a_team_mission_walks_each_robot_then_scans_with_one_volume_and_resumes(tiny_ckpt, tmp_path):
    import yaml

    from lime_sim.tasks.mission import MISSION_FILE, read_mission_file, run_mission

    m = _mission(tiny_ckpt, robots=2, scan_views=4)
    d = run_mission(m, out=str(tmp_path / "t"), quiet=True, echo=lambda *a: None)
    for rel in (MISSION_FILE, "report.md", "mission.json", "cloud.ply", "navigate/team.json", "navigate/team_topdown.png",
                "navigate/robot0/arrival.json", "navigate/robot1/arrival.json", "navigate/robot1/steps.jsonl",
                "scan/team.json", "scan/robot0/recon/cloud.ply", "scan/robot1/steps.jsonl"):
        assert os.path.isfile(os.path.join(d, rel)), rel
    assert read_mission_file(d) == m
    assert not os.path.exists(os.path.join(d, "scan", "robot1", "recon"))  # one cloud: the team's

    arrivals = [_json(os.path.join(d, "navigate", f"robot{k}", "arrival.json")) for k in (0, 1)]
    with open(os.path.join(d, "scan", "config.yaml")) as f:
        scan_cfg = yaml.safe_load(f)
    s = _json(os.path.join(d, "mission.json"))
    order = s["scan"]["robots"]
    assert sorted(order) == [0, 1]
    assert [arrivals[k]["target_point"] is None for k in order] == sorted(arrivals[k]["target_point"] is None for k in order)
    for i, k in enumerate(order):  # each scanning robot starts where its own walk ended, aimed at its own estimate
        rc = scan_cfg["robots"][i]
        last = _lines(os.path.join(d, "navigate", f"robot{k}", "steps.jsonl"))[-1]
        assert rc["start"][:2] == pytest.approx(last["base_xy_yaw"][:2])
        assert rc["judge"]["name"] == "team_scan_coverage" and rc["judge"]["params"].get("region") == "own"
        shared = arrivals[order[0]]["target_point"]
        if arrivals[k]["target_point"] is not None:
            assert rc["start_look_at"] == pytest.approx(arrivals[k]["target_point"])
            assert rc["labels"]["aim"] == "its own target point"
        elif shared is not None:  # told where the team's first robot saw it
            assert rc["start_look_at"] == pytest.approx(shared) and rc["labels"]["aim"] == f"robot {order[0]}'s target point"
        else:
            assert rc["start_look_at"] is None and rc["labels"]["aim"] == "its last view"
    team = _json(os.path.join(d, "scan", "team.json"))
    # 4 views in all: the 2 start views and one round of 2 steps, on one shared visited list
    assert team["team"]["views"] == 4 and [r["steps"] for r in team["robots"]] == [1, 1]
    assert s["scan"]["views"] == 4 and s["scan"]["rounds"] == 1
    assert s["scan"]["coverage@2cm"] == team["team"]["final"]["coverage@2cm"]
    nav = _json(os.path.join(d, "navigate", "team.json"))
    assert [r["steps"] for r in s["navigation"]["robots"]] == [r["steps"] for r in nav["robots"]]
    assert s["navigation"]["overlaps"] == 0 and s["navigation"]["robot_contacts"] == 0
    report = _text(os.path.join(d, "report.md"))
    sh = nav["team"].get("sighting")
    assert s["navigation"]["shared_sighting"] == sh
    for field in ("team mission: 2 robots", "The walks", "The team scan", "coverage@2cm", "team_topdown.png", "cloud.ply",
                  "Shared sighting: robot" if sh else "nothing was shared"):
        assert field in report, field

    # interrupted during the scan: resume runs the scan again from the same starts, the walks stay as they were
    before = _text(os.path.join(d, "navigate", "team.json"))
    os.remove(os.path.join(d, "scan", "team.json"))
    run_mission(resume=d, quiet=True, echo=lambda *a: None)
    assert _text(os.path.join(d, "navigate", "team.json")) == before
    again = _json(os.path.join(d, "scan", "team.json"))
    assert again["team"]["final"]["coverage@2cm"] == team["team"]["final"]["coverage@2cm"]
    assert [r["steps"] for r in again["robots"]] == [1, 1]


@pytest.mark.parametrize("args, hint, msg", [
    (["--robots", "2", "--start", "1,1.5,0;2,1.5,0;3,1.5,0"], "--start", "3 start poses for 2 robots"),
    (["--robots", "2", "--views", "2"], "--views", "2 views for 2 robots"),
    (["--robots", "2", "--start", "1,1.5,0;20,2,0"], "--start", "outside every room"),
])
def test_cli_team_mission_bad_input(args, hint, msg, tmp_path):
    out = tmp_path / "never"
    res = _cli(["mission", "--scene", "two_rooms", "--target", "bunny", *args, "--out", str(out), "--quiet"])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert hint in flat and msg in flat, res.output
    assert not out.exists()


def test_a_robot_that_stops_itself_shares_its_sighting_once():
    from types import SimpleNamespace as NS

    from lime_sim.selection.explore import TEAM_SIGHTING_KEY
    from lime_sim.tasks.multi import _share_sighting

    def loop(stopped_by, point):
        return NS(res=NS(stopped_by=stopped_by), stop=NS(sighting=lambda: point))

    team = NS(shared={}, ctxs=[NS(obs_extras={}, steps=[1, 2]) for _ in range(3)])
    loops = [loop("max_steps", [9, 9, 9]), loop("own_stop", None), loop("own_stop", [1.0, 2.0, 0.5])]
    _share_sighting(team, loops, 0)  # not its own stop
    _share_sighting(team, loops, 1)  # its own stop, but its last look did not see the target
    assert team.shared == {} and all(not c.obs_extras for c in team.ctxs)
    _share_sighting(team, loops, 2)
    assert team.shared["sighting"]["robot"] == 2
    assert [c.obs_extras.get(TEAM_SIGHTING_KEY) for c in team.ctxs] == [{"point": [1.0, 2.0, 0.5], "robot": 2}] * 2 + [None]
    loops[0] = loop("own_stop", [7.0, 7.0, 0.5])
    _share_sighting(team, loops, 0)  # the first sighting stays the team's
    assert team.ctxs[1].obs_extras[TEAM_SIGHTING_KEY]["point"] == [1.0, 2.0, 0.5]


def _team_choices(d: str) -> dict:
    out = {}
    for phase in ("navigate", "scan"):
        for k in (0, 1):
            p = os.path.join(d, phase, f"robot{k}", "steps.jsonl")
            if os.path.isfile(p):
                st = _lines(p)
                out[(phase, k)] = ([s["T_world_cam"] for s in st], [s["chosen_index"] for s in st])
    out["sighting"] = _json(os.path.join(d, "navigate", "team.json"))["team"].get("sighting")
    return out


@pytest.mark.slow
def test_the_team_missions_choices_do_not_read_the_target_box(tiny_ckpt, tmp_path, monkeypatch):
    """As for one robot: a lying target box, pose and size and a segmentation that says every pixel is the target
    leave both robots' walks, the shared sighting and the team scan's choices as they were."""
    from lime_sim.tasks.mission import run_mission
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.pybullet_backend import PyBulletBackend
    from lime_sim.world.scene import Scene

    m = _mission(tiny_ckpt, robots=2, scan_views=4)
    a = run_mission(m, out=str(tmp_path / "a"), quiet=True, echo=lambda *x: None)
    real_by_name, real_render = Scene.by_name, PyBulletBackend.render
    target_id = load_scene(m.scene).by_name(m.target).id
    with monkeypatch.context() as mp:
        mp.setattr(Scene, "by_name", lambda self, name: _poisoned(real_by_name(self, name)) if name == m.target
                   else real_by_name(self, name))

        def render_wrong_seg(self, *args, **kw):
            o = real_render(self, *args, **kw)
            o.seg = np.full_like(o.seg, target_id)
            return o

        mp.setattr(PyBulletBackend, "render", render_wrong_seg)
        b = run_mission(m, out=str(tmp_path / "b"), quiet=True, echo=lambda *x: None)
    assert _team_choices(a) == _team_choices(b)
    sa, sb = (_json(os.path.join(d, "mission.json")) for d in (a, b))
    assert [r["distance_to_target_m"] for r in sa["navigation"]["robots"]] != \
        [r["distance_to_target_m"] for r in sb["navigation"]["robots"]]  # the poison reached the judge


def test_the_walk_says_the_users_words_at_every_step():
    """``--intent`` of a mission: the walk's episode cycles the one filled text, with the target's scene name; a
    malformed template is refused before anything runs."""
    import typer

    from lime_sim.cli.mission import _mission_config
    from lime_sim.tasks.mission import nav_config

    args = dict(start=None, policy="lime", ckpt=None, nav_strategy="explore_then_mean", nav_steps=3,
                scan_strategy="infogain_sphere", views=3, samples=2, seed=0, scene_seed=0, robot="legged_arm",
                small=True, export="ply", renderer="auto", backend="pybullet")
    m = _mission_config("two_rooms", "fridge", intent="I want to see the {target}", **args)
    assert (m.target, m.nav_intent) == ("silver fridge", "I want to see the {target}")
    from types import SimpleNamespace

    from lime_sim.tasks.components import CycleIntent

    cfg = nav_config(m)
    assert len(cfg.intent.params["texts"]) == 1
    said = CycleIntent(**cfg.intent.params).intent(SimpleNamespace(target=SimpleNamespace(name=cfg.target)), 2)
    assert said == "I want to see the silver fridge"
    assert len(nav_config(_mission_config("two_rooms", "bunny", **args)).intent.params["texts"]) == 3
    with pytest.raises(typer.BadParameter):
        _mission_config("two_rooms", "bunny", intent="go to {target:>999999999}", **args)
