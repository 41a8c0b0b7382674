"""The result of one jump plan, :class:`JumpSolution`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from planner.jump.verify import box_clearance
from planner.model import (
    BodyState,
    Obstacle,
    StanceScalings,
    StrideTrajectory,
)
from planner.params import (
    GaitParams,
)


@dataclass(frozen=True)
class JumpSolution:
    """Result of one jump plan.

    Attributes:
        success: A trajectory satisfying every constraint was found.
        status: The solver's return status (or our pre-check's).
        reason: Human-readable explanation when ``success`` is False ("" otherwise).
        alpha_x_front: Horizontal front scaling α_x^f (N).
        alpha_x_hind: Horizontal hind scaling α_x^h (N).
        alpha_z_front: Vertical front scaling α_z^f (N).
        alpha_z_hind: Vertical hind scaling α_z^h (N).
        flight_time_s: Jumping flight duration T_air2.
        trajectory: The analytic stride (state, shoulders, feet, forces at any t),
            built with the jump's swing curves (``trajectory.gait``); None when
            the solver returned no finite point.
        solve_time_s: Wall time of the whole call (the solver starts), as measured on
            this machine.
        iterations: Solver iterations, all starts together.
        max_violation: Largest constraint violation of the returned point.
        starts: Number of initial guesses tried.
        state: The start state the plan was made from.
        obstacle: The obstacle it was made for.
        gait: The gait with the jump's swing curves, for the simulator.
        compute_time_s: The call's time on the compute clock it was solved with
            (:mod:`planner.clock`): the latency charged for its work by the modelled
            clock, or ``solve_time_s`` on the wall clock.
        timing: The name of that clock ("modelled" or "wall").
        knees_backward: (front, hind) knee directions the verification assumes.

    The verification (:func:`box_clearance`: the clearance above the true box on a
    fine grid, independent of the NLP's samples) runs when ``clearance_m`` or
    ``clearance_by_part_m`` is first read, not in the solve: nothing the loop decides
    depends on it, and it took ~5 ms of a solve.
    """

    success: bool
    status: str
    reason: str
    alpha_x_front: float
    alpha_x_hind: float
    alpha_z_front: float
    alpha_z_hind: float
    flight_time_s: float
    trajectory: StrideTrajectory | None
    solve_time_s: float
    iterations: int
    max_violation: float
    starts: int
    state: BodyState
    obstacle: Obstacle
    gait: GaitParams
    compute_time_s: float = math.nan
    timing: str = ""
    knees_backward: tuple[bool, bool] = (True, True)

    @cached_property
    def clearance_by_part_m(self) -> dict[str, float]:
        """Clearance per part, m (:func:`box_clearance`; {} without a trajectory).

        Parts: "front_foot", "hind_foot", "body", "front_knee", "hind_knee", "front_leg",
        "hind_leg".
        """
        if self.trajectory is None:
            return {}
        return box_clearance(
            self.trajectory,
            self.state.x_m + self.obstacle.distance_m,
            self.obstacle,
            front_knee_backward=self.knees_backward[0],
            hind_knee_backward=self.knees_backward[1],
        )

    @property
    def clearance_m(self) -> float:
        """Smallest gap between the feet, torso or legs and the true box while over it, m.

        Negative means contact; NaN without a trajectory.
        """
        parts = self.clearance_by_part_m
        return float(min(parts.values())) if parts else math.nan

    @property
    def scalings(self) -> StanceScalings:
        """The four scalings as :class:`~planner.model.StanceScalings`."""
        return StanceScalings(
            self.alpha_x_front, self.alpha_z_front, self.alpha_x_hind, self.alpha_z_hind
        )

    @property
    def swing_front(self):
        """The front swing curve the simulator must execute."""
        return self.gait.swing_front

    @property
    def swing_hind(self):
        """The hind swing curve the simulator must execute."""
        return self.gait.swing_hind
