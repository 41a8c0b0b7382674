"""Low-level bounding controller after Park, Wensing & Kim, IJRR 2017 (the paper's [17]).

One stride runs from a front touchdown to the next (the phases of
:mod:`planner.model`): front stance, aerial I, hind stance, aerial II.

* **Gait clock.** Stance durations and aerial I are fixed (``GaitParams``);
  the stride starts at the detected front touchdown and the hind stance is
  scheduled one stance plus one aerial phase later, exactly the time-switched
  pattern the planner's model assumes. Gait-pattern stabiliser: a stance can
  only begin on contact, so a late foot keeps extending (and its stance
  starts at impact); an early foot is held at its touchdown offset until the
  schedule; the vertical impulse is split between the pairs with feedback on
  the touchdown vertical velocities so the pattern returns to the nominal
  timing.
* **Stance.** The vertical force is the Bézier profile α_z·shape; the
  scaling is the vertical impulse scaling (both stances supply m·g·T* per
  stride) plus the pattern feedback. The horizontal force is the periodic
  orbit's feed-forward α_x·shape, a per-stance impulse that tracks the
  commanded speed, and a pitch PD about the model's nominal pitch trajectory.
  Forces are clipped to the friction cone and to ``max_leg_force_n``.
* **Swing.** The foot follows the swing Bézier curve relative to the
  shoulder (world-aligned axes, first point = lift-off offset, completed in
  ``swing_fraction`` of the expected flight, then held; see
  :class:`planner.params.SwingCurve`) with a Cartesian PD, so the foot lands
  at shoulder x + the curve's touchdown offset, the model's placement rule.
* **Torques.** Every force goes to the hip and knee through the transpose of
  the foot site's Jacobian (``mujoco.mj_jacSite``), clipped to the motor limits.

Inputs per stride: a desired speed (:meth:`BoundingController.set_speed`) and
an optional :class:`StrideOverride` for the next stride (jump or landing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import mujoco
import numpy as np

from planner import bezier
from planner.model import (
    BodyState,
    ForceShapes,
    StanceScalings,
    build_stride,
    integrate_piece,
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
        speed_gain: Fraction of the speed error removed per stride by the horizontal impulse.
        vertical_gain: Fraction of the touchdown vertical-velocity error removed per stance.
        friction_coefficient: Friction limit |F_x| ≤ μ F_z the controller respects.
        min_swing_fraction: A contact before this fraction of the expected flight is ignored.
        search_speed_mps: Rate at which a late foot keeps extending downward.
        stance_damping_nms: Joint damping added in stance (keeps a loaded leg from buckling).
        speed_grid_mps: Grid step of the cached periodic orbits (interpolated between).
        impact_compensation: Share of the leg pair's touchdown momentum m_pair·v_foot
            returned through the horizontal force of the stance that follows.
        weight_vertical: Weight of the lift-off vertical-velocity error in the stance plan.
        weight_pitch_rate: Weight of the lift-off pitch-rate error in the stance plan.
        weight_speed: Weight of the lift-off speed error in the stance plan.
        speed_integral_gain: Share of each stride's mean-speed error added to the speed bias
            (integral action against unmodelled losses: leg swing, impacts).
        speed_bias_limit_mps: Bound of that bias.
        override_leg_compensation: In an overridden stride, still return the touchdown
            impact momentum of the legs (the planner's model has massless legs).
    """

    control_period_s: float = 0.001  # 1 kHz (issue: ≥ 1 kHz)
    swing_kp_npm: tuple[float, float] = (2500.0, 2500.0)  # estimate, tuned in MuJoCo
    swing_kd_nspm: tuple[float, float] = (60.0, 60.0)  # estimate, tuned in MuJoCo
    pitch_kp_per_s2: float = 100.0  # estimate, tuned in MuJoCo
    pitch_kd_per_s: float = 10.0  # estimate, tuned in MuJoCo
    speed_gain: float = 1.0  # tuned in MuJoCo (speed steps 2.4→1.8→3.0)
    vertical_gain: float = 0.5  # estimate, tuned in MuJoCo
    friction_coefficient: float = 0.8  # below the MJCF's 1.0 for margin
    min_swing_fraction: float = 0.5  # estimate
    search_speed_mps: float = 1.0  # estimate
    stance_damping_nms: float = 0.5  # estimate
    speed_grid_mps: float = 0.1  # estimate: orbits change smoothly with speed
    impact_compensation: float = 0.8  # measured: a touchdown takes ~0.8 m_pair·v_foot
    weight_vertical: float = 0.3  # (m/s)⁻²: lift-off ż error in the stance plan, tuned
    weight_pitch_rate: float = 0.1  # (rad/s)⁻²: lift-off θ̇ error in the stance plan, tuned
    weight_speed: float = 10.0  # (m/s)⁻²: lift-off ẋ error in the stance plan, tuned
    speed_integral_gain: float = 0.15  # per stride, tuned
    speed_bias_limit_mps: float = 1.0  # anti-windup
    override_leg_compensation: bool = True  # emulate massless legs in overridden strides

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
        check_range("speed_gain", self.speed_gain, 0.0, 1.0)
        check_range("vertical_gain", self.vertical_gain, 0.0, 1.0)
        check_range("friction_coefficient", self.friction_coefficient, 0.0, 2.0, low_open=True)
        check_range("min_swing_fraction", self.min_swing_fraction, 0.0, 1.0)
        check_positive("search_speed_mps", self.search_speed_mps)
        check_range("stance_damping_nms", self.stance_damping_nms, 0.0, 100.0)
        check_range("speed_grid_mps", self.speed_grid_mps, 0.01, 1.0)
        check_range("impact_compensation", self.impact_compensation, 0.0, 2.0)
        check_range("speed_integral_gain", self.speed_integral_gain, 0.0, 1.0)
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
        peak_force_n: Largest commanded vertical force of the stride.
        torque_saturated: Whether any motor command hit its limit.
        hind_liftoff_state: Torso state at hind lift-off (start of aerial II).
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
    peak_force_n: float = 0.0
    torque_saturated: bool = False
    hind_liftoff_state: BodyState | None = None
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
    vz_touchdown_front: float
    vz_touchdown_hind: float
    liftoff_front: tuple[float, float]  # (ż, θ̇) at the end of the front stance
    liftoff_hind: tuple[float, float]  # (ż, θ̇) at the end of the hind stance
    pitch_ref: np.ndarray  # θ at 1 ms samples from front touchdown over one stride
    pitch_rate_ref: np.ndarray


