"""Issue 14: a planning grid that misses nothing, an exact base re-check, deterministic planning, a verified oracle."""

import hashlib
import json

import numpy as np
import pytest
import trimesh

from lime_sim.planning import BasePlanner, PlanningConfig
from lime_sim.planning.checks import check_base_path, check_base_path_exact, footprint_collides
from lime_sim.world import build_scene, parse_scene
from lime_sim.world.assets import ASSETS
from lime_sim.world.footprints import BODY_BAND

LEGGED = (1.2, 0.62)


def _room_with(objects: list[dict]):
    return build_scene(parse_scene({"name": "one", "rooms": [{"name": "r", "footprint": [0, 0, 5, 4], "height": 3}],
                                    "objects": objects}))


@pytest.mark.parametrize("category", sorted(ASSETS))
def test_every_asset_category_occupies_the_cells_it_touches(category):
    """Every category, standing on the floor: each cell holding a point of its surface below the band's top is occupied."""
    sc = _room_with([{"name": "o", "category": category, "position": [2.53, 1.97], "yaw": 17}])
    inst = sc.by_name("o")
    occ = sc.occupancy(band=BODY_BAND, conservative=True)
    pts, _ = trimesh.sample.sample_surface(inst.mesh(), 4000, seed=0)
    low = pts[pts[:, 2] < BODY_BAND[1]]
    assert len(low), category
    c = occ.world_to_cell(low[:, :2])
    assert occ.occ[c[:, 1], c[:, 0]].all(), f"{category}: {int((~occ.occ[c[:, 1], c[:, 0]]).sum())} surface points on free cells"
    shapes = sc.floor_shapes(BODY_BAND)
    assert "o" in shapes.names
    x, y = low[0, :2]
    assert "o" in shapes.rect_hits(float(x), float(y), 0.3, 0.05, 0.05)  # the exact check sees it too


def test_thin_poles_and_low_bases_are_obstacles():
    """A floor lamp's 1.5 cm pole between cell centres: missed by the centre grid, caught by the conservative grid and the shapes."""
    sc = _room_with([{"name": "lamp", "category": "floor lamp", "position": [2.05, 2.0]}])
    centre = sc.occupancy()
    cons = sc.occupancy(band=BODY_BAND, conservative=True)
    assert not (centre.occ & ~cons.occ).any()  # the conservative grid only adds cells
    path = np.array([[0.9, 2.0, 0.0], [3.4, 2.0, 0.0]])  # walks straight through the pole
    assert check_base_path(centre, path, *LEGGED)[0]  # the centre-sampled grid lets it pass …
    assert not check_base_path(cons, path, *LEGGED)[0]  # … the conservative one does not
    ok, bad, hit = check_base_path_exact(sc.floor_shapes(BODY_BAND), path, *LEGGED)
    assert not ok and hit == "lamp" and bad > 0
    assert footprint_collides(cons, 2.05, 2.0, 0.0, 0.1, 0.1)


def test_apartment_lamps_occupy_their_cells():
    from lime_sim.world.catalog import load_scene

    n = 0
    for s in range(20000, 20008):
        sc = load_scene("apartment", s)
        cons = sc.occupancy(band=BODY_BAND, conservative=True)
        assert not (sc.occupancy().occ & ~cons.occ).any()
        for inst in sc.objects:
            if inst.category == "floor lamp":
                c = cons.world_to_cell(inst.center[None, :2])[0]
                assert cons.occ[c[1], c[0]], (s, inst.name)
                n += 1
    assert n >= 3


#: sha256[:16] of (the generated scene spec, its default occupancy grid) at commit f0a08d0, before
#: the conservative grid existed: the generator's acceptance tests (walkway, spawn) and the benchmark's
#: draws read the default grid, so neither the scenes nor lime-bench-v2 may change.
REFERENCE = {9000: ("e474d12f1218bbe5", "2eba17bc002a1990"), 9001: ("7dc6b58971b449d2", "e85ae0e0b930017e"),
             9002: ("2c0eaeda01073f8c", "d16274a36ccbb15e"), 20000: ("b94d9e912474d44b", "1ea71e43ae00c559"),
             20001: ("ba6bf84cf62cbc6d", "4926b693096699db"), 0: ("0d1252f92c0a3a28", "0f8accd4377cb122"),
             1: ("6a9343e7f9448f3f", "29b94faa874a072e")}


def test_generated_scenes_and_their_default_grid_are_unchanged():
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.splits import SPLITS

    assert list(SPLITS["bench"])[:3] == [9000, 9001, 9002]
    for s, (spec_h, grid_h) in REFERENCE.items():
        sc = load_scene("apartment", s)
        spec = json.dumps(sc.spec.model_dump(mode="json"), sort_keys=True)
        assert hashlib.sha256(spec.encode()).hexdigest()[:16] == spec_h, s
        assert hashlib.sha256(sc.occupancy().occ.tobytes()).hexdigest()[:16] == grid_h, s


