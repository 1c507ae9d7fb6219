import os
import textwrap

import numpy as np
import pytest

from lime_sim.geometry import Intrinsics, look_at, project
from lime_sim.world import SceneError, build_scene, generate_apartment, make_backend, parse_scene
from lime_sim.world.spec import load_scene_file

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

ROOM = {"name": "r", "type": "living_room", "footprint": [0, 0, 5, 4], "height": 2.6}


def spec_with(objects, rooms=None, doors=None):
    return {"name": "t", "rooms": rooms or [ROOM], "doors": doors or [], "objects": objects}


def write(tmp_path, text):
    p = tmp_path / "bad.yaml"
    p.write_text(textwrap.dedent(text))
    return str(p)


# ------------------------------------------------------------------ scene validation errors
def test_missing_key_names_file_and_path(tmp_path):
    p = write(tmp_path, """
        name: x
        rooms:
          - {name: a, type: kitchen, height: 2.6}
    """)
    with pytest.raises(SceneError) as e:
        load_scene_file(p)
    msg = str(e.value)
    assert p in msg and "rooms[0].footprint" in msg and "required" in msg.lower()


def test_wrong_type_is_reported(tmp_path):
    p = write(tmp_path, """
        name: x
        rooms:
          - {name: a, footprint: [0, 0, 4, 4], height: tall}
    """)
    with pytest.raises(SceneError, match=r"rooms\[0\]\.height"):
        load_scene_file(p)


def test_unknown_asset_suggests(tmp_path):
    with pytest.raises(SceneError, match="did you mean 'sofa'"):
        build_scene(parse_scene(spec_with([{"name": "s", "category": "sofaa", "position": [2, 2]}])))


def test_unknown_colour():
    with pytest.raises(SceneError, match="unknown colour 'redd'"):
        build_scene(parse_scene(spec_with([{"name": "s", "category": "sofa", "color": "redd", "position": [2, 2]}])))


def test_object_outside_room_or_too_big():
    with pytest.raises(SceneError, match=r"objects\[0\].*does not fit in room 'r'"):
        build_scene(parse_scene(spec_with([{"name": "s", "category": "sofa", "position": [0.3, 2]}])))
    with pytest.raises(SceneError, match="lies outside every room"):
        build_scene(parse_scene(spec_with([{"name": "s", "category": "chair", "position": [9, 9]}])))


def test_overlapping_objects():
    objs = [{"name": "a", "category": "dining table", "position": [2, 2]}, {"name": "b", "category": "chair", "position": [2.1, 2]}]
    with pytest.raises(SceneError, match="overlaps 'a'"):
        build_scene(parse_scene(spec_with(objs)))


def test_support_must_exist_and_fit():
    with pytest.raises(SceneError, match=r"objects\[0\]\.support"):
        parse_scene(spec_with([{"name": "m", "category": "mug", "placement": "top", "support": "nothing"}]))
    objs = [{"name": "t", "category": "coffee table", "position": [2, 2]},
            {"name": "m", "category": "mug", "placement": "top", "support": "t", "position": [0.5, 0]}]
    with pytest.raises(SceneError, match="does not fit on 't'"):
        build_scene(parse_scene(spec_with(objs)))
    objs = [{"name": "c", "category": "chair", "position": [2, 2]},
            {"name": "m", "category": "mug", "placement": "top", "support": "c"}]
    with pytest.raises(SceneError, match="no usable top surface"):
        build_scene(parse_scene(spec_with(objs)))


def test_door_must_be_on_shared_wall():
    rooms = [ROOM, {"name": "k", "footprint": [5, 0, 9, 4]}]
    with pytest.raises(SceneError, match=r"doors\[0\].*not on a wall shared"):
        build_scene(parse_scene(spec_with([], rooms, [{"rooms": ["r", "k"], "at": [3, 0]}])))


def test_yaml_syntax_error(tmp_path):
    p = write(tmp_path, "name: [unclosed\n")
    with pytest.raises(SceneError, match="not valid YAML"):
        load_scene_file(p)


def test_hand_written_scenes_build():
    for f in ("studio.yaml", "two_rooms.yaml"):
        s = build_scene(load_scene_file(os.path.join(REPO, "scenes", f)))
        assert len(s.objects) >= 10
        ids = [i.id for i in s.instances]
        assert len(ids) == len(set(ids))


