"""Replaying a run folder's episode (``lime-sim view``): read its records back, then write them as a Rerun
recording (``.rrd``) with :func:`lime_sim.viz.rerun_view.log_episode`; what is replayed is described there.

Reading needs the run's own config (:mod:`lime_sim.tasks.runs`), so it lives with the tasks; the drawing below
them, in :mod:`lime_sim.viz`.
"""

from __future__ import annotations

import json
import os

from lime_sim.tasks.runs import RunConfigError, load_run_config, read_episodes
from lime_sim.viz.rerun_view import (
    APP_ID,
    EpisodeRecords,
    ViewError,
    ViewerUnavailable,
    default_out,
    log_episode,
    viewer_executable,
    viewer_problem,
)


def _read_steps(path: str) -> list[dict]:
    """Step records of ``steps.jsonl``; a torn (unparseable) last line is dropped."""
    out: list[dict] = []
    with open(path) as f:
        lines = [ln for ln in f.read().splitlines() if ln.strip()]
    for i, ln in enumerate(lines):
        try:
            d = json.loads(ln)
        except json.JSONDecodeError:
            if i == len(lines) - 1:
                break
            raise ViewError(f"{path}: line {i + 1} is not JSON; the step records are corrupt") from None
        if not isinstance(d, dict) or "T_world_cam" not in d:
            raise ViewError(f"{path}: line {i + 1} is not a step record")
        out.append(d)
    return out


def load_episode(run_dir: str, episode: int = 0) -> EpisodeRecords:
    """Episode ``episode`` of the run folder ``run_dir``; :class:`ViewError` naming the path or episode when
    the folder is not a run folder or has no such episode."""
    if not os.path.isdir(run_dir):
        raise ViewError(f"{run_dir}: no such folder" if not os.path.exists(run_dir) else f"{run_dir} is a file, not a run folder")
    if os.path.exists(os.path.join(run_dir, "navigation_table.yaml")):
        subs = sorted(d for d in os.listdir(run_dir) if os.path.isfile(os.path.join(run_dir, d, "config.yaml")))
        raise ViewError(f"{run_dir} is a navigation table (one run folder per policy): view one of its run folders"
                        + (f", e.g. {os.path.join(run_dir, subs[0])} (all: {', '.join(subs)})" if subs else ""))
    if not os.path.exists(os.path.join(run_dir, "config.yaml")):
        raise ViewError(f"{run_dir} is not a run folder (it has no config.yaml)")
    if os.path.exists(os.path.join(run_dir, "team.json")):
        raise ViewError(f"{run_dir} is a multi-robot team folder; view replays single-robot run folders only")
    try:
        rc = load_run_config(run_dir)
    except RunConfigError as e:
        raise ViewError(str(e)) from None
    n = len(rc.overrides) if rc.overrides else rc.episodes
    if isinstance(episode, bool) or not isinstance(episode, int) or not 0 <= episode < n:
        raise ViewError(f"episode {episode} is out of range: {run_dir} has {n} episode{'s' if n != 1 else ''} "
                        f"({'0' if n == 1 else f'0–{n - 1}'})")
    ep_dir = os.path.join(run_dir, "episodes", f"ep_{episode:05d}")
    steps_path = os.path.join(ep_dir, "steps.jsonl")
    if not os.path.isfile(steps_path):
        raise ViewError(f"episode {episode} of {run_dir} has no step records ({steps_path} is missing): it has not run "
                        "yet, or its recorders did not include 'steps'")
    if rc.overrides and not rc.vary_scene_seed:  # build only this episode's config (a full benchmark has thousands)
        one = rc.model_copy(update={"overrides": [rc.overrides[episode]]})
        cfg = one.episode_configs(None)[0].model_copy(update={"episode_id": episode, "out_dir": ep_dir})
    else:
        cfg = rc.episode_configs(run_dir)[episode]
    steps = _read_steps(steps_path)
    result = next((r for r in read_episodes(os.path.join(run_dir, "episodes.jsonl")) if r.get("episode_id") == episode), None)
    return EpisodeRecords(run_dir, episode, n, ep_dir, cfg, steps, result)



def write_recording(run_dir: str, episode: int = 0, out: str | None = None, spawn: bool = False) -> dict:
    """Write episode ``episode`` of ``run_dir`` as a Rerun recording; with ``spawn`` also stream it to a viewer.

    Returns ``{"out", "episode", "kind", "steps", "warnings"}``. Bad input raises :class:`ViewError`; no
    rerun-sdk, or ``spawn`` where no viewer can open, raises :class:`ViewerUnavailable` (after the file is
    written, in the second case).
    """
    ep = load_episode(run_dir, episode)
    out = out or default_out(ep)
    if not out.endswith(".rrd"):
        raise ViewError(f"--out {out}: a recording is a .rrd file")
    if os.path.isdir(out):
        raise ViewError(f"--out {out} is a folder; give a .rrd file")
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(parent):
        raise ViewError(f"--out {out}: folder {parent} does not exist")
    try:
        import rerun as rr
    except ImportError:
        raise ViewerUnavailable("lime-sim view needs rerun-sdk: pip install -e '.[viewer]'") from None
    problem = viewer_problem() if spawn else None
    rec_id = f"{os.path.basename(os.path.normpath(run_dir))}-ep{episode:05d}"
    rec = rr.RecordingStream(APP_ID, recording_id=rec_id)
    if spawn and problem is None:
        port = 9876
        rr.spawn(port=port, connect=False, executable_path=viewer_executable(), recording=rec)
        rr.set_sinks(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"), rr.FileSink(out), recording=rec)
    else:
        rec.save(out)
    strict = rr.strict_mode()
    rr.set_strict_mode(True)  # a wrong argument is a bug here: raise, do not warn into a half-empty recording
    try:
        log_episode(rec, ep)
    finally:
        rr.set_strict_mode(strict)
        rec.flush()
        rec.disconnect()
    summary = {"out": out, "episode": episode, "kind": ep.kind, "steps": len(ep.steps), "warnings": ep.warnings}
    if problem is not None:
        raise ViewerUnavailable(f"cannot open the Rerun viewer: {problem}. The recording is saved: {out} "
                                f"(open it with `rerun {out}` where there is a display)")
    return summary


__all__ = ["ViewError", "ViewerUnavailable", "load_episode", "write_recording"]
