"""``lime-sim view``: one episode of a run folder as a Rerun recording (``.rrd``), from the folder's own records
(read by :func:`lime_sim.tasks.replay.load_episode`, written by :func:`lime_sim.tasks.replay.write_recording`).

What is replayed: only what the folder holds. An entity whose source is missing is left out, so
older runs still view, with less in them:

- ``config.yaml``: the episode's camera intrinsics, scene, target and goal pose. The scene's
  geometry is rebuilt from the scene spec and seed the episode ran on (boxes and meshes; nothing
  is simulated or rendered again);
- ``steps.jsonl``: per step the camera pose before and after, every sampled target, the chosen
  one, the observation-gain text, the executed camera path and the planned base path, the costs
  and the judge's numbers;
- ``frames/step_XXX.png`` and ``frames/depth_XXX.png`` (16-bit millimetres), or a benchmark
  episode's ``start.png`` / ``final.png``; a frame with depth is also back-projected into the world
  as coloured points (what the camera saw, in 3-D);
- a scan's ``recon/views/cloud_XXX.ply`` (the cloud after each step), else ``recon/cloud.ply`` at
  the last step, and ``recon/gt.ply`` (the target's ground-truth surface).

Timeline ``step`` (a sequence): 0 is the start view, k the view after step k; the samples, the
chosen target and the paths logged at k are those of step k (proposed from view k − 1). Poses are
OpenCV camera poses in the z-up world frame; Rerun's Pinhole default frame (RDF) is OpenCV's.
"""

from __future__ import annotations

import os
import shutil
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: entity paths of a recording (``ENTITIES[name]``), the whole layout in one place
ENTITIES: dict[str, str] = {
    "floor": "world/scene/floor",  # Mesh3D, static
    "walls": "world/scene/walls",  # Boxes3D (wireframe), static
    "objects": "world/scene/objects",  # Mesh3D, static
    "target": "world/target",  # Boxes3D: the target's AABB, static
    "target_surface": "world/target/surface",  # Points3D: a scan's ground-truth surface, static
    "goal": "world/goal",  # Transform3D + Pinhole: a benchmark / navigation episode's goal camera, static
    "camera": "world/camera",  # Transform3D per step + Pinhole
    "image": "world/camera/image",  # EncodedImage
    "depth": "world/camera/depth",  # EncodedDepthImage
    "view_points": "world/view_points",  # Points3D: the view's depth back-projected, in its colours
    "chosen": "world/chosen",  # Transform3D + Pinhole of the step's chosen target (cleared when none)
    "samples": "world/samples",  # LineStrips3D: every sampled target of the step as a small frustum
    "camera_path": "world/camera_path",  # LineStrips3D: the step's executed camera path
    "trail": "world/trail",  # LineStrips3D: the camera's path so far
    "base": "world/robot/base",  # Boxes3D: the base footprint
    "base_path": "world/robot/base_path",  # LineStrips3D: the step's planned base path
    "base_trail": "world/robot/trail",  # LineStrips3D: the base's path so far
    "recon": "world/recon",  # Points3D: the reconstruction fused so far
    "gain": "text/gain",  # TextDocument: intent and observation gain
    "step": "text/step",  # TextDocument: the choice, planner, costs, judge
    "episode": "text/episode",  # TextDocument: the episode's outcome, static
    "metrics": "metrics",  # Scalars below it: cost/step, cost/cumulative, judge/<number>
}

TIMELINE = "step"
APP_ID = "lime_sim"
#: task name in config.yaml → what the replay calls the episode
KINDS = {"scan": "scan", "evaluate": "benchmark", "navigate": "navigation"}
SAMPLE_DEPTH_M = 0.2  # size of a sample's frustum
VIEW_POINTS = 30_000  # at most this many back-projected points per view
CAMERA_PLANE_M = 0.35  # image plane distance of the camera's and the chosen target's frusta


class ViewError(ValueError):
    """Bad input to ``view``: not a run folder, an episode it does not have, a bad ``--out`` (exit 2)."""


class ViewerUnavailable(RuntimeError):
    """The Rerun SDK or viewer cannot be used here (no rerun-sdk, no display); names what was saved (exit 1)."""


