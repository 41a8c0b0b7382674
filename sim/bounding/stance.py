"""The stance law of the bounding controller: force profiles, stance plan, pitch law, servo.

* **Force profile.** The vertical force is α_z·shape, the horizontal force α_x·shape,
  shapes from :class:`planner.model.ForceShapes`; :func:`shape_value` is the 1 kHz
  copy of :func:`planner.model.stance_shape_value` (pure floats, tested equal).
* **Stance plan** (:func:`plan_stance`): the pair (α_x, α_z) chosen at touchdown on
  the planner's own model from the measured state, in closed form through
  :func:`stance_basis`.
* **Pitch law** (:func:`stance_pitch`, :func:`stance_force`): a PD about the model's
  predicted pitch of the stance, acting through the horizontal force.
* **Impulse servo** (:func:`measure_impulses`, :func:`impulse_servo`): in open-loop
  (overridden) stances, the measured ground impulse is made equal to the profile's.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from planner.model import stance_shape_value
from planner.params import GaitParams, RobotParams
from sim.bounding.legs import LegState
from sim.bounding.orbit import NominalStride
from sim.bounding.params import BoundingParams
from sim.bounding.records import StrideRecord

# --------------------------------------------------------------------------- force shapes


def bezier3(c: tuple[float, float, float, float], s: float) -> float:
    """Cubic Bernstein polynomial at s (pure floats: this runs at 1 kHz)."""
    u = 1.0 - s
    return u * u * u * c[0] + 3.0 * u * u * s * c[1] + 3.0 * u * s * s * c[2] + s * s * s * c[3]


def shape_value(shape_pair, s: float) -> float:
    """Force shape at normalised stance time s ∈ [0, 1] (rise half, then fall half).

    :func:`planner.model.stance_shape_value` for one float, specialised for the
    1 kHz tick (a test holds the two equal to 1e-12; bench/bench_sim.py times both).
    """
    if s < 0.5:
        return bezier3(shape_pair[0], 2.0 * s)
    return bezier3(shape_pair[1], min(2.0 * s - 1.0, 1.0))


def shape_mean(shape_pair) -> float:
    """Mean of a shape over the stance (each half's mean is its coefficients' mean)."""
    return 0.5 * (float(np.mean(shape_pair[0])) + float(np.mean(shape_pair[1])))


def shape_key(pair) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A shape pair as nested float tuples (hashable: the cache key of :func:`stance_basis`)."""
    return tuple(float(v) for v in pair[0]), tuple(float(v) for v in pair[1])


@dataclass(frozen=True)
class StanceBasis:
    """Integrals of a stance's force shapes that give the model's pitch in closed form.

    With u_x = (α_x/m) φ_x(t), u_z = (α_z/m) φ_z(t), x(t) = x0 + ẋ0 t + (α_x/m) Φ_x(t),
    z(t) = z0 + ż0 t − g t²/2 + (α_z/m) Φ_z(t) (Φ: double integrals), the model's
    θ̈ = (m/I)(z u_x − (x − p) u_z) is a sum of seven known functions of t
    (φ_x, t φ_x, t² φ_x, Φ_z φ_x, φ_z, t φ_z, Φ_x φ_z) times products of the
    state and the α's. ``rate[i]`` is the running integral of function i and
    ``angle[i]`` its second integral, sampled at the control ticks.
    """

    t: np.ndarray
    rate: np.ndarray  # (7, n)
    angle: np.ndarray  # (7, n)


@lru_cache(maxsize=64)
def stance_basis(shape_x, shape_z, stance_s: float, tick_s: float) -> StanceBasis:
    """Precompute :class:`StanceBasis` for one pair of shapes (cached; exact to ~1e-8)."""
    n_fine = 8000  # Simpson-like accuracy via cumulative trapezoid on a fine grid
    t = np.linspace(0.0, stance_s, n_fine + 1)
    s = t / stance_s

    def cum(f):
        out = np.zeros_like(f)
        out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))
        return out

    fx, fz = stance_shape_value(shape_x, s), stance_shape_value(shape_z, s)
    big_x, big_z = cum(cum(fx)), cum(cum(fz))
    funcs = [fx, t * fx, t * t * fx, big_z * fx, fz, t * fz, big_x * fz]
    rate = np.array([cum(f) for f in funcs])
    angle = np.array([cum(r) for r in rate])
    n_ticks = round(stance_s / tick_s)
    idx = np.round(np.linspace(0, n_fine, n_ticks + 1)).astype(int)
    return StanceBasis(t[idx], rate[:, idx], angle[:, idx])


