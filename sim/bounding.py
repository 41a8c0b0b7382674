"""Low-level bounding controller after Park, Wensing & Kim, IJRR 2017 (the paper's [17]).

One stride runs from a front touchdown to the next (the phases of
:mod:`planner.model`): front stance, aerial I, hind stance, aerial II.

* **Gait clock.** Each stance lasts ``GaitParams.stance_duration_s`` from its
  start; a stride starts at the detected front touchdown. Gait-pattern
  stabiliser: in normal strides a stance starts at the touchdown whenever it
  comes after half the expected flight (an early foot held against the moving
  ground would only brake the robot; a late one keeps extending until it
  lands), and the stance plan below steers the lift-off state back to the
  periodic orbit, which restores the pattern. In overridden strides the hind
  stance's force starts on the model's clock at t2 = T_stance + T_air (an early
  hind foot waits, limp), exactly the time-switched pattern the planner assumes.
* **Stance.** The vertical force is the Bézier profile α_z·shape, the
  horizontal force α_x·shape. In normal strides the pair (α_x, α_z) is planned
  at touchdown on the planner's own model from the measured state: α_z starts
  from the vertical impulse scaling (both stances supply m·g·T* per stride) and
  corrects the lift-off vertical velocity, α_x stabilises the pitch (lift-off
  pitch rate of the periodic orbit) and tracks the commanded speed (with an
  integral over strides against leg and impact losses); a weighted least
  squares picks both (the lift-off state is affine/bilinear in them, computed
  in closed form, :func:`stance_basis`). A pitch PD about the model's predicted
  pitch of that stance acts through the horizontal force. Forces respect the
  friction cone and ``RobotParams.max_leg_force_n``.
* **Overridden strides** (jump, landing): the given α's and shapes are applied
  open loop, with an impulse servo that makes the measured ground impulse
  equal the profile's (the model's legs are massless; the simulated ones lose
  momentum at touchdown).
* **Swing.** The foot follows the swing Bézier curve relative to the
  shoulder (world-aligned axes, first point = lift-off offset, completed in
  ``swing_fraction`` of the expected flight, then held; see
  :class:`planner.params.SwingCurve`) with a Cartesian PD, so the foot lands
  at shoulder x + the curve's touchdown offset, the model's placement rule
  (a correction learned from each touchdown removes the PD's overshoot; at
  speeds other than 2.4 m/s the touchdown point moves to the neutral point,
  :func:`gait_for_speed`, except before an overridden stride).
* **Torques.** Every force goes to the hip and knee through the transpose of
  the foot Jacobian (closed form, equal to ``mujoco.mj_jacSite`` on the foot
  site, tested), plus the legs' own gravity/Coriolis terms, clipped to the
  motor limits.

Inputs per stride: a desired speed (:meth:`BoundingController.set_speed`) and
an optional :class:`StrideOverride` for the next stride (jump or landing).
"""

from __future__ import annotations

import collections
import math
import threading
from dataclasses import dataclass, field, replace
from functools import lru_cache

import mujoco
import numpy as np

from planner import bezier
from planner.model import (
    BodyState,
    ForceShapes,
    PeriodicBound,
    StanceScalings,
    build_stride,
    periodic_bound,
)
from planner.params import (
    GaitParams,
    RobotParams,
    SwingCurve,
    check_positive,
    check_range,
)
from sim import constants as C
from sim.model import ModelParams

FRONT, HIND = C.FRONT, C.HIND
STANCE, SWING = "stance", "swing"


@dataclass(frozen=True)
class BoundingParams:
    """Gains and limits of the bounding controller.

    Attributes:
        control_period_s: Controller period (≥ 1 kHz).
        swing_kp_npm: Cartesian stiffness of the swing foot PD (x, z).
        swing_kd_nspm: Cartesian damping of the swing foot PD (x, z).
        pitch_kp_per_s2: Pitch PD stiffness: commanded θ̈ per rad of pitch error.
        pitch_kd_per_s: Pitch PD damping: commanded θ̈ per rad/s of pitch-rate error.
        speed_gain: Share of the speed error each stance targets, doubled (1: half the error
            per stance; 2: the front stance targets all of it).
        friction_coefficient: Friction limit |F_x| ≤ μ F_z the controller respects.
        min_swing_fraction: A contact before this fraction of the expected flight is ignored.
        search_speed_mps: Rate at which a late foot keeps extending downward.
        stance_damping_nms: Joint damping added in stance (keeps a loaded leg from buckling).
        speed_grid_mps: Grid step of the cached periodic orbits (interpolated between).
        impact_compensation: Share of the leg pair's touchdown momentum m_pair·v_foot
            returned through the horizontal force of the stance that follows.
        placement_learning_gain: Share of each touchdown's placement error (foot x minus
            shoulder x minus the curve's touchdown x) taken off the next swing's end point.
        impact_vertical_compensation: Share of m_pair·|v_foot| taken off the planned
            vertical impulse: stopping the foot by friction at touchdown needs a normal
            impulse of about that size, which the massless-leg model does not see.
        weight_vertical: Weight of the lift-off vertical-velocity error in the stance plan.
        weight_pitch_rate: Weight of the lift-off pitch-rate error in the stance plan.
        weight_speed: Weight of the lift-off speed error in the stance plan.
        speed_integral_gain: Share of each stride's mean-speed error added to the speed bias
            (integral action against unmodelled losses: leg swing, impacts).
        speed_bias_limit_mps: Bound of that bias.
        startup_speed_mps: Speed of the first strides after the start from standing.
        startup_ramp_mps: Largest speed-command change per stride during the start-up ramp.
        startup_hop_mps: Vertical take-off speed of the hop that starts the gait.
        impulse_servo_time_s: Time constant of the impulse servo of open-loop (overridden)
            stances, which makes the ground impulse equal the profile's despite the legs'
            mass and the touchdown impact (0 turns it off).
    """

    control_period_s: float = 0.001  # 1 kHz (issue: ≥ 1 kHz)
    swing_kp_npm: tuple[float, float] = (5000.0, 5000.0)  # tuned: lands ~1 cm from the rule
    swing_kd_nspm: tuple[float, float] = (100.0, 100.0)  # tuned (ζ ≈ 0.55 with the leg pair)
    pitch_kp_per_s2: float = 100.0  # estimate, tuned in MuJoCo
    pitch_kd_per_s: float = 10.0  # estimate, tuned in MuJoCo
    speed_gain: float = 1.7  # tuned in MuJoCo: 90 % of a speed step in one stride (eq. 2)
    friction_coefficient: float = 0.8  # below the MJCF's 1.0 for margin
    min_swing_fraction: float = 0.5  # estimate
    search_speed_mps: float = 0.3  # tuned: a late foot extends slowly
    stance_damping_nms: float = 0.5  # estimate
    speed_grid_mps: float = 0.1  # estimate: orbits change smoothly with speed
    impact_compensation: float = 0.8  # measured: a touchdown takes ~0.8 m_pair·v_foot
    placement_learning_gain: float = 0.5  # per touchdown, tuned
    impact_vertical_compensation: float = 0.2  # tuned: stride period ≈ T*
    weight_vertical: float = 0.3  # (m/s)⁻²: lift-off ż error in the stance plan, tuned
    weight_pitch_rate: float = 0.1  # (rad/s)⁻²: lift-off θ̇ error in the stance plan, tuned
    weight_speed: float = 10.0  # (m/s)⁻²: lift-off ẋ error in the stance plan, tuned
    speed_integral_gain: float = 0.15  # per stride, tuned
    speed_bias_limit_mps: float = 1.0  # anti-windup
    startup_speed_mps: float = 0.3  # estimate: first speed command after the hop
    startup_ramp_mps: float = 0.3  # estimate: per stride, ~β·v of Table I at 1 m/s
    startup_hop_mps: float = 0.2  # tuned: a small hop keeps the start-up pitch within ±17°
    impulse_servo_time_s: float = 0.003  # tuned: apex within 2 cm of the model

    def __post_init__(self) -> None:
        check_range("control_period_s", self.control_period_s, 1e-4, 1e-3)
        for name in ("swing_kp_npm", "swing_kd_nspm"):
            vals = tuple(float(v) for v in getattr(self, name))
            if len(vals) != 2:
                raise ValueError(f"{name} must have 2 entries (x, z), got {vals!r}")
            for v in vals:
                check_range(name, v, 0.0, 1e5)
            object.__setattr__(self, name, vals)
        check_range("pitch_kp_per_s2", self.pitch_kp_per_s2, 0.0, 1e4)
        check_range("pitch_kd_per_s", self.pitch_kd_per_s, 0.0, 1e3)
        check_range("speed_gain", self.speed_gain, 0.0, 2.0)
        check_range("friction_coefficient", self.friction_coefficient, 0.0, 2.0, low_open=True)
        check_range("min_swing_fraction", self.min_swing_fraction, 0.0, 1.0)
        check_positive("search_speed_mps", self.search_speed_mps)
        check_range("stance_damping_nms", self.stance_damping_nms, 0.0, 100.0)
        check_range("speed_grid_mps", self.speed_grid_mps, 0.01, 1.0)
        check_range("impact_compensation", self.impact_compensation, 0.0, 2.0)
        check_range("placement_learning_gain", self.placement_learning_gain, 0.0, 1.0)
        check_range("impact_vertical_compensation", self.impact_vertical_compensation, 0.0, 3.0)
        check_range("speed_integral_gain", self.speed_integral_gain, 0.0, 1.0)
        check_range("impulse_servo_time_s", self.impulse_servo_time_s, 0.0, 1.0)
        check_range("startup_speed_mps", self.startup_speed_mps, 0.1, 2.0)
        check_range("startup_ramp_mps", self.startup_ramp_mps, 0.01, 2.0)
        check_range("startup_hop_mps", self.startup_hop_mps, 0.0, 3.0)
        check_range("speed_bias_limit_mps", self.speed_bias_limit_mps, 0.0, 3.0)
        for name in ("weight_vertical", "weight_pitch_rate", "weight_speed"):
            check_range(name, getattr(self, name), 0.0, 1e3, low_open=True)


