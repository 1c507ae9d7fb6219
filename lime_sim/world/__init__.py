"""The indoor world: scene specs and files, the apartment generator, built scenes and backends."""

from lime_sim.world.backend import BACKENDS, Backend, Contact, Frame, make_backend
from lime_sim.world.catalog import list_scenes, load_scene, resolve_spec
from lime_sim.world.generator import PRESETS, generate_apartment
from lime_sim.world.scene import Instance, Scene, build_scene
from lime_sim.world.spec import SceneError, SceneSpec, load_scene_file, parse_scene

__all__ = [
    "BACKENDS", "PRESETS", "Backend", "Contact", "Frame", "Instance", "Scene", "SceneError", "SceneSpec",
    "build_scene", "generate_apartment", "list_scenes", "load_scene", "load_scene_file", "make_backend",
    "parse_scene", "resolve_spec",
]
