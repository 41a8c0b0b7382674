"""The approach's result: the plan of the multiple-horizon MPC, and one stride of eq. (2)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.params import ApproachParams, check_finite


@dataclass(frozen=True)
class ApproachPlan:
    """The approach chosen by the multiple-horizon MPC (Sec. IV).

    Attributes:
        feasible: Whether some horizon has a feasible approach.
        n_steps: N*, strides until the jump stride starts (0 when infeasible).
        speed_changes_mps: Δv*_0 … Δv*_{N*−1}.
        distances_m: Predicted distance to the obstacle at stride starts 0…N*.
        speeds_mps: Predicted speed at stride starts 0…N*.
        cost: c(N*), ∞ when infeasible.
        costs_by_horizon: c(N) for every horizon tried, ∞ when infeasible.
        reason: Why there is no plan ("" when feasible).
        solve_time_s: Wall time of the whole decision.
        search: How the plan was found: "window", "estimate" (N̂ was best),
            "estimate+walk" (the window was extended), "estimate→exhaustive"
            (nothing feasible in the window) or "exhaustive".
        pruned_horizons: Horizons skipped with ``prune=True`` because their
            unconstrained minimum already exceeds the best c(N) found.
    """

    feasible: bool
    n_steps: int
    speed_changes_mps: np.ndarray
    distances_m: np.ndarray
    speeds_mps: np.ndarray
    cost: float
    costs_by_horizon: dict[int, float] = field(default_factory=dict)
    reason: str = ""
    solve_time_s: float = 0.0
    search: str = "estimate"
    pruned_horizons: tuple[int, ...] = ()

    @property
    def next_distance_m(self) -> float:
        """Predicted distance at the next stride start, d0 − T*(v0 + Δv*_0/2) (Sec. V-C)."""
        return float(self.distances_m[1]) if self.feasible else math.nan

    @property
    def next_speed_mps(self) -> float:
        """Speed commanded for the next stride start, v0 + Δv*_0."""
        return float(self.speeds_mps[1]) if self.feasible else math.nan

    @property
    def jump_next(self) -> bool:
        """The paper plans a jump when N* ≤ 2 (precautionary at N* = 2, Sec. V-C)."""
        return self.feasible and self.n_steps <= 2


def predict_next_state(
    distance_m: float,
    speed_mps: float,
    speed_change_mps: float,
    params: ApproachParams = ApproachParams(),
) -> tuple[float, float]:
    """One stride of eq. (2): (d0 − T*(v0 + κ Δv), v0 + Δv), κ = ``speed_change_travel``.

    This is the state the jump planner starts from (Sec. V-C passes
    d0 − v0 T* − ½ Δv0* T*, κ = ½); ``ApproachPlan.next_distance_m`` is the same number.
    """
    d0 = check_finite("distance_m", distance_m)
    v0 = check_finite("speed_mps", speed_mps)
    dv = check_finite("speed_change_mps", speed_change_mps)
    t = params.step_period_s
    return d0 - t * (v0 + params.speed_change_travel * dv), v0 + dv