# --------------------------------------------------------------------------- plan and pitch


def pitch_coefficients(
    state, ax: float, az: float, foot_x: float, robot: RobotParams
) -> np.ndarray:
    """Weights of the seven :class:`StanceBasis` functions in the model's θ̈ for one stance."""
    x, z, _, vx, vz, _ = state
    m = robot.mass_kg
    k, g = robot.inertia_ratio / m, robot.gravity_mps2
    return k * np.array(
        [
            ax * z,
            ax * vz,
            -0.5 * ax * g,
            ax * az / m,
            -az * (x - foot_x),
            -az * vx,
            -az * ax / m,
        ]
    )


def stance_pitch(
    state,
    ax: float,
    az: float,
    foot_x: float,
    shp_x,
    shp_z,
    robot: RobotParams,
    stance_s: float,
    tick_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Model pitch and pitch rate over one stance at the control ticks.

    The planner model's θ̈ = (m/I)(z u_x − (x − p) u_z) integrated through
    precomputed integrals of the force shapes (see :func:`stance_basis`).

    Returns:
        (θ samples, θ̇ samples), arrays of ``stance_s / tick_s + 1`` values.
    """
    basis = stance_basis(shape_key(shp_x), shape_key(shp_z), stance_s, tick_s)
    coef = pitch_coefficients(state, ax, az, foot_x, robot)
    rate = state[5] + coef @ basis.rate
    pitch = state[2] + state[5] * basis.t + coef @ basis.angle
    return pitch, rate


@dataclass(frozen=True)
class StanceTargets:
    """What a stance plan steers to: the nominal lift-off and the commanded speed.

    Attributes:
        nominal: The nominal stride at the commanded speed.
        speed_command_mps: Commanded speed.
        speed_bias_mps: Integral of past strides' speed errors.
        speed_weight: Weight of the lift-off speed error (None: the params' own).
    """

    nominal: NominalStride
    speed_command_mps: float
    speed_bias_mps: float
    speed_weight: float | None


def plan_stance(
    front: bool,
    state,
    foot_x: float,
    foot_vx: float,
    shp_x,
    shp_z,
    targets: StanceTargets,
    params: BoundingParams,
    robot: RobotParams,
    gait: GaitParams,
) -> tuple[float, float]:
    """Stance scalings (α_x, α_z) that steer the model to the nominal lift-off.

    Vertical impulse scaling with velocity feedback and pitch/speed
    stabilisation by the horizontal force, solved on the planner's model
    from the measured touchdown state: the lift-off vertical velocity,
    pitch rate and forward speed are affine in α_z, bilinear in (α_x, α_z)
    and affine in α_x respectively, so four model evaluations give them
    exactly and a few alternating least-squares steps pick the scalings.

    Args:
        front: The front pair (else the hind).
        state: Measured (x, z, θ, ẋ, ż, θ̇) at touchdown.
        foot_x: The foot's x at touchdown.
        foot_vx: The foot's world x velocity at its last swing tick.
        shp_x: Horizontal force shape (rise, fall).
        shp_z: Vertical force shape (rise, fall).
        targets: The nominal lift-off and the speed command.
        params: Controller gains.
        robot: Robot parameters.
        gait: Gait timing.
    """
    p, nom, m, ts = params, targets.nominal, robot.mass_kg, gait.stance_duration_s
    g = robot.gravity_mps2
    x, z, _, vx, vz, w = state
    vz_t, w_t = nom.liftoff_front if front else nom.liftoff_hind
    # Half the speed error per stance, plus the integral of past strides' errors.
    vx_t = vx + 0.5 * p.speed_gain * (targets.speed_command_mps - vx) + 0.5 * targets.speed_bias_mps
    # The foot lands moving with the body (held relative to the shoulder): the
    # impact takes about m_pair·v_foot of forward momentum; ask for it back.
    vx_t += p.impact_compensation * 2.0 * robot.leg_mass_kg * foot_vx / m
    # Stopping the foot by friction also needs a normal impulse, which the model
    # does not see: take it off the vertical target.
    vz_t -= p.impact_vertical_compensation * 2.0 * robot.leg_mass_kg * abs(foot_vx) / m
    kx = shape_mean(shp_x) * ts / m
    kz = shape_mean(shp_z) * ts / m
    az0 = nom.alpha_z
    basis = stance_basis(shape_key(shp_x), shape_key(shp_z), ts, p.control_period_s)
    e = basis.rate[:, -1]  # the seven shape integrals over the whole stance
    k = robot.inertia_ratio / m
    # θ̇_end = a0 + a1 α_x + a2 α_z + a3 α_x α_z (exact for the model), here around az0.
    a1 = k * (z * e[0] + vz * e[1] - 0.5 * g * e[2])
    a2 = -k * ((x - foot_x) * e[4] + vx * e[5])
    a3 = k * (e[3] - e[6]) / m
    a0 = w + a2 * az0
    a1 += a3 * az0
    wx = p.weight_speed if targets.speed_weight is None else targets.speed_weight
    if targets.speed_weight is None:
        wz = p.vertical_weight(targets.speed_command_mps)
    else:  # the approach's speed weight was tuned against the low-speed vertical weight
        wz = p.weight_vertical
    ww = p.weight_pitch_rate
    ax, daz = 0.0, 0.0
    az_max = robot.max_leg_force_n / max(max(shp_z[0]), max(shp_z[1]), 1e-6)
    for _ in range(3):
        b, c = a1 + a3 * daz, a0 + a2 * daz - w_t
        ax = -(ww * b * c + wx * kx * (vx - vx_t)) / (ww * b * b + wx * kx * kx)
        b2, c2 = a2 + a3 * ax, a0 + a1 * ax - w_t
        r0 = vz + kz * az0 - g * ts - vz_t
        daz = -(wz * kz * r0 + ww * b2 * c2) / (wz * kz * kz + ww * b2 * b2)
        daz = min(max(daz, 0.3 * az0 - az0), az_max - az0)
        lim = p.friction_coefficient * (az0 + daz)
        ax = min(max(ax, -lim), lim)
    return ax, az0 + daz


# --------------------------------------------------------------------------- 1 kHz stance law


def clip_force(fx: float, fz: float, mu: float, fz_max: float) -> tuple[float, float]:
    """Clip to 0 ≤ F_z ≤ fz_max, then into the friction cone |F_x| ≤ μ F_z.

    Comparisons rather than ``min``/``max`` calls (the same comparisons those
    make, so the same result, NaN included): this runs at 1 kHz.
    """
    if 0.0 > fz:
        fz = 0.0
    if fz_max < fz:
        fz = fz_max
    lim = mu * fz
    if -lim > fx:
        fx = -lim
    if lim < fx:
        fx = lim
    return fx, fz


def stance_force(
    leg, s: float, waiting: bool, z: float, th: float, w: float, p: BoundingParams, inertia: float
) -> tuple[float, float]:
    """The stance leg's force on the robot (x, z): the profile plus the pitch PD, unclipped.

    Args:
        leg: The leg's :class:`~sim.bounding.legs.LegState` (in stance).
        s: Normalised time of the force profile (0 while waiting for it).
        waiting: The profile has not started yet (an early hind foot in an overridden
            stride waits, limp, for the model's t2).
        z: Torso CoM height (the pitch law's lever arm).
        th: Torso pitch.
        w: Torso pitch rate.
        p: Controller gains.
        inertia: Pitch inertia of the robot.
    """
    shx, shz = leg.shapes
    envelope = shape_value(shz, s)
    fz = 0.0 if waiting else leg.alpha_z * envelope
    fx = 0.0 if waiting else leg.alpha_x * shape_value(shx, s)
    if leg.feedback:
        n_ref = len(leg.pitch_ref)
        k = int(s * (n_ref - 1) + 0.5)
        if n_ref - 1 < k:
            k = n_ref - 1
        acc = p.pitch_kp_per_s2 * (leg.pitch_ref[k] - th) + p.pitch_kd_per_s * (
            leg.pitch_rate_ref[k] - w
        )
        # θ̈ = (z F_x − (x − p) F_z)/I: the horizontal force moves the pitch.
        fx += envelope * inertia * acc / (0.2 if 0.2 > z else z)
    return fx, fz


def impulse_servo(
    leg, fx: float, fz: float, waiting: bool, p: BoundingParams, fz_max: float
) -> tuple[float, float]:
    """Feed back the stance's impulse error, so it delivers its profile's impulse.

    Legs' inertia and the touchdown impact make the ground force differ from the
    profile (the model's legs are massless); the error of the measured impulse
    (:func:`measure_impulses`) is integrated over the stance and returned through
    the force with time constant ``p.impulse_servo_time_s``.

    Args:
        leg: The leg's state (updated: the impulse error and the last profile force).
        fx: Clipped profile force, x.
        fz: Clipped profile force, z.
        waiting: The profile has not started yet (the error is kept, not applied).
        p: Controller gains.
        fz_max: Upper bound of the servoed vertical force.
    """
    dt = p.control_period_s
    if leg.servo_active:
        leg.imp_err_x += leg.des_x * dt - leg.imp_x
        leg.imp_err_z += leg.des_z * dt - leg.imp_z
    leg.servo_active = True
    leg.des_x, leg.des_z = fx, fz
    if waiting:
        return fx, fz
    fz = fz + leg.imp_err_z / p.impulse_servo_time_s
    fx = fx + leg.imp_err_x / p.impulse_servo_time_s
    return clip_force(fx, fz, p.friction_coefficient, fz_max)


def measure_impulses(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    foot_geom_leg: dict[int, LegState],
    legs: tuple[LegState, LegState],
    mass: float,
    g: float,
    dt: float,
    last_com_v: tuple[float, float] | None,
    rec: StrideRecord | None,
    f6: np.ndarray,
) -> tuple[float, float]:
    """Ground impulse of the last control tick per foot (for :func:`impulse_servo`).

    The total is exact, from the robot's momentum change (so it includes the
    touchdown impact between control ticks); it is split between the feet on
    the ground by their sampled contact forces.

    Args:
        model: The compiled scene.
        data: The simulation data.
        foot_geom_leg: Leg of each foot geom id.
        legs: (front, hind); each gets ``grf_z`` (normal force), ``imp_x``, ``imp_z``.
        mass: Robot mass.
        g: Gravity.
        dt: Control period.
        last_com_v: CoM (ẋ, ż) at the last tick, or None (then no force but gravity's).
        rec: The current stride, whose measured impulses are added to, or None.
        f6: Scratch array of 6 for ``mj_contactForce``.

    Returns:
        The CoM (ẋ, ż) now, the next tick's ``last_com_v``.
    """
    front, hind = legs
    front.grf_z = hind.grf_z = 0.0
    ncon = data.ncon
    if ncon:
        geoms = data.contact.geom.tolist()
        for k in range(ncon):
            g1, g2 = geoms[k]
            leg = foot_geom_leg.get(g2) or foot_geom_leg.get(g1)
            if leg is not None:
                mujoco.mj_contactForce(model, data, k, f6)
                leg.grf_z += float(f6[0])  # normal force: a share, sign-free
    mujoco.mj_subtreeVel(model, data)
    cv = data.subtree_linvel[1]
    cvx, cvz = float(cv[0]), float(cv[2])
    last = last_com_v or (cvx, cvz - g * dt)
    jx = mass * (cvx - last[0])
    jz = mass * (cvz - last[1] + g * dt)
    total = front.grf_z + hind.grf_z
    for leg in legs:
        share = leg.grf_z / total if total > 0.0 else 0.0
        leg.imp_x, leg.imp_z = share * jx, share * jz
        if rec is not None and share > 0.0:
            if leg is front:
                ix, iz = rec.measured_impulse_front_ns
                rec.measured_impulse_front_ns = (ix + leg.imp_x, iz + leg.imp_z)
            else:
                ix, iz = rec.measured_impulse_hind_ns
                rec.measured_impulse_hind_ns = (ix + leg.imp_x, iz + leg.imp_z)
    return cvx, cvz