# ------------------------------------------------------------------ generator
def test_generator_deterministic_and_diverse():
    a = generate_apartment(5).to_yaml()
    b = generate_apartment(5).to_yaml()
    assert a == b
    yamls = {generate_apartment(s).to_yaml() for s in range(12)}
    assert len(yamls) == 12
    n_rooms = {len(generate_apartment(s).rooms) for s in range(12)}
    assert n_rooms >= {1, 2, 3, 4} - {1} or len(n_rooms) >= 3


@pytest.mark.parametrize("preset", ["apartment-1", "apartment-2", "apartment-3", "apartment-4"])
def test_presets_build_with_walkway(preset):
    from lime_sim.world.generator import walkway_ok

    spec = generate_apartment(11, preset)
    assert len(spec.rooms) == int(preset[-1])
    s = build_scene(spec)
    assert walkway_ok(s)
    cats = {o.category for o in s.objects}
    assert len(cats) >= 6
    # the robot spawn has a free footprint
    x, y, _ = spec.robots[0].pose
    assert s.occupancy().clearance(np.array([[x, y]]))[0] > 0.4


# ------------------------------------------------------------------ registry, occupancy, point cloud
def test_registry_unknown_backend():
    with pytest.raises(KeyError, match="did you mean 'pybullet'"):
        make_backend("pybulet")


def test_occupancy_and_point_cloud(studio_scene):
    occ = studio_scene.occupancy()
    assert occ.occupied(np.array([[3.0, 0.0]]))[0]  # wall
    assert occ.occupied(np.array([[-1.0, 2.0]]))[0]  # outside
    assert not occ.occupied(np.array([[3.0, 1.2]]))[0]  # free floor in front of the spawn
    assert occ.occupied(np.array([[3.0, 3.2]]))[0]  # coffee table
    pc = studio_scene.point_cloud()
    assert pc.shape[1] == 3 and len(pc) > 10000
    # clearance of a point 0.5 m in front of the south wall, 1 m up
    d = studio_scene.clearance(np.array([[3.0, 0.55, 1.0]]))[0]
    assert 0.45 < d < 0.53


def test_instance_registry(studio_scene):
    mug = studio_scene.by_name("red mug")
    table = studio_scene.by_name("coffee table")
    assert mug.parent == "coffee table" and mug.category == "mug" and mug.color == "red"
    assert mug.aabb[0][2] == pytest.approx(table.top_z, abs=1e-6)
    m = mug.mesh()
    assert np.allclose(m.bounds[0], mug.aabb[0], atol=2e-3) and np.allclose(m.bounds[1], mug.aabb[1], atol=2e-3)
    with pytest.raises(KeyError, match="did you mean"):
        studio_scene.by_name("red mugg")


# ------------------------------------------------------------------ rendering conventions
@pytest.mark.parametrize("renderer", ["tiny", "auto"])
def test_rendered_object_lands_on_opencv_pixel(renderer):
    """A small sphere at a known world point appears where the OpenCV projection predicts."""
    objs = [{"name": "ball", "category": "apple", "color": "red", "position": [3.2, 2.4]}]
    scene = build_scene(parse_scene(spec_with(objs)))
    be = make_backend("pybullet", renderer=renderer)
    be.load_scene(scene)
    ball = scene.by_name("ball")
    center = ball.center
    intr = Intrinsics(640, 360, 310.0, 305.0, 290.0, 200.0)  # off-centre principal point on purpose
    for eye in ([1.2, 1.0, 1.5], [4.5, 1.0, 0.9]):
        T = look_at(eye, center + np.array([0.25, -0.1, 0.05]))  # ball off the optical axis
        f = be.render(intr, T)
        ys, xs = np.nonzero(f.seg == ball.id)
        assert len(xs) > 30
        uv, z = project(center[None], intr.K, T)
        assert np.hypot(xs.mean() - uv[0, 0], ys.mean() - uv[0, 1]) < 0.5
        # metric depth: the nearest surface is about one radius in front of the centre
        assert f.depth[ys, xs].min() == pytest.approx(z[0] - 0.04, abs=0.02)
        assert f.rgb.shape == (360, 640, 3) and f.rgb.dtype == np.uint8
    be.close()