@dataclass
class EpisodeRecords:
    """One episode of a run folder, as recorded."""

    run_dir: str
    episode_id: int
    n_episodes: int
    ep_dir: str
    config: Any  # EpisodeConfig
    steps: list[dict]
    result: dict | None = None  # its episodes.jsonl line (None: the episode has not finished)
    warnings: list[str] = field(default_factory=list)

    @property
    def kind(self) -> str:
        return KINDS.get(self.config.task, self.config.task)


def default_out(ep: EpisodeRecords) -> str:
    """``RUN_DIR/recording.rrd`` for a one-episode run, else ``RUN_DIR/episodes/ep_XXXXX/recording.rrd``."""
    if ep.n_episodes == 1:
        return os.path.join(ep.run_dir, "recording.rrd")
    return os.path.join(ep.ep_dir, "recording.rrd")


# ------------------------------------------------------------------------------------------- geometry
def _pose(T) -> np.ndarray | None:
    if T is None:
        return None
    T = np.asarray(T, dtype=np.float64)
    return T if T.shape == (4, 4) and np.all(np.isfinite(T)) else None


def rerun_K(K: np.ndarray, stride: float = 1.0) -> np.ndarray:
    """OpenCV intrinsics (pixel centres at integers) of an image subsampled by ``stride`` → Rerun's
    ``image_from_camera`` (pixel centres at +0.5: the image's corner is 0)."""
    Kr = np.asarray(K, dtype=np.float64).copy()
    Kr[:2] /= stride
    Kr[0, 2] += 0.5
    Kr[1, 2] += 0.5
    return Kr


def frustum_strips(T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int, depth: float) -> list[np.ndarray]:
    """Line strips of a camera frustum ``depth`` metres deep: the far rectangle and the four edges from the centre."""
    px = np.array([[-0.5, -0.5, 1], [width - 0.5, -0.5, 1], [width - 0.5, height - 0.5, 1], [-0.5, height - 0.5, 1]])
    cam = (np.linalg.inv(K) @ px.T).T * depth  # z = 1 rays scaled to z = depth
    w = cam @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
    c = T_world_cam[:3, 3]
    return [w[[0, 1, 2, 3, 0]], *[np.stack([c, w[i]]) for i in range(4)]]


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_quat()  # scalar last, as Rerun wants


def _yaw_quat(yaw: float) -> list[float]:
    return [0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2))]


# ------------------------------------------------------------------------------------------- logging
def _log_scene(rec, rr, ep: EpisodeRecords):
    """The scene's geometry (static): floor and objects as meshes, walls as wireframe boxes, the target's box."""
    from lime_sim.world.catalog import load_scene
    from lime_sim.world.scene import part_local_bounds

    cfg = ep.config
    try:
        sc = load_scene(cfg.scene, cfg.scene_seed)
    except Exception as e:  # a scene file moved since the run: replay without the scene
        ep.warnings.append(f"scene {cfg.scene!r} (seed {cfg.scene_seed}) could not be rebuilt ({type(e).__name__}: {e}); "
                           "the replay has no scene geometry")
        return None
    groups: dict[str, list] = {"floor": [], "objects": []}
    centers, halves, quats = [], [], []
    for inst in sc.instances:
        if inst.category == "ceiling":
            continue
        if inst.category == "wall":
            for p, T in inst.parts:
                loc = part_local_bounds(p)
                lo, hi = loc.min(axis=0), loc.max(axis=0)
                centers.append(T[:3, :3] @ ((lo + hi) / 2) + T[:3, 3])
                halves.append((hi - lo) / 2)
                quats.append(_quat_xyzw(T[:3, :3]))
            continue
        groups["floor" if inst.category == "floor" else "objects"].append(inst)
    for name, insts in groups.items():
        V, F, N, C, off = [], [], [], [], 0
        for inst in insts:
            m = inst.mesh()
            V.append(np.asarray(m.vertices, dtype=np.float32))
            F.append(np.asarray(m.faces, dtype=np.uint32) + off)
            N.append(np.asarray(m.vertex_normals, dtype=np.float32))
            C.append(np.tile(np.asarray(inst.rgb(), dtype=np.float32), (len(m.vertices), 1)))
            off += len(m.vertices)
        if V:
            rec.log(ENTITIES[name], rr.Mesh3D(vertex_positions=np.concatenate(V), triangle_indices=np.concatenate(F),
                                              vertex_normals=np.concatenate(N), vertex_colors=np.concatenate(C)), static=True)
    if centers:
        rec.log(ENTITIES["walls"], rr.Boxes3D(centers=centers, half_sizes=halves, quaternions=quats, colors=[90, 90, 90],
                                              radii=0.01), static=True)
    if cfg.target:
        try:
            inst = sc.by_name(cfg.target)
        except (KeyError, ValueError):
            ep.warnings.append(f"target {cfg.target!r} is not in the rebuilt scene")
        else:
            lo, hi = inst.aabb
            rec.log(ENTITIES["target"], rr.Boxes3D(centers=[(lo + hi) / 2], half_sizes=[(hi - lo) / 2], colors=[255, 140, 0],
                                                   radii=0.012, labels=[f"target: {inst.name}"]), static=True)
    return sc


