"""The on-disk dataset: a folder of tar shards that streams, plus a balanced index.

Layout of a dataset folder ``DIR``::

    DIR/dataset.json        format "lime_sim.dataset/1", the resolved mining config, split, seeds
    DIR/shards/shard-00000.tar
        frames/<frame key>.jpg   RGB frames (JPEG), only those some pair uses; key "s<seed>/<trajectory>/<i>"
        pairs.jsonl              one JSON record per pair (last member of the tar)
    DIR/shards/shard-00000.json  summary of the finished shard (seeds, pairs, seconds); its presence
                                 marks the shard as done, so an interrupted ``lime-sim mine`` resumes
    DIR/index.json          the balanced training set: [[pair id, intent kind], ...] + quotas
    DIR/stats.json, DIR/plots/*.png   distributions before and after balancing

A pair record (``pairs.jsonl``)::

    {"id", "scene_seed", "split", "source" (room_tour|interaction|external), "activity", "trajectory",
     "start", "goal" (frame keys), "T_world_start", "T_world_goal", "T_start_goal" (4×4, OpenCV),
     "intrinsics" {width, height, fx, fy, cx, cy}, "pose_summary", "translation_m", "rotation_deg",
     "motion_type", "labeller", "label" (the paper's schema, lime_sim.data.schema.PairLabel),
     "heldout_intentions" [{text, kind, anchor}], "targets" {anchor: object category}}

Shards are written to a temporary name and renamed when complete; readers stream them in order.
"""

from __future__ import annotations

import io
import json
import os
import tarfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

FORMAT = "lime_sim.dataset/1"


def encode_jpeg(rgb: np.ndarray, quality: int = 90) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(rgb, dtype=np.uint8)).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def decode_jpeg(data: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def shard_path(root: str | Path, k: int) -> Path:
    return Path(root) / "shards" / f"shard-{k:05d}.tar"


def shard_done(root: str | Path, k: int) -> bool:
    return shard_path(root, k).with_suffix(".json").is_file() and shard_path(root, k).is_file()


def write_shard(root: str | Path, k: int, frames: dict[str, bytes], records: list[dict], summary: dict) -> Path:
    """Write one shard atomically (tar, then its summary JSON)."""
    p = shard_path(root, k)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(".tar.tmp")
    with tarfile.open(tmp, "w") as tf:
        for key, data in frames.items():
            _add(tf, f"frames/{key}.jpg", data)
        _add(tf, "pairs.jsonl", "".join(json.dumps(r) + "\n" for r in records).encode())
    os.replace(tmp, p)
    p.with_suffix(".json").write_text(json.dumps({**summary, "pairs": len(records), "frames": len(frames)}))
    return p


def _add(tf: tarfile.TarFile, name: str, data: bytes) -> None:
    info = tarfile.TarInfo(name)
    info.size = len(data)
    info.mtime = int(time.time())
    tf.addfile(info, io.BytesIO(data))


def read_shard(path: str | Path) -> tuple[dict[str, bytes], list[dict]]:
    frames: dict[str, bytes] = {}
    records: list[dict] = []
    with tarfile.open(path, "r") as tf:
        for m in tf:
            f = tf.extractfile(m)
            if f is None:
                continue
            if m.name == "pairs.jsonl":
                records = [json.loads(line) for line in f.read().decode().splitlines() if line.strip()]
            elif m.name.startswith("frames/"):
                frames[m.name[len("frames/") : -len(".jpg")]] = f.read()
    return frames, records


class LimeDataset:
    """Read access to a dataset folder: stream shards, or load records (and JPEG bytes) into memory."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        meta = self.root / "dataset.json"
        if not meta.is_file():
            raise FileNotFoundError(f"{self.root} is not a lime_sim dataset (no dataset.json); mine one with `lime-sim mine`")
        self.meta = json.loads(meta.read_text())
        if self.meta.get("format") != FORMAT:
            raise ValueError(f"{meta}: format {self.meta.get('format')!r}, expected {FORMAT!r}")

    def shards(self) -> list[Path]:
        return sorted(p for p in (self.root / "shards").glob("shard-*.tar") if p.with_suffix(".json").is_file())

    def iter_shards(self) -> Iterator[tuple[dict[str, bytes], list[dict]]]:
        for p in self.shards():
            yield read_shard(p)

    def iter_records(self) -> Iterator[dict]:
        for _, recs in self.iter_shards():
            yield from recs

    def load(self) -> tuple[list[dict], dict[str, bytes]]:
        """All records and all frames' JPEG bytes (a few kB each)."""
        records: list[dict] = []
        frames: dict[str, bytes] = {}
        for fr, recs in self.iter_shards():
            frames.update(fr)
            records.extend(recs)
        return records, frames

    def index(self) -> dict | None:
        p = self.root / "index.json"
        return json.loads(p.read_text()) if p.is_file() else None

    def record(self, i: int) -> tuple[dict, np.ndarray, np.ndarray]:
        """The i-th record (in stream order) with its decoded start and goal frames."""
        n = 0
        for fr, recs in self.iter_shards():
            if i < n + len(recs):
                r = recs[i - n]
                return r, decode_jpeg(fr[r["start"]]), decode_jpeg(fr[r["goal"]])
            n += len(recs)
        raise IndexError(f"dataset {self.root} has {n} pairs; index {i} is out of range")
