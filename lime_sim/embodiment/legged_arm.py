"""The legged robot with an arm and a hand camera, and its whole-body camera-pose solver.

Locomotion is kinematic: the base moves in SE(2) with a body height (crouch … tall) and a small
pitch; the legs follow a trot gait with their feet on the floor. No physics walking.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from lime_sim.embodiment.base import ROBOTS, TOL_ROT, TOL_T, BodySpec, Embodiment, Solution, default_camera
from lime_sim.embodiment.legged_arm_model import (
    ARM_JOINTS,
    LEGS,
    LeggedArmParams,
    P,
    T_world_body,
    arm_ik,
    body_T_cam,
    leg_joints,
)
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import geodesic_angle, inv, wrap_angle
from lime_sim.observation import Observation
from lime_sim.world.backend import Backend, Contact
from lime_sim.world.occupancy import OccupancyGrid
from lime_sim.world.scene import ROBOT_ID_BASE, Scene

ROBOT_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets", "robots")
URDF_PATH = os.path.join(ROBOT_DIR, "legged_arm", "legged_arm.urdf")

ARM_LINKS = ["arm_upper", "arm_elbow", "arm_lower", "arm_wrist", "arm_hand", "hand_camera"]
BODY_LINKS = ["base_link", "body_stripe", "arm_turret"]
LEG_LINKS = [f"{leg}_{p}" for leg in LEGS for p in ("hip", "thigh", "shin", "foot")]
SELF_PAIRS = [(a, b) for a in ("arm_lower", "arm_wrist", "arm_hand", "hand_camera") for b in ("base_link", *[f"{leg}_thigh" for leg in LEGS])] + [
    ("arm_upper", "base_link"), ("arm_hand", "arm_upper"), ("hand_camera", "arm_upper")
]

def _ready_arm() -> np.ndarray:
    """The "ready" arm pose: camera 0.75 m ahead of the body centre at about 1.5 m, pitched 10° down."""
    from lime_sim.geometry.se3 import camera_pose

    T_body_cam = camera_pose([0.75, 0.0, 1.5 - P.stand_height], yaw=0.0, pitch=np.deg2rad(-10))
    q, exact = arm_ik(T_body_cam, P)
    assert exact, "ready pose must be reachable"
    return q


READY_ARM = _ready_arm()
#: Arm folded over the body for walking (inside the footprint, top ≈ 0.4 m above the body centre):
#: :meth:`LeggedArm.stow`, where the motion planner folds the arm before a walk.
STOW_ARM = np.array([0.0, -3.0, 2.8, 0.0, 0.0, 0.0])


@dataclass
class LeggedArmState:
    """Base SE(2) pose, body height/pitch/roll, arm joints and gait phase."""

    x: float
    y: float
    yaw: float
    height: float = P.stand_height
    pitch: float = 0.0
    roll: float = 0.0
    arm: NDArray[np.float64] = field(default_factory=lambda: READY_ARM.copy())
    phase: float = 0.0
    stride: float = 0.0
    walk_dir: float = 0.0

    def T_world_body(self) -> NDArray[np.float64]:
        return T_world_body(self.x, self.y, self.yaw, self.height, self.pitch, self.roll)

    def copy(self) -> LeggedArmState:
        return replace(self, arm=np.array(self.arm, dtype=np.float64))

    def to_dict(self) -> dict[str, Any]:
        return {"x": self.x, "y": self.y, "yaw": self.yaw, "height": self.height, "pitch": self.pitch,
                "roll": self.roll, "arm": [float(v) for v in self.arm]}


@dataclass(frozen=True)
class SolverConfig:
    reach_distances: tuple[float, ...] = (0.55, 0.42, 0.7, 0.3, 0.82, 0.18)
    yaw_offsets: tuple[float, ...] = (0.0, 0.5, -0.5, 1.1, -1.1, 1.6, -1.6)
    arm_dir_offsets: tuple[float, ...] = (0.0, 0.6, -0.6, 1.2, -1.2)
    pitches: tuple[float, ...] = (0.0, 0.2, -0.2)
    max_collision_checks: int = 60
    footprint_margin: float = 0.06
    contact_margin: float = 0.01
    #: try the target from where the robot stands first: the arm alone, then the body's height / pitch with
    #: the base's SE(2) pose held; walk only when neither reaches it (the scanning task turns this on)
    short_moves: bool = False


#: a candidate stance of the whole-body search: (preference cost, base x, base y, base yaw)
_Candidate = tuple[float, float, float, float]
#: the best inexact solution so far: (residual, state, camera pose)
_Inexact = tuple[float, LeggedArmState, NDArray[np.float64]]


class _StanceTest:
    """The solver's ``accept`` test of a stance, asked once per base pose (x, y, yaw to the millimetre): heights,
    pitches and arm solutions at one base pose share the verdict. After ``tries`` base poses refused every further
    stance counts as refused unasked. Without a test every stance passes."""

    def __init__(self, accept: Callable[[LeggedArmState], bool] | None, tries: int) -> None:
        self.accept, self.tries = accept, tries
        self.verdicts: dict[tuple[float, float, float], bool] = {}
        self.refused = 0  # base poses refused
        self.refused_exact = False  # a stance with an exact arm solution was refused

    @property
    def spent(self) -> bool:
        return self.refused >= self.tries

    def __call__(self, st: LeggedArmState, exact: bool = False) -> bool:
        if self.accept is None:
            return True
        key = (round(st.x, 3), round(st.y, 3), round(st.yaw, 3))
        ok = self.verdicts.get(key)
        if ok is None:
            if self.spent:
                return False
            ok = self.verdicts[key] = bool(self.accept(st))
            self.refused += not ok
        if not ok and exact:
            self.refused_exact = True
        return ok


@ROBOTS.register("legged_arm")
class LeggedArm(Embodiment):
    """A Spot-like quadruped (body 1.1 × 0.5 m) with a 6-DoF arm (reach 1 m) and an RGB-D hand camera."""

    name = "legged_arm"
    #: the footprint is the body plus the legs (:attr:`footprint` with the default parameters); the camera is
    #: 0.75 m ahead of the base on the arm at the ready pose; the navigation oracle stands with 0.5 m of clearance
    #: (room to turn the 1.2 m body)
    BODY = BodySpec((1.2, 0.62), 0.75, 0.5, (0.9, 1.6), frozenset({"base", "arm", "gait", "contact"}))
    STOW: ClassVar[NDArray[np.float64]] = STOW_ARM

    def __init__(
        self, backend: Backend, scene: Scene, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
        robot_name: str = "robot", index: int = 0, intrinsics: Intrinsics | None = None,
        params: LeggedArmParams = P, solver: SolverConfig | None = None, occupancy: OccupancyGrid | None = None,
    ) -> None:
        self.backend = backend
        self.scene = scene
        self.params = params
        self.robot_name = robot_name
        self.instance_id = ROBOT_ID_BASE + index
        self.intrinsics = intrinsics or default_camera()
        self.solver = solver or SolverConfig()
        self.handle: int = backend.add_robot(URDF_PATH, self.instance_id)
        self._floor_ids = {i.id for i in scene.instances if i.category == "floor"}
        # the grid the solver checks stances on: the base planner's (a navigation episode's conservative grid)
        self._occ = occupancy if occupancy is not None else scene.occupancy()
        self._state = LeggedArmState(x, y, yaw)
        self.set_state(self._state)

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> LeggedArmState:
        return self._state.copy()

    def joint_positions(self, s: LeggedArmState) -> dict[str, float]:
        j = dict(zip(ARM_JOINTS, (float(v) for v in s.arm), strict=True))
        j.update(self._legs(s))
        return j

    def _legs(self, s: LeggedArmState) -> dict[str, float]:
        """The leg joints of a body pose and gait (:func:`leg_joints`, a pure function), remembered for the last few
        body states: an arm plan checks hundreds of arm configurations at one body pose, each applying the state and
        restoring the previous one."""
        key = (float(s.x), float(s.y), float(s.yaw), float(s.height), float(s.pitch), float(s.roll), float(s.phase),
               float(s.stride), float(s.walk_dir))
        cache = self.__dict__.setdefault("_leg_cache", {})
        legs = cache.get(key)
        if legs is None:
            if len(cache) >= 8:
                cache.pop(next(iter(cache)))
            legs = cache[key] = leg_joints(s.T_world_body(), s.phase, s.stride, s.walk_dir, self.params)
        return legs

    def set_state(self, state: LeggedArmState) -> None:
        self.backend.set_robot_state(self.handle, state.T_world_body(), self.joint_positions(state))
        self._state = state.copy()

    def camera_pose(self, state: LeggedArmState | None = None) -> NDArray[np.float64]:
        s = state or self._state
        return s.T_world_body() @ body_T_cam(np.asarray(s.arm), self.params)

    def observe(self, extras: dict[str, Any] | None = None) -> Observation:
        T = self.camera_pose()
        f = self.backend.render(self.intrinsics, T)
        return Observation(f.rgb, f.depth, f.seg, self.intrinsics, T, dict(extras or {}))

    @property
    def footprint(self) -> tuple[float, float]:
        """Length and width of the base footprint used on the occupancy grid (legs included)."""
        return self.params.body_size[0] + 0.1, self.params.body_size[1] + 0.12

    # ------------------------------------------------------------------ collision
    def contacts(self, state: LeggedArmState | None = None, margin: float | None = None) -> list[Contact]:
        """Scene/robot contacts of ``state`` (applied temporarily) plus self-collisions of the arm."""
        m = self.solver.contact_margin if margin is None else margin
        prev = self._state
        if state is not None:
            self.backend.set_robot_state(self.handle, state.T_world_body(), self.joint_positions(state))
        out = self.backend.robot_contacts(self.handle, m, ARM_LINKS + BODY_LINKS)
        out += self.backend.robot_contacts(self.handle, m, LEG_LINKS, exclude_ids=self._floor_ids)
        out += self.backend.self_contacts(self.handle, SELF_PAIRS, 0.0)
        if state is not None:
            self.backend.set_robot_state(self.handle, prev.T_world_body(), self.joint_positions(prev))
        return out

    def in_collision(self, state: LeggedArmState | None = None) -> bool:
        """Whether :meth:`contacts` finds any (stops at the first group of links that touches something)."""
        return self._touches(state, self.solver.contact_margin, 0.0)

    def collides_exactly(self, state: LeggedArmState) -> bool:
        """Contacts of ``state`` straight from the backend, no margin (the planners' exact re-check): scene and other
        robots for the arm and body, the scene but the floor for the legs, and self-contacts deeper than 0.1 mm."""
        return self._touches(state, 0.0, -1e-4)

    def _touches(self, state: LeggedArmState | None, margin: float, self_margin: float) -> bool:
        """Any contact of ``state`` (applied temporarily; None: the current one) within ``margin``: arm and body with
        the scene and other robots, legs with all but the floor, then self-contacts within ``self_margin``."""
        be = self.backend
        prev = self._state
        if state is not None:
            be.set_robot_state(self.handle, state.T_world_body(), self.joint_positions(state))
        try:
            return bool(be.robot_contacts(self.handle, margin, ARM_LINKS + BODY_LINKS)
                        or be.robot_contacts(self.handle, margin, LEG_LINKS, exclude_ids=self._floor_ids)
                        or be.self_contacts(self.handle, SELF_PAIRS, self_margin))
        finally:
            if state is not None:
                be.set_robot_state(self.handle, prev.T_world_body(), self.joint_positions(prev))

    def base_free(self, x: float, y: float, yaw: float) -> bool:
        L, W = self.footprint
        mg = self.solver.footprint_margin
        return self._occ.footprint_free(x, y, yaw, L + mg, W + mg)

    # ------------------------------------------------------------------ whole-body solve
    def _height_order(self, wz: float) -> list[float]:
        lo, hi = self.params.height_range
        st = self.params.stand_height
        if wz > 1.25:
            hs = [hi, st]
        elif wz < 0.55:
            hs = [lo, 0.42, st]
        else:
            hs = [st, 0.45, hi, lo]
        return hs

    def solve(self, T_world_cam: NDArray[np.float64], hint: LeggedArmState | None = None,
              accept: Callable[[LeggedArmState], bool] | None = None, tries: int = 8) -> Solution:
        """Base stance, body pose and arm joints putting the hand camera at ``T_world_cam``.

        Candidates place the shoulder behind the wrist along the view direction at a few reach
        distances, with the body turned by a few offsets, at heights and pitches suited to the
        target's height. They are ordered by a preference cost (comfortable reach, small body
        turn, little base motion from ``hint``), then checked in that order: exact IK, free
        footprint on the occupancy grid, no contact with the scene or itself. The first that
        passes is returned. If none is exact, the collision-free configuration with the smallest
        residual is returned with ``reachable=False``.

        ``accept`` (None: every stance) is a further test of a stance, asked once per base pose before its contact
        check: a stance it refuses is passed over like one in contact, so the most preferred stance it accepts wins
        (a scan asks for stances a walk reaches, :func:`lime_sim.tasks.planning_bridge.clear_of_others`). The farther
        stances of the second pass are then searched too when the first pass had exact stances it refused; after
        ``tries`` refused base poses every further stance counts as refused (``info["stances_refused"]``: how many
        were). ``info["T_target"]`` is the requested pose (what a second solve with ``accept`` needs).
        """
        t0 = time.perf_counter()
        T = np.asarray(T_world_cam, dtype=np.float64)
        if not np.all(np.isfinite(T)):
            raise ValueError("solve: target pose contains non-finite values")
        if tries < 1:
            raise ValueError(f"solve: tries must be >= 1, got {tries}")
        test = _StanceTest(accept, tries)
        sol = self._solve(T, hint or self._state, test)
        sol.time_ms = (time.perf_counter() - t0) * 1e3
        sol.info["T_target"] = T.copy()
        if accept is not None:
            sol.info["stances_refused"] = test.refused
        return sol

    def _solve(self, T: NDArray[np.float64], hint: LeggedArmState, accept: _StanceTest) -> Solution:
        p, cfg = self.params, self.solver
        R_hand = T[:3, :3] @ np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]).T
        w = T[:3, 3] - p.hand * R_hand[:, 0]
        fwd = T[:3, 2]
        if np.hypot(fwd[0], fwd[1]) > 0.25:
            psi0 = float(np.arctan2(fwd[1], fwd[0]))
        else:  # looking (nearly) straight up or down: approach from where the robot is
            psi0 = float(np.arctan2(w[1] - hint.y, w[0] - hint.x))
        heights = self._height_order(float(w[2]))
        if cfg.short_moves:
            sol = self._solve_in_place(T, hint, heights, accept)
            if sol is not None:
                return sol
        best_inexact: _Inexact | None = None
        n_tried = n_coll = 0
        # pass 1: comfortable stances; pass 2 (only if nothing exact): farther stances, inexact allowed
        around = tuple(np.deg2rad(a) for a in range(0, 360, 45))
        passes = ((cfg.reach_distances, cfg.yaw_offsets, cfg.arm_dir_offsets), ((0.55, 0.8, 1.0, 1.3, 1.7, 2.2), (0.0, 0.6, -0.6), around))
        for reach, yaw_offs, dir_offs in passes:
            cands = self._candidates(w, psi0, hint, reach, yaw_offs, dir_offs)
            sol, best_inexact, n_tried, n_coll = self._search(cands, T, heights, hint, best_inexact, n_tried, n_coll, accept)
            if sol is not None:
                return sol
            if best_inexact is not None and not (accept.refused_exact and not accept.spent):
                break
        info: dict[str, Any] = {"collision_checks": n_coll}
        if best_inexact is not None:
            _, st, Tc = best_inexact
            rt = float(np.linalg.norm(Tc[:3, 3] - T[:3, 3]))
            rr = geodesic_angle(Tc[:3, :3], T[:3, :3])
            return Solution(st, Tc, rt, rr, False, True, n_tried, 0.0, "unreachable: nearest reachable pose returned", info)
        st = self._state.copy()
        Tc = self.camera_pose(st)
        return Solution(st, Tc, float(np.linalg.norm(Tc[:3, 3] - T[:3, 3])), geodesic_angle(Tc[:3, :3], T[:3, :3]),
                        False, not self.in_collision(st), n_tried, 0.0, "no collision-free stance found; staying put", info)

    def _solve_in_place(self, T: NDArray[np.float64], hint: LeggedArmState, heights: list[float],
                        accept: _StanceTest | None = None) -> Solution | None:
        """An exact, collision-free solve with the base's x, y and yaw held at ``hint``'s: the arm alone at the
        current body height and pitch first (``info["move"] == "arm"``), then other heights and pitches
        (``"body"``). None when the target needs a step."""
        p, cfg = self.params, self.solver
        bodies = [(hint.height, hint.pitch)] + [(h, pt) for h in heights for pt in cfg.pitches
                                                 if (abs(h - hint.height) > 1e-9 or abs(pt - hint.pitch) > 1e-9)]
        n_coll = 0
        for k, (h, pitch) in enumerate(bodies):
            Twb = T_world_body(hint.x, hint.y, hint.yaw, h, pitch)
            q, exact = arm_ik(inv(Twb) @ T, p, q_ref=hint.arm)
            if not exact:
                continue
            Tc = Twb @ body_T_cam(q, p)
            rt = float(np.linalg.norm(Tc[:3, 3] - T[:3, 3]))
            rr = geodesic_angle(Tc[:3, :3], T[:3, :3])
            if rt > TOL_T or rr > TOL_ROT:
                continue
            st = LeggedArmState(hint.x, hint.y, hint.yaw, h, pitch, 0.0, q)
            if accept is not None and not accept(st):
                continue
            n_coll += 1
            if self.in_collision(st):
                continue
            move = "arm" if k == 0 else "body"
            return Solution(st, Tc, rt, rr, True, True, k + 1, 0.0, "ok", {"collision_checks": n_coll, "move": move})
        return None

    def _candidates(self, w: NDArray[np.float64], psi0: float, hint: LeggedArmState, reach: tuple[float, ...],
                    yaw_offs: tuple[float, ...], dir_offs: tuple[float, ...]) -> list[_Candidate]:
        p = self.params
        mx, my = p.arm_mount[0], p.arm_mount[1]
        cands: list[_Candidate] = []
        for da in dir_offs:
            psia = psi0 + da
            for d in reach:
                sx, sy = w[0] - d * np.cos(psia), w[1] - d * np.sin(psia)
                for dy in yaw_offs:
                    yaw = float(wrap_angle(psia + dy))
                    bx = sx - (np.cos(yaw) * mx - np.sin(yaw) * my)
                    by = sy - (np.sin(yaw) * mx + np.cos(yaw) * my)
                    cost = abs(d - 0.5) + 0.6 * abs(dy) + 0.5 * abs(float(wrap_angle(da))) + 0.15 * np.hypot(bx - hint.x, by - hint.y) \
                        + 0.1 * abs(float(wrap_angle(yaw - hint.yaw)))
                    cands.append((cost, bx, by, yaw))
        cands.sort(key=lambda c: c[0])
        return cands

    def _search(self, cands: list[_Candidate], T: NDArray[np.float64], heights: list[float], hint: LeggedArmState,
                best_inexact: _Inexact | None, n_tried: int, n_coll: int,
                accept: _StanceTest) -> tuple[Solution | None, _Inexact | None, int, int]:
        p, cfg = self.params, self.solver
        free_cache: dict[tuple[float, float, float], bool] = {}
        for _, bx, by, yaw in cands:
            key = (round(bx, 3), round(by, 3), round(yaw, 3))
            if key not in free_cache:
                free_cache[key] = self.base_free(bx, by, yaw)
            if not free_cache[key]:
                continue
            for h in heights:
                for pitch in cfg.pitches:
                    n_tried += 1
                    Twb = T_world_body(bx, by, yaw, h, pitch)
                    q, exact = arm_ik(inv(Twb) @ T, p, q_ref=hint.arm)
                    st = LeggedArmState(bx, by, yaw, h, pitch, 0.0, q)
                    if not exact:
                        Tc = Twb @ body_T_cam(q, p)
                        res = float(np.linalg.norm(Tc[:3, 3] - T[:3, 3])) + 0.2 * geodesic_angle(Tc[:3, :3], T[:3, :3])
                        if (best_inexact is None or res < best_inexact[0]) and n_coll < cfg.max_collision_checks * 2 \
                                and accept(st):
                            if not self.in_collision(st):
                                best_inexact = (res, st, Tc)
                            n_coll += 1
                        continue
                    if n_coll >= cfg.max_collision_checks:
                        break
                    if not accept(st, exact=True):
                        continue
                    n_coll += 1
                    if self.in_collision(st):
                        continue
                    Tc = Twb @ body_T_cam(q, p)
                    rt = float(np.linalg.norm(Tc[:3, 3] - T[:3, 3]))
                    rr = geodesic_angle(Tc[:3, :3], T[:3, :3])
                    sol = Solution(st, Tc, rt, rr, rt <= TOL_T and rr <= TOL_ROT, True, n_tried, 0.0, "ok",
                                   {"collision_checks": n_coll})
                    return sol, best_inexact, n_tried, n_coll
        return None, best_inexact, n_tried, n_coll

    def ready_pose(self, x: float, y: float, yaw: float) -> LeggedArmState:
        return LeggedArmState(x, y, yaw)

    def clear_start(self) -> str | None:
        """At an episode's start: when the arm at its ready pose reaches into the scene (a spawn facing a wall or a
        plant, the camera 0.75 m ahead of the body), draw the camera back along the body's axis — 0.6, 0.45, 0.3,
        0.15 m ahead at the same height and pitch — until the arm touches nothing; the stow pose as a last resort.

        Every later state is planned collision-free, but a spawn is not: the arm planner refuses a start in contact,
        so such a robot never moved (2 of 90 val navigation episodes, 3 of 200 train rollouts). Contacts of the body
        or legs are left as they are (no arm pose removes them). Returns what was done, or None."""
        if not self.in_collision():
            return None
        s = self.state
        if self._touches_body(s):
            return None
        from lime_sim.geometry.se3 import camera_pose

        for ahead in (0.6, 0.45, 0.3, 0.15):
            T_body_cam = camera_pose([ahead, 0.0, 1.5 - self.params.stand_height], yaw=0.0, pitch=np.deg2rad(-10))
            q, exact = arm_ik(T_body_cam, self.params, q_ref=np.asarray(s.arm))
            c = s.copy()
            c.arm = np.asarray(q, dtype=np.float64)
            if exact and not self.in_collision(c):
                self.set_state(c)
                return f"arm drawn back: camera {ahead:.2f} m ahead"
        c = s.copy()
        c.arm = self.stow()
        if not self.in_collision(c):
            self.set_state(c)
            return "arm stowed"
        return None

    def stow(self) -> NDArray[np.float64]:
        """The arm folded over the body for walking (a copy of :attr:`STOW`, :data:`STOW_ARM` by default)."""
        return self.STOW.copy()

    def body_posture(self) -> tuple[float, float]:
        """The body's height and pitch now (a scan's arm move holds them, a body move changes them)."""
        return (self._state.height, self._state.pitch)

    def prefer_short_moves(self) -> None:
        """Turn on the solver's short moves (:attr:`SolverConfig.short_moves`): the arm alone, then the body's height
        and pitch, from where the robot stands before a walk."""
        self.solver = replace(self.solver, short_moves=True)

    def _touches_body(self, state: LeggedArmState) -> bool:
        """Contacts of the body or legs (not the arm) at ``state``, within the solver's margin."""
        be, m = self.backend, self.solver.contact_margin
        prev = self._state
        be.set_robot_state(self.handle, state.T_world_body(), self.joint_positions(state))
        try:
            return bool(be.robot_contacts(self.handle, m, BODY_LINKS)
                        or be.robot_contacts(self.handle, m, LEG_LINKS, exclude_ids=self._floor_ids))
        finally:
            be.set_robot_state(self.handle, prev.T_world_body(), self.joint_positions(prev))