def _start_base(ep: EpisodeRecords, scene) -> tuple[float, float, float] | None:
    cfg = ep.config
    if cfg.embodiment == "free_camera":
        return None
    if cfg.start is not None:
        x, y, yaw_deg = cfg.start
    elif scene is not None and 0 <= cfg.robot_index < len(scene.spec.robots):  # else the episode never started
        x, y, yaw_deg = scene.spawn(cfg.robot_index).pose
    else:
        return None
    return float(x), float(y), float(np.deg2rad(yaw_deg))


def _footprint(embodiment: str) -> tuple[float, float] | None:
    from lime_sim.embodiment.base import body_of
    from lime_sim.registry import RegistryError

    try:
        body = body_of(embodiment)
    except (RegistryError, TypeError):
        return None
    return body.footprint if body.has("base") else None


def _log_base(rec, rr, pose: tuple[float, float, float], footprint: tuple[float, float], label: str) -> None:
    L, W = footprint
    rec.log(ENTITIES["base"], rr.Boxes3D(centers=[[pose[0], pose[1], 0.25]], half_sizes=[[L / 2, W / 2, 0.25]],
                                         quaternions=[_yaw_quat(pose[2])], colors=[224, 168, 0], radii=0.01, labels=[label]))


def _frame_files(ep: EpisodeRecords) -> tuple[dict[int, str], dict[int, str]]:
    """{view index: rgb PNG} and {view index: depth PNG} of the episode (frames/, or a benchmark's start / final)."""
    rgb, depth = {}, {}
    fdir = os.path.join(ep.ep_dir, "frames")
    n = len(ep.steps)
    for k in range(n + 1):
        p = os.path.join(fdir, f"step_{k:03d}.png")
        if os.path.isfile(p):
            rgb[k] = p
        d = os.path.join(fdir, f"depth_{k:03d}.png")
        if os.path.isfile(d):
            depth[k] = d
    if not rgb:  # the benchmark's recorder: the start view and the first successful (else the last) view
        start, final = os.path.join(ep.ep_dir, "start.png"), os.path.join(ep.ep_dir, "final.png")
        if os.path.isfile(start):
            rgb[0] = start
        if os.path.isfile(final) and n:
            r = ep.result or {}
            last = int(r["success_step"]) if r.get("success") and r.get("success_step") else n
            rgb[min(last, n)] = final
    return rgb, depth


def _image_stride(path: str, width: int) -> float:
    from PIL import Image

    with Image.open(path) as im:
        w = im.size[0]
    return width / w


def _view_points(depth_png: str, rgb_png: str | None, K: np.ndarray, T: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """A recorded view's depth back-projected into the world ((N, 3)), with its pixels' colours ((N, 3) uint8)."""
    import imageio.v3 as iio

    from lime_sim.geometry.camera import backproject

    if T is None:
        return np.zeros((0, 3)), np.zeros((0, 3), np.uint8)
    d = iio.imread(depth_png).astype(np.float64) / 1000.0
    stride = max(1, int(np.ceil(np.sqrt(d.size / VIEW_POINTS))))
    pts = backproject(d, K, T, stride=stride)
    m = (d[::stride, ::stride] > 0).ravel()
    if rgb_png is not None:
        rgb = iio.imread(rgb_png)[..., :3]
        cols = rgb[::stride, ::stride].reshape(-1, 3)[m] if rgb.shape[:2] == d.shape else np.full((len(pts), 3), 200, np.uint8)
    else:
        cols = np.full((len(pts), 3), 200, np.uint8)
    return pts, cols


def _md(v) -> str:
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v).replace("|", "\\|")