def test_tiny_and_default_renderer_agree_on_geometry(studio_scene):
    intr = Intrinsics.from_focal(224, 128, 105.0)
    T = look_at([3.0, 1.0, 1.6], [3.0, 3.5, 0.6])
    tiny = make_backend("pybullet", renderer="tiny")
    tiny.load_scene(studio_scene)
    a = tiny.render(intr, T)
    tiny.close()
    auto = make_backend("pybullet")
    auto.load_scene(studio_scene)
    b = auto.render(intr, T)
    auto.close()
    assert (a.seg == b.seg).mean() > 0.97
    valid = (a.depth > 0) & (b.depth > 0)
    assert np.median(np.abs(a.depth - b.depth)[valid]) < 0.005
    assert (np.abs(a.depth - b.depth)[valid] < 0.03).mean() > 0.95


def test_ray_cast_hits_wall(studio_backend, studio_scene):
    frac, ids = studio_backend.ray_cast(np.array([[3.0, 2.0, 1.5]]), np.array([[3.0, -2.0, 1.5]]))
    assert ids[0] > 0 and studio_scene.by_id(int(ids[0])).category == "wall"
    assert frac[0] * 4.0 == pytest.approx(2.0 - 0.05, abs=0.01)


@pytest.mark.parametrize("renderer", ["tiny", "auto"])
def test_depth_matches_ray_plane_intersection(renderer):
    """Every floor pixel's depth equals the analytic OpenCV ray–floor intersection."""
    scene = build_scene(parse_scene({"name": "t", "rooms": [{"name": "r", "footprint": [0, 0, 20, 20], "height": 3}]}))
    intr = Intrinsics.from_focal(224, 128, 105.0)
    T = look_at([10, 3, 1.6], [10, 8, 0.6])
    v, u = np.mgrid[0:128, 0:224].astype(float)
    K = intr.K
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1) @ T[:3, :3].T
    with np.errstate(divide="ignore"):
        z = -T[2, 3] / rays[..., 2]
    be = make_backend("pybullet", renderer=renderer)
    be.load_scene(scene)
    f = be.render(intr, T)
    be.close()
    floor = np.isin(f.seg, [i.id for i in scene.instances if i.category == "floor"]) & (z > 0) & (z < 6)
    assert floor.sum() > 5000
    err = np.abs(f.depth - z)[floor]
    assert np.median(err) < 0.005
    assert np.percentile(err, 90) < 0.03


def test_auto_renderer_says_when_another_backend_holds_egl():
    """One live backend per process renders with EGL; a second one asking for "auto" falls back to TinyRenderer
    (other images, so other episodes) and must say so, not decide silently by what else is alive."""
    import warnings

    import pytest

    from lime_sim.world.backend import make_backend

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        a = make_backend("pybullet")  # holds EGL, unless something else in this process already does
    try:
        if a.renderer != "egl" and not a.egl_busy:
            pytest.skip("the PyBullet EGL plugin does not load on this machine")
        with pytest.warns(RuntimeWarning, match="holds EGL"):
            b = make_backend("pybullet")
        assert (b.renderer, b.egl_busy) == ("tiny", True)
        b.close()
        c = make_backend("pybullet", renderer="tiny")  # asking for TinyRenderer is not a fallback
        assert (c.renderer, c.egl_busy) == ("tiny", False)
        c.close()
    finally:
        a.close()


@pytest.mark.parametrize("verbose", [False, True])
def test_native_chatter_kept_out_of_the_terminal_unless_verbose(tmp_path, verbose):
    """PyBullet's C code prints its build line and the EGL device on stderr: hidden by default, let through by
    ``LIME_SIM_VERBOSE`` (so the test can fail: the verbose run must show what the quiet one hides)."""
    import subprocess
    import sys

    code = ("from lime_sim.world.pybullet_backend import PyBulletBackend\n"
            "b = PyBulletBackend()\nprint('made', flush=True)\nb.close()\n")
    env = {k: v for k, v in os.environ.items() if k not in ("LIME_SIM_VERBOSE", "LIME_SIM_NO_EGL")}
    if verbose:
        env["LIME_SIM_VERBOSE"] = "1"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    both = r.stdout + r.stderr
    assert "made" in r.stdout
    assert ("pybullet build time" in both) is verbose, both