def test_default_planning_config_keeps_the_centre_grid():
    from lime_sim.planning.grid import planning_occupancy, planning_shapes
    from lime_sim.tasks.navigation import nav_planning

    sc = _room_with([])
    assert planning_occupancy(sc) is sc.occupancy() and planning_shapes(sc) is None
    nav = nav_planning()
    assert nav.grid == "conservative" and nav.recheck_exact and nav.base_iterations > 0 and nav.arm_iterations > 0
    assert planning_occupancy(sc, nav) is sc.occupancy(band=tuple(nav.grid_band_m), conservative=True)
    with pytest.raises(ValueError, match="low < high"):
        PlanningConfig(grid_band_m=(1.0, 0.5))


def test_exact_recheck_rejects_a_path_the_grid_accepted():
    """A planner searching the centre-sampled grid walks through the pole; the exact shapes refuse the path."""
    sc = _room_with([{"name": "lamp", "category": "floor lamp", "position": [2.05, 2.0]}])
    cfg = PlanningConfig(recheck_exact=True, base_iterations=5000)
    bp = BasePlanner(sc.occupancy(), LEGGED, cfg, shapes=sc.floor_shapes(BODY_BAND))
    r = bp.plan((0.9, 2.0, 0.0), (3.4, 2.0, 0.0), seed=0)
    assert r.status == "recheck_failed" and r.info["recheck_by"] == "shapes" and r.info["recheck_hit"] == "lamp"
    # on the conservative grid the planner goes around, and the shapes agree
    bp = BasePlanner(sc.occupancy(band=BODY_BAND, conservative=True), LEGGED, cfg, shapes=sc.floor_shapes(BODY_BAND))
    r = bp.plan((0.9, 2.0, 0.0), (3.4, 2.0, 0.0), seed=0)
    assert r.ok, r.status
    assert check_base_path_exact(sc.floor_shapes(BODY_BAND), r.path, *LEGGED)[0]



def _first_pose_around_the_lamp(seed: int, tries: int, ok):
    """The first of ``tries`` seeded poses around the lamp of ``_room_with`` at (2.5, 2.0) for which ``ok(x, y, yaw)``."""
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        x, y, yaw = rng.uniform(1.2, 3.8), rng.uniform(0.8, 3.2), rng.uniform(-np.pi, np.pi)
        if ok(x, y, yaw):
            return (x, y, yaw)
    return None


def test_a_robot_standing_over_a_grazed_cell_can_walk_away():
    """The conservative grid marks a cell a lamp's round base only grazes; a robot standing over it (free in the
    exact shapes) used to see every path rejected at its first pose by the grid re-check (val scene 5658: all 36
    attempts). The re-check frees the cells its start footprint covers, and only when the exact shapes agree."""
    sc = _room_with([{"name": "lamp", "category": "floor lamp", "position": [2.5, 2.0]}])
    occ, shapes = sc.occupancy(band=BODY_BAND, conservative=True), sc.floor_shapes(BODY_BAND)
    bp = BasePlanner(occ, LEGGED, PlanningConfig(recheck_exact=True, base_iterations=5000), shapes=shapes)
    # seeded poses around the lamp: the first one over a cell only its base grazes
    start = _first_pose_around_the_lamp(0, 20_000, lambda x, y, yaw: footprint_collides(occ, x, y, yaw, *LEGGED)
                                        and not shapes.rect_hits(x, y, yaw, *LEGGED) and bp.valid(x, y, yaw, 0.0))
    assert start is not None, "no pose over a grazed cell: the case this test is about did not arise"
    r = bp.plan(start, (0.9, 1.2, 0.5), seed=0)
    assert r.ok, (r.status, r.info)
    assert r.info["recheck_start_cells_freed"] >= 1
    assert check_base_path_exact(shapes, r.path, *LEGGED)[0]
    # the grid is only freed for a start the exact shapes call free; one over the lamp itself keeps the grid
    assert bp._start_freed(occ, (2.5, 2.0, 0.0), {}) is occ
    assert bp._start_freed(occ, (0.9, 1.2, 0.0), {}) is occ  # nothing under it: unchanged

