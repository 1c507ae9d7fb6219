"""PyBullet implementation of the :class:`~lime_sim.world.backend.Backend` protocol.

Headless by default (``DIRECT``); ``gui=True`` opens a window. Rendering uses the EGL plugin when it
loads and works (Mesa's software EGL included), else TinyRenderer; ``renderer=`` forces one.
Every conversion between the OpenCV camera and PyBullet's OpenGL matrices goes through
:mod:`lime_sim.geometry.camera`.
"""

from __future__ import annotations

import os

import numpy as np

from lime_sim.geometry.camera import (
    PIXEL_OFFSET,
    Intrinsics,
    gl_projection_matrix,
    gl_view_matrix,
    linearize_gl_depth,
)
from lime_sim.world.backend import BACKENDS, Contact, Frame
from lime_sim.world.native import native_quiet
from lime_sim.world.scene import Instance, Scene

with native_quiet():
    import pybullet as pb
    from pybullet_utils.bullet_client import BulletClient

_LIGHT_DIR = [0.4, 0.3, 1.0]
#: PyBullet's EGL plugin keeps one GL context per process: a second client that loads it while
#: another is alive can be left with a dead context when either closes (seen here as a segfault).
#: So at most one live backend per process renders with EGL; the others use TinyRenderer.
_EGL_OWNER: list[int] = []


def _quat(R: np.ndarray) -> list[float]:
    """Rotation matrix → PyBullet quaternion (x, y, z, w)."""
    m = R
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return [float(x), float(y), float(z), float(w)]


def _T_from(pos, quat) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
    T[:3, 3] = pos
    return T


