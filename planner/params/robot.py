"""The robot (:class:`RobotParams`) and its running gait (:class:`GaitParams`, swing curves)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.params.checks import check_positive, check_range, check_vector

GRAVITY_MPS2 = 9.81  # m/s², standard gravity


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
