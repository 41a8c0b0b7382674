"""The robot, gait, approach and perception parameter sets, and the validation helpers.

See :mod:`planner.params` (which re-exports every name here) for the conventions.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

GRAVITY_MPS2 = 9.81  # m/s², standard gravity


# --------------------------------------------------------------------------- validation helpers


def _is_real(value: object) -> bool:
    """A Python or NumPy real number (a 0-d numeric array too); bools are not numbers."""
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:59] + "…"


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number.

    Args:
        name: Field or argument name used in the error message.
        value: The value to check.

    Returns:
        The value converted to ``float``.

    Raises:
        ValueError: If the value is not a real number (bools and strings are not, even
            ``True`` or ``"0.3"``), or is NaN or infinite.
    """
    if not _is_real(value):
        raise ValueError(f"{name} must be a finite real number, got {_shown(value)}")
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a finite real number, got {_shown(value)}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} must be a finite real number, got {_shown(value)}")
    return out


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Check that ``value`` is finite and inside an interval.

    Args:
        name: Field or argument name used in the error message.
        value: The value to check.
        low: Lower bound.
        high: Upper bound.
        low_open: Exclude ``low`` itself.
        high_open: Exclude ``high`` itself.

    Returns:
        The value as a float.

    Raises:
        ValueError: Naming the field, the value and the allowed range.
    """
    out = check_finite(name, value)
    too_low = out <= low if low_open else out < low
    too_high = out >= high if high_open else out > high
    if too_low or too_high:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ValueError(f"{name} must be in {left}{low:g}, {high:g}{right}, got {value!r}")
    return out


def check_positive(name: str, value: float) -> float:
    """Check that ``value`` is finite and strictly positive."""
    return check_range(name, value, 0.0, math.inf, low_open=True)


def check_vector(name: str, value: Sequence[float], length: int | None = None) -> tuple[float, ...]:
    """Check a sequence of finite numbers, optionally of a fixed length.

    Args:
        name: Field or argument name used in the error message.
        value: Sequence to check.
        length: Required number of entries, or None for any non-empty length.

    Returns:
        The entries as a tuple of floats.

    Raises:
        ValueError: If it is not a sequence of finite numbers of the required length.
    """
    if isinstance(value, str | bytes) or (
        isinstance(value, Sequence) and not all(_is_real(v) for v in value)
    ):  # np.asarray would read "0.3" and True as numbers
        raise ValueError(f"{name} must be a sequence of finite numbers, got {_shown(value)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(
            f"{name} must be a sequence of finite numbers, got {_shown(value)}"
        ) from None
    if arr.ndim != 1 or arr.size == 0 or (length is not None and arr.size != length):
        want = f"{length} finite numbers" if length is not None else "a non-empty 1-D sequence"
        raise ValueError(f"{name} must be {want}, got {_shown(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite numbers, got {_shown(value)}")
    return tuple(float(v) for v in arr)


# --------------------------------------------------------------------------- robot


@dataclass(frozen=True)
class RobotParams:
    """Physical constants of the Cheetah 2-like robot (planar, sagittal).

    The MuJoCo model in ``assets/cheetah2/`` is built from these numbers, so
    planner and simulator cannot disagree.

    Attributes:
        mass_kg: Total mass, body plus four legs.
        pitch_inertia_kgm2: Rotational inertia about the lateral axis through the CoM.
        shoulder_spacing_m: Distance between the front and hind hip axes (CoM midway).
        thigh_length_m: Hip-to-knee link length.
        shank_length_m: Knee-to-foot link length.
        leg_mass_kg: Mass of one leg (thigh plus shank); four legs in all.
        body_length_m: Length of the torso box, used for the body-clearance check.
        body_height_m: Height of the torso box, centred on the CoM.
        max_leg_force_n: Largest vertical ground force one leg pair can deliver.
        gravity_mps2: Gravitational acceleration.
    """

    mass_kg: float = 33.0  # Sec. VI, docs/design.md "The robot": Cheetah 2 is ~33 kg
    pitch_inertia_kgm2: float = 2.9  # estimate, see assets/cheetah2/README.md
    shoulder_spacing_m: float = 0.6  # estimate, see assets/cheetah2/README.md
    thigh_length_m: float = 0.25  # estimate: 40 cm is 80 % of leg length (Sec. VII)
    shank_length_m: float = 0.25  # estimate: 40 cm is 80 % of leg length (Sec. VII)
    leg_mass_kg: float = 0.825  # estimate: legs ~10 % of total mass (Sec. V-A footnote)
    body_length_m: float = 0.70  # estimate, see assets/cheetah2/README.md
    body_height_m: float = 0.10  # estimate, see assets/cheetah2/README.md
    max_leg_force_n: float = 1000.0  # estimate: Fig. 7 peaks at 1000 N per leg pair
    gravity_mps2: float = GRAVITY_MPS2  # m/s²

    def __post_init__(self) -> None:
        for name in (
            "mass_kg",
            "pitch_inertia_kgm2",
            "shoulder_spacing_m",
            "thigh_length_m",
            "shank_length_m",
            "body_length_m",
            "body_height_m",
            "max_leg_force_n",
            "gravity_mps2",
        ):
            check_positive(name, getattr(self, name))
        check_range("leg_mass_kg", self.leg_mass_kg, 0.0, self.mass_kg / 4.0, high_open=True)
        if self.body_length_m < self.shoulder_spacing_m:
            raise ValueError(
                f"body_length_m must be >= shoulder_spacing_m = {self.shoulder_spacing_m:g}, "
                f"got {self.body_length_m!r}"
            )

    @property
    def leg_length_m(self) -> float:
        """Fully extended leg length, thigh plus shank."""
        return self.thigh_length_m + self.shank_length_m

    @property
    def inertia_ratio(self) -> float:
        """The paper's α = m / I (eq. 13), in 1/m²."""
        return self.mass_kg / self.pitch_inertia_kgm2

    @property
    def front_shoulder_in_body_m(self) -> float:
        """Forward offset of the front hip from the CoM along the body axis."""
        return 0.5 * self.shoulder_spacing_m

    @property
    def hind_shoulder_in_body_m(self) -> float:
        """Forward offset of the hind hip from the CoM along the body axis (negative)."""
        return -0.5 * self.shoulder_spacing_m


