"""The periodic bound: the fixed point of the stride map at one speed, where jumps start."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from planner.model.pieces import shoulder_position
from planner.model.state import FRONT, HIND, BodyState, StanceScalings
from planner.model.stride import build_stride
from planner.params import GaitParams, RobotParams, check_range


@dataclass(frozen=True)
class PeriodicBound:
    """A periodic orbit of the stride map: the nominal bound at one speed.

    Attributes:
        state: State at front touchdown (x = 0).
        scalings: Force scalings that keep the orbit periodic.
        flight_time_s: Aerial II duration (the gait's nominal aerial duration).
        residual: Largest periodicity residual of the solution.
    """

    state: BodyState
    scalings: StanceScalings
    flight_time_s: float
    residual: float


def periodic_bound(
    speed_mps: float, robot: RobotParams = RobotParams(), gait: GaitParams = GaitParams()
) -> PeriodicBound:
    """Find the periodic bound at a forward speed with the nominal force profiles.

    Unknowns: the touchdown state (z, θ, ż, θ̇) and the horizontal scalings
    α_x^f, α_x^h; the vertical scalings are the vertical impulse scaling of
    the bounding controller (both stances together supply m g T*). Equations:
    the stride map returns (z, θ, ẋ, ż, θ̇) to themselves, and both feet touch
    down with the shoulder at the swing curve's touchdown height.

    Args:
        speed_mps: Forward speed ẋ at touchdown, in (0, 6] m/s.
        robot: Robot parameters.
        gait: Gait parameters.

    Returns:
        The periodic orbit.

    Raises:
        ValueError: If the speed is out of range.
        RuntimeError: If no periodic orbit is found (residual above 1e-8).
    """
    speed = check_range("speed_mps", speed_mps, 0.0, 6.0, low_open=True)
    az = gait.nominal_vertical_scaling_n(robot)
    z_td_front = -gait.swing_front.z_m[-1]
    z_td_hind = -gait.swing_hind.z_m[-1]

    def residual(u: np.ndarray) -> np.ndarray:
        z0, th0, vz0, w0, axf, axh = u
        traj = build_stride(
            (0.0, z0, th0, speed, vz0, w0),
            StanceScalings(axf, az, axh, az),
            gait.aerial_duration_s,
            robot,
            gait,
        )
        end = np.array(traj.final_state(), dtype=float)
        p = traj.pieces[2]
        _, zh2 = shoulder_position(p.x[-1], p.z[-1], p.pitch[-1], HIND, robot)
        _, zf0 = shoulder_position(0.0, z0, th0, FRONT, robot)
        return np.array(
            [
                end[1] - z0,
                end[2] - th0,
                end[3] - speed,
                end[4] - vz0,
                end[5] - w0,
                zf0 - z_td_front,
                zh2 - z_td_hind,
            ]
        )

    # Start near the symmetric bound (nose-down, pitching down at front touchdown, α_x = 0);
    # far-away starts can converge to a violently pitching orbit that also solves the equations.
    guess = np.array([z_td_front, -0.09, -0.3, -2.9, 0.0, 0.0])
    sol = least_squares(residual, guess, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
    err = float(np.max(np.abs(residual(sol.x))))
    if err > 1e-8:
        raise RuntimeError(f"no periodic bound found at {speed:g} m/s (residual {err:.3g})")
    z0, th0, vz0, w0, axf, axh = (float(v) for v in sol.x)
    return PeriodicBound(
        BodyState(0.0, z0, th0, speed, vz0, w0),
        StanceScalings(axf, az, axh, az),
        gait.aerial_duration_s,
        err,
    )


def nominal_touchdown_state(
    speed_mps: float, robot: RobotParams = RobotParams(), gait: GaitParams = GaitParams()
) -> BodyState:
    """The periodic bound's state at front touchdown (x_m = 0): where jump plans start."""
    return periodic_bound(speed_mps, robot, gait).state
