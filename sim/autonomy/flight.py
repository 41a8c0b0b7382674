"""The landing stride's override and the ballistic prediction of the next front touchdown."""

from __future__ import annotations

import numpy as np

from planner.jump import JumpSolution
from planner.model import BodyState, ForceShapes, shoulder_position
from planner.params import GaitParams, RobotParams, check_range, check_vector
from sim.autonomy.params import LANDING_FRONT_SHARE
from sim.bounding import StrideOverride
from sim.simulator import orbit_touchdown_state

# Landing force shape (rise, fall) of both stances of the landing stride: the whole stance at
# full force, the most impulse the legs can give (mean 1.0 instead of the running shape's 0.7).
LANDING_SHAPE = ((1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))


def landing_override(
    solution: JumpSolution,
    robot: RobotParams,
    gait: GaitParams,
    speed_mps: float,
    front_share: float = LANDING_FRONT_SHARE,
) -> StrideOverride:
    """Controller override for the landing stride from a jump plan (Sec. V-D, adapted).

    The paper returns ż to the bound's with the front stance alone (eq. 35,
    :func:`planner.landing.plan_landing`). Here that needs up to 1.6 F_max: a
    landing at ż ≈ −1.7 m/s asks the stride for m(ż_nom − ż(t4) + g T*) ≈ 150 N·s,
    and a front pair pushing it alone at F_max pitched the nose up by 0.5 rad at
    the next touchdown. So the vertical impulse is shared by both stances of the
    landing stride, both at the full :data:`LANDING_SHAPE`, the front taking
    ``front_share`` of it; the horizontal forces are left to the controller's
    pitch and speed feedback.

    Args:
        solution: The executed jump plan.
        robot: Robot parameters.
        gait: Running gait.
        speed_mps: Speed of the bound to return to.
        front_share: Share of the stride's vertical impulse given to the front stance.

    Returns:
        The override of the landing stride.
    """
    check_range("front_share", front_share, 0.0, 1.0)
    landing_vz = float(solution.trajectory.final_state()[4])
    bound = orbit_touchdown_state(speed_mps, robot, gait)
    needed = robot.mass_kg * (bound.vz_mps - landing_vz + robot.gravity_mps2 * gait.stride_period_s)
    total = needed / gait.stance_duration_s  # Σ α: the full shape's impulse is α·T_stance
    f_max = robot.max_leg_force_n
    alpha_front = float(np.clip(front_share * total, 0.0, f_max))
    alpha_hind = float(np.clip(total - alpha_front, 0.0, f_max))
    shapes = ForceShapes(LANDING_SHAPE, LANDING_SHAPE, LANDING_SHAPE, LANDING_SHAPE)
    return StrideOverride(alpha_z_front=alpha_front, alpha_z_hind=alpha_hind, shapes=shapes)


def predict_front_touchdown(
    state: BodyState,
    swing_end_in_s: float,
    robot: RobotParams = RobotParams(),
    shoulder_height_m: float = 0.41,
    swing_end_lead_s: float = 0.01,
    bias: tuple[float, ...] = (0.0,) * 6,
    max_time_s: float = 0.4,
) -> tuple[BodyState, float]:
    """Predict the front touchdown from a state in the last aerial phase of a stride.

    The whole robot's CoM flies ballistically and the pitch turns at the measured
    rate. The front feet hold their swing curve's end below the shoulder once the
    curve is done, so the touchdown is when the front shoulder descends to
    ``shoulder_height_m``, but not before the curve's end (less ``swing_end_lead_s``:
    a foot meets the ground on the curve's last descent).

    Args:
        state: Measured state (CoM position and velocity, torso pitch and rate).
        swing_end_in_s: Time from now to the end of the front swing curve.
        robot: Robot parameters (the shoulder's place on the body).
        shoulder_height_m: Front shoulder height at touchdown.
        swing_end_lead_s: Earliest touchdown before the swing curve's end.
        bias: Offset (x, z, θ, ẋ, ż, θ̇) added to the prediction.
        max_time_s: Longest flight considered.

    Returns:
        (predicted touchdown state, time from now to it in s).

    Raises:
        ValueError: If the state or times are not finite or out of range.
    """
    values = check_vector("state", state.as_array(), 6)
    check_range("swing_end_in_s", swing_end_in_s, -1.0, 1.0)
    check_range("max_time_s", max_time_s, 1e-3, 2.0)
    offset = check_vector("bias", bias, 6)
    x, z, th, vx, vz, w = values
    g = robot.gravity_mps2
    t = np.linspace(0.0, max_time_s, round(max_time_s / 5e-4) + 1)
    _, zs = shoulder_position(x + vx * t, z + vz * t - 0.5 * g * t * t, th + w * t, "front", robot)
    below = np.flatnonzero(zs <= shoulder_height_m)
    t_cross = float(t[below[0]]) if below.size else max_time_s
    t_td = float(np.clip(max(t_cross, swing_end_in_s - swing_end_lead_s), 0.0, max_time_s))
    predicted = np.array(
        [x + vx * t_td, z + vz * t_td - 0.5 * g * t_td**2, th + w * t_td, vx, vz - g * t_td, w]
    )
    return BodyState.from_array(predicted + offset), t_td
