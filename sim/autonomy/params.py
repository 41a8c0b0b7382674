"""Parameters of the autonomy loop (:class:`AutonomyParams`) and its in-flight re-plan modes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from planner.params import Choice, check_range, check_vector
from planner.pipeline import (
    MAX_JUMP_DISTANCE_M,
    MIN_JUMP_DISTANCE_M,
    ROBOT_FALLBACK_DISTANCE_M,
    ROBOT_FALLBACK_SPEED_MPS,
)
from planner.tuned import ROBOT_REFINE_MAX_ITERATIONS, ROBOT_TOUCHDOWN_BIAS, robot_goal_box

# Share of the landing stride's vertical impulse pushed by the front stance, tuned in MuJoCo
# (docs/tuning.md): the front pair lands first and takes the impact.
DEEP_DEPTH_M = 0.12  # AutonomyParams.deep_depth_m when on: the board's 5 cm plus 2-4 cm noise
LANDING_FRONT_SHARE = 0.55


class RefineMode(Choice):
    """When an armed jump is re-planned in flight (``AutonomyParams.refine_in_flight``)."""

    NEVER = "never"
    AFTER_LANDING = "after_landing"  # in the strides after a landing stride
    ALWAYS = "always"


REFINE_MODES = tuple(m.value for m in RefineMode)


@dataclass(frozen=True)
class AutonomyParams:
    """Parameters of the high-level loop.

    Attributes:
        nominal_speed_mps: Running speed away from obstacles (Sec. VI: 2.4 m/s).
        scan_period_s: Lidar period (Hokuyo UTM-30LX: 25 ms per scan).
        recover_strides: Strides at nominal speed after landing before the
            loop accepts a new obstacle.
        min_detections: Consistent detections needed before the estimate is used.
        plan_budget_fraction: Share of the stride period a plan may take and
            still be applied at the next stride.
        min_jump_distance_m: Shortest jump-stride distance (CoM to the near face)
            at which an emergency jump is still attempted; closer is "seen too late".
        recovery_speed_step_mps: Largest speed-command step per stride on the way back
            to the nominal speed after a landing.
        landing_speed_rise_mps: Largest rise of the landing stride's speed command above
            the speed the jump started at (no limit on braking to the nominal speed).
        max_jump_distance_m: Farthest jump-stride distance at which a jump is tried
            when the approach cannot reach the goal box (too close to brake into it).
        fallback_goal_distance_m: Wider goal box (d lower, upper) the approach aims for
            when the goal box is out of reach; None: no fallback.
        fallback_goal_speed_mps: Speed box (v lower, upper) of the fallback.
        hind_reach_margin_m: How much deeper than the planned hind shoulder height at t2
            the hind foot reaches in the jump stride.
        touchdown_bias: Prior of the (z, θ, ż, θ̇) offset of the measured touchdown state
            from the model's periodic orbit, added to the jump plan's start state.
        bias_window_strides: Strides of the exponential mean that refines the bias from
            steady running strides; 0 keeps the prior.
        landing_front_share: Share of the landing stride's vertical impulse pushed by the
            front stance (the hind stance gives the rest).
        approach_speed_weight: Weight of the lift-off speed error in the bound's stance
            plans while approaching (``BoundingParams.weight_speed`` otherwise); None keeps
            the bound's own throughout.
        recovery_speed_weight: The same weight in the landing and recovery strides, until
            the robot has recovered or approaches the next box; None: the bound's own.
        decide_mid_stride: When a touchdown finds no confirmed track and the track is
            confirmed later in that stride, take the stride's decision then (for the
            next stride, as at a touchdown) instead of a stride later.
        min_mid_stride_budget_s: Least stride time left for a mid-stride decision; later
            the next touchdown decides.
        refine_in_flight: When to re-plan an armed jump at the hind lift-off before the
            jump stride, from the touchdown state predicted ballistically from the
            measured state then (:func:`predict_front_touchdown`), keeping it only if it
            is solved in the flight time left: "never", "after_landing" (when the stride
            before the jump is one of the ``refine_strides_after_landing`` after a landing
            stride, whose touchdowns are off the orbit the touchdown plan predicts from)
            or "always" (a :class:`RefineMode`; its strings are ``REFINE_MODES``).
        refine_strides_after_landing: How many strides after a landing stride count as
            off the orbit for ``refine_in_flight="after_landing"``.
        touchdown_shoulder_height_m: Front shoulder height at which the front feet
            touch down (the swing curve's 0.40 m reach plus the foot).
        swing_end_lead_s: How long before the front swing curve's end a touchdown can
            come at the earliest.
        flight_bias: Mean offset (x, z, θ, ẋ, ż, θ̇) of the measured touchdown state
            from the ballistic prediction, added to it.
        refine_max_iterations: SQP iteration cap of the in-flight re-plan
            (:meth:`planner.jump.JumpPlanner.refine`).
        plan_from_landing: Plan the next box's approach at the landing touchdown (or
            when its track is confirmed in the landing stride), so that the first recovery
            stride's speed is the approach's; only a feasible approach is taken there.
        post_landing_stride_period_s: How long the stride after the landing stride lasts,
            for the approach planned in the landing stride (None: the approach's T*).
        stale_plan_tolerance_m: Largest difference between the jump stride's distance now
            predicted and the one a plan was made for, for that plan to fly when the plan
            meant to replace it fails or is late: the precautionary plan standing in for the
            final one, or the touchdown plan when the in-flight re-plan fails (else stop).
        stale_plan_speed_tolerance_mps: The same for the start speed.
        ballistic_strides_after_landing: How many strides from the landing stride on are
            decided again at their hind lift-off from the ballistic prediction of the next
            touchdown (their touchdowns take only an approach); 0: none.
    """

    nominal_speed_mps: float = 2.4  # Sec. VI
    scan_period_s: float = 0.025  # Hokuyo UTM-30LX-EW: 40 Hz
    recover_strides: int = 2  # estimate
    min_detections: int = 3  # estimate: ~75 ms of scans
    plan_budget_fraction: float = 0.9  # estimate: finish before the next touchdown
    min_jump_distance_m: float = MIN_JUMP_DISTANCE_M  # estimate: the foot stands in the window
    recovery_speed_step_mps: float = 0.6  # tuned in MuJoCo; ~βv of Table I at 2 m/s
    # The landing stance takes the landing's momentum; asked to speed up 0.7 m/s as well
    # (a 3.2 m/s bound after a 2.5 m/s jump) its horizontal force pitched the next touchdown
    # 0.37 rad nose-down, 10 cm high (docs/tuning.md, "Speed range"). Below the goal box's
    # lowest speed this never binds: at 2.4 m/s the landing asks for the nominal speed.
    landing_speed_rise_mps: float = 0.1
    max_jump_distance_m: float = MAX_JUMP_DISTANCE_M  # measured: the reach at 3 m/s ≈ 1.05 m
    # Where the jump's reach holds at 2.6–3.0 m/s up to 37 cm (docs/tuning.md, "Goal box");
    # the jump NLP decides whether the actual obstacle is feasible.
    fallback_goal_distance_m: tuple[float, float] | None = ROBOT_FALLBACK_DISTANCE_M
    fallback_goal_speed_mps: tuple[float, float] = ROBOT_FALLBACK_SPEED_MPS
    hind_reach_margin_m: float = 0.02  # estimate: the foot lands a little before t2
    # Ours: a deep box (below) is planned for the lidar's upper bound on its depth (the first
    # beam over the face that misses the top, planner.perception.detect.depth_bounds) plus
    # this margin; every other box as the paper's 5 cm board (docs/design.md, "Deep boxes").
    depth_margin_m: float = 0.02  # estimate: 2 σ of the bound's error at 0.6-1 m
    min_plan_depth_m: float = 0.05  # Sec. VI: the paper's board
    max_plan_depth_m: float = 0.60  # estimate: beyond it no jump of this robot clears
    # A box whose top the lidar saw reach deep_depth_m from the face is jumped from this goal
    # box, faster: at 2.4 m/s a 30 cm deep box is feasible only from 0.65-0.70 m up to 30 cm
    # high and not at all at 38 cm, at 2.9 m/s from 0.80-0.85 m up to 38 cm x 40 cm (docs/
    # tuning.md, "Deep boxes"); None: the board's box for every depth. The trigger is the seen
    # (lower) bound: the upper one is still loose for a board at the decision (a trigger on it
    # moved boards too: 18/30 on evaluate --seed 1).
    # None turns it off (every box is the board). It was off while a board with a box of its
    # height behind it was seen 4 m deep from afar (planner.perception.detect._MAX_TOP_STEP_M).
    deep_depth_m: float | None = DEEP_DEPTH_M
    deep_goal_distance_m: tuple[float, float] | None = (0.79, 0.86)
    deep_goal_speed_mps: tuple[float, float] | None = (2.8, 3.0)  # None: the approach's own
    # Ours: at the touchdown the upper bound is still 7-27 cm long (the decision is ~1.6 m
    # from the face); when no jump clears it, the touchdown plans for the lower bound plus
    # this, and that plan flies only if the in-flight re-plan, for the bound then (within
    # 3-6 cm of the depth at ~1 m), succeeds in time; otherwise the loop stops
    # (docs/design.md, "Deep boxes"). None: a failed plan for the bound stops.
    provisional_depth_margin_m: float | None = 0.05
    # The simulated bound touches down higher and pitching down slower than the model's
    # orbit (legs with mass, the foot PD): see planner.tuned.ROBOT_TOUCHDOWN_BIAS.
    touchdown_bias: tuple[float, float, float, float] = ROBOT_TOUCHDOWN_BIAS
    bias_window_strides: int = 8  # estimate: ~8 strides average out the scatter; 0: fixed
    landing_front_share: float = LANDING_FRONT_SHARE
    # Ours (the paper decides at touchdowns only): a track confirmed after a touchdown was
    # otherwise planned a stride late, where no approach may reach the goal box.
    decide_mid_stride: bool = True
    # The bound's stance-plan weight on the lift-off speed while approaching (its own
    # weight_speed, 10, is kept for running, landing and recovering, where the speed must come
    # back within three strides): at 10 a speed step took the front pair's vertical push
    # down and the next touchdown came low, under the jump stride's plan (docs/tuning.md).
    approach_speed_weight: float | None = 1.0
    # After the last box of a course the landing stride (0.45-0.55 s, the landing stance
    # pushes the body up) was followed by ever shorter, slower strides at the bound's own
    # weight (10), and 3 of the 5 falls of 100 courses (docs/tuning.md, "Courses").
    recovery_speed_weight: float | None = 1.0
    min_mid_stride_budget_s: float = 0.1  # estimate: a jump plan's p95 with margin
    # Ours (the paper plans at the touchdown only): after a landing the recovery strides are
    # off the orbit the touchdown plan predicts from, while from hind lift-off the flight is
    # ballistic. Not "always": its capped re-plans land less well than the touchdown plans
    # the margins were tuned with (docs/tuning.md, "In-flight re-plan").
    refine_in_flight: RefineMode = RefineMode.AFTER_LANDING
    # The strides after a landing stride stay off the orbit until the 4th; 6, not 4: an
    # approach begun in the recovery jumps from strides it disturbed (docs/tuning.md).
    refine_strides_after_landing: int = 6
    touchdown_shoulder_height_m: float = 0.41  # measured: 0.416 ± 0.012 m at the touchdowns
    swing_end_lead_s: float = 0.01  # fitted on the same strides (docs/tuning.md)
    refine_max_iterations: int = ROBOT_REFINE_MAX_ITERATIONS  # see planner.tuned
    # Ours (the paper's loop waits for the recovery): with 3-4 m to the next box the first
    # recovery stride already found its goal box out of every horizon's reach
    # (docs/design.md, "Courses").
    plan_from_landing: bool = True
    # Ours: the landing stride and the one after it are off the orbit and their touchdown
    # predictions miss by 14-17 cm (σ); they are decided again at the hind lift-off, from the
    # ballistic prediction (sim.autonomy.in_flight, docs/design.md "Courses"). 0: never.
    ballistic_strides_after_landing: int = 2
    # Measured: the stride after the landing stride is long (the landing stance leaves the
    # body low and rising: a long flight before the hind touchdown), 0.39 s median (p5 0.29,
    # p95 0.48) in this loop, not T* = 0.33 s. Planned as a normal stride, the approach from
    # the landing missed the next goal box (docs/tuning.md, "Courses"). None: T*.
    post_landing_stride_period_s: float | None = 0.40
    # A plan flies in place of a failed or late one only from about the start it was made
    # for: after a landing a precautionary plan 0.9 m off flew the robot into the box, and
    # touchdown plans whose in-flight re-plan failed fell (docs/tuning.md, "Courses").
    stale_plan_tolerance_m: float = 0.10  # estimate: 2-3 × the steady prediction's p95
    stale_plan_speed_tolerance_mps: float = 0.25  # estimate: a 0.44 m/s miss fell
    # Measured means (docs/tuning.md): the touchdown step's impact is in ẋ; the swinging
    # legs' reaction in θ̇ (the torso's rate, not the whole robot's).
    flight_bias: tuple[float, float, float, float, float, float] = (
        0.004,
        0.0,
        0.026,
        -0.039,
        0.026,
        0.194,
    )

    def __post_init__(self) -> None:
        check_range("nominal_speed_mps", self.nominal_speed_mps, 0.5, 4.0)
        check_range("scan_period_s", self.scan_period_s, 1e-3, 1.0)
        check_range("recover_strides", self.recover_strides, 0, 20)
        check_range("min_detections", self.min_detections, 1, 100)
        check_range("plan_budget_fraction", self.plan_budget_fraction, 0.0, 1.0, low_open=True)
        check_range("min_jump_distance_m", self.min_jump_distance_m, 0.0, 5.0)
        check_range("max_jump_distance_m", self.max_jump_distance_m, 0.0, 5.0)
        check_range("hind_reach_margin_m", self.hind_reach_margin_m, -0.1, 0.1)
        check_range("depth_margin_m", self.depth_margin_m, 0.0, 0.5)
        check_range("min_plan_depth_m", self.min_plan_depth_m, 0.0, 2.0, low_open=True)
        check_range("max_plan_depth_m", self.max_plan_depth_m, self.min_plan_depth_m, 2.0)
        if self.provisional_depth_margin_m is not None:
            check_range("provisional_depth_margin_m", self.provisional_depth_margin_m, 0.0, 0.5)
        if self.deep_depth_m is not None:
            check_range("deep_depth_m", self.deep_depth_m, 0.0, 2.0)
        if self.deep_goal_distance_m is not None:
            lo, hi = check_vector("deep_goal_distance_m", self.deep_goal_distance_m, 2)
            check_range("deep_goal_distance_m[0]", lo, 0.0, 6.0)
            check_range("deep_goal_distance_m[1]", hi, lo, 6.0)
        if self.deep_goal_speed_mps is not None:
            lo, hi = check_vector("deep_goal_speed_mps", self.deep_goal_speed_mps, 2)
            check_range("deep_goal_speed_mps[0]", lo, 0.5, 4.0)
            check_range("deep_goal_speed_mps[1]", hi, lo, 4.0)
        check_range("bias_window_strides", self.bias_window_strides, 0, 1000)
        bias = check_vector("touchdown_bias", self.touchdown_bias, 4)
        limits = (("z", 0.1), ("pitch", 0.3), ("vz", 1.0), ("pitch rate", 3.0))
        for (name, limit), value in zip(limits, bias, strict=True):
            check_range(f"touchdown_bias ({name})", value, -limit, limit)
        object.__setattr__(self, "touchdown_bias", tuple(float(v) for v in bias))
        check_range("landing_front_share", self.landing_front_share, 0.0, 1.0)
        if not isinstance(self.plan_from_landing, bool):
            raise ValueError(f"plan_from_landing must be a bool, got {self.plan_from_landing!r}")
        if not isinstance(self.decide_mid_stride, bool):
            raise ValueError(f"decide_mid_stride must be a bool, got {self.decide_mid_stride!r}")
        check_range("min_mid_stride_budget_s", self.min_mid_stride_budget_s, 0.0, 1.0)
        check_range("refine_strides_after_landing", self.refine_strides_after_landing, 1, 100)
        check_range("ballistic_strides_after_landing", self.ballistic_strides_after_landing, 0, 20)
        check_range("stale_plan_tolerance_m", self.stale_plan_tolerance_m, 0.0, 5.0)
        if self.post_landing_stride_period_s is not None:
            check_range(
                "post_landing_stride_period_s", self.post_landing_stride_period_s, 0.05, 2.0
            )
        check_range("stale_plan_speed_tolerance_mps", self.stale_plan_speed_tolerance_mps, 0.0, 5.0)
        refine = RefineMode.parse("refine_in_flight", self.refine_in_flight)
        object.__setattr__(self, "refine_in_flight", refine)
        check_range("touchdown_shoulder_height_m", self.touchdown_shoulder_height_m, 0.05, 1.0)
        check_range("swing_end_lead_s", self.swing_end_lead_s, -0.1, 0.1)
        if not isinstance(self.refine_max_iterations, int) or not (
            1 <= self.refine_max_iterations <= 100
        ):
            raise ValueError(
                "refine_max_iterations must be an integer in [1, 100], "
                f"got {self.refine_max_iterations!r}"
            )
        fb = check_vector("flight_bias", self.flight_bias, 6)
        limits = (("x", 0.2), ("z", 0.1), ("pitch", 0.3), ("vx", 1.0), ("vz", 1.0), ("rate", 3.0))
        for (name, limit), value in zip(limits, fb, strict=True):
            check_range(f"flight_bias ({name})", value, -limit, limit)
        object.__setattr__(self, "flight_bias", tuple(float(v) for v in fb))
        for name in ("approach_speed_weight", "recovery_speed_weight"):
            if getattr(self, name) is not None:
                check_range(name, getattr(self, name), 0.0, 1000.0, low_open=True)
        check_range(
            "recovery_speed_step_mps", self.recovery_speed_step_mps, 0.0, 6.0, low_open=True
        )
        check_range("landing_speed_rise_mps", self.landing_speed_rise_mps, 0.0, 6.0)
        for name in ("fallback_goal_distance_m", "fallback_goal_speed_mps"):
            value = getattr(self, name)
            if value is None and name == "fallback_goal_distance_m":
                continue
            lo, hi = check_vector(name, value, 2)
            check_range(f"{name}[0]", lo, 0.0, 6.0)
            check_range(f"{name}[1]", hi, lo, 6.0)

    @classmethod
    def for_speed(cls, nominal_speed_mps: float, **changes: Any) -> AutonomyParams:
        """The loop's parameters at a nominal speed, its reach from the speed's goal box.

        ``max_jump_distance_m`` and the fallback box come from
        :func:`planner.tuned.robot_goal_box` (at 2.4 m/s: the defaults); ``changes``
        override any field.

        Raises:
            ValueError: If the speed or a changed field is out of range.
        """
        box = robot_goal_box(nominal_speed_mps)
        fields: dict[str, Any] = {
            "nominal_speed_mps": float(nominal_speed_mps),
            "max_jump_distance_m": box.max_jump_distance_m,
            "fallback_goal_distance_m": box.fallback_distance_m,
            "fallback_goal_speed_mps": box.fallback_speed_mps,
        }
        fields.update(changes)
        return cls(**fields)
