"""One polynomial piece of the stride in closed form, and the body's geometry.

:func:`integrate_piece` antidifferentiates the model's accelerations over one piece
(eqs. 18, 19, 21); the geometry functions place the shoulders, the stance foot and
points of the torso from the CoM pose, for numbers or CasADi expressions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner import bezier
from planner.model.state import FRONT
from planner.params import GaitParams, RobotParams


def _backend(*values: Any):
    """Return (cos, sin, fmin, fmax, stack) for numpy or CasADi arguments."""
    if any(bezier.is_symbolic(v) for v in values):
        return ca.cos, ca.sin, ca.fmin, ca.fmax
    return np.cos, np.sin, np.minimum, np.maximum


@dataclass
class Piece:
    """One polynomial piece of the stride.

    Attributes:
        name: Phase name (front_stance, aerial_1, hind_stance, aerial_2).
        leg: Leg pair in stance, or None in flight.
        t_start_s: Start time (number or expression).
        duration_s: Duration (number or expression).
        foot_x_m: Stance foot position (None in flight).
        ux, uz: Bézier coefficients of u = F/m (degree 3).
        x, z, pitch: Bézier coefficients of position (degrees 5, 5, 10).
        vx, vz, pitch_rate: Bézier coefficients of velocity w.r.t. *time* (degrees 4, 4, 9).
    """

    name: str
    leg: str | None
    t_start_s: Any
    duration_s: Any
    foot_x_m: Any
    ux: Any
    uz: Any
    x: Any
    z: Any
    pitch: Any
    vx: Any
    vz: Any
    pitch_rate: Any

    def end_state(self) -> tuple[Any, ...]:
        """(x, z, θ, ẋ, ż, θ̇) at the end of the piece: the last Bézier coefficients."""
        return tuple(c[-1] for c in (self.x, self.z, self.pitch, self.vx, self.vz, self.pitch_rate))


def integrate_piece(
    state: tuple[Any, ...],
    ux: Any,
    uz: Any,
    duration_s: Any,
    foot_x_m: Any,
    alpha: float,
    gravity: float,
) -> tuple[Any, ...]:
    """Closed-form solution of the model over one piece of duration T.

    With s = (t − t0)/T, velocities are antiderivatives of the accelerations
    scaled by T and positions antiderivatives of the velocities scaled by T
    (c_{k+1} = c_k + T β_k/(n+1)); θ̈ is assembled from Bernstein products,
    which is where the degree 2n + 4 of eq. (20) comes from.

    Args:
        state: (x, z, θ, ẋ, ż, θ̇) at the start of the piece.
        ux: Bézier coefficients of u_x = F_x / m.
        uz: Bézier coefficients of u_z = F_z / m.
        duration_s: Piece duration T.
        foot_x_m: Stance foot position (any value in flight, where u = 0).
        alpha: m / I.
        gravity: g.

    Returns:
        Coefficients (x, z, θ, ẋ, ż, θ̇).
    """
    x0, z0, th0, vx0, vz0, w0 = state
    vx = bezier.antiderivative(ux, vx0, duration_s)
    x = bezier.antiderivative(vx, x0, duration_s)
    vz = bezier.antiderivative(uz - gravity, vz0, duration_s)
    z = bezier.antiderivative(vz, z0, duration_s)
    # θ̈ = α(−(x − p) u_z + z u_x); subtracting p from every coefficient shifts the polynomial.
    pitch_acc = alpha * (bezier.product(z, ux) - bezier.product(x - foot_x_m, uz))
    pitch_rate = bezier.antiderivative(pitch_acc, w0, duration_s)
    pitch = bezier.antiderivative(pitch_rate, th0, duration_s)
    return x, z, pitch, vx, vz, pitch_rate


def shoulder_position(x: Any, z: Any, pitch: Any, leg: str, robot: RobotParams) -> tuple[Any, Any]:
    """World position of a leg pair's shoulder (hip axis) from the CoM pose.

    Args:
        x: CoM x.
        z: CoM z.
        pitch: Body pitch θ (nose-up positive).
        leg: "front" or "hind".
        robot: Robot parameters.

    Returns:
        (x, z) of the shoulder in the world.
    """
    cos, sin, _, _ = _backend(x, z, pitch)
    d = robot.front_shoulder_in_body_m if leg == FRONT else robot.hind_shoulder_in_body_m
    return x + d * cos(pitch), z + d * sin(pitch)


def touchdown_offset_x(vx: Any, leg: str, gait: GaitParams) -> Any:
    """Horizontal foot placement ahead of the shoulder at touchdown.

    The neutral point ẋ·T_stance/2 (so the foot passes under the hip at
    mid-stance) plus the swing curve's last x. ``vx`` is the CoM speed at
    touchdown, which in the flight before touchdown is constant.
    """
    curve = gait.swing_front if leg == FRONT else gait.swing_hind
    return 0.5 * gait.stance_duration_s * vx + curve.x_m[-1]


def body_point(x: Any, z: Any, pitch: Any, point_in_body: tuple[float, float]) -> tuple[Any, Any]:
    """World position of a point given in the body frame (x forward, z up)."""
    cos, sin, _, _ = _backend(x, z, pitch)
    a, b = point_in_body
    return x + a * cos(pitch) - b * sin(pitch), z + a * sin(pitch) + b * cos(pitch)


def body_lower_corners(robot: RobotParams) -> tuple[tuple[float, float], tuple[float, float]]:
    """Lower front and lower rear corners of the torso box, in the body frame."""
    half_l, half_h = 0.5 * robot.body_length_m, 0.5 * robot.body_height_m
    return (half_l, -half_h), (-half_l, -half_h)
