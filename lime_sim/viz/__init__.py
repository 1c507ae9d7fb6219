"""Pictures and 3-D replays: the Rerun logging of an episode's records (``lime-sim view``; the run folder is read
by :mod:`lime_sim.tasks.replay`), contact sheets (:mod:`lime_sim.viz.sheet`) and the scene preview of
``lime-sim scenes show`` (:mod:`lime_sim.viz.preview`, the one part that builds a backend and renders).

It sits above the world, the robots and the reconstruction it draws, and below :mod:`lime_sim.tasks` (which
writes its sheets and recordings with it). ``rerun-sdk`` (the ``[viewer]`` extra) is imported lazily, inside
the functions that need it.
"""

from lime_sim.viz.rerun_view import (
    ENTITIES,
    EpisodeRecords,
    ViewError,
    ViewerUnavailable,
    default_out,
    log_episode,
)

__all__ = ["ENTITIES", "EpisodeRecords", "ViewError", "ViewerUnavailable", "default_out", "log_episode"]