# --------------------------------------------------------------------------- gait


@dataclass(frozen=True)
class SwingCurve:
    """Swing-foot path relative to the shoulder during flight (paper Fig. 6).

    A Bézier curve in world-aligned axes with its origin at the shoulder. Its
    first control point is replaced at run time by the foot's actual offset at
    lift-off (so the foot path is continuous); the remaining points are these.
    The last point is the touchdown placement: its x is *added* to the
    neutral-point offset ẋ·T_stance/2 (Raibert's rule: the foot is under the
    hip at mid-stance at any speed), its z is the touchdown offset z̃ of (31).
    The curve is traversed in ``GaitParams.swing_fraction`` of the expected
    flight time, then the last point is held until touchdown (Sec. V-A).

    Attributes:
        x_m: Horizontal control points after the first (forward positive); the
            last is an extra touchdown offset beyond the neutral point.
        z_m: Vertical control points after the first (up positive; negative is
            below the shoulder).
    """

    x_m: tuple[float, ...] = (-0.20, 0.05, 0.0)  # estimate: tuck back, swing forward
    z_m: tuple[float, ...] = (-0.10, -0.10, -0.40)  # estimate: tuck to ~18 cm, land at 40 cm

    def __post_init__(self) -> None:
        x = check_vector("x_m", self.x_m)
        z = check_vector("z_m", self.z_m)
        if len(x) != len(z):
            raise ValueError(
                f"x_m and z_m must have the same length, got {len(x)} and {len(z)} points"
            )
        object.__setattr__(self, "x_m", x)
        object.__setattr__(self, "z_m", z)

    def touchdown_offset_m(self, speed_mps: float, stance_duration_s: float) -> tuple[float, float]:
        """Foot position relative to the shoulder at touchdown (x, z) for a forward speed."""
        return 0.5 * speed_mps * stance_duration_s + self.x_m[-1], self.z_m[-1]


SHAPE_RISE = (0.0, 0.8, 1.0, 1.0)  # Sec. V-C: first half-stance Bézier shape
SHAPE_FALL = (1.0, 1.0, 0.8, 0.0)  # Sec. V-C: second half-stance, the mirror image


