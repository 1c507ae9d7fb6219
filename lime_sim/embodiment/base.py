"""The embodiment interface: robots whose camera the loop moves, found by name in ``ROBOTS``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from lime_sim.geometry.camera import Intrinsics
from lime_sim.observation import Observation
from lime_sim.registry import Registry

if TYPE_CHECKING:
    from lime_sim.world.backend import Backend
    from lime_sim.world.scene import Scene


@dataclass
class Solution:
    """Result of a whole-body camera-pose solve.

    ``state`` is the goal configuration (embodiment-specific); ``T_world_cam`` the camera pose it
    achieves; residuals compare it with the requested pose. ``reachable`` is False when the
    target could not be met within tolerance and the nearest feasible pose was returned instead.
    """

    state: Any
    T_world_cam: NDArray[np.float64]
    residual_t: float
    residual_rot: float
    reachable: bool
    collision_free: bool
    candidates_tried: int = 0
    time_ms: float = 0.0
    reason: str = ""
    info: dict[str, Any] = field(default_factory=dict)


#: What an embodiment can do, as the loop, the tasks and the planners ask it (never ``hasattr``):
#: ``base`` — a mobile base with a footprint on the occupancy grid (``footprint``, ``base_free``, a base path);
#: ``arm`` — an arm that carries the camera; ``gait`` — legs that step (a walking gait between base poses);
#: ``contact`` — a whole-body contact check against the scene (``in_collision``, ``contacts``).
CAPABILITIES = ("base", "arm", "gait", "contact")


@dataclass(frozen=True)
class BodySpec:
    """What an embodiment is, declared by its class (``BODY``), known before one is built (no backend, no assets).

    Navigation, the scan and team tasks and the planners read these fields instead of retyping a robot's size.
    """

    footprint: tuple[float, float]  # (length, width) on the occupancy grid; the base planner's rectangle
    reach_m: float  # horizontal offset of the camera ahead of the base at the ready pose
    stance_clearance_m: float  # the navigation oracle's stance: grid clearance with room to turn
    camera_z: tuple[float, float]  # heights the camera can take (the oracle's goal is clipped to them)
    capabilities: frozenset[str] = frozenset()
    camera_path: bool = False  # navigation's SPL path is the camera's own (no base)
    #: the camera's height when a task places the robot at a floor stance and its body does not set it (a camera
    #: with no body); None: the body sets it
    start_height: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "capabilities", frozenset(self.capabilities))
        bad = sorted(self.capabilities - set(CAPABILITIES))
        if bad:
            raise ValueError(f"BodySpec: unknown capabilities {bad} (known: {', '.join(CAPABILITIES)})")
        if len(self.footprint) != 2 or min(self.footprint) <= 0:
            raise ValueError(f"BodySpec: footprint must be (length, width) > 0, got {self.footprint}")

    @property
    def radius(self) -> float:
        """Inscribed radius: the clearance of the shortest-path bound's walk."""
        return self.footprint[1] / 2

    def has(self, capability: str) -> bool:
        """Whether the embodiment has ``capability`` (one of :data:`CAPABILITIES`; anything else raises)."""
        if capability not in CAPABILITIES:
            raise ValueError(f"unknown capability {capability!r} (known: {', '.join(CAPABILITIES)})")
        return capability in self.capabilities


class Embodiment(Protocol):
    """What the loop, the tasks and the planners ask of a robot. The robots subclass it and so inherit the defaults
    below (a robot without an arm to fold, nothing to clear at a start, ...) where they declare nothing else; tasks
    read these, never a robot's name or ``getattr``."""

    name: str
    intrinsics: Intrinsics
    BODY: ClassVar[BodySpec]
    #: arm joints folded for travel (:meth:`stow`); None: no arm to fold
    STOW: ClassVar[NDArray[np.float64] | None] = None
    #: the robot's handle in the backend; None: nothing of it is loaded there (a free camera)
    handle: int | None = None

    if TYPE_CHECKING:  # declared for the type checker only: each robot class defines its own constructor
        def __init__(self, backend: Backend, scene: Scene, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                     **kwargs: Any) -> None:
            """A robot at base pose ``(x, y, yaw)`` in ``scene`` (``make_robot`` builds one by name); the keywords
            are the robot's own (``robot_name``, ``index``, ``intrinsics``, ...)."""

    @property
    def state(self) -> Any: ...

    def set_state(self, state: Any) -> None:
        """Apply a configuration in the backend."""

    def camera_pose(self, state: Any | None = None) -> NDArray[np.float64]:
        """World pose of the (OpenCV) camera for ``state`` (default: the current one)."""

    def observe(self, extras: dict[str, Any] | None = None) -> Observation:
        """Render the camera."""

    def solve(self, T_world_cam: NDArray[np.float64], hint: Any | None = None) -> Solution:
        """Whole-body configuration whose camera matches ``T_world_cam``."""

    def stow(self) -> NDArray[np.float64] | None:
        """The arm joints folded for travel (a copy of :attr:`STOW`), or None for a robot with no arm to fold."""
        return None if self.STOW is None else np.array(self.STOW, dtype=np.float64)

    def clear_start(self) -> str | None:
        """At an episode's start, free a spawn pose that touches the scene where the robot can (what was done, or
        None). By default there is nothing to do."""
        return None

    def place_camera(self, T_world_cam: NDArray[np.float64]) -> None:
        """At an episode's start, put the camera at ``T_world_cam``: the whole-body solve's configuration when it is
        collision-free, else the robot stays as it is."""
        sol = self.solve(T_world_cam, hint=self.state)
        if sol.collision_free:
            self.set_state(sol.state)

    def body_posture(self) -> tuple[float, float] | None:
        """The body's (height, pitch) now, what a scan compares to tell an arm move from a body move; None for a
        robot whose body does not change height or pitch."""
        return None

    def prefer_short_moves(self) -> None:
        """Ask the solver to reach a target from where the robot stands (the arm, then the body) before walking;
        a robot whose solver has no such preference ignores it."""
        return None


ROBOTS: Registry[type[Embodiment]] = Registry("robot")


def robot_class(name: str) -> type[Embodiment]:
    """The registered robot class ``name`` (the built-in robots are imported on first use); unknown names raise
    :class:`~lime_sim.registry.RegistryError` with a "did you mean"."""
    load_builtin_robots()
    return ROBOTS.get(name)


def load_builtin_robots() -> None:
    """Import (register) the robots that ship with lime_sim: each registers itself where it is defined."""
    import lime_sim.embodiment.fetch
    import lime_sim.embodiment.free_camera
    import lime_sim.embodiment.legged_arm  # noqa: F401


def body_of(robot: object) -> BodySpec:
    """The :class:`BodySpec` of a robot, a robot class or a registered robot name."""
    cls = robot_class(robot) if isinstance(robot, str) else (robot if isinstance(robot, type) else type(robot))
    spec = getattr(cls, "BODY", None)
    if not isinstance(spec, BodySpec):
        raise TypeError(f"{cls.__name__} declares no BODY (a lime_sim.embodiment.base.BodySpec)")
    return spec

#: Solver tolerances (the issue's 1 cm / 1°).
TOL_T = 0.01
TOL_ROT = np.deg2rad(1.0)


def default_camera(width: int = 640, height: int = 360, f: float = 300.0) -> Intrinsics:
    """The hand camera: 640×360, square pixels, f = 300 px (vertical FoV ≈ 62°, inside the paper's range)."""
    return Intrinsics.from_focal(width, height, f * width / 640.0)
