"""Robots whose camera the loop moves: the legged robot with an arm, and a free-flying camera."""

from lime_sim.embodiment.base import ROBOTS, Embodiment, Solution, default_camera


def make_robot(name: str, backend, scene, x: float, y: float, yaw: float, **kwargs) -> Embodiment:
    """Instantiate a registered robot by name at a base pose (imports it lazily)."""
    if name not in ROBOTS:
        import lime_sim.embodiment.fetch
        import lime_sim.embodiment.free_camera
        import lime_sim.embodiment.legged_arm  # noqa: F401
    return ROBOTS.get(name)(backend, scene, x, y, yaw, **kwargs)


__all__ = ["ROBOTS", "Embodiment", "Solution", "default_camera", "make_robot"]
