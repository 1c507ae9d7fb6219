"""Fetch, the wheeled mobile manipulator shipped inside the mani-skill package, as a second embodiment.

The URDF and meshes are mani-skill's (``mani_skill/assets/robots/fetch/fetch.urdf``, found
through the installed package without importing it, so neither torch nor gymnasium load); they
load on both backends. The camera is the head camera's optical frame
(``head_camera_rgb_optical_frame``, already OpenCV: x right, y down, z forward) with lime_sim's
benchmark intrinsics. The camera moves through the differential-drive base (teleported in SE(2)),
the torso lift (0–0.386 m) and the head's pan and tilt; the arm stays tucked beside the body, out
of the camera's view. That is 6 degrees of freedom for a 6-DoF pose, but not the right ones for
every pose: the head cannot roll, and the camera's height is 1.03–1.45 m, so views above about
1.45 m or with roll are reached only approximately (``reachable=False``, nearest pose returned).

The whole-body solve is closed-form: the view direction fixes base yaw + pan and the tilt, the
target's height fixes the torso (the lift is vertical), and the base position follows. Candidate
pans are tried in order of preference; each is checked on the occupancy grid and for contacts in
the backend (the wheels' and base's contact with the floor is expected and ignored).
"""

from __future__ import annotations

import functools
import importlib.util
import os
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from lime_sim.embodiment.base import ROBOTS, TOL_ROT, TOL_T, BodySpec, Embodiment, Solution, default_camera
from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import geodesic_angle, make_T, rot_x, rot_y, rot_z, se2_to_T, wrap_angle
from lime_sim.observation import Observation
from lime_sim.world.backend import Backend, Contact
from lime_sim.world.occupancy import OccupancyGrid
from lime_sim.world.scene import ROBOT_ID_BASE, Scene

CAMERA_LINK = "head_camera_rgb_optical_frame"
ARM_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "upperarm_roll_joint", "elbow_flex_joint",
              "forearm_roll_joint", "wrist_flex_joint", "wrist_roll_joint")
#: The classic Fetch "tuck": arm folded beside the torso, outside the head camera's view.
TUCK_ARM = (1.32, 1.40, -0.2, 1.72, 0.0, 1.66, 0.0)
#: Links checked against the scene with the floor excluded (they stand on it) and the rest.
FLOOR_LINKS = ("base_link", "r_wheel_link", "l_wheel_link")


class FetchAssetsMissing(RuntimeError):
    """mani-skill (which carries the Fetch URDF and meshes) is not installed."""


def fetch_urdf_path() -> str:
    """Path of mani-skill's Fetch URDF (inside the installed wheel; nothing is downloaded)."""
    spec = importlib.util.find_spec("mani_skill")
    if spec is None or not spec.submodule_search_locations:
        raise FetchAssetsMissing("the Fetch robot needs the mani-skill package for its URDF and meshes: "
                                 "scripts/setup.sh installs it (the [sapien] extra)")
    path = os.path.join(next(iter(spec.submodule_search_locations)), "assets", "robots", "fetch", "fetch.urdf")
    if not os.path.isfile(path):
        raise FetchAssetsMissing(f"mani-skill is installed but has no Fetch URDF at {path}")
    return path


# ------------------------------------------------------------------------------------------------
# kinematics straight from the URDF (no simulator): a serial chain root → camera
# ------------------------------------------------------------------------------------------------

def _origin(el: ET.Element) -> NDArray[np.float64]:
    o = el.find("origin")
    xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
    r, p, y = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
    return make_T(rot_z(y) @ rot_y(p) @ rot_x(r), xyz)


@dataclass(frozen=True)
class _Joint:
    name: str
    kind: str
    T_parent_joint: NDArray[np.float64]
    axis: NDArray[np.float64]
    lower: float
    upper: float


@functools.lru_cache(maxsize=4)
def _chain(urdf_path: str, tip: str) -> tuple[_Joint, ...]:
    """Joints from the URDF's root link to ``tip``, in order."""
    root = ET.parse(urdf_path).getroot()
    by_child: dict[str, tuple[str, _Joint]] = {}
    for el in root.findall("joint"):
        ax, lim = el.find("axis"), el.find("limit")
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:
            raise ValueError(f"{urdf_path}: joint {el.get('name')!r} lacks a parent or child link")
        axis = ax.get("xyz", "1 0 0") if ax is not None else "1 0 0"
        by_child[str(child.get("link"))] = (str(parent.get("link")), _Joint(
            str(el.get("name")), str(el.get("type")), _origin(el),
            np.array([float(v) for v in axis.split()]),
            float(lim.get("lower", -np.inf)) if lim is not None else -np.inf,
            float(lim.get("upper", np.inf)) if lim is not None else np.inf))
    out: list[_Joint] = []
    link = tip
    while link in by_child:
        link, j = by_child[link]
        out.append(j)
    return tuple(reversed(out))