@dataclass(frozen=True)
class StrideOverride:
    """Force profiles of one stride, replacing the nominal controller (jump, landing).

    Channels left as None keep the nominal controller (with its feedback).
    Given channels are applied open loop, exactly as ``planner.model``
    integrates them, unless ``feedback`` is True.

    Attributes:
        alpha_x_front: Horizontal front scaling α_x^f (N), or None.
        alpha_z_front: Vertical front scaling α_z^f (N), or None.
        alpha_x_hind: Horizontal hind scaling α_x^h (N), or None.
        alpha_z_hind: Vertical hind scaling α_z^h (N), or None.
        flight_time_s: Aerial II duration T_air2 (sets the expected swing times), or None.
        shapes: Per-channel Bézier shapes, or None for the gait's.
        swing_front: Swing curve of the front flight that starts in this stride, or None.
        swing_hind: Swing curve of the hind flight that starts in this stride, or None.
        feedback: Add the nominal pitch/speed/vertical feedback to given channels too.
        hind_reach_m: Depth below the hind shoulder that the hind foot reaches for at
            this stride's hind touchdown, or None for the swing curve's end. The
            planner's model has the hind foot on the ground at t2 whatever the shoulder
            height; a foot that only reaches the curve's 0.40 m lands late under a
            higher shoulder and the hind stance starts late.
    """

    alpha_x_front: float | None = None
    alpha_z_front: float | None = None
    alpha_x_hind: float | None = None
    alpha_z_hind: float | None = None
    flight_time_s: float | None = None
    shapes: ForceShapes | None = None
    swing_front: SwingCurve | None = None
    swing_hind: SwingCurve | None = None
    feedback: bool = False
    hind_reach_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("alpha_x_front", "alpha_x_hind"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, check_range(name, v, -1e4, 1e4))
        for name in ("alpha_z_front", "alpha_z_hind"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, check_range(name, v, 0.0, 1e4))
        if self.flight_time_s is not None:
            object.__setattr__(
                self,
                "flight_time_s",
                check_range("flight_time_s", self.flight_time_s, 0.0, 2.0, low_open=True),
            )
        if self.hind_reach_m is not None:
            object.__setattr__(
                self, "hind_reach_m", check_range("hind_reach_m", self.hind_reach_m, 0.05, 1.0)
            )
        if self.shapes is not None and not isinstance(self.shapes, ForceShapes):
            raise ValueError(f"shapes must be a ForceShapes, got {self.shapes!r}")
        for name in ("swing_front", "swing_hind"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, SwingCurve):
                raise ValueError(f"{name} must be a SwingCurve, got {v!r}")

    @classmethod
    def from_scalings(
        cls, scalings: StanceScalings, flight_time_s: float, **kwargs
    ) -> StrideOverride:
        """Override of all four channels from a planner solution."""
        return cls(
            float(scalings.alpha_x_front),
            float(scalings.alpha_z_front),
            float(scalings.alpha_x_hind),
            float(scalings.alpha_z_hind),
            float(flight_time_s),
            **kwargs,
        )


@dataclass
class StrideRecord:
    """What happened in one stride (front touchdown to the next).

    Attributes:
        index: Stride number, from 0.
        t_start_s: Time of the front touchdown that began it.
        state: Torso state at that touchdown.
        speed_command_mps: Desired speed during the stride.
        overridden: Whether a :class:`StrideOverride` drove it.
        scalings: The α's actually used, as planned at each stance start
            (feedback inside the stance comes on top).
        front_liftoff_s: End of the front stance.
        hind_touchdown_s: Start of the hind stance (None if it never came).
        hind_liftoff_s: End of the hind stance.
        t_end_s: Time of the next front touchdown.
        duration_s: Stride period.
        mean_speed_mps: Mean forward speed over the stride (Δx / Δt).
        impulse_front_ns: Commanded ground impulse (x, z) of the front stance.
        impulse_hind_ns: Commanded ground impulse (x, z) of the hind stance.
        measured_impulse_front_ns: Ground impulse (x, z) measured on the front feet in
            this stride (from the robot's momentum; only when the impulse servo runs).
        measured_impulse_hind_ns: The same for the hind feet.
        peak_force_n: Largest commanded vertical force of the stride.
        torque_saturated: Whether any motor command hit its limit.
        hind_liftoff_state: Robot state at hind lift-off (start of aerial II).
        front_foot_offset_m: Front foot x minus front shoulder x at the front touchdown
            (the model's placement rule puts it at the swing curve's touchdown x).
        hind_foot_offset_m: The same for the hind pair at its touchdown.
        apex_height_m: Highest torso height in aerial II.
    """

    index: int
    t_start_s: float
    state: BodyState
    speed_command_mps: float
    overridden: bool
    scalings: dict[str, float] = field(default_factory=dict)
    front_liftoff_s: float | None = None
    hind_touchdown_s: float | None = None
    hind_liftoff_s: float | None = None
    t_end_s: float | None = None
    duration_s: float | None = None
    mean_speed_mps: float | None = None
    impulse_front_ns: tuple[float, float] = (0.0, 0.0)
    impulse_hind_ns: tuple[float, float] = (0.0, 0.0)
    measured_impulse_front_ns: tuple[float, float] = (0.0, 0.0)
    measured_impulse_hind_ns: tuple[float, float] = (0.0, 0.0)
    peak_force_n: float = 0.0
    torque_saturated: bool = False
    hind_liftoff_state: BodyState | None = None
    front_foot_offset_m: float | None = None
    hind_foot_offset_m: float | None = None
    apex_height_m: float | None = None