def test_a_robot_spawned_over_grid_cells_the_exact_shapes_call_free_can_plan():
    """A start the conservative grid calls occupied even without the margin (a spawn 2 cm from a table's footprint)
    but the exact shapes call free: the planner used to answer invalid_start every time (4 of 200 train rollouts never
    moved); it now plans on the grid with the start footprint's cells freed, and the path passes the exact re-check."""
    sc = _room_with([{"name": "lamp", "category": "floor lamp", "position": [2.5, 2.0]}])
    occ, shapes = sc.occupancy(band=BODY_BAND, conservative=True), sc.floor_shapes(BODY_BAND)
    bp = BasePlanner(occ, LEGGED, PlanningConfig(recheck_exact=True, base_iterations=5000), shapes=shapes)
    # seeded poses around the lamp: one the grid refuses outright, the exact shapes accept
    start = _first_pose_around_the_lamp(1, 50_000, lambda x, y, yaw: not bp.valid(x, y, yaw, 0.0)
                                        and shapes.rect_inside_rooms(x, y, yaw, *LEGGED)
                                        and not shapes.rect_hits(x, y, yaw, *LEGGED))
    assert start is not None, "no start the grid refuses and the shapes accept: the case this test is about did not arise"
    r = bp.plan(start, (0.9, 1.2, 0.5), seed=0)
    assert r.ok, (r.status, r.info)
    assert r.info["start_cells_freed"] >= 1
    assert check_base_path_exact(shapes, r.path, *LEGGED)[0]
    # a start inside the lamp itself stays refused
    assert bp.plan((2.5, 2.0, 0.0), (0.9, 1.2, 0.5), seed=0).status == "invalid_start"


def test_a_spawn_whose_arm_reaches_into_a_wall_draws_the_arm_back():
    """The arm at the ready pose holds the camera 0.75 m ahead of the body: a spawn facing a wall 0.7 m away put the
    hand inside it, the arm planner refused that start, and the robot never moved (2 of 90 val episodes). The episode
    start draws the camera back along the body until the arm touches nothing."""
    from lime_sim.embodiment import make_robot
    from lime_sim.world.backend import make_backend

    sc = _room_with([])
    be = make_backend("pybullet", renderer="tiny")
    try:
        be.load_scene(sc)
        robot = make_robot("legged_arm", be, sc, 4.3, 2.0, 0.0)  # facing the wall at x = 5, 0.7 m ahead
        assert robot.in_collision(), "the ready arm does not reach the wall: the case this test is about did not arise"
        cam_before = robot.camera_pose()[:3, 3]
        note = robot.clear_start()
        assert note is not None and "drawn back" in note
        assert not robot.in_collision()
        cam = robot.camera_pose()[:3, 3]
        assert cam[0] < cam_before[0] - 0.1 and abs(cam[1] - 2.0) < 0.05  # drawn back, still straight ahead
        assert robot.clear_start() is None  # nothing to do once clear
        free = make_robot("legged_arm", be, sc, 2.5, 2.0, 0.0, index=1)  # room ahead: left as it is
        assert free.clear_start() is None
    finally:
        be.close()


# BITstar spends its whole iteration budget (about 130 s here): the default planner runs in the default suite
@pytest.mark.parametrize("planner", ["RRTConnect", pytest.param("BITstar", marks=pytest.mark.slow)])
def test_iteration_limited_plans_do_not_depend_on_load(planner):
    """Termination by iterations: the same seed gives the same path, even with another thread hogging the interpreter."""
    import threading

    from lime_sim.world.catalog import load_scene

    sc = load_scene("two_rooms")
    cfg = PlanningConfig(base_planner=planner, base_iterations=300, base_simplify_max=True, grid="conservative")
    occ = sc.occupancy(band=BODY_BAND, conservative=True)
    start, goal = (1.2, 2.2, 0.0), (3.9, 1.9, 1.57)  # around the coffee table

    def plan():
        r = BasePlanner(occ, LEGGED, cfg).plan(start, goal, seed=4)
        return r.status, r.path, r.info.get("iterations")

    a = plan()
    stop = threading.Event()
    import sys

    switch = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)  # the hog still takes the interpreter between the planner's callbacks, in less time

    def hog():
        x = 0
        while not stop.is_set():
            x += sum(range(2000))

    t = threading.Thread(target=hog)
    t.start()
    try:
        b = plan()
    finally:
        stop.set()
        t.join()
        sys.setswitchinterval(switch)
    assert a[0] == b[0] == "exact" and a[2] == b[2]
    np.testing.assert_array_equal(a[1], b[1])


def test_restart_schedule_keeps_the_shortest_of_its_seeded_searches():
    from lime_sim.world.catalog import load_scene

    sc = load_scene("two_rooms")
    occ = sc.occupancy(band=BODY_BAND, conservative=True)
    one = PlanningConfig(base_iterations=3000, base_simplify_max=True)
    three = one.model_copy(update={"base_restarts": 3})
    start, goal = (1.2, 2.2, 0.0), (3.9, 1.9, 1.57)
    r1 = BasePlanner(occ, LEGGED, one).plan(start, goal, seed=2)
    r3 = BasePlanner(occ, LEGGED, three).plan(start, goal, seed=2)
    assert r1.ok and r3.ok
    assert r3.length <= r1.length + 1e-9 and r3.info["restarts"] == 3 and r3.info["chosen_restart"] in (0, 1, 2)
    np.testing.assert_array_equal(r3.path, BasePlanner(occ, LEGGED, three).plan(start, goal, seed=2).path)