def gait_for_speed(gait: GaitParams, speed_mps: float) -> GaitParams:
    """The gait with its swing curves' touchdown x moved to the neutral point v·T_stance/2.

    ``GaitParams.foot_touchdown_offset_m`` (0.12 m) is the neutral point at
    2.4 m/s, where this returns the curves unchanged (the planner model's
    placement rule holds exactly). At other speeds a fixed placement would
    need large opposing horizontal forces (the periodic orbit at 1.8 m/s has
    α_x = ±566 N and a ±0.3 rad pitch swing), so the last control point moves
    by (v − 2.4)·T_stance/2, as in Raibert-style bounding.
    """
    shift = speed_mps * gait.stance_duration_s / 2.0 - gait.foot_touchdown_offset_m
    if abs(shift) < 1e-12:
        return gait

    def moved(curve: SwingCurve) -> SwingCurve:
        return SwingCurve(x_m=(*curve.x_m[:-1], curve.x_m[-1] + shift), z_m=curve.z_m)

    return replace(gait, swing_front=moved(gait.swing_front), swing_hind=moved(gait.swing_hind))


@lru_cache(maxsize=128)
def _nominal_on_grid(speed_mps: float, robot: RobotParams, gait: GaitParams) -> NominalStride:
    gait = gait_for_speed(gait, speed_mps)
    pb = periodic_bound(speed_mps, robot, gait)
    traj = build_stride(pb.state, pb.scalings, pb.flight_time_s, robot, gait)
    t = np.arange(0.0, float(traj.duration_s) + 1e-9, 1e-3)
    states = traj.state(t)
    t1, t2, t3, _ = traj.phase_times
    lo_f, lo_h = traj.state(t1)[0], traj.state(t3)[0]
    return NominalStride(
        speed_mps,
        float(pb.scalings.alpha_x_front),
        float(pb.scalings.alpha_x_hind),
        float(pb.scalings.alpha_z_front),
        float(pb.state.vz_mps),
        float(traj.state(t2)[0, 4]),
        (float(lo_f[4]), float(lo_f[5])),
        (float(lo_h[4]), float(lo_h[5])),
        states[:, 2].copy(),
        states[:, 5].copy(),
    )


