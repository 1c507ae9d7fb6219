import numpy as np
import pytest

from lime_sim.geometry import Intrinsics, look_at
from lime_sim.tasks.benchmark.judges import aabb_distance, adaptive_threshold, perspective_ok, visibility
from lime_sim.world import build_scene, make_backend, parse_scene

ROOMS = [{"name": "a", "footprint": [0, 0, 5, 4], "height": 2.6}, {"name": "b", "footprint": [5, 0, 9, 4], "height": 2.6}]
OBJS = [
    {"name": "red armchair", "category": "armchair", "color": "red", "position": [2.5, 2.0], "yaw": 0},
    {"name": "table", "category": "dining table", "color": "wood", "position": [7.0, 2.0]},
]


@pytest.fixture(scope="module")
def world():
    scene = build_scene(parse_scene({"name": "j", "rooms": ROOMS, "objects": OBJS,
                                     "doors": [{"rooms": ["a", "b"], "at": [5.0, 0.8]}]}))
    be = make_backend("pybullet")
    be.load_scene(scene)
    yield scene, be
    be.close()


INTR = Intrinsics.from_focal(640, 360, 300.0)


def judge(scene, be, T, name="red armchair"):
    inst = scene.by_name(name)
    f = be.render(INTR, T)
    return inst, visibility(inst, f.seg, f.depth, INTR, T), f


def test_facing_target_half_a_metre_away_passes(world):
    scene, be = world
    inst = scene.by_name("red armchair")
    front = inst.T_world_obj[:3, 0]
    eye = inst.center + front * (inst.size[0] / 2 + 0.5) + np.array([0, 0, 0.5])
    T = look_at(eye, inst.center)
    _, v, _ = judge(scene, be, T)
    assert v.recognisable
    assert aabb_distance(T[:3, 3], inst.aabb) < adaptive_threshold(inst.size[1], 0.2, 2.0)


def test_facing_away_fails(world):
    scene, be = world
    inst = scene.by_name("red armchair")
    eye = inst.center + np.array([1.0, 0, 0.5])
    T = look_at(eye, eye + np.array([1.0, 0, 0]))
    _, v, _ = judge(scene, be, T)
    assert not v.recognisable and v.visible_px == 0


def test_target_behind_a_wall_fails(world):
    scene, be = world
    # from room b, looking west through the wall (not the door) at the armchair in room a
    T = look_at([6.0, 2.6, 1.3], scene.by_name("red armchair").center)
    _, v, _ = judge(scene, be, T)
    assert not v.recognisable
    assert v.unoccluded < 0.5


def test_cut_off_by_border_fails(world):
    scene, be = world
    inst = scene.by_name("red armchair")
    eye = inst.center + np.array([0.9, 0.0, 0.3])
    T = look_at(eye, inst.center + np.array([0, 1.6, 0.0]))  # target at the image's edge
    _, v, _ = judge(scene, be, T)
    assert v.in_image < 0.6 and not v.recognisable


def test_adaptive_threshold():
    assert adaptive_threshold(0.1, 0.2, 2.0) == pytest.approx(0.8)
    assert adaptive_threshold(3.0, 0.2, 2.0) == pytest.approx(1.2)
    assert adaptive_threshold(1.1, 0.2, 2.0) == pytest.approx(1.0)
    assert aabb_distance(np.array([2.0, 0, 0]), (np.zeros(3), np.ones(3))) == pytest.approx(1.0)
    assert aabb_distance(np.array([0.5, 0.5, 0.5]), (np.zeros(3), np.ones(3))) == 0.0


def test_perspective_predicates(world):
    scene, be = world
    table = scene.by_name("table")
    _, hi = table.aabb
    T0 = look_at([7.0, 0.6, 1.6], table.center)
    inst, v0, f0 = judge(scene, be, T0, "table")
    region = np.array([7.0, 2.0, 0.35])
    T_under = look_at([7.0, 0.5, 0.3], region)
    _, vu, fu = judge(scene, be, T_under, "table")
    assert perspective_ok("under", inst, T_under, T0, vu, INTR, fu.seg, fu.depth)
    assert not perspective_ok("under", inst, T0, T0, v0, INTR, f0.seg, f0.depth)
    T_above = look_at([7.2, 2.0, hi[2] + 1.0], table.center)
    _, va, _ = judge(scene, be, T_above, "table")
    assert perspective_ok("above", inst, T_above, T0, va, INTR)
    assert not perspective_ok("above", inst, T0, T0, v0, INTR)
    T_other = look_at([7.0, 3.5, 1.5], table.center)
    _, vo, _ = judge(scene, be, T_other, "table")
    assert perspective_ok("other_side", inst, T_other, T0, vo, INTR)
    assert not perspective_ok("other_side", inst, T0, T0, v0, INTR)
    with pytest.raises(ValueError, match="unknown perspective"):
        perspective_ok("sideways", inst, T0, T0, v0, INTR)


def test_surface_samples_belong_to_their_own_instance_across_scenes():
    """Scenes come and go during generation and evaluation; CPython reuses the memory (and the id())
    of dead instances, so a cache keyed by id() handed new instances a dead one's samples."""
    from lime_sim.tasks.benchmark.judges import surface_samples
    from lime_sim.world.catalog import load_scene

    for seed in (9000, 9001, 9002, 9003):
        scene = load_scene("apartment", seed)
        for inst in scene.objects:
            pts, _ = surface_samples(inst, 200)
            lo, hi = inst.aabb
            assert np.all(pts >= lo - 1e-6) and np.all(pts <= hi + 1e-6), (seed, inst.name)
        del scene