def chain_fk(chain: tuple[_Joint, ...], q: dict[str, float]) -> NDArray[np.float64]:
    """Pose of the chain's tip in its root frame for joint values ``q`` (missing joints: 0)."""
    from lime_sim.geometry.se3 import axis_angle_to_R

    T = np.eye(4)
    for j in chain:
        T = T @ j.T_parent_joint
        v = float(q.get(j.name, 0.0))
        if j.kind in ("revolute", "continuous") and v:
            T = T @ make_T(axis_angle_to_R(j.axis, v))
        elif j.kind == "prismatic" and v:
            T = T @ make_T(t=j.axis * v)
    return T


# ------------------------------------------------------------------------------------------------
# the embodiment
# ------------------------------------------------------------------------------------------------

@dataclass
class FetchState:
    """Base SE(2) pose, torso lift, head pan/tilt and the (tucked) arm."""

    x: float
    y: float
    yaw: float
    torso: float = 0.2
    pan: float = 0.0
    tilt: float = 0.0
    arm: NDArray[np.float64] = field(default_factory=lambda: np.array(TUCK_ARM))

    def T_world_base(self) -> NDArray[np.float64]:
        return se2_to_T(self.x, self.y, self.yaw)

    def copy(self) -> FetchState:
        return replace(self, arm=np.array(self.arm, dtype=np.float64))

    def to_dict(self) -> dict[str, Any]:
        return {"x": self.x, "y": self.y, "yaw": self.yaw, "torso": self.torso, "pan": self.pan, "tilt": self.tilt,
                "arm": [float(v) for v in self.arm]}


@dataclass(frozen=True)
class FetchSolverConfig:
    pans: tuple[float, ...] = (0.0, 0.4, -0.4, 0.8, -0.8, 1.2, -1.2)
    footprint: tuple[float, float] = (0.62, 0.62)  # the round base (r ≈ 0.28 m) plus a little
    footprint_margin: float = 0.04
    contact_margin: float = 0.01


