"""Finding scenes by name: generator presets, scene files in ``scenes/``, or a path to a YAML file."""

from __future__ import annotations

import glob
import os

from lime_sim.registry import did_you_mean
from lime_sim.world.generator import PRESETS, generate_apartment
from lime_sim.world.scene import Scene, build_scene
from lime_sim.world.spec import SceneError, SceneSpec, load_scene_file

#: the scenes that ship inside the package (``lime_sim/assets/scenes``; the repository's ``scenes`` links there)
PACKAGE_SCENES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets", "scenes")


def scene_dirs() -> list[str]:
    dirs = []
    if os.environ.get("LIME_SIM_SCENES"):
        dirs.append(os.environ["LIME_SIM_SCENES"])
    dirs += [PACKAGE_SCENES, os.path.join(os.getcwd(), "scenes")]
    out = []
    for d in dirs:
        if os.path.isdir(d) and os.path.realpath(d) not in out:
            out.append(os.path.realpath(d))
    return out


def scene_files() -> dict[str, str]:
    """Scene files by stem (first directory wins)."""
    found: dict[str, str] = {}
    for d in scene_dirs():
        for f in sorted(glob.glob(os.path.join(d, "*.yaml"))):
            found.setdefault(os.path.splitext(os.path.basename(f))[0], f)
    return found


def list_scenes() -> list[tuple[str, str, str]]:
    """(name, kind, description) for every preset and scene file."""
    rows = [(p.name, "preset", p.description + " (use --seed)") for p in PRESETS.values()]
    for name, path in scene_files().items():
        rows.append((name, "file", os.path.relpath(path)))
    return rows


def resolve_spec(name: str, seed: int = 0) -> SceneSpec:
    """A preset name (generated with ``seed``), a scene-file stem, or a path to a YAML file."""
    if name in PRESETS:
        return generate_apartment(seed, name)
    if name.endswith((".yaml", ".yml")) or os.sep in name:
        return load_scene_file(name)
    files = scene_files()
    if name in files:
        return load_scene_file(files[name])

    known = list(PRESETS) + list(files)
    hint = did_you_mean(name, known, cutoff=0.6)
    raise SceneError(f"unknown scene {name!r}{hint} (presets and files: {', '.join(known)})")


def load_scene(name: str, seed: int = 0) -> Scene:
    """Resolve and build a scene."""
    spec = resolve_spec(name, seed)
    return build_scene(spec, source=name)
