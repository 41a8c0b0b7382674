"""The swing law of the bounding controller: the foot's curve and its Cartesian PD.

The foot follows the swing Bézier curve relative to the shoulder (world-aligned
axes, first point = lift-off offset, completed in ``swing_fraction`` of the expected
flight, then held; see :class:`planner.params.SwingCurve`), so it lands at shoulder
x + the curve's touchdown offset, the model's placement rule. The curve is turned
into a power-basis polynomial at lift-off (:func:`prepare_swing`) and evaluated by
Horner's rule at each 1 kHz tick (:func:`swing_force`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from planner import bezier
from planner.params import GaitParams, SwingCurve
from sim.bounding.params import BoundingParams


def gait_for_speed(gait: GaitParams, speed_mps: float) -> GaitParams:
    """The gait with each swing curve's last x made the absolute touchdown offset.

    In :class:`~planner.params.SwingCurve` the last x is an offset *beyond*
    the neutral point ẋ·T_stance/2 (the planner model's placement rule, see
    :func:`planner.model.touchdown_offset_x`); the swing PD needs the absolute
    target, so this adds the neutral point for the speed expected at
    touchdown. For the controller's use only: the planner's functions take the
    unshifted gait.
    """
    return replace(
        gait,
        swing_front=absolute_curve(gait.swing_front, gait, speed_mps),
        swing_hind=absolute_curve(gait.swing_hind, gait, speed_mps),
    )


def absolute_curve(curve: SwingCurve, gait: GaitParams, speed_mps: float) -> SwingCurve:
    """A swing curve with its last x made absolute: ẋ·T_stance/2 + the curve's extra offset."""
    end = 0.5 * gait.stance_duration_s * speed_mps + curve.x_m[-1]
    return SwingCurve(x_m=(*curve.x_m[:-1], end), z_m=curve.z_m)


def bezier_to_power(pts: tuple[float, ...]) -> tuple[float, ...]:
    """Power-basis coefficients c0..cn of a Bézier curve (Horner at 1 kHz is cheap)."""
    return tuple(float(v) for v in bezier.to_monomial(np.asarray(pts, dtype=float)))


def horner(c: tuple[float, ...], u: float) -> tuple[float, float]:
    """Polynomial Σ c_k u^k and its derivative at u."""
    value, rate = 0.0, 0.0
    for ck in reversed(c):
        rate = rate * u + value
        value = value * u + ck
    return value, rate


def prepare_swing(leg, swing_fraction: float) -> None:
    """Swing curve → power-basis polynomial of u ∈ [0, 1] (fast per-tick evaluation).

    The end point is moved by the leg's learned placement correction, so that
    the foot *lands* at the curve's touchdown offset despite the PD's overshoot.

    Args:
        leg: The leg's :class:`~sim.bounding.legs.LegState` (its curve, lift-off
            offset and expected flight set; the polynomials are written to it).
        swing_fraction: Share of the expected flight the curve takes.
    """
    leg.swing_rate = 1.0 / (swing_fraction * leg.expected_flight_s)
    end_x = leg.curve_x[-1] + leg.placement_correction
    leg.swing_end_x = end_x
    leg.swing_poly_x = bezier_to_power((leg.lift_dx, *leg.curve_x[:-1], end_x))
    leg.swing_poly_z = bezier_to_power((leg.lift_dz, *leg.curve_z))


def swing_force(
    leg,
    t: float,
    torso: tuple[float, ...],
    cos_sin: tuple[float, float],
    p: BoundingParams,
    min_foot_z: float,
    foot_r: float,
) -> tuple[float, float]:
    """The swing foot's Cartesian PD force (x, z) towards the curve's point at time t.

    Past the expected flight without a touchdown the target keeps moving down at
    ``p.search_speed_mps``, never below ``min_foot_z`` under the shoulder.

    Args:
        leg: The leg's state (in swing; ``leg.kin`` of this tick; ``foot_vx`` is set).
        t: Time.
        torso: Torso (x, z, θ, ẋ, ż, θ̇).
        cos_sin: cos θ and sin θ of this tick (from the kinematics).
        p: Controller gains.
        min_foot_z: Lowest target of the foot below the shoulder.
        foot_r: Foot radius (the target is the sphere's centre, the contact point + r).
    """
    x, z, _, vx, vz, w = torso
    foot_x, foot_z, fvx, fvz = leg.kin[:4]
    # The shoulder (_shoulder of the controller) with this tick's cos/sin of θ.
    c, sn = cos_sin
    d_sh = leg.shoulder_x_body
    xs, zs = x + d_sh * c, z + d_sh * sn
    vxs, vzs = vx - d_sh * sn * w, vz + d_sh * c * w
    flown = t - leg.phase_start_s
    u = flown * leg.swing_rate
    if u < 1.0:
        if 0.0 > u:
            u = 0.0
        dx, vdx = horner(leg.swing_poly_x, u)
        dz, vdz = horner(leg.swing_poly_z, u)
        vdx *= leg.swing_rate
        vdz *= leg.swing_rate
    else:
        dx, dz = leg.swing_end_x, leg.curve_z[-1]
        vdx = vdz = 0.0
    late = flown - leg.expected_flight_s
    if late > 0.0:  # no touchdown yet: keep reaching for the ground
        dz -= p.search_speed_mps * late
        vdz -= p.search_speed_mps
    if min_foot_z > dz:
        dz = min_foot_z
    leg.foot_vx = fvx
    fx = p.swing_kp_npm[0] * (xs + dx - foot_x) + p.swing_kd_nspm[0] * (vxs + vdx - fvx)
    fz = p.swing_kp_npm[1] * (zs + dz + foot_r - foot_z) + p.swing_kd_nspm[1] * (vzs + vdz - fvz)
    return fx, fz