@dataclass(frozen=True)
class GaitParams:
    """Timing and shapes of the bounding gait (Sec. V-A, V-C).

    Attributes:
        stance_duration_s: Duration of each stance phase, front and hind.
        aerial_duration_s: Duration of each aerial phase of the nominal bound
            (aerial I; aerial II of a normal stride has the same length).
        shape_rise: Bézier coefficients of the force shape in the first half of
            a stance (4 values, cubic), scaled by the α's of the planner.
        shape_fall: Coefficients in the second half of a stance.
        swing_front: Swing curve of the front feet relative to the front shoulder.
        swing_hind: Swing curve of the hind feet relative to the hind shoulder.
        swing_fraction: Fraction of the expected flight time in which the swing
            curve is completed (Fig. 6: 90 %).
    """

    stance_duration_s: float = 0.1  # docs/design.md "The robot", from [16] at 2.4 m/s
    aerial_duration_s: float = 0.065  # from [16] (docs/design.md): T* = 2(0.1 + 0.065) = 0.33 s
    shape_rise: tuple[float, ...] = SHAPE_RISE  # Sec. V-C
    shape_fall: tuple[float, ...] = SHAPE_FALL  # Sec. V-C
    swing_front: SwingCurve = field(default_factory=SwingCurve)  # estimate, Fig. 6
    swing_hind: SwingCurve = field(default_factory=SwingCurve)  # estimate, "similar pattern"
    swing_fraction: float = 0.9  # Fig. 6 caption

    def __post_init__(self) -> None:
        check_range("stance_duration_s", self.stance_duration_s, 0.0, 1.0, low_open=True)
        check_range("aerial_duration_s", self.aerial_duration_s, 0.0, 1.0, low_open=True)
        object.__setattr__(self, "shape_rise", check_vector("shape_rise", self.shape_rise, 4))
        object.__setattr__(self, "shape_fall", check_vector("shape_fall", self.shape_fall, 4))
        check_range("swing_fraction", self.swing_fraction, 0.0, 1.0, low_open=True)
        for name in ("swing_front", "swing_hind"):
            if not isinstance(getattr(self, name), SwingCurve):
                raise ValueError(f"{name} must be a SwingCurve, got {getattr(self, name)!r}")

    @property
    def stride_period_s(self) -> float:
        """The nominal stride period T* = 2 (T_stance + T_air) (Sec. IV)."""
        return 2.0 * (self.stance_duration_s + self.aerial_duration_s)

    @property
    def stance_impulse_factor(self) -> float:
        """Mean of a stance's Bézier force coefficients: impulse = α · factor · T_stance."""
        return 0.5 * (float(np.mean(self.shape_rise)) + float(np.mean(self.shape_fall)))

    def nominal_vertical_scaling_n(self, robot: RobotParams) -> float:
        """Vertical scaling α_z per stance that supplies m·g·T* per stride with two stances.

        This is the vertical impulse scaling of the bounding controller [17].
        """
        factor = self.stance_impulse_factor
        if factor <= 0.0:
            raise ValueError(f"shape mean must be positive to carry the weight, got {factor!r}")
        return (
            robot.mass_kg
            * robot.gravity_mps2
            * self.stride_period_s
            / (2.0 * factor * self.stance_duration_s)
        )


# --------------------------------------------------------------------------- approach


