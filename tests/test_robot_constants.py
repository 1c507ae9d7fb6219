"""Robots own their constants: the stow pose, the start height, the short-move preference, what a start clears.

Every registered robot answers the :class:`~lime_sim.embodiment.base.Embodiment` protocol's questions (its own answer
or the protocol's default), and the tasks and planners read those answers: a robot class with other constants changes
what they do, with no robot named anywhere in them.
"""

import importlib.util
import pathlib
import re

import numpy as np
import pytest

from lime_sim.embodiment import ROBOTS, BodySpec, Embodiment, body_of, make_robot
from lime_sim.embodiment.base import load_builtin_robots
from lime_sim.embodiment.fetch import TUCK_ARM
from lime_sim.embodiment.free_camera import FreeCamera
from lime_sim.embodiment.legged_arm import STOW_ARM, LeggedArm
from lime_sim.geometry.se3 import camera_pose
from lime_sim.world import build_scene, parse_scene
from lime_sim.world.backend import make_backend

ROOT = pathlib.Path(__file__).resolve().parents[1] / "lime_sim"
#: what each built-in robot declares: its stow pose (None: no arm to fold) and its start height at a floor stance
DECLARED = {
    "legged_arm": (STOW_ARM, None),
    "fetch": (np.array(TUCK_ARM), None),
    "free_camera": (None, 1.4),
}


def _room():
    return build_scene(parse_scene({"name": "one", "rooms": [{"name": "r", "footprint": [0, 0, 5, 4], "height": 3}],
                                    "objects": []}))


@pytest.fixture(scope="module")
def room():
    sc = _room()
    be = make_backend("pybullet", renderer="tiny")
    be.load_scene(sc)
    yield sc, be
    be.close()


def test_every_registered_robot_is_an_embodiment_with_its_declared_constants():
    load_builtin_robots()
    assert set(DECLARED) <= set(ROBOTS.names())
    for name in ROBOTS.names():
        cls = ROBOTS.get(name)
        assert Embodiment in cls.__mro__, name  # the protocol's defaults are inherited
        for member in ("stow", "clear_start", "place_camera", "body_posture", "prefer_short_moves"):
            assert callable(getattr(cls, member)), (name, member)
    for name, (stow, start_height) in DECLARED.items():
        cls = ROBOTS.get(name)
        if stow is None:
            assert cls.STOW is None, name
        else:
            assert np.array_equal(cls.STOW, stow), name
        assert body_of(name).start_height == start_height, name
    assert body_of("legged_arm").stance_clearance_m == 0.5 and body_of("fetch").stance_clearance_m == 0.4


def test_robots_answer_for_themselves(room):
    sc, be = room
    legged = make_robot("legged_arm", be, sc, 2.5, 2.0, 0.0)
    free = make_robot("free_camera", be, sc, 1.0, 1.0, 0.0)
    stow = legged.stow()
    assert np.array_equal(stow, STOW_ARM)
    stow[0] = 1.0  # a copy: the class's pose is left as it is
    assert np.array_equal(LeggedArm.STOW, STOW_ARM) and LeggedArm.STOW is STOW_ARM
    assert free.stow() is None
    s = legged.state
    assert legged.body_posture() == (s.height, s.pitch) and free.body_posture() is None
    assert not legged.solver.short_moves
    legged.prefer_short_moves()
    assert legged.solver.short_moves
    before = free.state
    free.prefer_short_moves()  # nothing to turn on: nothing changes
    assert np.array_equal(free.state, before)
    assert free.clear_start() is None and free.handle is None and isinstance(legged.handle, int)
    # the free camera's state is its pose: placed where asked, even where a solve would refuse it (in the wall)
    T = camera_pose([5.0, 2.0, 1.2], yaw=0.0)
    assert not free.solve(T).reachable
    free.place_camera(T)
    assert np.array_equal(free.camera_pose(), T)
    # a body is placed through its solve
    T = camera_pose([3.4, 2.0, 1.3], yaw=0.0, pitch=-0.2)
    legged.place_camera(T)
    assert np.allclose(legged.camera_pose(), T, atol=0.01)
    be.remove_robot(legged.handle)


def test_fetch_answers_for_itself(room):
    if importlib.util.find_spec("mani_skill") is None:  # found, never imported (it pulls in torch)
        pytest.skip("mani-skill (the Fetch URDF and meshes) is not installed")
    sc, be = room
    fetch = make_robot("fetch", be, sc, 2.5, 2.0, 0.0, index=2)
    try:
        assert np.array_equal(fetch.stow(), np.array(TUCK_ARM))
        assert fetch.body_posture() is None and fetch.clear_start() is None
        solver = fetch.solver
        fetch.prefer_short_moves()
        assert fetch.solver is solver
    finally:
        be.remove_robot(fetch.handle)


class _LowStow(LeggedArm):
    """The legged robot with its wrist pitched in the stow pose."""

    STOW = np.array([0.0, -3.0, 2.8, 0.0, 0.3, 0.0])


