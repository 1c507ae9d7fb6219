"""Recorders: what an episode writes to its folder (step records, frames, the GIF, the top-down map).

A recorder has ``reset(ctx)``, ``on_step(ctx, step, obs, path_frames)`` and ``finish(ctx, result)``,
the last returning ``{artefact name: path relative to the episode folder}``. Recorders never
change the episode; with no ``out_dir`` they are not built.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from lime_sim.embodiment.base import body_of
from lime_sim.registry import Registry

if TYPE_CHECKING:
    from lime_sim.observation import Observation
    from lime_sim.tasks.components import EpisodeContext
    from lime_sim.tasks.records import EpisodeResult, StepRecord


class Recorder(Protocol):
    """What the episode loop calls on a recorder (built only when the episode has an ``out_dir``)."""

    def reset(self, ctx: EpisodeContext) -> None: ...
    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None: ...
    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]: ...


RECORDERS: Registry[type[Recorder]] = Registry("recorder")


def out_dir_of(ctx: EpisodeContext) -> str:
    """The episode folder a recorder writes into (ValueError when the episode has none)."""
    if ctx.out_dir is None:
        raise ValueError("a recorder needs the episode's out_dir")
    return ctx.out_dir


def _json_default(o: object) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dumps(obj: object) -> str:
    return json.dumps(obj, sort_keys=True, default=_json_default, allow_nan=False)


#: recorder fields that name a file inside the episode folder
PATH_FIELDS = ("filename", "file")


def path_problem(name: object) -> str | None:
    """Why ``name`` is not a plain relative path inside the episode folder (None when it is one)."""
    if not isinstance(name, str) or not name.strip():
        return f"a file name inside the episode folder, got {name!r}"
    if "\0" in name or os.path.isabs(name) or name.startswith("~"):
        return f"{name!r} must be a relative file name inside the episode folder (no absolute path)"
    if os.path.normpath(name) == "." or ".." in name.replace("\\", "/").split("/"):
        return f"{name!r} must stay inside the episode folder (no '..')"
    return None


def recorder_path_problem(recorder: object) -> str | None:
    """The first file-name field of a built recorder that would leave the episode folder, as ``field: why``."""
    for f in PATH_FIELDS:
        value = getattr(recorder, f, None)
        if value is not None:
            problem = path_problem(value)
            if problem:
                return f"{f}: {problem}"
    return None


def episode_file(out_dir: str, name: str) -> str:
    """``out_dir/name``, refusing a name that would leave the episode folder (absolute, ``..`` or a link out)."""
    problem = path_problem(name)
    if problem:
        raise ValueError(f"recorder file: {problem}")
    path = os.path.join(out_dir, name)
    root = os.path.realpath(out_dir)
    if os.path.commonpath([root, os.path.realpath(path)]) != root:
        raise ValueError(f"recorder file: {name!r} leads outside the episode folder {out_dir}")
    return path


@RECORDERS.register("steps")
@dataclass
class StepsRecorder:
    """``steps.jsonl``: every step record (all samples, choice and why, costs, planner status, times)."""

    filename: str = "steps.jsonl"

    def reset(self, ctx: EpisodeContext) -> None:
        self.path = episode_file(out_dir_of(ctx), self.filename)
        open(self.path, "w").close()  # truncates: only ever a file inside the episode folder

    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None:
        with open(self.path, "a") as f:
            f.write(dumps(step.to_dict()) + "\n")

    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]:
        return {"steps": self.filename}


@RECORDERS.register("frames")
@dataclass
class FramesRecorder:
    """``frames/step_XXX.png``: the full-resolution hand-camera frame after every step (and the start).

    ``depth``: also ``frames/depth_XXX.png``, the depth as 16-bit millimetres (0: no return), for
    ``lime-sim view``.
    """

    depth: bool = False

    def reset(self, ctx: EpisodeContext) -> None:
        os.makedirs(os.path.join(out_dir_of(ctx), "frames"), exist_ok=True)

    def write(self, ctx: EpisodeContext, k: int, rgb: np.ndarray, depth: np.ndarray | None = None) -> None:
        from PIL import Image

        # zlib level 1: lossless like the default, ~3× faster to write at 640×360, files ~1.5× larger
        Image.fromarray(np.ascontiguousarray(rgb)).save(os.path.join(out_dir_of(ctx), "frames", f"step_{k:03d}.png"),
                                                        compress_level=1)
        if self.depth and depth is not None:
            Image.fromarray(depth_mm(depth)).save(os.path.join(out_dir_of(ctx), "frames", f"depth_{k:03d}.png"),
                                                  compress_level=1)

    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None:
        if step.step == 1 and ctx.start_rgb is not None:
            self.write(ctx, 0, ctx.start_rgb, ctx.start_depth)
        self.write(ctx, step.step, obs.rgb, obs.depth)

    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]:
        return {"frames": "frames"}


def depth_mm(depth: np.ndarray) -> np.ndarray:
    """(H, W) float metres → uint16 millimetres; no return, non-finite or beyond 65.5 m → 0."""
    d = np.nan_to_num(np.asarray(depth, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    mm = np.round(d * 1000.0)
    return np.where((mm > 0) & (mm <= 65535), mm, 0).astype(np.uint16)


def _resize(rgb: np.ndarray, width: int) -> np.ndarray:
    from PIL import Image

    h, w = rgb.shape[:2]
    if w == width:
        return rgb
    return np.asarray(Image.fromarray(rgb).resize((width, max(1, round(h * width / w))), Image.Resampling.BILINEAR))


@RECORDERS.register("gif")
@dataclass
class GifRecorder:
    """``camera.gif``: the hand-camera view along the whole trajectory (frames rendered along paths)."""

    filename: str = "camera.gif"
    fps: float = 8.0
    frames: list = field(default_factory=list)

    def reset(self, ctx: EpisodeContext) -> None:
        episode_file(out_dir_of(ctx), self.filename)  # refused before the episode, not after it
        self.frames = []
        self.width = ctx.config.camera.preview_width
        if ctx.start_rgb is not None:
            self.frames.append(_resize(ctx.start_rgb, self.width))

    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None:
        self.frames += [_resize(f, self.width) for f in path_frames]
        self.frames += [_resize(obs.rgb, self.width)] * 3  # linger on each step's view

    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]:
        import imageio.v2 as imageio

        if not self.frames:
            return {}
        imageio.mimsave(episode_file(out_dir_of(ctx), self.filename), self.frames, duration=1.0 / self.fps, loop=0)
        return {"gif": self.filename}


@RECORDERS.register("topdown")
@dataclass
class TopdownRecorder:
    """``topdown.png``: scene map with the base path, footprints per step, every sampled target as a
    frustum (light) and the chosen one highlighted, and the camera path."""

    filename: str = "topdown.png"
    max_width_in: float = 12.0

    def reset(self, ctx: EpisodeContext) -> None:
        episode_file(out_dir_of(ctx), self.filename)  # refused before the episode, not after it
        self.steps: list = []

    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None:
        self.steps.append(step)

    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from lime_sim.world.topdown import draw_frustum, draw_robot, draw_scene, pose3

        sc = ctx.scene
        lo, hi = sc.bounds
        w, h = hi[0] - lo[0], hi[1] - lo[1]
        fig, ax = plt.subplots(figsize=(min(self.max_width_in, 2.0 + w * 1.1), min(11, 1.5 + h * 1.1)), dpi=110)
        draw_scene(ax, sc, label_small=False)
        intr = ctx.robot.intrinsics
        L, W = ctx.robot.footprint if body_of(ctx.robot).has("base") else (0.0, 0.0)
        cmap = plt.get_cmap("viridis")
        n = max(1, len(self.steps))
        if ctx.start_base is not None and L > 0:
            draw_robot(ax, *pose3(ctx.start_base), L, W, color="#bbbbbb", alpha=0.6)
        cams = [ctx.visited[0][:3, 3]] if ctx.visited else []
        for k, st in enumerate(self.steps):
            col = cmap(k / n)
            for j, T in enumerate(st.T_world_samples):
                if j != st.chosen_index:
                    draw_frustum(ax, T, intr, color="#9ecae1", depth=0.35, lw=0.5, alpha=0.25)
            if st.T_world_target is not None:
                draw_frustum(ax, st.T_world_target, intr, color="#d62728", depth=0.5, lw=1.4, alpha=0.5)
            bp = np.asarray(st.base_path)
            if len(bp) > 1:
                ax.plot(bp[:, 0], bp[:, 1], "-", color=col, lw=2.0, zorder=9)
            if st.base_xy_yaw is not None and L > 0 and st.moved:
                draw_robot(ax, *pose3(st.base_xy_yaw), L, W, color=col, alpha=0.45)
            cams.append(st.T_world_cam[:3, 3])
        if cams:
            c = np.array(cams)
            ax.plot(c[:, 0], c[:, 1], "--", color="k", lw=0.8, zorder=10)
            for k, p in enumerate(c):
                ax.text(p[0], p[1], str(k), fontsize=6, color="k", zorder=11)
        ax.set_title(f"{ctx.config.task} · episode {ctx.config.episode_id} · {ctx.config.policy.name}/"
                     f"{ctx.config.strategy.name} · {'success' if result.success else 'no success'}", fontsize=9)
        fig.tight_layout()
        fig.savefig(episode_file(out_dir_of(ctx), self.filename))
        plt.close(fig)
        return {"topdown": self.filename}


@RECORDERS.register("rerun")
@dataclass
class RerunRecorder:
    """``live.rrd``: a Rerun recording written *while* the episode runs (``--rerun`` on run commands). Per step,
    on the ``step`` timeline: the camera pose and its frame (``world/camera``), every sampled and the chosen
    camera pose (``world/samples``, ``world/chosen``), the executed camera path and the gain text.

    ``spawn``: stream to a Rerun viewer this recorder starts instead of the file (needs a display).
    ``lime-sim view RUN_DIR`` later writes the fuller recording (scene, reconstruction) from the records.
    """

    spawn: bool = False
    file: str = "live.rrd"

    def reset(self, ctx: EpisodeContext) -> None:
        try:
            import rerun as rr
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("the rerun recorder needs the [viewer] extra: pip install 'lime_sim[viewer]'") from e
        self._rr = rr
        cfg = ctx.config
        self._rec = rr.RecordingStream(application_id="lime_sim", recording_id=f"live-ep{cfg.episode_id:05d}")
        if self.spawn:
            self._rec.spawn()
        else:
            self._rec.save(episode_file(out_dir_of(ctx), self.file))
        self._rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._pinhole_logged = False

    def _camera(self, rr: Any, obs: Observation) -> None:
        if not self._pinhole_logged:
            intr = obs.intrinsics
            self._rec.log("world/camera", rr.Pinhole(image_from_camera=intr.K, resolution=[intr.width, intr.height],
                                                     camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.3),
                          static=True)
            self._pinhole_logged = True

    def on_step(self, ctx: EpisodeContext, step: StepRecord, obs: Observation, path_frames: list[np.ndarray]) -> None:
        rr, rec = self._rr, self._rec
        self._camera(rr, obs)
        if step.step == 1:
            rec.set_time("step", sequence=0)
            T0 = np.asarray(step.T_world_cam_before)
            rec.log("world/camera", rr.Transform3D(translation=T0[:3, 3], mat3x3=T0[:3, :3]))
            if ctx.start_rgb is not None:
                rec.log("world/camera/image", rr.Image(ctx.start_rgb))
        rec.set_time("step", sequence=step.step)
        T = np.asarray(step.T_world_cam)
        rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        rec.log("world/camera/image", rr.Image(obs.rgb))
        S = np.asarray(step.T_world_samples)
        if len(S):
            rec.log("world/samples", rr.Arrows3D(origins=S[:, :3, 3], vectors=0.25 * S[:, :3, 2], colors=[90, 160, 255]))
        if step.T_world_target is not None:
            G = np.asarray(step.T_world_target)
            rec.log("world/chosen", rr.Arrows3D(origins=G[None, :3, 3], vectors=0.35 * G[None, :3, 2], colors=[230, 40, 40]))
        path = np.asarray(step.camera_path)
        if len(path) > 1:
            rec.log("world/camera_path", rr.LineStrips3D([path], colors=[20, 20, 20]))
        rec.log("gain", rr.TextDocument(f"**Intent:** {step.intent}\n\n**Observation gain:** {step.gain_text or '—'}",
                                        media_type=rr.MediaType.MARKDOWN))

    def finish(self, ctx: EpisodeContext, result: EpisodeResult) -> dict[str, str]:
        self._rec.flush()
        self._rec.disconnect()
        return {} if self.spawn else {"rerun": self.file}