def _step_markdown(st: dict) -> str:
    ci = st.get("chosen_index")
    rows = [("chosen sample", "synthesised (not one of the samples)" if ci is None and st.get("T_world_target") is not None
             else ("none: stayed" if ci is None else ci)),
            ("why", st.get("chosen_reason", "")), ("planner", st.get("planner_status", "")),
            ("attempts", len(st.get("attempts") or [])), ("moved", st.get("moved")), ("clipped", st.get("clipped")),
            ("cost", st.get("cost")), ("cumulative cost", st.get("cum_cost")), ("eligible", st.get("eligible")),
            ("camera path [m]", st.get("camera_path_m")), ("clearance [m]", st.get("clearance_m")),
            ("success", st.get("success"))]
    for k, v in sorted((st.get("judge") or {}).items()):
        if isinstance(v, bool | int | float | str) and k != "success":
            rows.append((f"judge: {k}", v))
    body = "\n".join(f"| {k} | {_md(v)} |" for k, v in rows)
    return f"### Step {st.get('step')}\n\n| | |\n|---|---|\n{body}\n"


def _episode_markdown(ep: EpisodeRecords) -> str:
    cfg, r = ep.config, ep.result or {}
    ex = cfg.labels or cfg.extras or {}  # run folders from before ``labels`` kept the bookkeeping in extras
    rows = [("run folder", ep.run_dir), ("episode", ep.episode_id), ("kind", ep.kind), ("scene", f"{cfg.scene} (seed {cfg.scene_seed})"),
            ("robot", cfg.embodiment), ("policy", cfg.policy.name), ("strategy", cfg.strategy.name),
            ("samples per step", cfg.n_samples), ("target", cfg.target or "–")]
    rows += [(k, ex[k]) for k in ("method", "example", "family", "run") if k in ex]
    if r:
        rows += [("status", r.get("status")), ("success", r.get("success")), ("success step", r.get("success_step")),
                 ("CA success", r.get("ca_success")), ("steps", r.get("steps")), ("cost", r.get("cost")),
                 ("stopped by", r.get("stopped_by"))]
        rows += [(k, v) for k, v in sorted((r.get("metrics") or {}).items()) if isinstance(v, int | float) and v is not None]
        if r.get("error"):
            rows.append(("error", (r["error"].strip().splitlines() or [""])[0]))
    else:
        rows.append(("status", "not finished (no line in episodes.jsonl)"))
    body = "\n".join(f"| {k} | {_md(v)} |" for k, v in rows)
    return f"## {ep.kind.capitalize()} episode {ep.episode_id}\n\n| | |\n|---|---|\n{body}\n"


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c == "_" else "_" for c in name)


def _log_scalars(rec, rr, st: dict) -> None:
    base = ENTITIES["metrics"]
    for key, name in (("cost", "step"), ("cum_cost", "cumulative")):
        v = st.get(key)
        if isinstance(v, int | float):
            rec.log(f"{base}/cost/{name}", rr.Scalars(float(v)))
    for k, v in (st.get("judge") or {}).items():
        if k in ("cum_cost", "view"):  # logged above / the step itself
            continue
        if isinstance(v, bool):
            v = float(v)
        if isinstance(v, float) and np.isfinite(v):  # (counts such as pixels or points would dwarf the rest)
            rec.log(f"{base}/judge/{_safe(k)}", rr.Scalars(v))


def _eye(T0: np.ndarray | None, focus: np.ndarray | None) -> dict:
    """The 3-D view's starting eye: behind and above the start camera, looking at the target (or where the
    start camera looks), far enough back to hold both."""
    if T0 is None:
        return {}
    c = T0[:3, 3]
    if focus is None:
        focus = c + 1.5 * T0[:3, 2]
    d = np.asarray(focus, dtype=np.float64) - c
    d[2] = 0.0
    if np.linalg.norm(d) < 1e-6:
        d = T0[:3, 2].copy()
        d[2] = 0.0
    d = d / max(np.linalg.norm(d), 1e-9)
    span = max(2.5, 1.2 * float(np.linalg.norm((np.asarray(focus) - c)[:2])))
    eye = c - 0.8 * span * d + np.array([0.0, 0.0, 0.9 * span])
    return {"position": eye.tolist(), "look_target": np.asarray(focus, dtype=np.float64).tolist(), "eye_up": [0.0, 0.0, 1.0]}


