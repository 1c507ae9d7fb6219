"""The ``CameraMotionPolicy`` protocol, the ``Proposal`` it returns, the policy registry and input checks.

A policy is a config dataclass registered by name (``@POLICIES.register("name")``) whose ``build()``
returns the policy; heavy imports (torch) happen inside ``build``. ``make_policy(name, **cfg)``
is the one factory. A policy *spec* ``name@ARG`` fills the one config field the policy names in
``spec_field`` (``lime@CKPT_DIR``, ``remote@HOST:PORT``); :func:`parse_policy_spec` reads it, and
``POLICIES.get`` and ``make_policy`` accept specs wherever they accept names.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from lime_sim.observation import Observation
from lime_sim.registry import Registry, RegistryError

#: Longest intent (characters) any policy accepts; longer ones are truncated with a warning.
MAX_INTENT_CHARS = 512


@dataclass
class Proposal:
    """What a policy proposes for one observation and intent.

    T_cam_target: (n, 4, 4) float64 relative target poses in the current OpenCV camera frame
    (``T_world_target = T_world_cam @ T_cam_target``); gain_text: the observation-gain description
    (None for policies without one); ms_*: wall-clock milliseconds of the stages; stop: the policy
    believes the intent is already satisfied (no baseline sets it; selection/tasks may read it).
    """

    T_cam_target: np.ndarray
    gain_text: str | None = None
    ms_total: float = 0.0
    ms_encode: float = 0.0
    ms_gain: float = 0.0
    ms_head: float = 0.0
    stop: bool = False
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        T = np.asarray(self.T_cam_target, dtype=np.float64)
        if T.ndim != 3 or T.shape[1:] != (4, 4) or T.shape[0] < 1:
            raise ValueError(f"Proposal.T_cam_target must be (n ≥ 1, 4, 4), got {T.shape}")
        check_poses(T)
        self.T_cam_target = T

    @property
    def n(self) -> int:
        return int(self.T_cam_target.shape[0])


def check_poses(T: np.ndarray, tol: float = 1e-5) -> None:
    """Raise ``ValueError`` unless every pose is finite, rigid (orthonormal R, det +1) and homogeneous."""
    if not np.all(np.isfinite(T)):
        bad = np.flatnonzero(~np.all(np.isfinite(T.reshape(len(T), -1)), axis=1)).tolist()
        raise ValueError(f"policy produced non-finite poses (samples {bad}); refusing to return them")
    R = T[:, :3, :3]
    err = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max()
    if err > tol or np.any(np.linalg.det(R) < 0):
        raise ValueError(f"policy produced non-rigid poses (max |RᵀR − I| = {err:.2e})")
    if np.abs(T[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max() > tol:
        raise ValueError("policy produced poses whose last row is not [0, 0, 0, 1]")


@runtime_checkable
class CameraMotionPolicy(Protocol):
    """Proposes relative target camera poses for an observation and a free-form intent."""

    name: str

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        """``n_samples`` target poses T_cam_target for ``intent``; every random choice from ``rng``."""
        ...


def check_request(observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> str:
    """Validate a ``propose`` call; returns the (possibly truncated) intent.

    Raises ``TypeError``/``ValueError`` for a non-Observation, an empty intent, n_samples < 1 or a
    missing Generator; an intent longer than :data:`MAX_INTENT_CHARS` is truncated with a warning.
    """
    if not isinstance(observation, Observation):
        raise TypeError(f"propose expects an Observation, got {type(observation).__name__}")
    if not isinstance(intent, str):
        raise TypeError(f"intent must be a str, got {type(intent).__name__}")
    if not intent.strip():
        raise ValueError("intent is empty; give the policy something to do (e.g. 'look under the table')")
    if len(intent) > MAX_INTENT_CHARS:
        warnings.warn(
            f"intent of {len(intent)} characters truncated to {MAX_INTENT_CHARS}", stacklevel=3
        )
        intent = intent[:MAX_INTENT_CHARS]
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return intent.strip()


class PolicyConfig:
    """Base of the registered policy configs: ``build()`` returns the policy.

    Class-level declarations a config may override: ``spec_field`` / ``spec_metavar``, the field a
    spec's ``@ARG`` fills and how help texts name it; ``observation_fields``, the parts of an
    :class:`Observation` the policy reads besides ``intrinsics`` and ``T_world_cam`` (a remote client
    sends only these); ``needs_server``, the policy cannot be built without a running server (so
    :func:`policy_names` leaves it out of the every-policy listing).
    """

    spec_field: ClassVar[str | None] = None
    spec_metavar: ClassVar[str] = "ARG"
    observation_fields: ClassVar[tuple[str, ...]] = ("rgb", "depth", "seg", "extras")
    needs_server: ClassVar[bool] = False

    def build(self) -> CameraMotionPolicy:  # pragma: no cover - each config overrides
        raise NotImplementedError


class PolicyRegistry(Registry[type[PolicyConfig]]):
    """The policy registry: ``get`` also takes a spec ``name@ARG`` (checked by :func:`parse_policy_spec`)."""

    def get(self, name: str) -> type[PolicyConfig]:
        _load_builtin()
        base, at, _ = name.partition("@")
        if at:
            parse_policy_spec(name)
        return super().get(base)


#: name → config dataclass (a subclass of :class:`PolicyConfig`).
POLICIES: PolicyRegistry = PolicyRegistry("policy")


def parse_policy_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``"name"`` → ``("name", {})``; ``"name@ARG"`` → ``("name", {spec_field: "ARG"})``.

    Raises :class:`~lime_sim.registry.RegistryError` for an unknown name (with "did you mean"), an
    ``@`` on a policy that takes none, or an empty ``ARG``.
    """
    _load_builtin()
    name, at, arg = spec.partition("@")
    cls = Registry.get(POLICIES, name)
    if not at:
        return name, {}
    field_name = getattr(cls, "spec_field", None)
    if field_name is None:
        takes = [f"{n} takes @{Registry.get(POLICIES, n).spec_metavar}" for n in POLICIES.names()
                 if getattr(Registry.get(POLICIES, n), "spec_field", None)]
        raise RegistryError(f"policy {name!r} takes no @ARG (only {' and '.join(takes)})")
    if not arg:
        raise RegistryError(f"{spec!r}: empty {cls.spec_metavar} after '@'")
    return name, {field_name: arg}


def make_policy(name: str, **config: Any) -> CameraMotionPolicy:
    """Build the policy registered as ``name`` (or a spec ``name@ARG``) from keyword config fields (unknown fields raise)."""
    base, params = parse_policy_spec(name)
    cls = POLICIES.get(base)
    clash = {k for k in params if k in config and config[k] != params[k]}
    if clash:
        raise TypeError(f"policy spec {name!r} and the config disagree on {', '.join(sorted(clash))}")
    try:
        cfg = cls(**{**params, **config})
    except TypeError as e:
        fields = ", ".join(getattr(cls, "__dataclass_fields__", {}))
        raise TypeError(f"bad config for policy {base!r}: {e} (fields: {fields})") from e
    return cfg.build()


def policy_names(include_remote: bool = False) -> list[str]:
    """Registered policy names; those that need a running server (``remote``) only with ``include_remote``."""
    _load_builtin()
    return [n for n in POLICIES.names() if include_remote or not getattr(Registry.get(POLICIES, n), "needs_server", False)]


def _load_builtin() -> None:
    # registration happens on import of these light modules (no torch, websockets or msgpack at import time)
    from lime_sim.policy import baselines, lime  # noqa: F401
    POLICIES.register_lazy("remote", "lime_sim.serve.client")  # serve sits above policy: imported on first lookup