def robot_state(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[float, ...]:
    """(x, z, θ, ẋ, ż, θ̇): whole-robot CoM position and velocity, torso pitch and rate.

    The planner's rigid body is the whole robot with massless legs, so its CoM
    and momentum are the robot's; the pitch is the torso's (the MJCF puts the
    standing robot's CoM at the torso origin, between the shoulders).
    """
    mujoco.mj_subtreeVel(model, data)
    torso = 1  # the first body after the world (checked by the tests)
    com = data.subtree_com[torso]
    vel = data.subtree_linvel[torso]
    return (
        float(com[0]),
        float(com[2]),
        float(data.qpos[2]),
        float(vel[0]),
        float(vel[2]),
        float(data.qvel[2]),
    )


# --------------------------------------------------------------------------- nominal orbit


@dataclass(frozen=True)
class NominalStride:
    """The periodic bound at one speed, tabulated for the controller."""

    speed_mps: float
    alpha_x_front: float
    alpha_x_hind: float
    alpha_z: float
    liftoff_front: tuple[float, float]  # (ż, θ̇) at the end of the front stance
    liftoff_hind: tuple[float, float]  # (ż, θ̇) at the end of the hind stance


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


_ORBITS: collections.OrderedDict[tuple, PeriodicBound] = collections.OrderedDict()
_ORBITS_KEPT = 512  # a few gaits × a speed grid
_ORBITS_LOCK = threading.Lock()


def periodic_orbit(
    speed_mps: float, robot: RobotParams = RobotParams(), gait: GaitParams = GaitParams()
) -> PeriodicBound:
    """:func:`planner.model.periodic_bound`, cached by its (hashable) inputs.

    The orbit is a pure function of the exact speed and the frozen parameter sets,
    and a solve costs 15–25 ms; the cached object is the one the solver returned,
    so results are the same bit for bit. Thread-safe (the studio finds orbits in a
    background thread); the least recently used of more than 512 are dropped.

    Raises:
        ValueError: If the speed is out of range.
        RuntimeError: If no periodic orbit is found.
    """
    found = known_periodic_orbit(speed_mps, robot, gait)
    if found is not None:
        return found
    bound = periodic_bound(speed_mps, robot, gait)
    with _ORBITS_LOCK:
        _ORBITS[(float(speed_mps), robot, gait)] = bound
        while len(_ORBITS) > _ORBITS_KEPT:
            _ORBITS.popitem(last=False)
    return bound


def known_periodic_orbit(
    speed_mps: float, robot: RobotParams = RobotParams(), gait: GaitParams = GaitParams()
) -> PeriodicBound | None:
    """The cached :func:`periodic_orbit` at a speed if it has been found already, else None."""
    key = (float(speed_mps), robot, gait)
    with _ORBITS_LOCK:
        found = _ORBITS.get(key)
        if found is not None:
            _ORBITS.move_to_end(key)
        return found


@lru_cache(maxsize=128)
def nominal_stride_on_grid(speed_mps: float, robot: RobotParams, gait: GaitParams) -> NominalStride:
    """:class:`NominalStride` of the periodic orbit at exactly this speed (cached).

    :func:`nominal_stride` interpolates between these at multiples of its grid step.
    """
    pb = periodic_orbit(speed_mps, robot, gait)
    traj = build_stride(pb.state, pb.scalings, pb.flight_time_s, robot, gait)
    t1, _, t3, _ = traj.phase_times
    lo_f, lo_h = traj.state(t1)[0], traj.state(t3)[0]
    return NominalStride(
        speed_mps,
        float(pb.scalings.alpha_x_front),
        float(pb.scalings.alpha_x_hind),
        float(pb.scalings.alpha_z_front),
        (float(lo_f[4]), float(lo_f[5])),
        (float(lo_h[4]), float(lo_h[5])),
    )


def nominal_stride(
    speed_mps: float, robot: RobotParams, gait: GaitParams, grid_mps: float = 0.1
) -> NominalStride:
    """Periodic bound at a speed, linearly interpolated between cached grid speeds."""
    speed = check_range("speed_mps", speed_mps, 0.05, 6.0)
    lo = math.floor(speed / grid_mps + 1e-9) * grid_mps
    lo = max(round(lo, 6), grid_mps)
    hi = round(lo + grid_mps, 6)
    a = nominal_stride_on_grid(lo, robot, gait)
    if abs(speed - lo) < 1e-9:
        return a
    b = nominal_stride_on_grid(hi, robot, gait)
    w = (speed - lo) / grid_mps
    mix = lambda u, v: (1.0 - w) * u + w * v  # noqa: E731
    return NominalStride(
        speed,
        mix(a.alpha_x_front, b.alpha_x_front),
        mix(a.alpha_x_hind, b.alpha_x_hind),
        mix(a.alpha_z, b.alpha_z),
        (mix(a.liftoff_front[0], b.liftoff_front[0]), mix(a.liftoff_front[1], b.liftoff_front[1])),
        (mix(a.liftoff_hind[0], b.liftoff_hind[0]), mix(a.liftoff_hind[1], b.liftoff_hind[1])),
    )


def _bezier3(c: tuple[float, float, float, float], s: float) -> float:
    """Cubic Bernstein polynomial at s (pure floats: this runs at 1 kHz)."""
    u = 1.0 - s
    return u * u * u * c[0] + 3.0 * u * u * s * c[1] + 3.0 * u * s * s * c[2] + s * s * s * c[3]


def _bezier_to_power(pts: tuple[float, ...]) -> tuple[float, ...]:
    """Power-basis coefficients c0..cn of a Bézier curve (Horner at 1 kHz is cheap)."""
    return tuple(float(v) for v in bezier.to_monomial(np.asarray(pts, dtype=float)))


def _horner(c: tuple[float, ...], u: float) -> tuple[float, float]:
    """Polynomial Σ c_k u^k and its derivative at u."""
    value, rate = 0.0, 0.0
    for ck in reversed(c):
        rate = rate * u + value
        value = value * u + ck
    return value, rate


def _shape_value(shape_pair, s: float) -> float:
    """Force shape at normalised stance time s ∈ [0, 1] (rise half, then fall half)."""
    if s < 0.5:
        return _bezier3(shape_pair[0], 2.0 * s)
    return _bezier3(shape_pair[1], min(2.0 * s - 1.0, 1.0))


def _shape_mean(shape_pair) -> float:
    return 0.5 * (float(np.mean(shape_pair[0])) + float(np.mean(shape_pair[1])))


def _shape_key(pair) -> tuple[tuple[float, ...], tuple[float, ...]]:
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

    def shape(pair):
        rise, fall = np.asarray(pair[0]), np.asarray(pair[1])
        lo = s < 0.5
        out = np.empty_like(s)
        out[lo] = bezier.evaluate(rise, 2.0 * s[lo])
        out[~lo] = bezier.evaluate(fall, np.minimum(2.0 * s[~lo] - 1.0, 1.0))
        return out

    def cum(f):
        out = np.zeros_like(f)
        out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))
        return out

    fx, fz = shape(shape_x), shape(shape_z)
    big_x, big_z = cum(cum(fx)), cum(cum(fz))
    funcs = [fx, t * fx, t * t * fx, big_z * fx, fz, t * fz, big_x * fz]
    rate = np.array([cum(f) for f in funcs])
    angle = np.array([cum(r) for r in rate])
    n_ticks = round(stance_s / tick_s)
    idx = np.round(np.linspace(0, n_fine, n_ticks + 1)).astype(int)
    return StanceBasis(t[idx], rate[:, idx], angle[:, idx])