def _blueprint(eye: dict | None = None):
    import rerun.blueprint as rrb

    cam = ENTITIES["camera"]
    return rrb.Blueprint(
        rrb.Horizontal(
            # the depth is in 3-D already as the coloured view points: not a second, colour-mapped copy
            rrb.Spatial3DView(origin="world", name="scene", contents=["+ $origin/**", f"- /{ENTITIES['depth']}"],
                              eye_controls=rrb.EyeControls3D(**eye) if eye else None),
            rrb.Vertical(rrb.Horizontal(rrb.Spatial2DView(origin=cam, name="hand camera", contents=[f"+ /{ENTITIES['image']}"]),
                                        rrb.Spatial2DView(origin=cam, name="depth", contents=[f"+ /{ENTITIES['depth']}"])),
                         rrb.TextDocumentView(origin=ENTITIES["gain"], name="observation gain"),
                         rrb.TextDocumentView(origin=ENTITIES["step"], name="step"),
                         rrb.Horizontal(rrb.TimeSeriesView(origin=f"{ENTITIES['metrics']}/judge", name="judge"),
                                        rrb.TimeSeriesView(origin=f"{ENTITIES['metrics']}/cost", name="motion cost"))),
            column_shares=[3, 2]),
        collapse_panels=False)


class _Shown:
    """Logs per-step data and clears an entity at the steps without it (only once it has shown something:
    the latest value would otherwise stay on screen, e.g. an old frame on a moved camera)."""

    def __init__(self, rec, rr) -> None:
        self.rec, self.rr = rec, rr
        self.on: set[str] = set()

    def log(self, name: str, *archetypes) -> None:
        for a in archetypes:
            self.rec.log(ENTITIES[name], a)
        self.on.add(name)

    def clear(self, name: str) -> None:
        if name in self.on:
            self.rec.log(ENTITIES[name], self.rr.Clear(recursive=False))
            self.on.discard(name)


def log_episode(rec, ep: EpisodeRecords) -> None:
    """Log ``ep`` into the recording stream ``rec`` (see the module docstring for what goes where)."""
    import rerun as rr

    from lime_sim.geometry.camera import Intrinsics

    cfg = ep.config
    cam = cfg.camera
    K = Intrinsics.from_focal(cam.width, cam.height, cam.f).K
    scene, focus = _log_static(rec, rr, ep, K)
    rgb_files, depth_files = _frame_files(ep)
    stride = _image_stride(next(iter(rgb_files.values())), cam.width) if rgb_files else 1.0
    rec.log(ENTITIES["camera"], rr.Pinhole(image_from_camera=rerun_K(K, stride), resolution=[cam.width / stride, cam.height / stride],
                                           image_plane_distance=CAMERA_PLANE_M, color=[30, 110, 230]), static=True)
    footprint = _footprint(cfg.embodiment)
    base = _start_base(ep, scene)
    views = os.path.join(ep.ep_dir, "recon", "views")
    final_cloud = os.path.join(ep.ep_dir, "recon", "cloud.ply")
    has_views = os.path.isdir(views) and any(f.startswith("cloud_") for f in os.listdir(views))
    T0 = _pose(ep.steps[0]["T_world_cam_before"]) if ep.steps else None
    rec.send_blueprint(_blueprint(_eye(T0, focus)))
    if not ep.steps:
        ep.warnings.append(f"episode {ep.episode_id} recorded no steps: the recording holds the scene only")
        return
    trail = [T0[:3, 3]] if T0 is not None else []
    base_trail = [np.array([base[0], base[1], 0.02])] if base is not None else []
    show = _Shown(rec, rr)
    for k in range(len(ep.steps) + 1):
        rec.set_time(TIMELINE, sequence=k)
        st = ep.steps[k - 1] if k else None
        T = T0 if st is None else _pose(st.get("T_world_cam"))
        _log_view(show, rr, k, T, rgb_files, depth_files, stride, K)
        if st is None:
            _log_texts(rec, rr, 0, None, ep.steps[0].get("intent", ""))
            if base is not None and footprint is not None:
                _log_base(rec, rr, base, footprint, cfg.embodiment)
            continue
        _log_texts(rec, rr, k, st, "")
        _log_targets(show, rr, st, K, cam.width, cam.height)
        _log_camera_path(show, rr, st, T, trail)
        _log_base_path(show, rr, st, footprint, cfg.embodiment, base_trail)
        cloud = os.path.join(views, f"cloud_{k:03d}.ply")
        if not os.path.isfile(cloud):
            cloud = final_cloud if (k == len(ep.steps) and not has_views and os.path.isfile(final_cloud)) else ""
        if cloud:
            from lime_sim.recon.export import read_point_cloud

            pts, cols = read_point_cloud(cloud)
            rec.log(ENTITIES["recon"], rr.Points3D(pts, colors=cols if len(cols) == len(pts) else [200, 200, 200],
                                                   radii=0.003))
        _log_scalars(rec, rr, st)