def nominal_stride(
    speed_mps: float, robot: RobotParams, gait: GaitParams, grid_mps: float = 0.1
) -> NominalStride:
    """Periodic bound at a speed, linearly interpolated between cached grid speeds."""
    speed = check_range("speed_mps", speed_mps, 0.05, 6.0)
    lo = math.floor(speed / grid_mps + 1e-9) * grid_mps
    lo = max(round(lo, 6), grid_mps)
    hi = round(lo + grid_mps, 6)
    a = _nominal_on_grid(lo, robot, gait)
    if abs(speed - lo) < 1e-9:
        return a
    b = _nominal_on_grid(hi, robot, gait)
    w = (speed - lo) / grid_mps
    n = min(a.pitch_ref.size, b.pitch_ref.size)
    mix = lambda u, v: (1.0 - w) * u + w * v  # noqa: E731
    return NominalStride(
        speed,
        mix(a.alpha_x_front, b.alpha_x_front),
        mix(a.alpha_x_hind, b.alpha_x_hind),
        mix(a.alpha_z, b.alpha_z),
        mix(a.vz_touchdown_front, b.vz_touchdown_front),
        mix(a.vz_touchdown_hind, b.vz_touchdown_hind),
        (mix(a.liftoff_front[0], b.liftoff_front[0]), mix(a.liftoff_front[1], b.liftoff_front[1])),
        (mix(a.liftoff_hind[0], b.liftoff_hind[0]), mix(a.liftoff_hind[1], b.liftoff_hind[1])),
        mix(a.pitch_ref[:n], b.pitch_ref[:n]),
        mix(a.pitch_rate_ref[:n], b.pitch_rate_ref[:n]),
    )


def _bezier3(c: tuple[float, float, float, float], s: float) -> float:
    """Cubic Bernstein polynomial at s (pure floats: this runs at 1 kHz)."""
    u = 1.0 - s
    return u * u * u * c[0] + 3.0 * u * u * s * c[1] + 3.0 * u * s * s * c[2] + s * s * s * c[3]


def _bezier_and_rate(pts: tuple[float, ...], s: float) -> tuple[float, float]:
    """Bézier curve of any degree and its derivative w.r.t. s (de Casteljau)."""
    n = len(pts) - 1
    if n == 0:
        return pts[0], 0.0
    work = list(pts)
    for r in range(n, 1, -1):
        work = [(1.0 - s) * work[i] + s * work[i + 1] for i in range(r)]
    # work has two points now: value is their blend, derivative n·(b1 − b0).
    return (1.0 - s) * work[0] + s * work[1], n * (work[1] - work[0])


def _shape_value(shape_pair, s: float) -> float:
    """Force shape at normalised stance time s ∈ [0, 1] (rise half, then fall half)."""
    if s < 0.5:
        return _bezier3(shape_pair[0], 2.0 * s)
    return _bezier3(shape_pair[1], min(2.0 * s - 1.0, 1.0))


def _shape_mean(shape_pair) -> float:
    return 0.5 * (float(np.mean(shape_pair[0])) + float(np.mean(shape_pair[1])))


