"""SAPIEN 3 implementation of the :class:`~lime_sim.world.backend.Backend` protocol.

Same scene semantics as :mod:`lime_sim.world.pybullet_backend`: one static actor per scene
instance (its parts as render and collision shapes), instance ids in the segmentation, robots
loaded from their URDF and moved by teleporting (no dynamics), collision queries, ray casts. Every camera convention goes through :mod:`lime_sim.geometry.camera`.

Rendering is Vulkan. Without a GPU SAPIEN needs Mesa's lavapipe ≥ 24.3 (older lavapipe lacks
``VK_KHR_external_semaphore_fd`` and SAPIEN finds no rendering device); ``scripts/setup.sh``
installs it from bookworm-backports. :func:`vulkan_status` says whether a device can be had.

Cameras use SAPIEN's ``minimal`` shader by default (colour plus a position/segmentation buffer,
about 4× faster than ``default`` on lavapipe); its positions are integer millimetres, so depth is
quantised to 1 mm. Collision queries run PhysX's narrow phase through one zero-gravity step whose
contact offsets cover the query margin; the robots' joint positions are restored afterwards, so the
world stays kinematic.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import sapien

from lime_sim.geometry.camera import Intrinsics, cv_to_sapien_pose, sapien_intrinsics
from lime_sim.geometry.se3 import inv, make_T, rot_y
from lime_sim.world.backend import BACKENDS, Contact, Frame
from lime_sim.world.scene import Instance, Scene

#: Direction *towards* the light, as on PyBullet (lime_sim.world.pybullet_backend._LIGHT_DIR).
_LIGHT_DIR = np.array([0.4, 0.3, 1.0])
#: SAPIEN shades in linear light and writes sRGB (x^(1/2.2)); these reproduce PyBullet's
#: ``0.6 ambient + 0.45 diffuse`` on sRGB colours: 0.6^2.2 ≈ 0.32, and (0.32 + E/π)^(1/2.2) ≈ 1.05.
_AMBIENT = 0.32
_SUN = 2.45
#: Contact offset given to robot collision shapes: queries with a margin up to this are exact.
_ROBOT_CONTACT_OFFSET = 0.05
#: Step used to leave a shape a ray starts in (see ray_cast).
_RAY_STEP = 0.01
#: SAPIEN's cylinders lie along their local x axis; scene parts along z.
_X_TO_Z = rot_y(-np.pi / 2)
SETUP_HINT = ("SAPIEN needs a Vulkan device: on a machine without a GPU, Mesa's lavapipe 24.3 or newer "
              "(Debian 12: mesa-vulkan-drivers and libvulkan1 from bookworm-backports; scripts/setup.sh installs them as root)")


def _pose(T: np.ndarray) -> sapien.Pose:
    return sapien.Pose(np.asarray(T, dtype=np.float32))


def _srgb_to_linear(c: float) -> float:
    return float(c) ** 2.2


_STATUS: list[str | None] = []
#: An empty render system held for the life of the process: SAPIEN frees its Vulkan context (and
#: the shader pipelines compiled for it, seconds of work on lavapipe) when the last one goes, so a
#: later backend would compile them all again.
_KEEPALIVE: list = []


def vulkan_status() -> str | None:
    """None when SAPIEN can render here; otherwise why not (probed once, in a child process,
    because a failing Vulkan driver may abort the process instead of raising)."""
    if _STATUS:
        return _STATUS[0]
    code = "import sapien; sapien.render.RenderSystem(); print('ok')"
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        ok = r.returncode == 0 and r.stdout.strip().endswith("ok")
        tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or [f"exit code {r.returncode}"]
        reason = None if ok else f"{tail[0]} — {SETUP_HINT}"
    except (OSError, subprocess.TimeoutExpired) as e:
        reason = f"probing SAPIEN failed: {e}"
    _STATUS.append(reason)
    return reason


def _shader_dir(shader: str) -> str:
    if shader == "default":
        return ""
    d = Path(sapien.__file__).parent / "vulkan_shader" / shader
    if not (d / "gbuffer.vert").exists():
        raise ValueError(f"unknown SAPIEN camera shader {shader!r} (use 'minimal' or 'default')")
    return str(d)


@BACKENDS.register("sapien")
class SapienBackend:
    """Kinematic SAPIEN 3 world: static scene actors, URDF robots moved by teleporting."""

    name = "sapien"

    def __init__(self, shader: str = "minimal", renderer: str = "auto", **_: object) -> None:
        # ``renderer`` is what commands pass to every backend (PyBullet's auto/egl/tiny); here it may
        # name a shader, anything else means the default choice
        if renderer in ("minimal", "default"):
            shader = renderer
        if shader not in ("minimal", "default"):
            raise ValueError(f"shader must be 'minimal' or 'default', got {shader!r}")
        self.shader = shader
        self.renderer = f"sapien-{shader}"
        sapien.render.set_log_level(os.environ.get("LIME_SIM_SAPIEN_LOG", "off"))
        sapien.physx.set_scene_config(gravity=np.zeros(3, dtype=np.float32))
        try:
            self._scene = sapien.Scene()
        except RuntimeError as e:
            raise RuntimeError(f"SAPIEN could not start: {e}. {SETUP_HINT}") from None
        if not _KEEPALIVE:
            _KEEPALIVE.append(sapien.render.RenderSystem())
        self._scene.set_timestep(1e-3)
        self._scene.set_ambient_light([_AMBIENT] * 3)
        d = -_LIGHT_DIR / np.linalg.norm(_LIGHT_DIR)
        self._scene.add_directional_light(d.tolist(), [_SUN] * 3, shadow=False)
        self._actors: list[sapien.Entity] = []
        self._instance_actor: dict[int, sapien.Entity] = {}
        self._psid_to_instance: dict[int, int] = {}
        self._lut = np.full(1, -1, dtype=np.int32)
        self._robots: dict[int, dict] = {}
        self._link_of: dict[int, tuple[int, str]] = {}  # per-scene id of a link entity → (handle, link)
        self._next_handle = 1
        self._cameras: dict[tuple[int, int], sapien.render.RenderCameraComponent] = {}
        self._materials: dict[tuple[float, ...], sapien.render.RenderMaterial] = {}
        self._contacts: list | None = None
        self.scene: Scene | None = None

    # ------------------------------------------------------------------ scene
    def load_scene(self, scene: Scene) -> None:
        for ent in self._actors:
            self._scene.remove_entity(ent)
        self._actors, self._instance_actor = [], {}
        self._psid_to_instance = {k: v for k, v in self._psid_to_instance.items() if k in self._link_of}
        for inst in scene.instances:
            ent = self._create_instance(inst)
            self._actors.append(ent)
            self._instance_actor[inst.id] = ent
            self._psid_to_instance[ent.per_scene_id] = inst.id
        self.scene = scene
        self._rebuild_lut()
        self._contacts = None

    def _material(self, rgb) -> sapien.render.RenderMaterial:
        key = tuple(round(float(c), 4) for c in rgb)
        if key not in self._materials:
            self._materials[key] = sapien.render.RenderMaterial(
                base_color=[*(_srgb_to_linear(c) for c in key), 1.0], specular=0.0, roughness=1.0, metallic=0.0)
        return self._materials[key]

    def _create_instance(self, inst: Instance) -> sapien.Entity:
        b = self._scene.create_actor_builder()
        T0 = inst.T_world_obj
        T0inv = inv(T0)
        base = inst.rgb()
        for part, T in inst.parts:
            rel = T0inv @ T
            mat = self._material(part.rgb(base))
            if part.kind == "box":
                p, he = _pose(rel), [s / 2 for s in part.size]
                b.add_box_visual(pose=p, half_size=he, material=mat)
                b.add_box_collision(pose=p, half_size=he)
            elif part.kind == "cylinder":
                p = _pose(rel @ make_T(_X_TO_Z))
                r, hl = part.size[0] / 2, part.size[2] / 2
                b.add_cylinder_visual(pose=p, radius=r, half_length=hl, material=mat)
                b.add_cylinder_collision(pose=p, radius=r, half_length=hl)
            elif part.kind == "sphere":
                p = _pose(rel)
                b.add_sphere_visual(pose=p, radius=part.size[0] / 2, material=mat)
                b.add_sphere_collision(pose=p, radius=part.size[0] / 2)
            elif part.kind == "mesh":
                p, s = _pose(rel), [part.size[2]] * 3
                b.add_visual_from_file(part.mesh_path, pose=p, scale=s, material=mat)
                b.add_nonconvex_collision_from_file(part.mesh_path, pose=p, scale=s)
            else:
                raise ValueError(f"unknown part kind {part.kind!r}")
        b.set_initial_pose(_pose(T0))
        return b.build_static(name=f"{inst.id}:{inst.name}")

    def _rebuild_lut(self) -> None:
        top = max([*self._psid_to_instance.keys(), 0]) + 2
        lut = np.full(top, -1, dtype=np.int32)
        for k, v in self._psid_to_instance.items():
            lut[k] = v
        self._lut = lut

    # ------------------------------------------------------------------ rendering
    def _camera(self, w: int, h: int) -> sapien.render.RenderCameraComponent:
        cam = self._cameras.get((w, h))
        if cam is None:
            ent = sapien.Entity()
            ent.name = f"camera_{w}x{h}"
            cam = sapien.render.RenderCameraComponent(w, h, _shader_dir(self.shader))
            ent.add_component(cam)
            self._scene.add_entity(ent)
            self._cameras[(w, h)] = cam
        return cam

    def render(self, intr: Intrinsics, T_world_cam: np.ndarray, near: float = 0.02, far: float = 30.0) -> Frame:
        cam = self._camera(intr.width, intr.height)
        fx, fy, cx, cy = sapien_intrinsics(intr)
        cam.set_perspective_parameters(near, far, fx, fy, cx, cy, 0.0)
        cam.entity.set_pose(_pose(cv_to_sapien_pose(T_world_cam)))
        self._scene.update_render()
        cam.take_picture()
        rgba = cam.get_picture("Color")
        if self.shader == "minimal":
            ps = cam.get_picture("PositionSegmentation")
            z = -ps[..., 2].astype(np.float32) / 1000.0  # integer millimetres, truncated towards 0
            psid = ps[..., 3].astype(np.int64)
            z = np.where(z > 0, z + 0.0005, 0.0)
        else:
            pos = cam.get_picture("Position")
            z = np.where(pos[..., 3] < 1.0, -pos[..., 2], 0.0)
            psid = cam.get_picture("Segmentation")[..., 1].astype(np.int64)
        lut = self._lut
        ids = np.where((psid > 0) & (psid < len(lut)), lut[np.clip(psid, 0, len(lut) - 1)], -1).astype(np.int32)
        depth = np.where(ids >= 0, z, 0.0).astype(np.float32)
        rgb = np.clip(rgba[..., :3] * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return Frame(rgb=rgb, depth=depth, seg=ids)

    # ------------------------------------------------------------------ robots
    def add_robot(self, urdf_path: str, instance_id: int) -> int:
        loader = self._scene.create_urdf_loader()
        # a fixed root link gets no contacts with static actors in PhysX: the root floats (zero gravity,
        # poses restored after every query step), which keeps the robot kinematic all the same
        loader.fix_root_link = False
        art = loader.load(urdf_path)
        if isinstance(art, list):  # a URDF with several roots
            art = art[0]
        handle = self._next_handle
        self._next_handle += 1
        links = {lk.name: lk for lk in art.links}
        joints = {j.name: k for k, j in enumerate(art.active_joints)}
        for lk in art.links:
            for s in lk.collision_shapes:
                s.set_contact_offset(_ROBOT_CONTACT_OFFSET)
            psid = lk.entity.per_scene_id
            self._link_of[psid] = (handle, lk.name)
            self._psid_to_instance[psid] = instance_id
        art.set_qpos(np.zeros(art.dof, dtype=np.float32))
        self._robots[handle] = {"art": art, "links": links, "joints": joints, "id": instance_id}
        self._rebuild_lut()
        self._contacts = None
        return handle

    def remove_robot(self, handle: int) -> None:
        r = self._robots.pop(handle)
        for lk in r["art"].links:
            psid = lk.entity.per_scene_id
            self._link_of.pop(psid, None)
            self._psid_to_instance.pop(psid, None)
        self._scene.remove_articulation(r["art"])
        self._rebuild_lut()
        self._contacts = None

    def robot_joint_names(self, handle: int) -> list[str]:
        return list(self._robots[handle]["joints"])

    def robot_link_names(self, handle: int) -> list[str]:
        return list(self._robots[handle]["links"])

    def set_robot_state(self, handle: int, T_world_base: np.ndarray, joints: dict[str, float]) -> None:
        r = self._robots[handle]
        art = r["art"]
        art.set_root_pose(_pose(T_world_base))
        if joints:
            q = art.get_qpos()
            jmap = r["joints"]
            for name, v in joints.items():
                q[jmap[name]] = v
            art.set_qpos(q)
        self._contacts = None

    def link_pose(self, handle: int, link: str) -> np.ndarray:
        return self._robots[handle]["links"][link].entity_pose.to_transformation_matrix().astype(np.float64)

    # ------------------------------------------------------------------ collision queries
    def _all_contacts(self) -> list[tuple[int, int, float]]:
        """(per-scene id A, per-scene id B, min separation) for every shape pair within the contact offsets.

        PhysX generates contacts during a step from the poses at its start; a zero-gravity step
        may still nudge the robots (penetration recovery), so root poses and joint positions are
        put back afterwards."""
        if self._contacts is not None:
            return self._contacts
        saved = []
        for r in self._robots.values():
            art = r["art"]
            saved.append((art, art.get_qpos(), art.get_root_pose()))
            art.set_qvel(np.zeros(art.dof, dtype=np.float32))
            art.get_root().wake_up()
        self._scene.step()
        best: dict[tuple[int, int], float] = {}
        for c in self._scene.get_contacts():
            if not c.points:
                continue
            a, b = c.bodies[0].entity.per_scene_id, c.bodies[1].entity.per_scene_id
            sep = min(float(p.separation) for p in c.points)
            key = (a, b) if a <= b else (b, a)
            if sep < best.get(key, np.inf):
                best[key] = sep
        for art, q, root in saved:
            art.set_root_pose(root)
            art.set_qpos(q)
            art.set_qvel(np.zeros(art.dof, dtype=np.float32))
        self._contacts = [(a, b, s) for (a, b), s in best.items()]
        return self._contacts

    def robot_contacts(self, handle: int, margin: float = 0.0, links: list[str] | None = None,
                       exclude_ids: set[int] | None = None) -> list[Contact]:
        if margin > _ROBOT_CONTACT_OFFSET:
            raise ValueError(f"robot_contacts: margin {margin} m exceeds the SAPIEN backend's contact offset "
                             f"({_ROBOT_CONTACT_OFFSET} m)")
        want = set(links) if links is not None else None
        exclude = exclude_ids or set()
        out: dict[tuple[str, int, str | None], float] = {}
        for a, b, sep in self._all_contacts():
            if sep > margin:
                continue
            for mine, other in ((a, b), (b, a)):
                h, link = self._link_of.get(mine, (None, ""))
                if h != handle or (want is not None and link not in want):
                    continue
                if other in self._link_of:
                    oh, olink = self._link_of[other]
                    if oh == handle:
                        continue  # self contact: see self_contacts
                    oid, key_link = self._robots[oh]["id"], olink
                else:
                    oid, key_link = self._psid_to_instance.get(other, -1), None
                if oid < 0 or oid in exclude:
                    continue
                key = (link, oid, key_link)
                out[key] = min(out.get(key, np.inf), sep)
        return [Contact(k[0], k[1], k[2], float(d)) for k, d in out.items()]

    def self_contacts(self, handle: int, pairs: list[tuple[str, str]], margin: float = 0.0) -> list[Contact]:
        want = {frozenset(p) for p in pairs}
        found: dict[frozenset, float] = {}
        for a, b, sep in self._all_contacts():
            if sep > margin or a not in self._link_of or b not in self._link_of:
                continue
            (ha, la), (hb, lb) = self._link_of[a], self._link_of[b]
            k = frozenset((la, lb))
            if ha == hb == handle and k in want:
                found[k] = min(found.get(k, np.inf), sep)
        rid = self._robots[handle]["id"]
        out = []
        for la, lb in pairs:
            k = frozenset((la, lb))
            if k in found:
                out.append(Contact(la, rid, lb, float(found[k])))
        return out

    def ray_cast(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
        e = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
        frac = np.ones(len(s))
        ids = np.full(len(s), -1, dtype=np.int64)
        system = self._scene.physx_system
        for k in range(len(s)):
            d = e[k] - s[k]
            L = float(np.linalg.norm(d))
            if L <= 0:
                continue
            u = (d / L).astype(np.float32)
            hit = system.raycast(s[k].astype(np.float32), u, L)
            # PhysX reports a ray that starts inside a shape as a hit at distance 0; Bullet (and so
            # the PyBullet backend) ignores the shape it starts in. March out of it in 1 cm steps.
            off = 0.0
            while hit is not None and hit.distance <= 0.0 and off + _RAY_STEP < L:
                off += _RAY_STEP
                hit = system.raycast((s[k] + off * d / L).astype(np.float32), u, L - off)
            if hit is not None and hit.distance > 0.0:
                frac[k] = min(1.0, (off + float(hit.distance)) / L)
                ids[k] = self._psid_to_instance.get(hit.component.entity.per_scene_id, -1)
        return frac, ids

    def close(self) -> None:
        """Drop every entity; SAPIEN frees the scene when the last reference goes."""
        if getattr(self, "_scene", None) is None:
            return
        with contextlib.suppress(Exception):
            for r in list(self._robots):
                self.remove_robot(r)
            for ent in self._actors:
                self._scene.remove_entity(ent)
            for cam in self._cameras.values():
                self._scene.remove_entity(cam.entity)
        self._actors, self._cameras = [], {}
        self._scene = None  # type: ignore[assignment]

    def __del__(self) -> None:  # pragma: no cover - best effort
        with contextlib.suppress(Exception):
            self.close()
