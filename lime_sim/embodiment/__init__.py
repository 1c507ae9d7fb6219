"""Robots whose camera the loop moves: the legged robot with an arm, and a free-flying camera."""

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


def make_robot(name: str, backend, scene, x: float, y: float, yaw: float, **kwargs) -> Embodiment:
    """Instantiate a registered robot by name at a base pose (imports it lazily)."""
    return robot_class(name)(backend, scene, x, y, yaw, **kwargs)


__all__ = ["CAPABILITIES", "ROBOTS", "BodySpec", "Embodiment", "Solution", "body_of", "default_camera", "make_robot",
           "robot_class"]