# --------------------------------------------------------------------------- controller


@dataclass
class _Leg:
    name: str
    site_id: int
    touch_adr: int
    hip_dof: int
    knee_dof: int
    hip_act: int
    knee_act: int
    shoulder_x_body: float
    phase: str = SWING
    foot_vx: float = 0.0  # world foot velocity at the last swing tick
    pitch_ref: np.ndarray = field(default_factory=lambda: np.zeros(1))
    pitch_rate_ref: np.ndarray = field(default_factory=lambda: np.zeros(1))
    phase_start_s: float = 0.0
    force_start_s: float = 0.0  # start of the force profile (≥ the stance start)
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
        self.tau_limit = {
            "hip": model_params.hip_torque_limit_nm,
            "knee": model_params.knee_torque_limit_nm,
        }
        self._jac = np.zeros((3, model.nv))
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
                robot.front_shoulder_in_body_m if leg == FRONT else robot.hind_shoulder_in_body_m,
            )
        self._default_shapes = ForceShapes.from_gait(gait)
        self.reset(2.4)

    # ------------------------------------------------------------------ commands
    def reset(self, speed_mps: float, t_s: float = 0.0) -> None:
        """Forget the gait state; the next front touchdown starts stride 0."""
        self.speed_command = check_range("speed_mps", speed_mps, 0.0, 6.0)
        self._pending_speed: float | None = None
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
        self.saturated = False
        self.speed_bias = 0.0  # integral of the stride speed error (m/s)
        for leg in self.legs.values():
            leg.phase = SWING
            leg.expected_flight_s = self.gait.aerial_duration_s * 2 + self.gait.stance_duration_s
            # As if the swing had just finished, so a touchdown is accepted at once.
            leg.phase_start_s = t_s - self.gait.swing_fraction * leg.expected_flight_s
            curve = self.gait.swing_front if leg.name == FRONT else self.gait.swing_hind
            leg.curve_x, leg.curve_z = curve.x_m, curve.z_m
            # Start as if the swing had finished: hold the touchdown offset.
            leg.lift_dx, leg.lift_dz = curve.x_m[-1], curve.z_m[-1]
        # Before the first front touchdown the hind pair is treated as landing on schedule.

    def start_on_orbit(self, t_s: float, traj) -> None:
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
        hind.lift_dx, hind.lift_dz = -self.gait.swing_hind.x_m[-1], self.gait.swing_hind.z_m[-1]

    def set_speed(self, speed_mps: float) -> None:
        """Desired forward speed, taken up at the next front touchdown (one per stride)."""
        self._pending_speed = check_range("speed_mps", speed_mps, 0.0, 6.0)

    def override_next_stride(self, override: StrideOverride | None) -> None:
        """Drive the next stride (from the next front touchdown) with these force profiles."""
        if override is not None and not isinstance(override, StrideOverride):
            raise ValueError(f"override must be a StrideOverride or None, got {override!r}")
        self._pending_override = override

    # ------------------------------------------------------------------ helpers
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
                self.speed_bias = min(max(self.speed_bias + self.params.speed_integral_gain * err, -lim), lim)
        if self._pending_speed is not None:
            self.speed_command = self._pending_speed
            self._pending_speed = None
        self.override, self._pending_override = self._pending_override, None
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

    def _stance_pieces(self, state, ax: float, az: float, foot_x: float, shp_x, shp_z):
        """The model's two half-stance pieces from ``state`` (closed form, planner.model)."""
        m, half = self.mass, 0.5 * self.gait.stance_duration_s
        out, st = [], tuple(state)
        for k in (0, 1):
            ux = (ax / m) * np.asarray(shp_x[k], dtype=float)
            uz = (az / m) * np.asarray(shp_z[k], dtype=float)
            c = integrate_piece(st, ux, uz, half, foot_x, self.robot.inertia_ratio, self.g)
            out.append(c)
            st = tuple(float(v[-1]) for v in c)
        return out, st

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
        x, z, th, vx, vz, w = state
        vz_t, w_t = nom.liftoff_front if front else nom.liftoff_hind
        # Half the speed error per stance, plus the integral of past strides' errors.
        vx_t = vx + 0.5 * p.speed_gain * (self.speed_command - vx) + 0.5 * self.speed_bias
        # The foot lands moving with the body (held relative to the shoulder): the
        # impact takes about m_pair·v_foot of forward momentum; ask for it back.
        vx_t += p.impact_compensation * 2.0 * self.robot.leg_mass_kg * leg.foot_vx / m
        kx = _shape_mean(shp_x) * ts / m
        kz = _shape_mean(shp_z) * ts / m
        az0 = nom.alpha_z
        w00 = self._stance_pieces(state, 0.0, az0, foot_x, shp_x, shp_z)[1][5]
        w10 = self._stance_pieces(state, 100.0, az0, foot_x, shp_x, shp_z)[1][5]
        w01 = self._stance_pieces(state, 0.0, az0 + 100.0, foot_x, shp_x, shp_z)[1][5]
        w11 = self._stance_pieces(state, 100.0, az0 + 100.0, foot_x, shp_x, shp_z)[1][5]
        # θ̇_end = a0 + a1 α_x + a2 (α_z − az0) + a3 α_x (α_z − az0)
        a1 = (w10 - w00) / 100.0
        a2 = (w01 - w00) / 100.0
        a3 = (w11 - w10 - w01 + w00) / 1e4
        a0 = w00
        wz, ww, wx = p.weight_vertical, p.weight_pitch_rate, p.weight_speed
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
            if self.params.override_leg_compensation:
                # The model's legs are massless: return the touchdown impact momentum.
                mean_x = _shape_mean(shp_x)
                ax += (
                    self.params.impact_compensation
                    * 2.0
                    * self.robot.leg_mass_kg
                    * leg.foot_vx
                    / (mean_x * self.gait.stance_duration_s)
                )
        # Reference for the in-stance pitch PD: the model's own prediction of this stance.
        pieces, _ = self._stance_pieces(state, ax, az, foot_x, shp_x, shp_z)
        n_half = max(int(round(0.5 * self.gait.stance_duration_s / self.params.control_period_s)), 1)
        s = np.linspace(0.0, 1.0, n_half + 1)[:-1]
        leg.pitch_ref = np.concatenate([bezier.evaluate(pc[2], s) for pc in pieces] + [[pieces[1][2][-1]]])
        leg.pitch_rate_ref = np.concatenate(
            [bezier.evaluate(pc[5], s) for pc in pieces] + [[pieces[1][5][-1]]]
        )
        leg.phase, leg.phase_start_s = STANCE, t
        leg.force_start_s = t
        if ov is not None and not front and self.hind_scheduled_s is not None:
            # Time-switched like the model: an early hind foot waits, limp, for t2.
            leg.force_start_s = max(t, self.hind_scheduled_s)
        leg.foot_x_m = foot_x
        leg.alpha_x, leg.alpha_z = ax, az
        leg.shapes = (tuple(shp_x[0]), tuple(shp_x[1])), (tuple(shp_z[0]), tuple(shp_z[1]))
        leg.feedback = leg_fb
        if self.current is not None:
            self.current.scalings[f"alpha_x_{leg.name}"] = ax
            self.current.scalings[f"alpha_z_{leg.name}"] = az
            if not front and self.current.hind_touchdown_s is None:
                self.current.hind_touchdown_s = t

    def _begin_swing(self, leg: _Leg, t: float, state, torso, foot) -> None:
        xs, zs, _, _ = self._shoulder(leg, *torso)
        leg.phase, leg.phase_start_s = SWING, t
        leg.lift_dx, leg.lift_dz = foot[0] - xs, foot[1] - self.foot_r - zs
        ts, ta, t2 = self.gait.stance_duration_s, self.gait.aerial_duration_s, self._flight_time()
        ov = self.override
        gait = gait_for_speed(self.gait, self.speed_command)
        if leg.name == FRONT:
            leg.expected_flight_s = ta + ts + t2
            curve = ov.swing_front if ov is not None and ov.swing_front else gait.swing_front
        else:
            leg.expected_flight_s = t2 + ts + ta
            curve = ov.swing_hind if ov is not None and ov.swing_hind else gait.swing_hind
        leg.curve_x, leg.curve_z = curve.x_m, curve.z_m
        rec = self.current
        if rec is not None:
            if leg.name == FRONT and rec.front_liftoff_s is None:
                rec.front_liftoff_s = t
            elif leg.name == HIND and rec.hind_touchdown_s is not None and rec.hind_liftoff_s is None:
                rec.hind_liftoff_s = t
                rec.hind_liftoff_state = BodyState(*state)

    # ------------------------------------------------------------------ control law
    def compute(self, data: mujoco.MjData) -> None:
        """Run one control tick: update the gait, write ``data.ctrl``."""
        m, p = self.model, self.params
        t = data.time
        q, qd = data.qpos, data.qvel
        state = (
            float(q[0]),
            float(q[1]),
            float(q[2]),
            float(qd[0]),
            float(qd[1]),
            float(qd[2]),
        )
        x, z, th, vx, vz, w = state
        ts = self.gait.stance_duration_s
        front, hind = self.legs[FRONT], self.legs[HIND]
        com_state = None  # whole-robot CoM state, computed only when an event needs it
        feet = {}
        for leg in (front, hind):
            fp = data.site_xpos[leg.site_id]
            feet[leg.name] = (float(fp[0]), float(fp[2]))

        # ---- gait events
        for leg in (front, hind):
            in_contact = data.sensordata[leg.touch_adr] > 1.0
            if leg.phase == STANCE:
                if t - leg.force_start_s >= ts - 1e-9:
                    com_state = com_state or robot_state(m, data)
                    self._begin_swing(leg, t, com_state, state, feet[leg.name])
                continue
            flown = t - leg.phase_start_s
            if not in_contact or flown < p.min_swing_fraction * leg.expected_flight_s:
                continue
            # A touchdown starts the stance whenever it comes (early or late): a swing
            # foot held against the moving ground would only brake the robot.
            com_state = com_state or robot_state(m, data)
            if leg.name == FRONT:
                self._start_stride(t, com_state)
            self._begin_stance(leg, t, com_state, feet[leg.name][0])

        # ---- forces and torques
        tau = [0.0, 0.0, 0.0, 0.0]
        bias = data.qfrc_bias  # gravity + Coriolis (from the last physics step)
        nom = self.nominal
        for i, leg in enumerate((front, hind)):
            mujoco.mj_jacSite(m, data, self._jac, None, leg.site_id)
            jx_h, jx_k = self._jac[0, leg.hip_dof], self._jac[0, leg.knee_dof]
            jz_h, jz_k = self._jac[2, leg.hip_dof], self._jac[2, leg.knee_dof]
            if leg.phase == STANCE:
                s = max((t - leg.force_start_s) / ts, 0.0)
                (shx, shz) = leg.shapes
                waiting = t < leg.force_start_s
                fz = 0.0 if waiting else leg.alpha_z * _shape_value(shz, s)
                fx = 0.0 if waiting else leg.alpha_x * _shape_value(shx, s)
                if leg.feedback:
                    k = min(int(round(s * (leg.pitch_ref.size - 1))), leg.pitch_ref.size - 1)
                    th_ref, w_ref = leg.pitch_ref[k], leg.pitch_rate_ref[k]
                    acc = p.pitch_kp_per_s2 * (th_ref - th) + p.pitch_kd_per_s * (w_ref - w)
                    # θ̈ = (z F_x − (x − p) F_z)/I: the horizontal force moves the pitch.
                    envelope = _shape_value(shz, s)
                    fx += envelope * self.robot.pitch_inertia_kgm2 * acc / max(z, 0.2)
                fz = min(max(fz, 0.0), self.robot.max_leg_force_n)
                lim = p.friction_coefficient * fz
                fx = min(max(fx, -lim), lim)
                # The leg pushes the ground with −F: τ = −Jᵀ F.
                th_h = -(jx_h * fx + jz_h * fz)
                th_k = -(jx_k * fx + jz_k * fz)
                th_h -= p.stance_damping_nms * qd[leg.hip_dof]
                th_k -= p.stance_damping_nms * qd[leg.knee_dof]
                # Cancel the legs' own gravity and velocity terms: the ground then sees
                # the commanded force, as if the legs were massless (the model's assumption).
                th_h += bias[leg.hip_dof]
                th_k += bias[leg.knee_dof]
                if self.current is not None:
                    dt = p.control_period_s
                    if leg.name == FRONT:
                        ix, iz = self.current.impulse_front_ns
                        self.current.impulse_front_ns = (ix + fx * dt, iz + fz * dt)
                    else:
                        ix, iz = self.current.impulse_hind_ns
                        self.current.impulse_hind_ns = (ix + fx * dt, iz + fz * dt)
                    self.current.peak_force_n = max(self.current.peak_force_n, fz)
            else:
                xs, zs, vxs, vzs = self._shoulder(leg, *state)
                frac_t = p.control_period_s  # noqa: F841 (kept for clarity of units)
                t_swing = self.gait.swing_fraction * leg.expected_flight_s
                flown = t - leg.phase_start_s
                tau_s = min(max(flown / t_swing, 0.0), 1.0)
                dx, ddx = _bezier_and_rate((leg.lift_dx, *leg.curve_x), tau_s)
                dz, ddz = _bezier_and_rate((leg.lift_dz, *leg.curve_z), tau_s)
                rate = 1.0 / t_swing if tau_s < 1.0 else 0.0
                vdx, vdz = ddx * rate, ddz * rate
                late = flown - leg.expected_flight_s
                if late > 0.0:  # no touchdown yet: keep reaching for the ground
                    dz -= p.search_speed_mps * late
                    vdz -= p.search_speed_mps
                reach = self.robot.leg_length_m - 0.02
                dz = max(dz, -reach)
                # Targets for the foot site (sphere centre = contact point + r).
                px_d, pz_d = xs + dx, zs + dz + self.foot_r
                vx_d, vz_d = vxs + vdx, vzs + vdz
                fx_pos, fz_pos = feet[leg.name]
                jv = self._jac @ qd
                leg.foot_vx = float(jv[0])
                fx = p.swing_kp_npm[0] * (px_d - fx_pos) + p.swing_kd_nspm[0] * (vx_d - jv[0])
                fz = p.swing_kp_npm[1] * (pz_d - fz_pos) + p.swing_kd_nspm[1] * (vz_d - jv[2])
                th_h = jx_h * fx + jz_h * fz + bias[leg.hip_dof]
                th_k = jx_k * fx + jz_k * fz + bias[leg.knee_dof]
            tau[2 * i], tau[2 * i + 1] = th_h, th_k

        sat = False
        for i, leg in enumerate((front, hind)):
            lh, lk = self.tau_limit["hip"], self.tau_limit["knee"]
            h, k = tau[2 * i], tau[2 * i + 1]
            if abs(h) > lh or abs(k) > lk:
                sat = True
            data.ctrl[leg.hip_act] = min(max(h, -lh), lh)
            data.ctrl[leg.knee_act] = min(max(k, -lk), lk)
        if sat and self.current is not None:
            self.current.torque_saturated = True
        rec = self.current
        if rec is not None and rec.hind_liftoff_s is not None and front.phase == SWING:
            zc = float(data.subtree_com[1, 2])  # whole-robot CoM height, aerial II
            rec.apex_height_m = zc if rec.apex_height_m is None else max(rec.apex_height_m, zc)