# --------------------------------------------------------------------------- controller


@dataclass(frozen=True)
class LegTelemetry:
    """One leg pair's controller state after the last control tick (for display and logs).

    Attributes:
        name: "front" or "hind".
        phase: "stance" or "swing" (:data:`STANCE`, :data:`SWING`).
        contact: Whether the foot's touch sensor reads above the controller's 1 N
            touchdown threshold, in the data as it is now (after the physics steps).
        foot_site_id: MuJoCo id of the foot site (the point the controller drives).
        measured_force_n: Ground force (x, z) on the feet over the last tick, from the
            robot's momentum change split by contact force (only while the impulse
            servo runs, i.e. in and before overridden strides; else zero or stale).
        profile_force_n: Force (x, z) of the stance profile at the last tick, as fed to
            the impulse servo (zero when it is off or the leg swings).
    """

    name: str
    phase: str
    contact: bool
    foot_site_id: int
    measured_force_n: tuple[float, float]
    profile_force_n: tuple[float, float]

    @property
    def in_stance(self) -> bool:
        """Whether the leg is in stance."""
        return self.phase == STANCE


@dataclass(frozen=True)
class ControllerTelemetry:
    """Snapshot of :class:`BoundingController` (see :meth:`BoundingController.telemetry`).

    Attributes:
        time_s: Simulation time of the data the snapshot was taken from.
        stride_index: Current stride, −1 before the first front touchdown.
        speed_command_mps: Desired speed of the current stride.
        speed_weight: Speed weight of the stance plans (None: ``BoundingParams.weight_speed``).
        overridden: Whether a :class:`StrideOverride` drives the current stride.
        legs: Per leg pair, in the order of ``sim.constants.LEGS`` (front, hind).
    """

    time_s: float
    stride_index: int
    speed_command_mps: float
    speed_weight: float | None
    overridden: bool
    legs: tuple[LegTelemetry, ...]

    def leg(self, name: str) -> LegTelemetry:
        """The telemetry of leg pair ``name`` ("front" or "hind")."""
        for leg in self.legs:
            if leg.name == name:
                return leg
        raise ValueError(f"leg must be one of {[leg.name for leg in self.legs]}, got {name!r}")


@dataclass
class _Leg:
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