def _log_static(rec, rr, ep: EpisodeRecords, K: np.ndarray) -> tuple[Any, np.ndarray | None]:
    """The static part: the world frame, the episode's card, the scene, the target's surface, the goal's camera;
    returns the scene (None when it cannot be rebuilt) and the target's centre (None without one)."""
    cfg = ep.config
    cam = cfg.camera
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(ENTITIES["episode"], rr.TextDocument(_episode_markdown(ep), media_type=rr.MediaType.MARKDOWN), static=True)
    scene = _log_scene(rec, rr, ep)
    focus = None
    if scene is not None and cfg.target:
        try:
            focus = np.asarray(scene.by_name(cfg.target).center, dtype=np.float64)
        except (KeyError, ValueError):
            pass
    gt = os.path.join(ep.ep_dir, "recon", "gt.ply")
    if os.path.isfile(gt):
        from lime_sim.recon.export import read_point_cloud

        pts, _ = read_point_cloud(gt)
        rec.log(ENTITIES["target_surface"], rr.Points3D(pts, colors=[255, 140, 0], radii=0.002), static=True)
    T_goal = _pose(((cfg.extras or {}).get("target") or {}).get("T_world_goal"))
    if T_goal is not None:
        rec.log(ENTITIES["goal"], rr.Transform3D(translation=T_goal[:3, 3], mat3x3=T_goal[:3, :3]), static=True)
        rec.log(ENTITIES["goal"], rr.Pinhole(image_from_camera=rerun_K(K), resolution=[cam.width, cam.height],
                                             image_plane_distance=CAMERA_PLANE_M, color=[40, 180, 60]), static=True)
    return scene, focus


