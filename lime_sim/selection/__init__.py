"""Sample-selection strategies: which of a policy's n target poses the robot goes to.

A strategy ranks the samples (world poses) into an ordered list of :class:`Choice`; the runner
tries them in order until one can be planned and executed. Strategies are registered by name in
``STRATEGIES``; ``make_strategy(name, feasibility=..., **params)`` builds one, optionally wrapped in
the :class:`Feasible` filter.
"""

from lime_sim.selection import explore, infogain  # noqa: F401  (register "explore_then_mean", "infogain")
from lime_sim.selection.strategies import (
    STRATEGIES,
    Choice,
    Feasible,
    SelectionContext,
    SelectionStrategy,
    make_strategy,
    novelty_scores,
    view_distance,
)

__all__ = [
    "STRATEGIES",
    "Choice",
    "Feasible",
    "SelectionContext",
    "SelectionStrategy",
    "make_strategy",
    "novelty_scores",
    "view_distance",
]