def test_the_walk_folds_the_arm_into_the_robots_own_stow_pose(room):
    from lime_sim.planning import PlanningConfig
    from lime_sim.planning.motion import motion_planner

    sc, be = room
    robot = _LowStow(be, sc, 1.5, 2.0, 0.0, index=3)
    try:
        mp = motion_planner(robot, PlanningConfig())
        assert np.array_equal(mp.stow, _LowStow.STOW)
        start = robot.state
        goal = start.copy()
        goal.x = 2.6
        plan = mp.plan(start, goal, seed=0)
        assert plan.ok, plan.status
        walking = [s for s in plan.states if s.stride > 0]
        assert walking and all(np.array_equal(s.arm, _LowStow.STOW) for s in walking)
    finally:
        be.remove_robot(robot.handle)


def test_team_scan_spaces_stances_for_the_body_it_is_given():
    from lime_sim.tasks.multi import largest_body, team_scan_starts
    from lime_sim.world.catalog import load_scene

    big = largest_body()
    legged = body_of("legged_arm")  # the largest of the shipped robots
    assert big.footprint == legged.footprint and big.reach_m == legged.reach_m
    sc = load_scene("studio", 0)
    starts = team_scan_starts(sc, "teddy bear", 3, 0)
    assert starts == team_scan_starts(sc, "teddy bear", 3, 0, body=legged)
    long_reach = BodySpec(legged.footprint, 1.6, legged.stance_clearance_m, legged.camera_z)
    assert team_scan_starts(sc, "teddy bear", 3, 0, body=long_reach) != starts


class _HoverCamera(FreeCamera):
    """A free camera declared to start lower at a stance."""

    BODY = BodySpec((0.3, 0.3), 0.0, 0.2, (0.9, 1.6), frozenset(), camera_path=True, start_height=1.1)


def test_team_members_start_at_the_height_their_class_declares(monkeypatch):
    from lime_sim.tasks.multi import team_scan_config

    load_builtin_robots()
    monkeypatch.setitem(ROBOTS._items, "hover_camera", _HoverCamera)
    tc = team_scan_config("studio", 0, "teddy bear", 3, "oracle", rounds=1, recon=False,
                          embodiments=["legged_arm", "free_camera", "hover_camera"])
    assert [r.embodiment for r in tc.robots] == ["legged_arm", "free_camera", "hover_camera"]
    assert [r.start_height for r in tc.robots] == [None, 1.4, 1.1]


class _ClearingLegged(LeggedArm):
    """The legged robot, counting the starts it is asked to clear."""

    cleared = 0

    def clear_start(self) -> str | None:
        type(self).cleared += 1
        return super().clear_start()


def test_an_episode_start_asks_the_robot_not_its_name(monkeypatch):
    from lime_sim.tasks.config import EpisodeConfig
    from lime_sim.tasks.episode import setup_episode, teardown

    load_builtin_robots()
    monkeypatch.setitem(ROBOTS._items, "clearing_legged", _ClearingLegged)
    monkeypatch.setitem(ROBOTS._items, "hover_camera", _HoverCamera)
    cam = {"width": 160, "height": 90, "f": 80.0}
    ctx = setup_episode(EpisodeConfig(scene="two_rooms", embodiment="clearing_legged", renderer="tiny", camera=cam))
    try:
        assert _ClearingLegged.cleared == 1 and isinstance(ctx.robot, _ClearingLegged)
    finally:
        teardown(ctx)
    # a robot without a base takes the start height; a start pose is set through its own place_camera
    ctx = setup_episode(EpisodeConfig(scene="two_rooms", embodiment="hover_camera", renderer="tiny", camera=cam,
                                      start=(1.0, 1.0, 0.0), start_height=1.1))
    try:
        assert isinstance(ctx.robot, _HoverCamera) and ctx.robot.camera_pose()[2, 3] == pytest.approx(1.1)
    finally:
        teardown(ctx)


def _source_lines(*subs: str):
    for sub in subs:
        for p in sorted((ROOT / sub).rglob("*.py")):
            for i, line in enumerate(p.read_text().splitlines(), 1):
                yield f"{p.relative_to(ROOT)}:{i}", line


def test_no_task_or_planner_probes_a_robot_or_names_one():
    probe = re.compile(r"\b(getattr|hasattr)\((robot|r|ctx\.robot|self\.robot|c\.robot|lp\.ctx\.robot)\b")
    named = re.compile(r"(embodiment|emb|\.name)\s*[!=]=\s*[\"'](legged_arm|fetch|free_camera)[\"']")
    found = [f"{where}: {line.strip()}" for where, line in _source_lines("tasks", "planning")
             if probe.search(line) or named.search(line)]
    assert not found, found
    assert not [where for where, line in _source_lines("embodiment") if "lime_sim.planning" in line]
    assert "body_of(\"legged_arm\")" not in (ROOT / "tasks" / "multi.py").read_text()
