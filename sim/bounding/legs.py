"""Per-leg state of the bounding controller and its 1 kHz foot kinematics.

:func:`foot_kinematics` is the sagittal two-link leg of :mod:`planner.kinematics`
(:func:`~planner.kinematics.leg_fk`, :func:`~planner.kinematics.leg_jacobian`)
carried into the world through the torso's pose and velocity, fused into one pass
of floats because it runs twice per control tick; :func:`both_kinematics` does
both legs with one sin/cos of the pitch. A test holds them to the shared functions
within 1e-12 over a grid, and bench/bench_sim.py times them against the shared path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.bounding.records import SWING


@dataclass
class LegState:
    """One leg pair's MuJoCo addresses and gait state, mutated by the controller's tick.

    Attributes mirror what each law needs: MuJoCo ids and addresses (site, touch
    sensor, dofs, actuators, qpos), the shoulder's x in the body frame, the phase and
    its clocks, the impulse servo's accumulators, the swing polynomials and curve,
    the stance's scalings and shapes, and ``kin``, this tick's :func:`foot_kinematics`.
    """

    name: str
    site_id: int
    touch_adr: int
    hip_dof: int
    knee_dof: int
    hip_act: int
    knee_act: int
    hip_qpos: int
    knee_qpos: int
    shoulder_x_body: float
    phase: str = SWING
    foot_vx: float = 0.0  # world foot velocity at the last swing tick
    pitch_ref: np.ndarray = field(default_factory=lambda: np.zeros(1))
    pitch_rate_ref: np.ndarray = field(default_factory=lambda: np.zeros(1))
    phase_start_s: float = 0.0
    force_start_s: float = 0.0  # start of the force profile (≥ the stance start)
    grf_x: float = 0.0  # measured ground force this tick
    grf_z: float = 0.0
    des_x: float = 0.0  # profile force of the last tick
    des_z: float = 0.0
    imp_err_x: float = 0.0  # ∫(profile − measured) over the stance so far
    imp_err_z: float = 0.0
    imp_x: float = 0.0  # measured ground impulse of the last tick
    imp_z: float = 0.0
    servo_active: bool = False
    swing_rate: float = 1.0  # 1 / (swing_fraction · expected flight)
    swing_poly_x: tuple[float, ...] = (0.0,)  # power basis in u
    swing_poly_z: tuple[float, ...] = (0.0,)
    kin: tuple[float, ...] = ()  # this tick's foot_kinematics()
    swing_end_x: float = 0.0  # held touchdown offset actually commanded
    placement_correction: float = 0.0  # learned: commanded minus intended end x
    # Stance.
    foot_x_m: float = 0.0
    alpha_x: float = 0.0
    alpha_z: float = 0.0
    shapes: tuple = ()
    feedback: bool = True
    # Swing.
    lift_dx: float = 0.0
    lift_dz: float = 0.0
    expected_flight_s: float = 0.23
    curve_x: tuple[float, ...] = ()
    curve_z: tuple[float, ...] = ()


def foot_kinematics(leg: LegState, q: list[float], qd: list[float], l1: float, l2: float):
    """Foot site position, velocity and hip/knee Jacobian in the world (x, z).

    Closed-form planar kinematics of the MJCF chain (equal to ``mj_jacSite`` on
    the foot site, which the tests check), in pure Python because it runs at
    1 kHz.

    Args:
        leg: The leg (its qpos/dof addresses and shoulder x).
        q: ``qpos`` as a list (x, z, θ first).
        qd: ``qvel`` as a list.
        l1: Thigh length.
        l2: Shank length.

    Returns:
        (px, pz, vx, vz, jx_hip, jz_hip, jx_knee, jz_knee).
    """
    th = q[2]
    c, s = math.cos(th), math.sin(th)
    q1, q12 = q[leg.hip_qpos], q[leg.hip_qpos] + q[leg.knee_qpos]
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q12), math.cos(q12)
    bx = l1 * s1 + l2 * s12 + leg.shoulder_x_body  # foot in the torso frame
    bz = -l1 * c1 - l2 * c12
    # ∂(foot in torso frame)/∂q: hip column (a1, b1), knee column (a2, b2).
    a2, b2 = l2 * c12, l2 * s12
    a1, b1 = l1 * c1 + a2, l1 * s1 + b2
    jx1, jz1 = c * a1 - s * b1, s * a1 + c * b1
    jx2, jz2 = c * a2 - s * b2, s * a2 + c * b2
    rx, rz = c * bx - s * bz, s * bx + c * bz
    w, d1, d2 = qd[2], qd[leg.hip_dof], qd[leg.knee_dof]
    vx = qd[0] - w * rz + jx1 * d1 + jx2 * d2
    vz = qd[1] + w * rx + jz1 * d1 + jz2 * d2
    return q[0] + rx, q[1] + rz, vx, vz, jx1, jz1, jx2, jz2


def both_kinematics(
    legs: tuple[LegState, ...], q: list[float], qd: list[float], l1: float, l2: float
) -> tuple[float, float]:
    """:func:`foot_kinematics` of each leg into ``leg.kin``, the body's sin/cos once.

    The same expressions in the same order as :func:`foot_kinematics` (so the same
    bits; tested), with one pair of trigonometric calls for the torso pitch and
    no function call per leg.

    Returns:
        (cos θ, sin θ), for this tick's shoulder positions.
    """
    th = q[2]
    c, s = math.cos(th), math.sin(th)
    w, x0, z0, vx0, vz0 = qd[2], q[0], q[1], qd[0], qd[1]
    for leg in legs:
        q1, q12 = q[leg.hip_qpos], q[leg.hip_qpos] + q[leg.knee_qpos]
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q12), math.cos(q12)
        bx = l1 * s1 + l2 * s12 + leg.shoulder_x_body
        bz = -l1 * c1 - l2 * c12
        a2, b2 = l2 * c12, l2 * s12
        a1, b1 = l1 * c1 + a2, l1 * s1 + b2
        jx1, jz1 = c * a1 - s * b1, s * a1 + c * b1
        jx2, jz2 = c * a2 - s * b2, s * a2 + c * b2
        rx, rz = c * bx - s * bz, s * bx + c * bz
        d1, d2 = qd[leg.hip_dof], qd[leg.knee_dof]
        vx = vx0 - w * rz + jx1 * d1 + jx2 * d2
        vz = vz0 + w * rx + jz1 * d1 + jz2 * d2
        leg.kin = (x0 + rx, z0 + rz, vx, vz, jx1, jz1, jx2, jz2)
    return c, s