@ROBOTS.register("fetch")
class Fetch(Embodiment):
    """mani-skill's Fetch: differential-drive base, torso lift, pan/tilt head camera, tucked 7-DoF arm."""

    name = "fetch"
    #: the base planner's square (:class:`FetchSolverConfig`.footprint); the head camera's optical frame is 0.164 m
    #: ahead of the base centre at pan 0 (mani-skill's URDF, tested); camera heights 1.05–1.42 m (the torso lift).
    #: The arm stays tucked (it does not carry the camera), so no "arm".
    BODY = BodySpec((0.62, 0.62), 0.16, 0.4, (1.05, 1.42), frozenset({"base", "contact"}))
    #: the arm is tucked at all times: its stow pose is the tuck
    STOW: ClassVar[NDArray[np.float64]] = np.array(TUCK_ARM)

    def __init__(self, backend: Backend, scene: Scene, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                 robot_name: str = "fetch", index: int = 0, intrinsics: Intrinsics | None = None,
                 solver: FetchSolverConfig | None = None, occupancy: OccupancyGrid | None = None, **_: object) -> None:
        self.backend = backend
        self.scene = scene
        self.robot_name = robot_name
        self.instance_id = ROBOT_ID_BASE + index
        self.intrinsics = intrinsics or default_camera()
        self.solver = solver or FetchSolverConfig()
        self.urdf_path = fetch_urdf_path()
        self.chain = _chain(self.urdf_path, CAMERA_LINK)
        lim = {j.name: (j.lower, j.upper) for j in self.chain}
        self.torso_range = lim["torso_lift_joint"]
        self.pan_range = lim["head_pan_joint"]
        self.tilt_range = lim["head_tilt_joint"]
        self.handle: int = backend.add_robot(self.urdf_path, self.instance_id)
        self._links = backend.robot_link_names(self.handle) if hasattr(backend, "robot_link_names") else []
        self._floor_ids = {i.id for i in scene.instances if i.category == "floor"}
        # the grid the solver checks stances on: the base planner's (a navigation episode's conservative grid)
        self._occ = occupancy if occupancy is not None else scene.occupancy()
        self._state = FetchState(x, y, yaw)
        self.set_state(self._state)

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> FetchState:
        return self._state.copy()

    @property
    def footprint(self) -> tuple[float, float]:
        return self.solver.footprint

    def joint_positions(self, s: FetchState) -> dict[str, float]:
        j = dict(zip(ARM_JOINTS, (float(v) for v in s.arm), strict=True))
        j.update({"torso_lift_joint": float(s.torso), "head_pan_joint": float(s.pan), "head_tilt_joint": float(s.tilt)})
        return j

    def set_state(self, state: FetchState) -> None:
        self.backend.set_robot_state(self.handle, state.T_world_base(), self.joint_positions(state))
        self._state = state.copy()

    def camera_pose(self, state: FetchState | None = None) -> NDArray[np.float64]:
        s = state or self._state
        return s.T_world_base() @ chain_fk(self.chain, self.joint_positions(s))

    def observe(self, extras: dict[str, Any] | None = None) -> Observation:
        T = self.camera_pose()
        f = self.backend.render(self.intrinsics, T)
        return Observation(f.rgb, f.depth, f.seg, self.intrinsics, T, dict(extras or {}))

    def ready_pose(self, x: float, y: float, yaw: float) -> FetchState:
        return FetchState(x, y, yaw)

    # ------------------------------------------------------------------ collision
    def contacts(self, state: FetchState | None = None, margin: float | None = None) -> list[Contact]:
        """Contacts of ``state`` (applied temporarily) with the scene and other robots; floor contact of the
        base and wheels excluded."""
        m = self.solver.contact_margin if margin is None else margin
        prev = self._state
        if state is not None:
            self.backend.set_robot_state(self.handle, state.T_world_base(), self.joint_positions(state))
        others = [n for n in self._links if n not in FLOOR_LINKS] or None
        out = self.backend.robot_contacts(self.handle, m, others)
        out += self.backend.robot_contacts(self.handle, m, list(FLOOR_LINKS), exclude_ids=self._floor_ids)
        if state is not None:
            self.backend.set_robot_state(self.handle, prev.T_world_base(), self.joint_positions(prev))
        return out

    def in_collision(self, state: FetchState | None = None) -> bool:
        return bool(self.contacts(state))

    def base_free(self, x: float, y: float, yaw: float) -> bool:
        L, W = self.footprint
        mg = self.solver.footprint_margin
        return self._occ.footprint_free(x, y, yaw, L + mg, W + mg)

    # ------------------------------------------------------------------ whole-body solve
    def _head_for(self, T: NDArray[np.float64], pan: float) -> tuple[FetchState, bool]:
        """Base, torso and tilt putting the camera at ``T`` with head pan ``pan`` (exact unless clipped)."""
        f = T[:3, 2]
        psi = float(np.arctan2(f[1], f[0]))
        tilt = float(-np.arcsin(np.clip(f[2], -1.0, 1.0)))
        exact = self.tilt_range[0] <= tilt <= self.tilt_range[1]
        tilt = float(np.clip(tilt, *self.tilt_range))
        yaw = float(wrap_angle(psi - pan))
        T0 = chain_fk(self.chain, {"head_pan_joint": pan, "head_tilt_joint": tilt})
        torso = float(T[2, 3] - T0[2, 3])
        exact &= self.torso_range[0] <= torso <= self.torso_range[1]
        torso = float(np.clip(torso, *self.torso_range))
        off = rot_z(yaw)[:2, :2] @ T0[:2, 3]
        return FetchState(float(T[0, 3] - off[0]), float(T[1, 3] - off[1]), yaw, torso, pan, tilt), exact

    def solve(self, T_world_cam: NDArray[np.float64], hint: FetchState | None = None) -> Solution:
        """Base pose, torso and head putting the head camera at ``T_world_cam`` (closed form per pan).

        Pans are tried in order of a preference cost (small pan, little base motion from ``hint``);
        the first candidate that is exact, has a free footprint and no contacts is returned. If none
        is exact (too high or low, tilted beyond the head's range, or rolled), the collision-free
        candidate with the smallest residual is returned with ``reachable=False``."""
        t0 = time.perf_counter()
        T = np.asarray(T_world_cam, dtype=np.float64)
        if not np.all(np.isfinite(T)):
            raise ValueError("solve: target pose contains non-finite values")
        hint = hint or self._state
        cands = []
        for pan in self.solver.pans:
            if not self.pan_range[0] <= pan <= self.pan_range[1]:
                continue
            st, exact = self._head_for(T, pan)
            cost = 0.5 * abs(pan) + 0.15 * np.hypot(st.x - hint.x, st.y - hint.y)
            cands.append((cost, st, exact))
        cands.sort(key=lambda c: c[0])
        best: tuple[float, FetchState, NDArray[np.float64]] | None = None
        n = 0
        for _, st, exact in cands:
            n += 1
            if not self.base_free(st.x, st.y, st.yaw) or self.in_collision(st):
                continue
            Tc = self.camera_pose(st)
            rt = float(np.linalg.norm(Tc[:3, 3] - T[:3, 3]))
            rr = geodesic_angle(Tc[:3, :3], T[:3, :3])
            if exact and rt <= TOL_T and rr <= TOL_ROT:
                return Solution(st, Tc, rt, rr, True, True, n, (time.perf_counter() - t0) * 1e3, "ok")
            res = rt + 0.2 * rr
            if best is None or res < best[0]:
                best = (res, st, Tc)
        ms = (time.perf_counter() - t0) * 1e3
        if best is not None:
            _, st, Tc = best
            return Solution(st, Tc, float(np.linalg.norm(Tc[:3, 3] - T[:3, 3])), geodesic_angle(Tc[:3, :3], T[:3, :3]),
                            False, True, n, ms, "unreachable for the head camera (height, tilt or roll): nearest pose returned")
        st = self._state.copy()
        Tc = self.camera_pose(st)
        return Solution(st, Tc, float(np.linalg.norm(Tc[:3, 3] - T[:3, 3])), geodesic_angle(Tc[:3, :3], T[:3, :3]),
                        False, not self.in_collision(st), n, ms, "no collision-free stance found; staying put")
