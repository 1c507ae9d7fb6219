"""The ``Backend`` protocol: what the rest of lime_sim may ask of a simulator.

No simulator types cross this interface: poses are 4×4 numpy matrices, images numpy arrays,
objects are referred to by instance id (see :mod:`lime_sim.world.scene`) and robot links by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from lime_sim.geometry.camera import Intrinsics
from lime_sim.registry import Registry, RegistryError, did_you_mean
from lime_sim.world.scene import Scene


@dataclass
class Frame:
    """A rendered frame: rgb (H, W, 3) uint8, depth (H, W) float32 metres (0 = none), seg (H, W) int32 ids (-1 = none)."""

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray


@dataclass
class Contact:
    """A robot link within ``distance`` (negative = penetrating) of an instance (or of another robot link)."""

    link: str
    other_id: int
    other_link: str | None
    distance: float


@runtime_checkable
class Backend(Protocol):
    name: str

    def load_scene(self, scene: Scene) -> None:
        """Create every instance of the scene (replacing a previous scene)."""

    def render(self, intr: Intrinsics, T_world_cam: np.ndarray, near: float = 0.02, far: float = 30.0) -> Frame:
        """RGB, metric depth and instance segmentation of an OpenCV camera."""

    def add_robot(self, urdf_path: str, instance_id: int) -> int:
        """Load a robot (kinematic, fixed base) and return its handle."""

    def remove_robot(self, handle: int) -> None: ...

    def robot_joint_names(self, handle: int) -> list[str]: ...

    def set_robot_state(self, handle: int, T_world_base: np.ndarray, joints: dict[str, float]) -> None:
        """Teleport the base and set joint positions (no dynamics)."""

    def link_pose(self, handle: int, link: str) -> np.ndarray:
        """World pose (4×4) of a robot link frame."""

    def robot_contacts(
        self, handle: int, margin: float = 0.0, links: list[str] | None = None, exclude_ids: set[int] | None = None
    ) -> list[Contact]:
        """Scene instances (and other robots) within ``margin`` of the given links."""

    def self_contacts(self, handle: int, pairs: list[tuple[str, str]], margin: float = 0.0) -> list[Contact]:
        """Pairs of this robot's links within ``margin`` of each other."""

    def ray_cast(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hit fraction (1 = no hit) and instance id (-1 = none) for each (N, 3) segment."""

    def close(self) -> None: ...


BACKENDS: Registry[type[Backend]] = Registry("backend")


#: The backends lime_sim ships (registered lazily, so the registry alone cannot list them before import).
BACKEND_NAMES = ("pybullet", "sapien")


def _unknown_backend(name: str, **hint) -> str | None:
    """None when ``name`` is a backend lime_sim ships or one registered in ``BACKENDS``; else the error message, with
    a "did you mean" (``hint``: its ``n`` / ``cutoff``)."""
    if name in BACKEND_NAMES or name in BACKENDS:
        return None
    known = sorted(set(BACKEND_NAMES) | set(BACKENDS.names()))
    return f"unknown backend {name!r}" + did_you_mean(name, known, **hint) + f" (known: {', '.join(known)})"


def check_backend_name(name: str) -> str:
    """``name`` when it is a backend lime_sim ships or one registered in ``BACKENDS``; else ValueError with a
    "did you mean"."""
    msg = _unknown_backend(name, n=1, cutoff=0.6)
    if msg is not None:
        raise ValueError(msg)
    return name


def make_backend(name: str = "pybullet", **kwargs) -> Backend:
    """Instantiate a registered backend by name; a shipped one registers itself when its module
    (``lime_sim.world.<name>_backend``) is first imported."""
    msg = _unknown_backend(name)
    if msg is not None:
        raise RegistryError(msg)
    if name in BACKEND_NAMES and name not in BACKENDS:
        import importlib

        try:
            importlib.import_module(f"lime_sim.world.{name}_backend")
        except ImportError as e:
            if name == "pybullet":
                raise
            raise RuntimeError(f"the {name} backend is not available: {e}") from None
    return BACKENDS.get(name)(**kwargs)