@dataclass(frozen=True)
class ApproachParams:
    """Multiple-horizon approach MPC parameters (Sec. IV, Table I).

    Attributes:
        beta: Largest relative speed change per stride, |Δv_i| ≤ β v_i.
        mu: Discount base of the input weights r_i = max(μ^(i−(N−1)), μ_min) (eq. 7).
        mu_min: Floor of the input weights.
        q_final: Terminal weight Q_F as a 2×2 nested tuple (symmetric positive definite).
        goal_distance_m: Goal box on the final distance (d_F lower, upper).
        goal_speed_mps: Goal box on the final speed (v_F lower, upper).
        speed_bounds_mps: Speed bounds (v_min, v_max) on every predicted stride speed.
        step_period_s: The stride period T* of the model (eq. 2).
        speed_change_travel: κ, the share of a stride's speed change Δv_i that counts
            in its travel: d_{i+1} = d_i − T*(v_i + κ Δv_i). Eq. (2) is κ = ½ (the speed
            changes at an even rate over the stride); a robot whose stride stretches when
            it brakes and shortens when it speeds up covers less of the change (κ < ½).
        max_steps: Longest horizon N the planner considers. Eq. (8) bounds N for
            any finite d0; this cap keeps a far obstacle (beyond the horizon) a
            status instead of a QP with hundreds of variables.
    """

    beta: float = 0.3  # Table I
    mu: float = 1.1  # Table I (the text says μ < 1; Table I prints 1.1 — see approach.py)
    mu_min: float = 0.4  # Table I
    q_final: tuple[tuple[float, float], tuple[float, float]] = ((2.5, 0.0), (0.0, 1.0))  # Table I
    goal_distance_m: tuple[float, float] = (0.5, 0.9)  # Table I
    goal_speed_mps: tuple[float, float] = (1.8, 3.2)  # Table I
    speed_bounds_mps: tuple[float, float] = (1.0, 4.0)  # Table I
    step_period_s: float = GaitParams().stride_period_s  # Sec. IV: T*, from GaitParams
    speed_change_travel: float = 0.5  # Sec. IV, eq. 2
    # estimate: covers Fig. 4 (d0 ≤ 8 m needs N ≤ (8 − 0.5)/(1.0·0.33) ≈ 22.7) with margin
    max_steps: int = 30

    def __post_init__(self) -> None:
        steps = check_range("max_steps", self.max_steps, 1, 500)
        if isinstance(self.max_steps, bool) or steps != int(steps):
            raise ValueError(f"max_steps must be an integer in [1, 500], got {self.max_steps!r}")
        object.__setattr__(self, "max_steps", int(steps))
        check_range("beta", self.beta, 0.0, 1.0, low_open=True, high_open=True)
        check_range("speed_change_travel", self.speed_change_travel, 0.0, 1.0)
        check_range("mu", self.mu, 0.0, math.inf, low_open=True)
        check_range("mu_min", self.mu_min, 0.0, self.mu, low_open=True, high_open=True)
        try:
            q = np.asarray(self.q_final, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"q_final must be a 2x2 matrix, got {self.q_final!r}") from None
        if q.shape != (2, 2) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_final must be a finite 2x2 matrix, got {self.q_final!r}")
        if not np.allclose(q, q.T, atol=1e-12) or np.linalg.eigvalsh(q).min() <= 0.0:
            raise ValueError(f"q_final must be symmetric positive definite, got {self.q_final!r}")
        object.__setattr__(self, "q_final", tuple(tuple(float(v) for v in row) for row in q))
        for name, low in (
            ("goal_distance_m", 0.0),
            ("goal_speed_mps", 0.0),
            ("speed_bounds_mps", 0.0),
        ):
            lo, hi = check_vector(name, getattr(self, name), 2)
            check_range(f"{name}[0]", lo, low, math.inf)
            if lo > hi:
                raise ValueError(f"{name} must have lower <= upper, got {getattr(self, name)!r}")
            object.__setattr__(self, name, (lo, hi))
        check_range("speed_bounds_mps[0]", self.speed_bounds_mps[0], 0.0, math.inf, low_open=True)
        check_positive("step_period_s", self.step_period_s)

    @property
    def goal_center(self) -> np.ndarray:
        """The desired final state x_N^d, the middle of the goal box (eq. 5)."""
        return np.array(
            [sum(self.goal_distance_m) / 2.0, sum(self.goal_speed_mps) / 2.0], dtype=float
        )


# --------------------------------------------------------------------------- perception