class BoundingController:
    """Bounding controller for the planar Cheetah 2 model (see the module docstring).

    Args:
        model: The compiled scene.
        robot: Robot parameters (must match the model).
        gait: Gait timing, force shapes and swing curves.
        params: Controller gains.
        model_params: MJCF constants (foot radius, torque limits).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
        params: BoundingParams = BoundingParams(),
        model_params: ModelParams = ModelParams(),
    ):
        self.model = model
        self.robot = robot
        self.gait = gait
        self.params = params
        self.mp = model_params
        self.mass = robot.mass_kg
        self.g = robot.gravity_mps2
        self.foot_r = model_params.foot_radius_m
        self._tau_hip = model_params.hip_torque_limit_nm
        self._tau_knee = model_params.knee_torque_limit_nm
        self._f6 = np.zeros(6)
        self._last_com_v: tuple[float, float] | None = None
        self._foot_geom_leg: dict[int, _Leg] = {}
        self.legs: dict[str, _Leg] = {}
        for leg in C.LEGS:
            sensor = model.sensor(C.foot_touch_sensor(leg))
            self.legs[leg] = _Leg(
                leg,
                model.site(C.foot_site(leg)).id,
                int(model.sensor_adr[sensor.id]),
                int(model.jnt_dofadr[model.joint(C.hip_joint(leg)).id]),
                int(model.jnt_dofadr[model.joint(C.knee_joint(leg)).id]),
                model.actuator(C.hip_motor(leg)).id,
                model.actuator(C.knee_motor(leg)).id,
                int(model.jnt_qposadr[model.joint(C.hip_joint(leg)).id]),
                int(model.jnt_qposadr[model.joint(C.knee_joint(leg)).id]),
                robot.front_shoulder_in_body_m if leg == FRONT else robot.hind_shoulder_in_body_m,
            )
        for leg in C.LEGS:
            self._foot_geom_leg[model.geom(C.foot_geom(leg)).id] = self.legs[leg]
        # Foot site per leg pair: the point the controller drives (public, for displays).
        self.foot_site_ids: dict[str, int] = {leg: self.legs[leg].site_id for leg in C.LEGS}
        self._default_shapes = ForceShapes.from_gait(gait)
        # Constants of the 1 kHz tick, read once (the parameter sets are frozen).
        self._l1, self._l2 = robot.thigh_length_m, robot.shank_length_m
        self._min_foot_z = 0.02 - robot.leg_length_m
        self._max_force = robot.max_leg_force_n
        self._servo_max_force = 1.2 * robot.max_leg_force_n
        self._leg_order = (self.legs[FRONT], self.legs[HIND])
        self._data: mujoco.MjData | None = None  # the MjData whose views are bound below
        self.reset(2.4)

    # ------------------------------------------------------------------ commands
    def reset(self, speed_mps: float, t_s: float = 0.0) -> None:
        """Forget the gait state; the next front touchdown starts stride 0."""
        self.speed_command = check_range("speed_mps", speed_mps, 0.0, 6.0)
        self._pending_speed: float | None = None
        # Speed weight of the stance plans from the next one on; None: params.weight_speed.
        self.speed_weight: float | None = None
        self._speed_ramp: float | None = None
        self._pending_override: StrideOverride | None = None
        self.override: StrideOverride | None = None
        self.nominal = nominal_stride(
            max(self.speed_command, 0.1), self.robot, self.gait, self.params.speed_grid_mps
        )
        self.stride_start_s: float | None = None
        self.hind_scheduled_s: float | None = None
        self.stride_index = -1
        self.current: StrideRecord | None = None
        self.records: list[StrideRecord] = []
        self.speed_bias = 0.0  # integral of the stride speed error (m/s)
        self._last_com_v: tuple[float, float] | None = None
        for leg in self.legs.values():
            leg.placement_correction = 0.0
            leg.phase = SWING
            leg.expected_flight_s = self.gait.aerial_duration_s * 2 + self.gait.stance_duration_s
            # As if the swing had just finished, so a touchdown is accepted at once.
            leg.phase_start_s = t_s - self.gait.swing_fraction * leg.expected_flight_s
            curve = self.gait.swing_front if leg.name == FRONT else self.gait.swing_hind
            curve = absolute_curve(curve, self.gait, self.speed_command)
            leg.curve_x, leg.curve_z = curve.x_m, curve.z_m
            # Start as if the swing had finished: hold the touchdown offset.
            leg.lift_dx, leg.lift_dz = curve.x_m[-1], curve.z_m[-1]
            self._prepare_swing(leg)
        # Before the first front touchdown the hind pair is treated as landing on schedule.

    def start_on_orbit(self, t_s: float, traj=None) -> None:
        """Set the swing clocks as the model has them at a front touchdown at ``t_s``.

        The front pair has just finished its swing; the hind pair lifted off one
        aerial phase earlier at the mirror image of its touchdown offset (the
        planner model's assumption, see ``StrideTrajectory._swing``).
        """
        front, hind = self.legs[FRONT], self.legs[HIND]
        front.phase_start_s = t_s - front.expected_flight_s
        ta, ts = self.gait.aerial_duration_s, self.gait.stance_duration_s
        hind.phase_start_s = t_s - ta
        hind.expected_flight_s = 2 * ta + ts
        hind.lift_dx = -hind.curve_x[-1]
        hind.lift_dz = self.gait.swing_hind.z_m[-1]
        for leg in (front, hind):
            self._prepare_swing(leg)

    def set_speed(self, speed_mps: float, max_change_per_stride_mps: float | None = None) -> None:
        """Desired forward speed, taken up at the next front touchdown (one per stride).

        Args:
            speed_mps: Desired speed in [0, 6] m/s.
            max_change_per_stride_mps: If given, approach the speed by at most this much
                per stride (a ramp, e.g. for the start from standing); None jumps at once
                (the approach planner sends one command per stride itself).
        """
        self._pending_speed = check_range("speed_mps", speed_mps, 0.0, 6.0)
        self._speed_ramp = (
            None
            if max_change_per_stride_mps is None
            else check_range(
                "max_change_per_stride_mps", max_change_per_stride_mps, 0.0, 6.0, low_open=True
            )
        )

    def launch_from_standing(self, t_s: float, speed_mps: float = 2.4) -> None:
        """Start bounding from standing still on all four feet (both pairs in stance).

        Both pairs push once together (a small forward hop, the hind pair a little
        harder so the robot lands front first), then the normal gait takes over at the
        first front touchdown while the speed command ramps up to ``speed_mps`` by
        ``BoundingParams.startup_ramp_mps`` per stride.
        """
        speed = check_range("speed_mps", speed_mps, 0.0, 6.0)
        self.reset(self.params.startup_speed_mps, t_s)
        self.set_speed(speed, self.params.startup_ramp_mps)
        m, g, ts = self.mass, self.g, self.gait.stance_duration_s
        mean = self._default_shapes.front_z
        mean = 0.5 * (float(np.mean(mean[0])) + float(np.mean(mean[1])))
        # Vertical: weight over the stance plus a take-off velocity; horizontal: a nudge.
        az = m * (g * ts + self.params.startup_hop_mps) / (2.0 * mean * ts)
        ax = m * self.params.startup_speed_mps / (2.0 * mean * ts)
        shapes = self._default_shapes
        for leg, share in ((self.legs[FRONT], 0.9), (self.legs[HIND], 1.1)):
            leg.phase, leg.phase_start_s, leg.force_start_s = STANCE, t_s, t_s
            leg.alpha_x, leg.alpha_z = ax, share * az
            shp_x, shp_z = (shapes.front_x, shapes.front_z)
            leg.shapes = _shape_key(shp_x), _shape_key(shp_z)
            leg.feedback = False
            leg.expected_flight_s = self.gait.stance_duration_s

    def swing_end_s(self, leg: str) -> float | None:
        """Time the swing curve of ``leg`` ("front" or "hind") reaches its touchdown point.

        The foot then holds that point until it touches down, so a touchdown comes
        at this time at the earliest unless the ground is met on the way down.

        Returns:
            The time in s, or None when the leg is in stance.
        """
        if leg not in self.legs:
            raise ValueError(f"leg must be one of {sorted(self.legs)}, got {leg!r}")
        state = self.legs[leg]
        if state.phase != SWING:
            return None
        return state.phase_start_s + 1.0 / state.swing_rate

    def set_speed_weight(self, weight: float | None) -> None:
        """Weight of the lift-off speed error in the stance plans from the next one on.

        Args:
            weight: In (0, 1000] (the range of ``BoundingParams.weight_speed``, in
                (m/s)⁻²), or None for ``BoundingParams.weight_speed``. :meth:`reset`
                sets it back to None.

        Raises:
            ValueError: Naming the value and the range.
        """
        self.speed_weight = (
            None if weight is None else check_range("speed_weight", weight, 0.0, 1e3, low_open=True)
        )

    def telemetry(self) -> ControllerTelemetry:
        """A snapshot of the gait state and the last tick's forces (see :class:`LegTelemetry`)."""
        data, dt = self._data, self.params.control_period_s
        legs = []
        for name in C.LEGS:
            leg = self.legs[name]
            touch = 0.0 if data is None else float(data.sensordata[leg.touch_adr])
            legs.append(
                LegTelemetry(
                    name,
                    leg.phase,
                    touch > 1.0,
                    leg.site_id,
                    (float(leg.imp_x / dt), float(leg.imp_z / dt)),
                    (float(leg.des_x), float(leg.des_z)),
                )
            )
        return ControllerTelemetry(
            0.0 if data is None else float(data.time),
            self.stride_index,
            self.speed_command,
            self.speed_weight,
            self.override is not None,
            tuple(legs),
        )

    def override_next_stride(self, override: StrideOverride | None) -> None:
        """Drive the next stride (from the next front touchdown) with these force profiles."""
        if override is not None and not isinstance(override, StrideOverride):
            raise ValueError(f"override must be a StrideOverride or None, got {override!r}")
        self._pending_override = override

    # ------------------------------------------------------------------ helpers
    def foot_kinematics(self, leg: _Leg, q: list[float], qd: list[float]):
        """Foot site position, velocity and hip/knee Jacobian in the world (x, z).

        Closed-form planar kinematics of the MJCF chain (equal to ``mj_jacSite`` on
        the foot site, which the tests check), in pure Python because it runs at
        1 kHz: returns (px, pz, vx, vz, jx_hip, jz_hip, jx_knee, jz_knee).
        """
        l1, l2 = self.robot.thigh_length_m, self.robot.shank_length_m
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

    def _both_kinematics(self, q: list[float], qd: list[float]) -> None:
        """:meth:`foot_kinematics` of both legs into ``leg.kin``, the body's sin/cos once.

        The same expressions in the same order as the per-leg method (so the same
        bits; tested), with one pair of trigonometric calls for the torso pitch and
        no method call per leg.
        """
        l1, l2 = self._l1, self._l2
        th = q[2]
        c, s = math.cos(th), math.sin(th)
        self._pitch_cos_sin = c, s  # for this tick's shoulder positions
        w, x0, z0, vx0, vz0 = qd[2], q[0], q[1], qd[0], qd[1]
        for leg in self._leg_order:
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

    def _bind(self, data: mujoco.MjData) -> None:
        """Views into ``data``'s arrays (its buffers never move), made once per MjData."""
        self._data = data
        self._qpos, self._qvel = data.qpos, data.qvel
        self._sensordata, self._qfrc_bias, self._ctrl = data.sensordata, data.qfrc_bias, data.ctrl

    def _shoulder(self, leg: _Leg, x, z, th, vx, vz, w):
        c, s = math.cos(th), math.sin(th)
        d = leg.shoulder_x_body
        return x + d * c, z + d * s, vx - d * s * w, vz + d * c * w

    def _flight_time(self) -> float:
        if self.override is not None and self.override.flight_time_s is not None:
            return self.override.flight_time_s
        return self.gait.aerial_duration_s

    # ------------------------------------------------------------------ events
    def _start_stride(self, t: float, state: tuple[float, ...]) -> None:
        if self.current is not None:
            rec = self.current
            rec.t_end_s = t
            rec.duration_s = t - rec.t_start_s
            rec.mean_speed_mps = (state[0] - rec.state.x_m) / max(rec.duration_s, 1e-9)
            self.records.append(rec)
            if not rec.overridden:
                err = rec.speed_command_mps - rec.mean_speed_mps
                lim = self.params.speed_bias_limit_mps
                self.speed_bias = min(
                    max(self.speed_bias + self.params.speed_integral_gain * err, -lim), lim
                )
        if self._pending_speed is not None:
            if self._speed_ramp is None:
                self.speed_command = self._pending_speed
                self._pending_speed = None
            else:
                step = self._pending_speed - self.speed_command
                if abs(step) <= self._speed_ramp:
                    self.speed_command, self._pending_speed = self._pending_speed, None
                else:
                    self.speed_command += math.copysign(self._speed_ramp, step)
        self.override, self._pending_override = self._pending_override, None
        hind = self.legs[HIND]
        if self.override is not None and self.override.hind_reach_m is not None:
            if hind.phase == SWING and hind.curve_z:
                # Mid-swing (about a third through): moving the end point shifts the
                # target by u³ of the change, a few millimetres now.
                reach = min(self.override.hind_reach_m, self.robot.leg_length_m - 0.02)
                hind.curve_z = (*hind.curve_z[:-1], -reach)
                self._prepare_swing(hind)
        self.nominal = nominal_stride(
            max(self.speed_command, 0.1), self.robot, self.gait, self.params.speed_grid_mps
        )
        self.stride_index += 1
        self.stride_start_s = t
        self.hind_scheduled_s = t + self.gait.stance_duration_s + self.gait.aerial_duration_s
        self.current = StrideRecord(
            self.stride_index,
            t,
            BodyState(*state),
            self.speed_command,
            self.override is not None,
        )

    def stance_pitch(self, state, ax: float, az: float, foot_x: float, shp_x, shp_z):
        """Model pitch and pitch rate over one stance at the control ticks.

        The planner model's θ̈ = (m/I)(z u_x − (x − p) u_z) integrated through
        precomputed integrals of the force shapes (see :func:`stance_basis`).

        Returns:
            (θ samples, θ̇ samples), arrays of ``T_stance / control_period + 1`` values.
        """
        basis = stance_basis(
            _shape_key(shp_x),
            _shape_key(shp_z),
            self.gait.stance_duration_s,
            self.params.control_period_s,
        )
        coef = self._pitch_coefficients(state, ax, az, foot_x)
        rate = state[5] + coef @ basis.rate
        pitch = state[2] + state[5] * basis.t + coef @ basis.angle
        return pitch, rate

    def _pitch_coefficients(self, state, ax: float, az: float, foot_x: float) -> np.ndarray:
        x, z, _, vx, vz, _ = state
        m, k = self.mass, self.robot.inertia_ratio / self.mass
        return k * np.array(
            [
                ax * z,
                ax * vz,
                -0.5 * ax * self.g,
                ax * az / m,
                -az * (x - foot_x),
                -az * vx,
                -az * ax / m,
            ]
        )

    def _plan_stance(self, leg: _Leg, state, foot_x: float, shp_x, shp_z) -> tuple[float, float]:
        """Stance scalings (α_x, α_z) that steer the model to the nominal lift-off.

        Vertical impulse scaling with velocity feedback and pitch/speed
        stabilisation by the horizontal force, solved on the planner's model
        from the measured touchdown state: the lift-off vertical velocity,
        pitch rate and forward speed are affine in α_z, bilinear in (α_x, α_z)
        and affine in α_x respectively, so four model evaluations give them
        exactly and a few alternating least-squares steps pick the scalings.
        """
        p, nom, m, ts = self.params, self.nominal, self.mass, self.gait.stance_duration_s
        front = leg.name == FRONT
        x, z, _, vx, vz, w = state
        vz_t, w_t = nom.liftoff_front if front else nom.liftoff_hind
        # Half the speed error per stance, plus the integral of past strides' errors.
        vx_t = vx + 0.5 * p.speed_gain * (self.speed_command - vx) + 0.5 * self.speed_bias
        # The foot lands moving with the body (held relative to the shoulder): the
        # impact takes about m_pair·v_foot of forward momentum; ask for it back.
        vx_t += p.impact_compensation * 2.0 * self.robot.leg_mass_kg * leg.foot_vx / m
        # Stopping the foot by friction also needs a normal impulse, which the model
        # does not see: take it off the vertical target.
        vz_t -= p.impact_vertical_compensation * 2.0 * self.robot.leg_mass_kg * abs(leg.foot_vx) / m
        kx = _shape_mean(shp_x) * ts / m
        kz = _shape_mean(shp_z) * ts / m
        az0 = nom.alpha_z
        basis = stance_basis(_shape_key(shp_x), _shape_key(shp_z), ts, p.control_period_s)
        e = basis.rate[:, -1]  # the seven shape integrals over the whole stance
        k = self.robot.inertia_ratio / m
        # θ̇_end = a0 + a1 α_x + a2 α_z + a3 α_x α_z (exact for the model), here around az0.
        a1 = k * (z * e[0] + vz * e[1] - 0.5 * self.g * e[2])
        a2 = -k * ((x - foot_x) * e[4] + vx * e[5])
        a3 = k * (e[3] - e[6]) / m
        a0 = w + a2 * az0
        a1 += a3 * az0
        wx = p.weight_speed if self.speed_weight is None else self.speed_weight
        wz, ww = p.weight_vertical, p.weight_pitch_rate
        ax, daz = 0.0, 0.0
        az_max = self.robot.max_leg_force_n / max(max(shp_z[0]), max(shp_z[1]), 1e-6)
        for _ in range(3):
            b, c = a1 + a3 * daz, a0 + a2 * daz - w_t
            ax = -(ww * b * c + wx * kx * (vx - vx_t)) / (ww * b * b + wx * kx * kx)
            b2, c2 = a2 + a3 * ax, a0 + a1 * ax - w_t
            r0 = vz + kz * az0 - self.g * ts - vz_t
            daz = -(wz * kz * r0 + ww * b2 * c2) / (wz * kz * kz + ww * b2 * b2)
            daz = min(max(daz, 0.3 * az0 - az0), az_max - az0)
            lim = p.friction_coefficient * (az0 + daz)
            ax = min(max(ax, -lim), lim)
        return ax, az0 + daz

    def _begin_stance(self, leg: _Leg, t: float, state, foot_x: float) -> None:
        ov = self.override
        front = leg.name == FRONT
        shapes = ov.shapes if ov is not None and ov.shapes is not None else self._default_shapes
        shp_x, shp_z = (shapes.front_x, shapes.front_z) if front else (shapes.hind_x, shapes.hind_z)
        ax_given = None if ov is None else (ov.alpha_x_front if front else ov.alpha_x_hind)
        az_given = None if ov is None else (ov.alpha_z_front if front else ov.alpha_z_hind)
        if ax_given is None or az_given is None:
            ax, az = self._plan_stance(leg, state, foot_x, shp_x, shp_z)
            ax = ax if ax_given is None else ax_given
            az = az if az_given is None else az_given
            leg_fb = True
        else:
            ax, az, leg_fb = ax_given, az_given, ov.feedback

        # Reference for the in-stance pitch PD: the model's own prediction of this stance.
        leg.pitch_ref, leg.pitch_rate_ref = (
            v.tolist() for v in self.stance_pitch(state, ax, az, foot_x, shp_x, shp_z)
        )
        leg.phase, leg.phase_start_s = STANCE, t
        leg.force_start_s = t
        leg.imp_err_x = leg.imp_err_z = 0.0
        leg.servo_active = True  # the impact of this very tick counts
        leg.des_x = leg.des_z = 0.0
        if ov is not None and not front and self.hind_scheduled_s is not None:
            # Time-switched like the model: an early hind foot waits, limp, for t2.
            leg.force_start_s = max(t, self.hind_scheduled_s)
        leg.foot_x_m = foot_x
        offset = foot_x - self._shoulder(leg, *self._torso_state)[0]
        if leg.curve_x:
            # Learn the landing error of the foot PD (placement rule: the curve's end x).
            err = offset - leg.curve_x[-1]
            gain = self.params.placement_learning_gain
            leg.placement_correction = min(max(leg.placement_correction - gain * err, -0.05), 0.05)
        rec = self.current
        if rec is not None:
            if front and rec.front_foot_offset_m is None:
                rec.front_foot_offset_m = offset
            elif not front and rec.hind_foot_offset_m is None:
                rec.hind_foot_offset_m = offset
        leg.alpha_x, leg.alpha_z = ax, az
        leg.shapes = (tuple(shp_x[0]), tuple(shp_x[1])), (tuple(shp_z[0]), tuple(shp_z[1]))
        leg.feedback = leg_fb
        if self.current is not None:
            self.current.scalings[f"alpha_x_{leg.name}"] = ax
            self.current.scalings[f"alpha_z_{leg.name}"] = az
            if not front and self.current.hind_touchdown_s is None:
                self.current.hind_touchdown_s = t

    def _prepare_swing(self, leg: _Leg) -> None:
        """Swing curve → power-basis polynomial of u ∈ [0, 1] (fast per-tick evaluation).

        The end point is moved by the leg's learned placement correction, so that
        the foot *lands* at the curve's touchdown offset despite the PD's overshoot.
        """
        leg.swing_rate = 1.0 / (self.gait.swing_fraction * leg.expected_flight_s)
        end_x = leg.curve_x[-1] + leg.placement_correction
        leg.swing_end_x = end_x
        leg.swing_poly_x = _bezier_to_power((leg.lift_dx, *leg.curve_x[:-1], end_x))
        leg.swing_poly_z = _bezier_to_power((leg.lift_dz, *leg.curve_z))

    def _begin_swing(self, leg: _Leg, t: float, state, torso, foot) -> None:
        xs, zs, _, _ = self._shoulder(leg, *torso)
        leg.phase, leg.phase_start_s = SWING, t
        leg.lift_dx, leg.lift_dz = foot[0] - xs, foot[1] - self.foot_r - zs
        ts, ta, t2 = self.gait.stance_duration_s, self.gait.aerial_duration_s, self._flight_time()
        ov = self.override
        # The touchdown offset is the neutral point for the speed at touchdown: the
        # command in normal strides; before an overridden stride, the speed now (the
        # planner's model places that stride's feet with the touchdown ẋ).
        speed = state[3] if self._pending_override is not None else self.speed_command
        if leg.name == FRONT:
            leg.expected_flight_s = ta + ts + t2
            curve = ov.swing_front if ov is not None and ov.swing_front else self.gait.swing_front
        else:
            leg.expected_flight_s = t2 + ts + ta
            curve = ov.swing_hind if ov is not None and ov.swing_hind else self.gait.swing_hind
        curve = absolute_curve(curve, self.gait, speed)
        leg.curve_x, leg.curve_z = curve.x_m, curve.z_m
        self._prepare_swing(leg)
        rec = self.current
        if rec is not None:
            if leg.name == FRONT and rec.front_liftoff_s is None:
                rec.front_liftoff_s = t
            elif (
                leg.name == HIND and rec.hind_touchdown_s is not None and rec.hind_liftoff_s is None
            ):
                rec.hind_liftoff_s = t
                rec.hind_liftoff_state = BodyState(*state)

    # ------------------------------------------------------------------ control law
    def _measure_impulses(self, data: mujoco.MjData) -> None:
        """Ground impulse of the last control tick per foot (for the impulse servo).

        The total is exact, from the robot's momentum change (so it includes the
        touchdown impact between control ticks); it is split between the feet on
        the ground by their sampled contact forces.
        """
        m, front, hind = self.model, self.legs[FRONT], self.legs[HIND]
        front.grf_z = hind.grf_z = 0.0
        ncon = data.ncon
        if ncon:
            geoms = data.contact.geom.tolist()
            for k in range(ncon):
                g1, g2 = geoms[k]
                leg = self._foot_geom_leg.get(g2) or self._foot_geom_leg.get(g1)
                if leg is not None:
                    mujoco.mj_contactForce(m, data, k, self._f6)
                    leg.grf_z += float(self._f6[0])  # normal force: a share, sign-free
        mujoco.mj_subtreeVel(m, data)
        cv = data.subtree_linvel[1]
        cvx, cvz = float(cv[0]), float(cv[2])
        dt = self.params.control_period_s
        last = self._last_com_v or (cvx, cvz - self.g * dt)
        jx = self.mass * (cvx - last[0])
        jz = self.mass * (cvz - last[1] + self.g * dt)
        self._last_com_v = (cvx, cvz)
        total = front.grf_z + hind.grf_z
        rec = self.current
        for leg in (front, hind):
            share = leg.grf_z / total if total > 0.0 else 0.0
            leg.imp_x, leg.imp_z = share * jx, share * jz
            if rec is not None and share > 0.0:
                if leg.name == FRONT:
                    ix, iz = rec.measured_impulse_front_ns
                    rec.measured_impulse_front_ns = (ix + leg.imp_x, iz + leg.imp_z)
                else:
                    ix, iz = rec.measured_impulse_hind_ns
                    rec.measured_impulse_hind_ns = (ix + leg.imp_x, iz + leg.imp_z)

    def compute(self, data: mujoco.MjData) -> None:
        """Run one control tick: update the gait, write ``data.ctrl``.

        Written for speed (it runs 1000 times per simulated second): small
        arrays are read once as Python lists, the swing curves are
        pre-converted to polynomials at lift-off, both legs' kinematics share one
        sin/cos of the pitch, and clamps are comparisons rather than ``min``/``max``
        calls (the same comparisons those make, so the same result, NaN included).
        """
        m, p = self.model, self.params
        if data is not self._data:
            self._bind(data)
        t = data.time
        q = self._qpos.tolist()
        qd = self._qvel.tolist()
        state = (q[0], q[1], q[2], qd[0], qd[1], qd[2])
        x, z, th, vx, vz, w = state
        self._torso_state = state
        ts = self.gait.stance_duration_s
        front, hind = self._leg_order
        sensors = self._sensordata.tolist()
        self._both_kinematics(q, qd)
        com_state = None  # whole-robot CoM state, computed only when an event needs it
        servo = p.impulse_servo_time_s > 0.0 and (
            self.override is not None or self._pending_override is not None
        )
        if servo:
            self._measure_impulses(data)
        else:
            self._last_com_v = None

        # ---- gait events
        for leg in (front, hind):
            if leg.phase == STANCE:
                if t - leg.force_start_s >= ts - 1e-9:
                    com_state = com_state or robot_state(m, data)
                    self._begin_swing(leg, t, com_state, state, leg.kin[:2])
                continue
            if sensors[leg.touch_adr] <= 1.0:
                continue
            if t - leg.phase_start_s < p.min_swing_fraction * leg.expected_flight_s:
                continue
            # A touchdown starts the stance whenever it comes (early or late): a swing
            # foot held against the moving ground would only brake the robot.
            com_state = com_state or robot_state(m, data)
            if leg.name == FRONT:
                self._start_stride(t, com_state)
            self._begin_stance(leg, t, com_state, leg.kin[0])

        # ---- forces and torques
        bias = self._qfrc_bias.tolist()  # gravity + Coriolis (from the last physics step)
        rec = self.current
        dt = p.control_period_s
        ctrl = self._ctrl
        sat = False
        for leg in (front, hind):
            hd, kd = leg.hip_dof, leg.knee_dof
            foot_x, foot_z, fvx, fvz, jx_h, jz_h, jx_k, jz_k = leg.kin
            if leg.phase == STANCE:
                waiting = t < leg.force_start_s
                s = 0.0 if waiting else (t - leg.force_start_s) / ts
                shx, shz = leg.shapes
                envelope = _shape_value(shz, s)
                fz = 0.0 if waiting else leg.alpha_z * envelope
                fx = 0.0 if waiting else leg.alpha_x * _shape_value(shx, s)
                if leg.feedback:
                    n_ref = len(leg.pitch_ref)
                    k = int(s * (n_ref - 1) + 0.5)
                    if n_ref - 1 < k:
                        k = n_ref - 1
                    acc = p.pitch_kp_per_s2 * (leg.pitch_ref[k] - th) + p.pitch_kd_per_s * (
                        leg.pitch_rate_ref[k] - w
                    )
                    # θ̈ = (z F_x − (x − p) F_z)/I: the horizontal force moves the pitch.
                    fx += envelope * self.robot.pitch_inertia_kgm2 * acc / (0.2 if 0.2 > z else z)
                if 0.0 > fz:
                    fz = 0.0
                if self._max_force < fz:
                    fz = self._max_force
                lim = p.friction_coefficient * fz
                if -lim > fx:
                    fx = -lim
                if lim < fx:
                    fx = lim
                if servo and not leg.feedback:
                    # Impulse servo: legs' inertia and the touchdown impact make the ground
                    # force differ from the profile; feed back the impulse error so each
                    # stance delivers its Bézier profile's impulse (what the model uses).
                    if leg.servo_active:
                        leg.imp_err_x += leg.des_x * dt - leg.imp_x
                        leg.imp_err_z += leg.des_z * dt - leg.imp_z
                    leg.servo_active = True
                    leg.des_x, leg.des_z = fx, fz
                    if not waiting:
                        fz = fz + leg.imp_err_z / p.impulse_servo_time_s
                        fx = fx + leg.imp_err_x / p.impulse_servo_time_s
                        if 0.0 > fz:
                            fz = 0.0
                        if self._servo_max_force < fz:
                            fz = self._servo_max_force
                        lim = p.friction_coefficient * fz
                        if -lim > fx:
                            fx = -lim
                        if lim < fx:
                            fx = lim
                # The leg pushes the ground with −F: τ = −Jᵀ F; the bias terms cancel the
                # legs' own gravity and velocity forces, as if they were massless (the model).
                th_h = -(jx_h * fx + jz_h * fz) - p.stance_damping_nms * qd[hd] + bias[hd]
                th_k = -(jx_k * fx + jz_k * fz) - p.stance_damping_nms * qd[kd] + bias[kd]
                if rec is not None:
                    if leg.name == FRONT:
                        ix, iz = rec.impulse_front_ns
                        rec.impulse_front_ns = (ix + fx * dt, iz + fz * dt)
                    else:
                        ix, iz = rec.impulse_hind_ns
                        rec.impulse_hind_ns = (ix + fx * dt, iz + fz * dt)
                    if fz > rec.peak_force_n:
                        rec.peak_force_n = fz
            else:
                # _shoulder(leg, x, z, th, vx, vz, w) inline, with this tick's cos/sin of θ.
                c, sn = self._pitch_cos_sin
                d_sh = leg.shoulder_x_body
                xs, zs = x + d_sh * c, z + d_sh * sn
                vxs, vzs = vx - d_sh * sn * w, vz + d_sh * c * w
                flown = t - leg.phase_start_s
                u = flown * leg.swing_rate
                if u < 1.0:
                    if 0.0 > u:
                        u = 0.0
                    dx, vdx = _horner(leg.swing_poly_x, u)
                    dz, vdz = _horner(leg.swing_poly_z, u)
                    vdx *= leg.swing_rate
                    vdz *= leg.swing_rate
                else:
                    dx, dz = leg.swing_end_x, leg.curve_z[-1]
                    vdx = vdz = 0.0
                late = flown - leg.expected_flight_s
                if late > 0.0:  # no touchdown yet: keep reaching for the ground
                    dz -= p.search_speed_mps * late
                    vdz -= p.search_speed_mps
                if self._min_foot_z > dz:
                    dz = self._min_foot_z
                leg.foot_vx = fvx
                # Targets for the foot site (sphere centre = contact point + r).
                fx = p.swing_kp_npm[0] * (xs + dx - foot_x) + p.swing_kd_nspm[0] * (vxs + vdx - fvx)
                fz = p.swing_kp_npm[1] * (zs + dz + self.foot_r - foot_z) + p.swing_kd_nspm[1] * (
                    vzs + vdz - fvz
                )
                th_h = jx_h * fx + jz_h * fz + bias[hd]
                th_k = jx_k * fx + jz_k * fz + bias[kd]
            lh, lk = self._tau_hip, self._tau_knee
            if th_h > lh or th_h < -lh or th_k > lk or th_k < -lk:
                sat = True
            if -lh > th_h:
                th_h = -lh
            if lh < th_h:
                th_h = lh
            if -lk > th_k:
                th_k = -lk
            if lk < th_k:
                th_k = lk
            ctrl[leg.hip_act] = th_h
            ctrl[leg.knee_act] = th_k
        if rec is not None:
            if sat:
                rec.torque_saturated = True
            if rec.hind_liftoff_s is not None and front.phase == SWING:
                zc = float(data.subtree_com[1, 2])  # whole-robot CoM height, aerial II
                if rec.apex_height_m is None or zc > rec.apex_height_m:
                    rec.apex_height_m = zc