@BACKENDS.register("pybullet")
class PyBulletBackend:
    """Kinematic PyBullet world: static scene bodies, fixed-base robots moved by teleporting."""

    name = "pybullet"

    def __init__(self, gui: bool = False, renderer: str = "auto") -> None:
        if renderer not in ("auto", "tiny", "egl"):
            raise ValueError(f"renderer must be 'auto', 'tiny' or 'egl', got {renderer!r}")
        self.gui = gui
        with native_quiet():
            self._client = BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)
        self._client.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0) if gui else None
        self._client.setGravity(0, 0, 0)
        self._egl_plugin = -1
        self.renderer = "tiny"
        self.egl_busy = False  # True: "auto" fell back to TinyRenderer only because another live backend holds EGL
        if renderer in ("auto", "egl") and not gui:
            if _EGL_OWNER:
                # a backend that was dropped without close() may still hold EGL until the cycle
                # collector runs; collect first so that the renderer does not depend on GC timing
                import gc

                gc.collect()
            if _EGL_OWNER:
                if renderer == "egl":
                    raise RuntimeError("another live PyBullet backend in this process already renders with EGL; "
                                       "close it first or use renderer='tiny'")
                # TinyRenderer's images differ from EGL's, so the episodes rendered here would differ from the same
                # episodes in a fresh process: say so instead of deciding silently by what else is alive
                import warnings

                self.egl_busy = True
                warnings.warn("renderer 'auto': another live PyBullet backend in this process holds EGL, so this one "
                              "renders with TinyRenderer (other images, so other episodes, than in a fresh process); "
                              "close that backend first, or ask for renderer='tiny'", RuntimeWarning, stacklevel=3)
            elif self._load_egl_quietly():
                self.renderer = "egl"
                _EGL_OWNER.append(id(self))
            elif renderer == "egl":
                raise RuntimeError("the PyBullet EGL renderer plugin could not be loaded on this machine")
        self._body_to_instance: dict[int, int] = {}
        self._instance_bodies: dict[int, int] = {}
        self._aabb_ids: np.ndarray = np.zeros(0, dtype=np.int64)
        self._aabb_lo = np.zeros((0, 3))
        self._aabb_hi = np.zeros((0, 3))
        self._robots: dict[int, dict] = {}
        self._lut = np.full(1, -1, dtype=np.int32)
        self.scene: Scene | None = None

    # ------------------------------------------------------------------ renderer selection
    def _load_egl_quietly(self) -> bool:
        with native_quiet():
            return self._load_egl()

    def _load_egl(self) -> bool:
        if os.environ.get("LIME_SIM_NO_EGL"):
            return False
        try:
            import pkgutil

            egl = pkgutil.get_loader("eglRenderer")
            path = egl.get_filename() if egl is not None else None  # type: ignore[union-attr,attr-defined]
            if path:
                self._egl_plugin = self._client.loadPlugin(path, "_eglRendererPlugin")
            else:
                self._egl_plugin = self._client.loadPlugin("eglRendererPlugin")
        except Exception:
            self._egl_plugin = -1
        if self._egl_plugin < 0:
            return False
        # a plugin that loads but cannot render returns an empty image: probe once
        try:
            w, h, rgb, _, _ = self._client.getCameraImage(8, 8, renderer=pb.ER_BULLET_HARDWARE_OPENGL)
            ok = w == 8 and h == 8 and np.asarray(rgb).size == 8 * 8 * 4
        except Exception:
            ok = False
        if not ok:
            self._client.unloadPlugin(self._egl_plugin)
            self._egl_plugin = -1
        return ok

    # ------------------------------------------------------------------ scene
    def _sync_renderer(self) -> None:
        """Let the EGL plugin take in the bodies added since its last frame before any is removed: bodies added and
        removed between two frames (a robot set up and torn down unrendered) left the next scene's meshes in a stale
        state (a white bunny rendered black), so a scene's images depended on what the process had done before."""
        if self.renderer == "egl":
            self._client.getCameraImage(8, 8, renderer=pb.ER_BULLET_HARDWARE_OPENGL)

    def load_scene(self, scene: Scene) -> None:
        c = self._client
        self._sync_renderer()
        for body in list(self._body_to_instance):
            if body not in {r["body"] for r in self._robots.values()}:
                c.removeBody(body)
        self._body_to_instance = {k: v for k, v in self._body_to_instance.items() if k in {r["body"] for r in self._robots.values()}}
        self._instance_bodies = {}
        shape_cache: dict = {}
        for inst in scene.instances:
            body = self._create_instance(inst, shape_cache)
            self._body_to_instance[body] = inst.id
            self._instance_bodies[inst.id] = body
        self.scene = scene
        ids, lo, hi = [], [], []
        for inst in scene.instances:
            a, b = inst.aabb
            ids.append(inst.id)
            lo.append(a)
            hi.append(b)
        self._aabb_ids = np.array(ids)
        self._aabb_lo = np.array(lo)
        self._aabb_hi = np.array(hi)
        self._rebuild_lut()

    def _shapes(self, part, rgb, cache) -> tuple[int, int]:
        c = self._client
        key = (part.kind, tuple(round(s, 5) for s in part.size), part.mesh, tuple(round(v, 3) for v in rgb))
        if key in cache:
            return cache[key]
        rgba = [*rgb, 1.0]
        if part.kind == "box":
            he = [s / 2 for s in part.size]
            vis = c.createVisualShape(pb.GEOM_BOX, halfExtents=he, rgbaColor=rgba)
            col = c.createCollisionShape(pb.GEOM_BOX, halfExtents=he)
        elif part.kind == "cylinder":
            vis = c.createVisualShape(pb.GEOM_CYLINDER, radius=part.size[0] / 2, length=part.size[2], rgbaColor=rgba)
            col = c.createCollisionShape(pb.GEOM_CYLINDER, radius=part.size[0] / 2, height=part.size[2])
        elif part.kind == "sphere":
            vis = c.createVisualShape(pb.GEOM_SPHERE, radius=part.size[0] / 2, rgbaColor=rgba)
            col = c.createCollisionShape(pb.GEOM_SPHERE, radius=part.size[0] / 2)
        elif part.kind == "mesh":
            s = [part.size[2]] * 3
            vis = c.createVisualShape(pb.GEOM_MESH, fileName=part.mesh_path, meshScale=s, rgbaColor=rgba)
            col = c.createCollisionShape(pb.GEOM_MESH, fileName=part.mesh_path, meshScale=s, flags=pb.GEOM_FORCE_CONCAVE_TRIMESH)
        else:
            raise ValueError(f"unknown part kind {part.kind!r}")
        cache[key] = (vis, col)
        return vis, col

    def _create_instance(self, inst: Instance, cache) -> int:
        c = self._client
        base = inst.rgb()
        shapes = [self._shapes(p, p.rgb(base), cache) for p, _ in inst.parts]
        T0 = inst.T_world_obj
        if len(inst.parts) == 1:
            (vis, col), (_, T) = shapes[0], inst.parts[0]
            return c.createMultiBody(0, col, vis, basePosition=T[:3, 3].tolist(), baseOrientation=_quat(T[:3, :3]))
        T0inv = np.linalg.inv(T0)
        n = len(inst.parts)
        rel = [T0inv @ T for _, T in inst.parts]
        return c.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=-1,
            basePosition=T0[:3, 3].tolist(), baseOrientation=_quat(T0[:3, :3]),
            linkMasses=[0] * n,
            linkCollisionShapeIndices=[s[1] for s in shapes],
            linkVisualShapeIndices=[s[0] for s in shapes],
            linkPositions=[r[:3, 3].tolist() for r in rel],
            linkOrientations=[_quat(r[:3, :3]) for r in rel],
            linkInertialFramePositions=[[0, 0, 0]] * n,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n,
            linkJointAxis=[[0, 0, 1]] * n,
        )

    def _rebuild_lut(self) -> None:
        top = max([*self._body_to_instance.keys(), 0]) + 2
        lut = np.full(top, -1, dtype=np.int32)
        for b, i in self._body_to_instance.items():
            lut[b] = i
        self._lut = lut

    # ------------------------------------------------------------------ rendering
    def render(self, intr: Intrinsics, T_world_cam: np.ndarray, near: float = 0.02, far: float = 30.0) -> Frame:
        view = gl_view_matrix(T_world_cam)
        opengl = self.renderer == "egl" or self.gui
        proj = gl_projection_matrix(intr, near, far, PIXEL_OFFSET["opengl" if opengl else "tiny"])
        renderer = pb.ER_BULLET_HARDWARE_OPENGL if opengl else pb.ER_TINY_RENDERER
        _, _, rgba, zbuf, seg = self._client.getCameraImage(
            intr.width, intr.height, viewMatrix=view, projectionMatrix=proj, renderer=renderer,
            shadow=0, lightDirection=_LIGHT_DIR, lightAmbientCoeff=0.6, lightDiffuseCoeff=0.45, lightSpecularCoeff=0.05,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(intr.height, intr.width)
        seg = np.asarray(seg, dtype=np.int64).reshape(intr.height, intr.width)
        body = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
        ids = np.where((body >= 0) & (body < len(self._lut)), self._lut[np.clip(body, 0, len(self._lut) - 1)], -1).astype(np.int32)
        depth = linearize_gl_depth(zbuf, near, far)
        depth[ids < 0] = 0.0
        return Frame(rgb=np.ascontiguousarray(rgba[..., :3]), depth=depth, seg=ids)

    # ------------------------------------------------------------------ robots
    def add_robot(self, urdf_path: str, instance_id: int) -> int:
        c = self._client
        body = c.loadURDF(urdf_path, useFixedBase=True, flags=pb.URDF_USE_MATERIAL_COLORS_FROM_MTL)
        links = {c.getBodyInfo(body)[0].decode(): -1}
        joints: dict[str, int] = {}
        for j in range(c.getNumJoints(body)):
            info = c.getJointInfo(body, j)
            links[info[12].decode()] = j
            if info[2] != pb.JOINT_FIXED:
                joints[info[1].decode()] = j
        self._robots[body] = {"body": body, "links": links, "joints": joints, "id": instance_id}
        self._body_to_instance[body] = instance_id
        self._rebuild_lut()
        return body

    def remove_robot(self, handle: int) -> None:
        self._sync_renderer()
        self._client.removeBody(handle)
        self._robots.pop(handle, None)
        self._body_to_instance.pop(handle, None)
        self._rebuild_lut()

    def robot_joint_names(self, handle: int) -> list[str]:
        return list(self._robots[handle]["joints"])

    def robot_link_names(self, handle: int) -> list[str]:
        return list(self._robots[handle]["links"])

    def set_robot_state(self, handle: int, T_world_base: np.ndarray, joints: dict[str, float]) -> None:
        c = self._client
        c.resetBasePositionAndOrientation(handle, T_world_base[:3, 3].tolist(), _quat(T_world_base[:3, :3]))
        jmap = self._robots[handle]["joints"]
        for name, q in joints.items():
            c.resetJointState(handle, jmap[name], float(q))

    def link_pose(self, handle: int, link: str) -> np.ndarray:
        idx = self._robots[handle]["links"][link]
        if idx < 0:
            pos, orn = self._client.getBasePositionAndOrientation(handle)
            return _T_from(pos, orn)
        st = self._client.getLinkState(handle, idx, computeForwardKinematics=True)
        return _T_from(st[4], st[5])

    def robot_contacts(self, handle: int, margin: float = 0.0, links: list[str] | None = None, exclude_ids: set[int] | None = None) -> list[Contact]:
        c = self._client
        r = self._robots[handle]
        names = links if links is not None else list(r["links"])
        exclude = exclude_ids or set()
        out: list[Contact] = []
        inv_links = {v: k for k, v in r["links"].items()}
        other_robots = [rb for rb in self._robots.values() if rb["body"] != handle]
        for name in names:
            li = r["links"][name]
            lo, hi = (np.array(v) for v in c.getAABB(handle, li))
            if not np.all(np.isfinite(lo)):
                continue
            lo -= margin
            hi += margin
            hit = np.all(self._aabb_lo <= hi, axis=1) & np.all(self._aabb_hi >= lo, axis=1) if len(self._aabb_ids) else np.zeros(0, bool)
            for iid in self._aabb_ids[hit]:
                if int(iid) in exclude:
                    continue
                pts = c.getClosestPoints(handle, self._instance_bodies[int(iid)], margin, linkIndexA=li)
                if pts:
                    out.append(Contact(inv_links[li], int(iid), None, float(min(p[8] for p in pts))))
            for rb in other_robots:
                if rb["id"] in exclude:
                    continue
                pts = c.getClosestPoints(handle, rb["body"], margin, linkIndexA=li)
                if pts:
                    olinks = {v: k for k, v in rb["links"].items()}
                    p = min(pts, key=lambda q: q[8])
                    out.append(Contact(name, rb["id"], olinks.get(p[4]), float(p[8])))
        return out

    def self_contacts(self, handle: int, pairs: list[tuple[str, str]], margin: float = 0.0) -> list[Contact]:
        c = self._client
        links = self._robots[handle]["links"]
        out = []
        for a, b in pairs:
            pts = c.getClosestPoints(handle, handle, margin, linkIndexA=links[a], linkIndexB=links[b])
            if pts:
                out.append(Contact(a, self._robots[handle]["id"], b, float(min(p[8] for p in pts))))
        return out

    def ray_cast(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
        e = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
        frac = np.ones(len(s))
        ids = np.full(len(s), -1, dtype=np.int64)
        for k in range(0, len(s), 16000):  # rayTestBatch limit
            res = self._client.rayTestBatch(s[k : k + 16000].tolist(), e[k : k + 16000].tolist())
            for j, r in enumerate(res):
                if r[0] >= 0:
                    frac[k + j] = r[2]
                    ids[k + j] = self._body_to_instance.get(r[0], -1)
        return frac, ids

    def close(self) -> None:
        """Disconnect once. PyBullet reuses client ids, so a stale second disconnect (e.g. from a
        finaliser) would close whichever client owns the id by then; the id is cleared here."""
        cid = getattr(self._client, "_client", -1)
        if cid < 0:
            return
        with native_quiet():
            try:
                if self._egl_plugin >= 0:
                    self._client.unloadPlugin(self._egl_plugin)
            except Exception:
                pass
            try:
                pb.disconnect(physicsClientId=cid)
            except Exception:
                pass
        self._client._client = -1
        if id(self) in _EGL_OWNER:
            _EGL_OWNER.remove(id(self))

    def __del__(self) -> None:  # pragma: no cover - best effort (may run during interpreter shutdown)
        try:
            self.close()
        except BaseException:
            pass