@dataclass(frozen=True)
class PerceptionParams:
    """Planar lidar and obstacle-detection parameters (Sec. III, Fig. 3).

    Beam angles are in the sensor frame, which is aligned with the body: 0 is
    body-forward, positive up, so a beam's world angle is its angle plus the
    body pitch. The sensor sits at the front of the torso; its origin is the
    reference point of :class:`~planner.perception.Detection` distances.

    Attributes:
        fov_min_rad: Lowest beam angle; the pre-processing walks up from here.
        fov_max_rad: Highest beam angle.
        resolution_rad: Angular step between beams.
        min_range_m: Shortest valid return; shorter ones are drop-outs.
        max_range_m: Longest valid return; longer (or no) returns are drop-outs.
        range_jump_m: Range step between successive valid beams that ends the
            contiguous ground-and-face subset (scaled by the number of beams
            skipped over drop-outs).
        max_distance_m: Horizontal distance beyond which returns are ignored
            (the paper's "small amount of logic" for distant static clutter);
            an obstacle beyond it is not reported.
        cluster_tolerance_m: Arc length along the scan within which (x, z)
            points are averaged into one IEPF input point.
        split_threshold_m: IEPF split threshold: every input point lies within
            this distance of its segment.
        min_segment_length_m: Shortest face (rise above the ground) reported
            as an obstacle; shorter segments are treated as noise.
        min_ground_length_m: Shortest segment accepted as the ground plane.
        ground_max_slope_rad: Largest slope of a segment taken as ground.
        face_min_angle_rad: Smallest angle above the horizontal of a segment
            taken as an obstacle face.
        vertical_tolerance_rad: Face tilt from vertical beyond which (if also
            statistically significant) the face is flagged as not vertical and
            the distance is taken at its nearest end.
        sensor_x_in_body_m: Lidar origin ahead of the CoM along the body axis.
        sensor_z_in_body_m: Lidar origin above the CoM, normal to the body axis.
        track_window: Number of recent consistent detections the across-scan
            estimator averages.
        track_gate_m: Largest change of the obstacle's world position or height
            for a detection to count as the same obstacle.
        track_switch_count: Consecutive inconsistent detections after which the
            estimator drops its track and follows the new obstacle.
    """

    fov_min_rad: float = -math.pi / 2.0  # Sec. III: 90° below the horizontal
    fov_max_rad: float = math.pi / 4.0  # Sec. III: 45° above the horizontal
    resolution_rad: float = math.radians(0.25)  # Sec. III: Hokuyo UTM-30LX-EW, 0.25°
    min_range_m: float = 0.1  # Hokuyo UTM-30LX-EW datasheet: 0.1 m
    max_range_m: float = 30.0  # Hokuyo UTM-30LX-EW datasheet: 30 m
    range_jump_m: float = 1.0  # estimate: ground at 8 m from 0.3 m still stays below it
    max_distance_m: float = 7.0  # estimate: ~9 strides at 2.4 m/s, enough to plan the approach
    cluster_tolerance_m: float = 0.03  # estimate, Sec. III "small tolerance"
    split_threshold_m: float = 0.03  # estimate: 3σ of averaged 1 cm range noise
    min_segment_length_m: float = 0.05  # estimate: half the smallest obstacle (10 cm)
    min_ground_length_m: float = 0.3  # estimate: the ground is "the long first segment"
    ground_max_slope_rad: float = math.radians(10.0)  # estimate
    face_min_angle_rad: float = math.radians(45.0)  # estimate
    vertical_tolerance_rad: float = math.radians(10.0)  # estimate
    sensor_x_in_body_m: float = 0.35  # estimate: front face of the 0.70 m torso (Fig. 1)
    sensor_z_in_body_m: float = 0.0  # estimate: on the torso's mid-plane
    track_window: int = 10  # estimate: 10 scans = 0.25 s at 40 Hz, under one stride
    track_gate_m: float = 0.15  # estimate: 15 σ of the per-scan height error
    track_switch_count: int = 3  # estimate

    def __post_init__(self) -> None:
        check_range("fov_min_rad", self.fov_min_rad, -math.pi, math.pi)
        check_range("fov_max_rad", self.fov_max_rad, self.fov_min_rad, math.pi, low_open=True)
        check_range("resolution_rad", self.resolution_rad, 0.0, 0.1, low_open=True)
        check_range("min_range_m", self.min_range_m, 0.0, math.inf)
        check_range("max_range_m", self.max_range_m, self.min_range_m, math.inf, low_open=True)
        for name in (
            "range_jump_m",
            "max_distance_m",
            "cluster_tolerance_m",
            "split_threshold_m",
            "min_segment_length_m",
            "min_ground_length_m",
        ):
            check_positive(name, getattr(self, name))
        check_range("ground_max_slope_rad", self.ground_max_slope_rad, 0.0, math.pi / 4)
        check_range(
            "face_min_angle_rad",
            self.face_min_angle_rad,
            self.ground_max_slope_rad,
            math.pi / 2,
            low_open=True,
        )
        check_range("vertical_tolerance_rad", self.vertical_tolerance_rad, 0.0, math.pi / 4)
        check_range("sensor_x_in_body_m", self.sensor_x_in_body_m, -2.0, 2.0)
        check_range("sensor_z_in_body_m", self.sensor_z_in_body_m, -2.0, 2.0)
        for name in ("track_window", "track_switch_count"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer in [1, inf), got {value!r}")
        check_positive("track_gate_m", self.track_gate_m)

    @property
    def n_beams(self) -> int:
        """Number of beams in one scan (541 for +45° … −90° at 0.25°)."""
        return round((self.fov_max_rad - self.fov_min_rad) / self.resolution_rad) + 1

    @property
    def beam_angles_rad(self) -> np.ndarray:
        """Beam angles in the sensor frame, from the lowest (−90°) up."""
        return np.linspace(self.fov_min_rad, self.fov_max_rad, self.n_beams)
