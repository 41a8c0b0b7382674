"""Landing control: scale the first front stance after a jump (Sec. V-D).

After the jump the front legs land with a vertical speed ż(t4) far below the
running gait's, and with extra angular momentum (the held swing foot hits the
ground fast). The landing front stance keeps the gait's Bézier shapes and
rescales them:

* vertical: the impulse brings ż back to its nominal value (eq. 35),
  ∫ u_z dt = ż_nom − ż(t4) + g T_stance, with ∫ u_z dt = α_z · T · mean(β)
  (the mean of the Bézier coefficients, no quadrature);
* horizontal: α_x is chosen so the stance's angular impulse cancels the extra
  angular momentum, returning θ̇ to its nominal value at front lift-off. The
  pitch rate at the end of a piece is the last Bézier coefficient of θ̇, i.e.
  θ̇0 + T · mean(θ̈ coefficients) — again a coefficient mean — and it is affine
  in α_x once α_z is fixed, so two closed-form evaluations give α_x exactly.

Eq. (35) of our copy reads ∫u_z dt = ż0 + ż(t4) + g T_stance; with ż(t4)
negative (falling) the momentum balance is ż_nom − ż(t4) + g T, which we use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.model import (
    FRONT,
    BodyState,
    ForceShapes,
    StanceScalings,
    build_stride,
    periodic_bound,
    shoulder_position,
    touchdown_offset_x,
)
from planner.params import GaitParams, RobotParams, check_range


@dataclass(frozen=True)
class LandingProfile:
    """Scaled force profiles of the first front stance after landing.

    Attributes:
        alpha_x_front: Horizontal scaling α_x^f of the landing stance (N).
        alpha_z_front: Vertical scaling α_z^f of the landing stance (N).
        vertical_impulse_ns: ∫F_z dt over the stance (N·s), eq. 35 times m.
        horizontal_impulse_ns: ∫F_x dt over the stance (N·s).
        target_vz_mps: ż the stance returns to (the bound's ż at front lift-off).
        target_pitch_rate_radps: θ̇ at front lift-off the stance aims for.
        extra_angular_momentum_nms: Angular momentum to cancel: I (θ̇(t4) − θ̇_nom) plus
            the impact's.
        speed_mps: Speed of the nominal bound used as the reference.
    """

    alpha_x_front: float
    alpha_z_front: float
    vertical_impulse_ns: float
    horizontal_impulse_ns: float
    target_vz_mps: float
    target_pitch_rate_radps: float
    extra_angular_momentum_nms: float
    speed_mps: float

    @property
    def scalings(self) -> StanceScalings:
        """Scalings for :func:`~planner.model.build_stride` (hind left at zero)."""
        return StanceScalings(self.alpha_x_front, self.alpha_z_front, 0.0, 0.0)


def impact_angular_momentum(
    state: BodyState, robot: RobotParams = RobotParams(), gait: GaitParams = GaitParams()
) -> float:
    """Estimate of the angular momentum about the CoM delivered by the front-foot impact.

    The held swing foot moves with the shoulder; at touchdown it stops. With
    an effective foot mass of one leg pair's shank (estimate: half of the two
    legs' mass), the impulse J = −m_eff v_foot acts at the foot, and the
    angular momentum change (θ nose-up) is z J_x + (p − x) J_z, the same
    lever arms as the model's θ̈ (eq. 13).

    Args:
        state: State at landing (front touchdown).
        robot: Robot parameters.
        gait: Gait (the touchdown offset of the front swing curve).

    Returns:
        Angular momentum change in N·m·s (nose-up positive).
    """
    xs, _ = shoulder_position(state.x_m, state.z_m, state.pitch_rad, FRONT, robot)
    d = robot.front_shoulder_in_body_m
    # Shoulder velocity = CoM velocity + θ̇ × offset (the foot is held relative to the shoulder).
    vx = state.vx_mps - d * math.sin(state.pitch_rad) * state.pitch_rate_radps
    vz = state.vz_mps + d * math.cos(state.pitch_rad) * state.pitch_rate_radps
    m_eff = robot.leg_mass_kg  # two legs × half a leg: estimate
    jx, jz = -m_eff * vx, -m_eff * vz
    foot_x = xs + touchdown_offset_x(state.vx_mps, FRONT, gait)
    return state.z_m * jx + (foot_x - state.x_m) * jz


def plan_landing(
    landing_state: BodyState,
    robot: RobotParams = RobotParams(),
    gait: GaitParams = GaitParams(),
    speed_mps: float | None = None,
    impact_angular_momentum_nms: float = 0.0,
    shapes: ForceShapes | None = None,
    max_force_n: float | None = None,
) -> LandingProfile:
    """Scale the landing front-stance force profiles (Sec. V-D, eq. 35).

    Args:
        landing_state: Planned state at landing t4 (``JumpSolution.trajectory.final_state()``).
        robot: Robot parameters.
        gait: Running gait (shapes, stance time) to return to.
        speed_mps: Speed of the reference bound; the landing state's ẋ when None.
        impact_angular_momentum_nms: Extra angular momentum from the foot impact, e.g.
            :func:`impact_angular_momentum` (the massless-leg model has none).
        shapes: Force shapes of the landing stance; the gait's when None. Only the
            front ones are used (the impulse factor is their coefficient mean).
        max_force_n: Peak force the leg pair can give; α_z is capped so the peak of
            the vertical profile stays below it (then ż is only partly restored, and
            α_x is solved for the capped α_z). None: no cap.

    Returns:
        The :class:`LandingProfile`.

    Raises:
        ValueError: If inputs are not finite or out of range.
    """
    speed, impact, shapes = _checked_inputs(
        landing_state, gait, speed_mps, impact_angular_momentum_nms, shapes, max_force_n
    )
    m, g, inertia = robot.mass_kg, robot.gravity_mps2, robot.pitch_inertia_kgm2
    t_stance = gait.stance_duration_s

    # The reference: the periodic bound's front stance, from its touchdown to its lift-off t1.
    bound = periodic_bound(speed, robot, gait)
    nominal = build_stride(bound.state, bound.scalings, bound.flight_time_s, robot, gait)
    lift = nominal.pieces[1].end_state()
    target_vz = float(lift[4])
    target_rate = float(lift[5]) - impact / inertia

    # Eq. 35: vertical impulse from the mean of the Bézier coefficients.
    impulse_z = target_vz - landing_state.vz_mps + g * t_stance  # ∫ u_z dt, m/s
    factor_z = _impulse_factor(shapes.front_z)  # mean of the rise and fall coefficients
    alpha_z = m * impulse_z / (t_stance * factor_z)
    if max_force_n is not None:
        peak = max(float(np.max(shapes.front_z[0])), float(np.max(shapes.front_z[1])), 1e-9)
        alpha_z = min(alpha_z, max_force_n / peak)

    # Horizontal: θ̇(t1) is affine in α_x; two closed-form evaluations give it exactly.
    def rate_at_liftoff(alpha_x: float) -> float:
        traj = build_stride(
            landing_state, StanceScalings(alpha_x, alpha_z, 0.0, 0.0), 0.0, robot, gait, shapes
        )
        return float(traj.pieces[1].end_state()[5])

    r0, r1 = rate_at_liftoff(0.0), rate_at_liftoff(1.0)
    alpha_x = (target_rate - r0) / (r1 - r0)
    factor_x = _impulse_factor(shapes.front_x)
    extra = inertia * (landing_state.pitch_rate_radps - bound.state.pitch_rate_radps) + impact
    return LandingProfile(
        alpha_x_front=float(alpha_x),
        alpha_z_front=float(alpha_z),
        vertical_impulse_ns=float(alpha_z * t_stance * factor_z),
        horizontal_impulse_ns=float(alpha_x * t_stance * factor_x),
        target_vz_mps=target_vz,
        target_pitch_rate_radps=target_rate,
        extra_angular_momentum_nms=float(extra),
        speed_mps=speed,
    )


def _checked_inputs(
    landing_state: BodyState,
    gait: GaitParams,
    speed_mps: float | None,
    impact_angular_momentum_nms: float,
    shapes: ForceShapes | None,
    max_force_n: float | None,
) -> tuple[float, float, ForceShapes]:
    """:func:`plan_landing`'s inputs checked: (speed, impact, shapes as float arrays)."""
    if not isinstance(landing_state, BodyState):
        raise ValueError(f"landing_state must be a BodyState, got {landing_state!r}")
    speed = landing_state.vx_mps if speed_mps is None else speed_mps
    speed = check_range("speed_mps", speed, 0.5, 6.0)
    impact = check_range("impact_angular_momentum_nms", impact_angular_momentum_nms, -100, 100)
    if max_force_n is not None:
        check_range("max_force_n", max_force_n, 0.0, 1e5, low_open=True)
    shapes = shapes or ForceShapes.from_gait(gait)
    if not isinstance(shapes, ForceShapes):
        raise ValueError(f"shapes must be a ForceShapes, got {shapes!r}")
    channels = (shapes.front_x, shapes.front_z, shapes.hind_x, shapes.hind_z)
    shapes = ForceShapes(*(tuple(np.asarray(h, dtype=float) for h in ch) for ch in channels))
    return speed, impact, shapes


def _impulse_factor(shape: tuple) -> float:
    """∫ profile dt / (α T) of a two-half shape: the mean of all its Bézier coefficients."""
    return 0.5 * (float(np.mean(shape[0])) + float(np.mean(shape[1])))
