"""Robots whose camera the loop moves: the legged robot with an arm, and a free-flying camera."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from lime_sim.embodiment.base import (
    CAPABILITIES,
    ROBOTS,
    BodySpec,
    Embodiment,
    Solution,
    body_of,
    default_camera,
    robot_class,
)

if TYPE_CHECKING:
    from lime_sim.world.backend import Backend
    from lime_sim.world.scene import Scene


def make_robot(name: str, backend: Backend, scene: Scene, x: float, y: float, yaw: float, **kwargs: Any) -> Embodiment:
    """Instantiate a registered robot by name at a base pose (imports it lazily)."""
    robot: Embodiment = robot_class(name)(backend, scene, x, y, yaw, **kwargs)
    return robot


__all__ = ["CAPABILITIES", "ROBOTS", "BodySpec", "Embodiment", "Solution", "body_of", "default_camera", "make_robot",
           "robot_class"]
