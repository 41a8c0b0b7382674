"""The predicted start of the jump stride from the approach plan (Sec. V-C)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from planner.model import (
    BodyState,
    nominal_touchdown_state,
)
from planner.params import (
    GaitParams,
    RobotParams,
    check_range,
)


@lru_cache(maxsize=64)
def _cached_touchdown(speed_mps: float, robot: RobotParams, gait: GaitParams) -> BodyState:
    return nominal_touchdown_state(speed_mps, robot, gait)


@dataclass(frozen=True)
class TouchdownPrediction:
    """Predicted start of the next stride.

    Attributes:
        state: Predicted state at the next front touchdown (x_m = 0 there).
        distance_m: Predicted distance from that CoM to the obstacle's near face.
    """

    state: BodyState
    distance_m: float


def predict_touchdown_state(
    distance_m: float,
    speed_mps: float,
    speed_change_mps: float = 0.0,
    robot: RobotParams = RobotParams(),
    gait: GaitParams = GaitParams(),
) -> TouchdownPrediction:
    """Predict the state and obstacle distance at the next stride start from the approach plan.

    The approach model (eq. 2) moves the robot by v0 T* + ½ Δv0 T* in one
    stride and changes its speed to v0 + Δv0 (the paper passes
    d0 − v0 T* − ½ Δv0 T* to the jump optimisation, Sec. V-C); the state at
    that touchdown is the periodic bound's at the new speed.

    Args:
        distance_m: Current distance from the CoM at this stride's touchdown to the near face.
        speed_mps: Current stride speed v0.
        speed_change_mps: Planned speed change Δv0* of this stride (ApproachPlan's first).
        robot: Robot parameters.
        gait: Gait parameters (T*).

    Returns:
        The :class:`TouchdownPrediction`.

    Raises:
        ValueError: If inputs are not finite or out of range.
    """
    d0 = check_range("distance_m", distance_m, 0.0, 100.0)
    v0 = check_range("speed_mps", speed_mps, 0.5, 6.0)
    dv = check_range("speed_change_mps", speed_change_mps, -v0 + 0.5, 6.0 - v0)
    period = gait.stride_period_s
    state = _cached_touchdown(round(v0 + dv, 9), robot, gait)
    return TouchdownPrediction(state, d0 - v0 * period - 0.5 * dv * period)
