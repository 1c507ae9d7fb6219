"""The paper's motion budget: transition cost ``max(Δt / 0.1 m, Δθ / 10°)``, cumulative ≤ 60.

A frame whose cumulative cost exceeds the budget is still recorded but is never a success
candidate (``eligible`` False). Costs are charged per transition between consecutive observed
frames (the executed camera pose change of a step, as in the paper's renderer protocol), not along
the planned path, whose length is recorded separately.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from lime_sim.geometry.se3 import MOTION_BUDGET, motion_cost


@dataclass
class BudgetMeter:
    budget: float = MOTION_BUDGET
    spent: float = 0.0

    def charge(self, T_before: np.ndarray, T_after: np.ndarray) -> tuple[float, float, bool]:
        """Charge one transition; returns (cost, cumulative cost, frame eligible)."""
        c = motion_cost(T_before, T_after)
        self.spent += c
        return c, self.spent, self.eligible

    @property
    def eligible(self) -> bool:
        return self.spent <= self.budget + 1e-9

    @property
    def exhausted(self) -> bool:
        return self.spent >= self.budget - 1e-9


def trajectory_costs(T_world_cams: list[np.ndarray], budget: float = MOTION_BUDGET) -> list[tuple[float, float, bool]]:
    """(cost, cumulative, eligible) of every frame after the first of a camera trajectory."""
    m = BudgetMeter(budget)
    return [m.charge(a, b) for a, b in itertools.pairwise(T_world_cams)]
