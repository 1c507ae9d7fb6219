"""Looking at runs: 3-D replays of run folders as Rerun recordings (``lime-sim view``).

Reads run folders only; never builds a backend, renders or simulates. ``rerun-sdk`` (the
``[viewer]`` extra) is imported lazily, inside the functions that need it.
"""

from lime_sim.viz.rerun_view import (
    ENTITIES,
    EpisodeRecords,
    ViewError,
    ViewerUnavailable,
    default_out,
    load_episode,
    write_recording,
)

__all__ = ["ENTITIES", "EpisodeRecords", "ViewError", "ViewerUnavailable", "default_out", "load_episode",
           "write_recording"]