def test_resolve_name_takes_what_a_user_types_and_refuses_what_is_ambiguous():
    """Hand-made scene: one fridge, two chairs, a blue bed called "double bed", a dining table called "kitchen
    table", a coffee table, an armchair (whose name ends with "armchair", not with "chair")."""
    objs = [
        {"name": "steel fridge", "category": "fridge", "color": "silver", "position": [0.5, 0.5]},
        {"name": "office chair", "category": "chair", "color": "black", "position": [2.0, 0.6]},
        {"name": "desk chair", "category": "chair", "color": "wood", "position": [3.0, 0.6]},
        {"name": "double bed", "category": "bed", "color": "blue", "position": [8.0, 2.0]},
        {"name": "kitchen table", "category": "dining table", "color": "wood", "position": [2.5, 2.6]},
        {"name": "coffee table", "category": "coffee table", "color": "wood", "position": [4.3, 3.3]},
        {"name": "yellow armchair", "category": "armchair", "color": "yellow", "position": [6.0, 0.8]},
    ]
    rooms = [ROOM, {"name": "b", "type": "bedroom", "footprint": [5, 0, 10, 4], "height": 2.6}]
    doors = [{"rooms": ["r", "b"], "at": [5.0, 2.0]}]
    s = build_scene(parse_scene(spec_with(objs, rooms, doors)))
    assert s.resolve_name("steel fridge") == "steel fridge"          # exact
    assert s.resolve_name("  The Steel   FRIDGE ") == "steel fridge"  # case, spaces, article
    assert s.resolve_name("fridge") == "steel fridge"                # the name's last word
    assert s.resolve_name("the blue bed") == "double bed"            # colour + category
    assert s.resolve_name("bed") == "double bed"                     # category
    assert s.resolve_name("armchair") == "yellow armchair"
    assert s.resolve_name("easy chair") == "yellow armchair"         # the category's synonym
    assert s.resolve_name("black chair") == "office chair"           # colour + category picks one of two chairs
    with pytest.raises(KeyError, match=r"names 2 objects.*desk chair, office chair"):
        s.resolve_name("chair")  # "armchair" does not end with the word "chair"
    with pytest.raises(KeyError, match=r"names 2 objects.*coffee table, kitchen table"):
        s.resolve_name("the table")  # "table" ends both names (and is the dining table's synonym)
    with pytest.raises(KeyError, match="no object named 'sofa'"):
        s.resolve_name("sofa")
    with pytest.raises(KeyError, match="empty"):
        s.resolve_name("  ")


def test_a_scene_renders_the_same_whatever_the_worker_set_up_before():
    """EGL: a robot set up and torn down without a frame rendered (a scan episode's set-up) left the next scene's
    meshes stale in PyBullet's EGL plugin (two_rooms' white bunny rendered black), so images, and so episodes,
    depended on what the process had done before; the backend lets the plugin take in new bodies before it removes
    any. One worker sets the scan up first, a fresh one does not: the same view must come out."""
    import hashlib

    from lime_sim.tasks.config import Component, EpisodeConfig, StopConfig
    from lime_sim.tasks.episode import setup_episode, teardown
    from lime_sim.tasks.scan import scan_episode_config
    from lime_sim.tasks.worker import Worker

    cam = {"width": 160, "height": 90, "f": 75.0}
    nav = EpisodeConfig(scene="two_rooms", renderer="auto", camera=cam, stop=StopConfig(max_steps=1),
                        policy=Component(name="random"))
    scan = scan_episode_config("scan_crowded", 0, "red chair", "random", None, "first", views=2, gif=False)

    def shot(before: bool) -> tuple[str, str]:
        w = Worker()
        try:
            if before:
                teardown(setup_episode(scan.model_copy(update={"camera": scan.camera.model_copy(update=cam)}), worker=w))
            ctx = setup_episode(nav, worker=w)
            try:
                return hashlib.md5(ctx.robot.observe({}).rgb.tobytes()).hexdigest(), ctx.backend.renderer
            finally:
                teardown(ctx)
        finally:
            w.close()

    after, renderer = shot(True)
    if renderer != "egl":
        pytest.skip("the stale meshes were an EGL plugin's; this backend renders with TinyRenderer")
    assert after == shot(False)[0]
