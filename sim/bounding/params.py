"""Parameters of the bounding controller: its gains and the per-stride override.

:class:`BoundingParams` holds the controller's gains and limits (frozen, checked);
:class:`StrideOverride` replaces the nominal stance plan of one stride by given
force profiles (a jump or a landing, from the planner).
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.model import ForceShapes, StanceScalings
from planner.params import SwingCurve, check_positive, check_range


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
        weight_vertical: Weight of the lift-off vertical-velocity error in the stance plan,
            at and below the first of ``weight_vertical_speeds_mps``, and in strides given a
            speed weight of their own (:meth:`BoundingController.set_speed_weight`: the
            approach, whose speed weight was tuned against this one).
        weight_vertical_fast: The same weight at and above the second of
            ``weight_vertical_speeds_mps`` (linear in the speed command in between; see
            :meth:`vertical_weight`).
        weight_vertical_speeds_mps: The speeds (low, high) between which the vertical
            weight goes from ``weight_vertical`` to ``weight_vertical_fast``.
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
    weight_vertical: float = 0.3  # (m/s)⁻²: lift-off ż error in the stance plan, tuned ≤ 2.6
    # Faster bounds need the vertical velocity held harder: at 3.2 m/s, 0.3 lost the bound
    # after 16 of 56 flight-phase kicks of the pitch rate and vertical speed, 1.0 after none
    # (docs/tuning.md, "Speed range"). Up to 2.6 m/s the bound keeps the weight it was tuned with.
    weight_vertical_fast: float = 1.0
    weight_vertical_speeds_mps: tuple[float, float] = (2.6, 2.8)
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
        for name in (
            "weight_vertical",
            "weight_vertical_fast",
            "weight_pitch_rate",
            "weight_speed",
        ):
            check_range(name, getattr(self, name), 0.0, 1e3, low_open=True)
        speeds = tuple(float(v) for v in self.weight_vertical_speeds_mps)
        if len(speeds) != 2:
            raise ValueError(
                f"weight_vertical_speeds_mps must have 2 entries (low, high), got {speeds!r}"
            )
        check_range("weight_vertical_speeds_mps[0]", speeds[0], 0.0, 10.0)
        check_range("weight_vertical_speeds_mps[1]", speeds[1], speeds[0], 10.0, low_open=True)
        object.__setattr__(self, "weight_vertical_speeds_mps", speeds)

    def vertical_weight(self, speed_mps: float) -> float:
        """The stance plan's vertical-velocity weight at a speed command.

        ``weight_vertical`` up to the first of ``weight_vertical_speeds_mps``,
        ``weight_vertical_fast`` from the second, linear in between.
        """
        low, high = self.weight_vertical_speeds_mps
        if speed_mps <= low:
            return self.weight_vertical
        if speed_mps >= high:
            return self.weight_vertical_fast
        share = (speed_mps - low) / (high - low)
        return self.weight_vertical + share * (self.weight_vertical_fast - self.weight_vertical)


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
