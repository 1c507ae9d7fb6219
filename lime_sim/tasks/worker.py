"""The per-process :class:`Worker`: what one process keeps between episodes.

A worker owns one simulator backend (rebuilt only when the backend or renderer changes), a few built scenes
(the one in the backend is not loaded again), and the policies built so far — a LIME checkpoint is read once
per process, not once per episode (minutes for a full-size backbone). Episodes stay pure functions of their
:class:`~lime_sim.tasks.config.EpisodeConfig`: the policies are stateless between calls (each step draws from
the episode's generator), so a cached policy gives the records a fresh one would (the reference runs pin it).

Pass one to :func:`~lime_sim.tasks.episode.run_episode`; without one, an episode uses the process's
:meth:`Worker.default`, which a run's worker processes (and the data miner's) also use.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from types import TracebackType
from typing import TYPE_CHECKING, Any, ClassVar

if TYPE_CHECKING:
    from lime_sim.tasks.config import Component, EpisodeConfig
    from lime_sim.world.backend import Backend
    from lime_sim.world.scene import Scene


class Worker:
    """One backend, a small scene cache and a policy cache for the episodes this process runs."""

    _default: ClassVar[Worker | None] = None

    def __init__(self, max_scenes: int = 5, max_policies: int = 4) -> None:
        self.max_scenes = max_scenes
        self.max_policies = max_policies
        self._backend: Backend | None = None
        self._backend_key: tuple[str, str] | None = None
        self._loaded: tuple | None = None  # the key of the scene inside the backend
        self._scenes: OrderedDict[tuple, Scene] = OrderedDict()
        self._policies: OrderedDict[tuple, Any] = OrderedDict()

    @classmethod
    def default(cls) -> Worker:
        """This process's worker (created on first use)."""
        if cls._default is None:
            cls._default = cls()
        return cls._default

    # ------------------------------------------------------------------------------------ backend
    def backend(self, renderer: str = "auto", backend: str = "pybullet") -> Backend:
        """The backend ``backend`` with ``renderer``; another pair closes the old one first."""
        from lime_sim.world.backend import make_backend

        key = (backend, renderer)
        if self._backend is None or self._backend_key != key:
            if self._backend is not None:
                self._backend.close()
            self._backend = make_backend(backend, renderer=renderer)  # SAPIEN maps "auto" to its minimal shader
            self._backend_key, self._loaded = key, None
        return self._backend

    @property
    def backend_name(self) -> str | None:
        """The name of the backend built so far (None before the first episode)."""
        return None if self._backend is None else self._backend.name

    # ------------------------------------------------------------------------------------- scenes
    def scene(self, name: str, seed: int | None = None) -> Scene:
        """The built scene ``name`` (generated from ``seed`` for presets), from the cache when it is there."""
        from lime_sim.world.catalog import load_scene

        key = (name, seed)
        if key not in self._scenes:
            if len(self._scenes) >= self.max_scenes:
                self._scenes.popitem(last=False)
            self._scenes[key] = load_scene(name, 0 if seed is None else seed)
        return self._scenes[key]

    def show(self, scene: Scene, key: tuple) -> None:
        """Make ``scene`` (identified by ``key``) the one inside the backend, loading it only when it is not."""
        if self._loaded != key:
            if self._backend is None:
                raise RuntimeError("the worker has no backend yet: build it with Worker.backend first")
            self._backend.load_scene(scene)
            self._loaded = key

    def scene_changed(self) -> None:
        """Someone loaded a scene into the backend directly (the data miner does): load the next one again."""
        self._loaded = None

    def load(self, cfg: EpisodeConfig) -> tuple[Scene, Backend]:
        """(scene, backend) of an episode config, the scene loaded in the backend."""
        scene = self.scene(cfg.scene, cfg.scene_seed)
        be = self.backend(cfg.renderer, cfg.backend)
        self.show(scene, (cfg.scene, cfg.scene_seed))
        return scene, be

    # ----------------------------------------------------------------------------------- policies
    def policy(self, spec: Component) -> Any:
        """The policy of a :class:`~lime_sim.tasks.config.Component` spec (name + params), built once per process."""
        from lime_sim.policy import make_policy

        key = (spec.name, json.dumps(spec.params, sort_keys=True, default=str))
        if key in self._policies:
            self._policies.move_to_end(key)
            return self._policies[key]
        pol = make_policy(spec.name, **spec.params)
        if len(self._policies) >= self.max_policies:
            self._policies.popitem(last=False)
        self._policies[key] = pol
        return pol

    def close(self) -> None:
        """Close the backend and forget everything."""
        if self._backend is not None:
            self._backend.close()
        self._backend, self._backend_key, self._loaded = None, None, None
        self._scenes.clear()
        self._policies.clear()
        if Worker._default is self:
            Worker._default = None

    def __enter__(self) -> Worker:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


__all__ = ["Worker"]