def _log_view(show: _Shown, rr, k: int, T: np.ndarray | None, rgb_files: dict, depth_files: dict,
              stride: float, K: np.ndarray) -> None:
    """View ``k``: the camera's pose, its frame, its depth and the depth's coloured points in the world."""
    if T is not None:
        show.rec.log(ENTITIES["camera"], rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
    if k in rgb_files:
        show.log("image", rr.EncodedImage(path=rgb_files[k], media_type="image/png"))
    else:  # no frame of this view: do not leave an older one on the moved camera
        show.clear("image")
    if k in depth_files and stride == 1.0:
        with open(depth_files[k], "rb") as f:
            show.log("depth", rr.EncodedDepthImage(blob=f.read(), media_type="image/png", meter=1000.0))
        pts, cols = _view_points(depth_files[k], rgb_files.get(k), K, T)
        if len(pts):
            show.log("view_points", rr.Points3D(pts, colors=cols, radii=0.006))
        else:
            show.clear("view_points")
    else:
        show.clear("depth")
        show.clear("view_points")


def _log_texts(rec, rr, k: int, st: dict | None, intent0: str) -> None:
    """The observation-gain and step panels: the start view's (``st`` None, with the first intent) or step ``k``'s."""
    if st is None:
        rec.log(ENTITIES["gain"], rr.TextDocument(f"### Start view\n\n**Intent:** {intent0}\n",
                                                  media_type=rr.MediaType.MARKDOWN))
        rec.log(ENTITIES["step"], rr.TextDocument("### Start view\n", media_type=rr.MediaType.MARKDOWN))
        return
    gain = st.get("gain_text")
    rec.log(ENTITIES["gain"], rr.TextDocument(
        f"### Step {k}\n\n**Intent:** {st.get('intent', '')}\n\n**Observation gain:** "
        + (gain if gain else "_(none: this policy describes no gain)_") + "\n", media_type=rr.MediaType.MARKDOWN))
    rec.log(ENTITIES["step"], rr.TextDocument(_step_markdown(st), media_type=rr.MediaType.MARKDOWN))


def _log_targets(show: _Shown, rr, st: dict, K: np.ndarray, width: int, height: int) -> None:
    """The step's sampled targets (frustums) and the chosen one (a camera)."""
    samples = [P for P in (_pose(S) for S in (st.get("T_world_samples") or [])) if P is not None]
    strips = [s for P in samples for s in frustum_strips(P, K, width, height, SAMPLE_DEPTH_M)]
    if strips:
        show.log("samples", rr.LineStrips3D(strips, colors=[120, 180, 230], radii=0.003))
    else:
        show.clear("samples")
    Tt = _pose(st.get("T_world_target"))
    if Tt is not None:
        show.log("chosen", rr.Transform3D(translation=Tt[:3, 3], mat3x3=Tt[:3, :3]),
                 rr.Pinhole(image_from_camera=rerun_K(K), resolution=[width, height],
                            image_plane_distance=CAMERA_PLANE_M * 0.7, color=[220, 40, 40]))
    else:
        show.clear("chosen")


def _log_camera_path(show: _Shown, rr, st: dict, T: np.ndarray | None, trail: list) -> None:
    """The step's executed camera path and the camera's trail so far (``trail`` grows in place)."""
    path = np.asarray(st.get("camera_path") or [], dtype=np.float64).reshape(-1, 3)
    if len(path) < 2 and T is not None and trail:  # older records (no path) or a teleport: the straight move
        path = np.stack([trail[-1], T[:3, 3]]) if st.get("moved") else np.zeros((0, 3))
    if len(path) >= 2:
        show.log("camera_path", rr.LineStrips3D([path], colors=[220, 40, 40], radii=0.006))
        trail.extend(path[1:])
    else:
        show.clear("camera_path")
    if T is not None and (not trail or np.linalg.norm(trail[-1] - T[:3, 3]) > 1e-6):
        trail.append(T[:3, 3])
    if len(trail) >= 2:
        show.rec.log(ENTITIES["trail"], rr.LineStrips3D([np.array(trail)], colors=[20, 20, 20], radii=0.004))


def _log_base_path(show: _Shown, rr, st: dict, footprint, embodiment, base_trail: list) -> None:
    """The step's planned base path, the base's footprint where it ended and its trail so far (grows in place)."""
    rec = show.rec
    bp = np.asarray(st.get("base_path") or [], dtype=np.float64).reshape(-1, 3)
    if len(bp) >= 2:
        xyz = np.column_stack([bp[:, 0], bp[:, 1], np.full(len(bp), 0.02)])
        show.log("base_path", rr.LineStrips3D([xyz], colors=[240, 120, 0], radii=0.02))
        base_trail.extend(xyz[1:])
    else:
        show.clear("base_path")
    bxy = st.get("base_xy_yaw")
    if bxy is not None and footprint is not None:
        _log_base(rec, rr, tuple(bxy), footprint, embodiment)
        if base_trail and np.linalg.norm(base_trail[-1][:2] - np.asarray(bxy[:2])) > 1e-6:
            base_trail.append(np.array([bxy[0], bxy[1], 0.02]))
    if len(base_trail) >= 2:
        rec.log(ENTITIES["base_trail"], rr.LineStrips3D([np.array(base_trail)], colors=[224, 168, 0], radii=0.015))


# ------------------------------------------------------------------------------------------- the command
def viewer_executable() -> str | None:
    try:
        import rerun_cli

        exe = os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")
        if os.path.isfile(exe) and os.access(exe, os.X_OK):
            return exe
    except ImportError:
        pass
    return shutil.which("rerun")


def viewer_problem() -> str | None:
    """Why the Rerun viewer cannot open a window here (None: it should)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    if viewer_executable() is None:
        return "the Rerun viewer executable was not found (install rerun-sdk: pip install -e '.[viewer]')"
    return None
