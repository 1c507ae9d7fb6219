"""Small OMPL helpers: quiet logging, per-plan seeding, status names, planner construction.

OMPL 2.0's nanobind bindings: states come from ``space.allocState()``, a plain Python callable is a
validity checker, ``og.SimpleSetup`` drives a solve. OMPL draws every sampler's seed from one
process-wide seed generator; re-seeding it right before each plan (and building a fresh
``SimpleSetup``) makes a plan a function of (problem, seed), which is what makes episodes
reproducible. OMPL logs an error when re-seeded after first use; logging is silenced here.
"""

from __future__ import annotations

import functools
from types import ModuleType
from typing import Any

from lime_sim.registry import did_you_mean


@functools.lru_cache(maxsize=1)
def ompl_modules() -> tuple[ModuleType, ModuleType, ModuleType]:
    """Import OMPL lazily (``ob``, ``og``, ``ou``) with its console output silenced."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    return ob, og, ou


def seed_ompl(seed: int) -> None:
    """Seed OMPL's process-wide seed generator (call before building each ``SimpleSetup``)."""
    _, _, ou = ompl_modules()
    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)


#: Planners selectable by name. ``RRTConnect`` (feasible, fast) is the default; the others are
#: asymptotically optimal and use their whole time budget.
PLANNERS = ("RRTConnect", "RRTstar", "InformedRRTstar", "BITstar", "AORRTC", "PRMstar")
OPTIMAL = {"RRTstar", "InformedRRTstar", "BITstar", "AORRTC", "PRMstar"}


def make_planner(name: str, si: Any) -> Any:
    """The OMPL planner ``name`` (one of :data:`PLANNERS`) for the space information ``si`` (OMPL objects, untyped)."""
    _, og, _ = ompl_modules()
    if name not in PLANNERS:

        raise ValueError(f"unknown OMPL planner {name!r}" + did_you_mean(name, PLANNERS, n=1, cutoff=0.6)
                         + f" (known: {', '.join(PLANNERS)})")
    return getattr(og, name)(si)


def status_name(status: object) -> str:
    """``'exact'``, ``'approximate'``, ``'timeout'`` … from an OMPL ``PlannerStatus``."""
    s = str(status).lower()
    for key in ("exact", "approximate", "timeout", "invalid start", "invalid goal", "unrecognized goal", "crash", "abort"):
        if key in s:
            return key.replace(" ", "_")
    return s.replace(" ", "_")