def test_oracle_standoff_passes_the_judges_test_at_the_reached_pose():
    from lime_sim.tasks.navigation import ViewCheck, draw_episode
    from lime_sim.world.catalog import load_scene

    sc = load_scene("two_rooms")
    d = draw_episode(sc, np.random.default_rng(0), target="silver fridge")
    assert d["goal_verified"]
    inst = sc.by_name("silver fridge")
    check = ViewCheck(sc, "legged_arm", d["start"])
    try:
        assert check(inst, np.array(d["T_world_goal"]), d["threshold"], margin=True)
        far = np.array(d["T_world_goal"])
        far[:3, 3] += 3.0 * far[:3, 2] * -1  # three metres back along the view: beyond the approach threshold
        assert not check(inst, far, d["threshold"], margin=False)
    finally:
        check.close()
    plain = draw_episode(sc, np.random.default_rng(0), target="silver fridge", verify_view=False)
    assert not plain["goal_verified"]


def test_a_spawn_inside_furniture_is_refused():
    from lime_sim.tasks.navigation import draw_episode

    sc = _room_with([{"name": "lamp", "category": "floor lamp", "position": [2.05, 2.0]},
                     {"name": "sofa", "category": "sofa", "position": [4.0, 2.0]}])
    with pytest.raises(ValueError, match="overlaps 'lamp'"):
        draw_episode(sc, np.random.default_rng(0), start=(2.3, 2.0, 0.0), target="sofa")


# ------------------------------------------------------------------------------------ reproducible tables
def _table_records(root: str) -> list:
    """Every episode record and its step records, without their wall-clock fields."""
    import os

    from lime_sim.tasks.records import strip_timing

    out = []
    with open(os.path.join(root, "oracle", "episodes.jsonl")) as f:
        eps = sorted((json.loads(x) for x in f if x.strip()), key=lambda r: r["episode_id"])
    for r in eps:
        with open(os.path.join(root, "oracle", "episodes", f"ep_{r['episode_id']:05d}", "steps.jsonl")) as f:
            out.append((strip_timing(r), [strip_timing(json.loads(x)) for x in f if x.strip()]))
    return out


def test_navigation_table_records_are_identical_twice_and_in_a_pool(tmp_path):
    """The same seed: the same records (timings aside) run twice in one process and with two worker processes."""
    from lime_sim.tasks import navigation
    from lime_sim.tasks.nav_task import navigate_table

    kw = {"episodes": 2, "policies": ["oracle"], "seed": 3, "steps": 2, "renderer": "tiny", "quiet": True,
          "camera": {"width": 160, "height": 90, "f": 75.0, "preview_width": 96}}
    runs = []
    for name, workers in (("a", 1), ("b", 1), ("c", 2)):
        navigation._DRAWN.clear()  # each table draws its episodes afresh, as a new process would
        runs.append(_table_records(navigate_table(out=str(tmp_path / name), workers=workers, **kw)))
    a, b, c = runs
    assert len(a) == 2 and all(steps for _, steps in a)
    assert any(len(s["base_path"]) > 1 for _, steps in a for s in steps)  # the robot walked
    assert a == b
    assert a == c


def test_episodes_never_draw_a_target_whose_words_also_name_a_twin():
    """"orange plant" and "orange plant 2" are both "the orange plant" in an intent: neither may be drawn (a robot
    stopping at the twin did what it was told); with the twin gone, the plant is drawn again."""
    from lime_sim.tasks.navigation import _said, draw_episode

    assert _said("orange plant 2") == "orange plant" and _said("orange plant") == "orange plant"
    assert _said("plant") == "plant" and _said("2") == "2"
    objects = [{"name": "orange plant", "category": "plant", "color": "orange", "position": [4.3, 3.3]},
               {"name": "orange plant 2", "category": "plant", "color": "orange", "position": [4.3, 0.7]},
               {"name": "red chair", "category": "chair", "color": "red", "position": [3.5, 2.0]}]

    def drawn(objs):
        sc = _room_with(objs)
        return {d["target"] for k in range(12)
                if (d := draw_episode(sc, np.random.default_rng(k), 1.0, 10.0, start=(0.7, 0.7, 0.0), verify_view=False))}

    assert drawn(objects) == {"red chair"}
    assert "orange plant" in drawn(objects[::2])
    from lime_sim.tasks.navigation import twins_of

    sc = _room_with(objects)
    assert twins_of(sc, "orange plant") == ["orange plant 2"] and twins_of(sc, "orange plant 2") == ["orange plant"]
    assert twins_of(sc, "red chair") == []
