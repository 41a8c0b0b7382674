"""The autonomy loop: detect → approach → jump → land → run (paper Fig. 2, Sec. VI-B).

:class:`Autonomy` drives a :class:`~sim.simulator.Simulator` one control
period at a time. Lidar scans arrive at the sensor rate and go through
:func:`planner.perception.detect_obstacle` into an
:class:`~planner.perception.ObstacleEstimator`. One decision is made per
stride, at the front touchdown that starts it:

- the approach MPC (:func:`planner.approach.plan_approach`) runs on the
  *predicted* state at the start of the next stride, and its first speed
  change is commanded for that stride;
- when the jump is due at the next stride (the predicted distance is in the
  goal box, or the MPC says one stride remains and the next is the jump), the
  jump NLP is solved from the predicted touchdown state of the jump stride
  and its force profiles are handed to the controller as an override of
  that stride; a precautionary plan is made one stride earlier (the paper's
  N* = 2) and used if the final one fails;
- after the jump stride, the landing stride's front-stance profiles come
  from :func:`planner.landing.landing_profiles`; then the robot recovers at
  the nominal speed and forgets the obstacle, ready for the next.

Timing is honest: every plan is applied at the stride *after* the one in
which it was computed (as on the hardware, where the jump plan computed at
(f) is applied 100 ms later), and a plan whose compute time exceeds the time
left before that stride starts is discarded as late. The compute time comes
from the loop's :class:`~planner.clock.ComputeClock`: by default the modelled
one, which charges each planner call for the work it did, so that an episode
does not depend on the machine that simulates it (docs/design.md, "Compute
clock"); the wall clock is the other choice.

Step counts below use the paper's convention: N* is the number of strides
from the current touchdown to the jump stride (the MPC runs one stride
ahead, so the paper's N* is the MPC's horizon plus one).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any

import numpy as np

from planner.approach import ApproachPlan, plan_approach
from planner.clock import MODELLED, ComputeClock, Stopwatch
from planner.jump import JumpPlanner, JumpSolution
from planner.model import (
    BodyState,
    ForceShapes,
    Obstacle,
    shoulder_position,
)
from planner.params import (
    ApproachParams,
    Choice,
    GaitParams,
    JumpParams,
    PerceptionParams,
    RobotParams,
    check_range,
    check_vector,
)
from planner.perception import ObstacleEstimate, ObstacleEstimator, detect_obstacle
from planner.tuned import (  # noqa: F401  moved to planner.tuned
    ROBOT_APPROACH,
    ROBOT_GOAL_DISTANCE_M,
    ROBOT_GOAL_SPEED_MPS,
    ROBOT_JUMP,
    ROBOT_Q_FINAL,
    ROBOT_REFINE_MAX_ITERATIONS,
    ROBOT_SPEED_CHANGE_TRAVEL,
    ROBOT_TOUCHDOWN_BIAS,
    robot_approach,
    robot_goal_box,
)
from sim.bounding import StrideOverride
from sim.simulator import Simulator, orbit_touchdown_state


class RefineMode(Choice):
    """When an armed jump is re-planned in flight (``AutonomyParams.refine_in_flight``)."""

    NEVER = "never"
    AFTER_LANDING = "after_landing"  # in the strides after a landing stride
    ALWAYS = "always"


REFINE_MODES = tuple(m.value for m in RefineMode)


class Mode(StrEnum):
    """States of the autonomy state machine."""

    RUNNING = "running"  # nominal bound, no obstacle in view
    APPROACHING = "approaching"  # obstacle tracked, approach MPC adjusting the speed
    JUMPING = "jumping"  # the jump stride is executing (planned in the stride before)
    LANDING = "landing"  # the landing stride is executing
    RECOVERING = "recovering"  # back to nominal speed after the landing
    STOPPED = "stopped"  # no feasible jump: the episode is stopped before impact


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
    """

    nominal_speed_mps: float = 2.4  # Sec. VI
    scan_period_s: float = 0.025  # Hokuyo UTM-30LX-EW: 40 Hz
    recover_strides: int = 2  # estimate
    min_detections: int = 3  # estimate: ~75 ms of scans
    plan_budget_fraction: float = 0.9  # estimate: finish before the next touchdown
    min_jump_distance_m: float = 0.35  # estimate: the front foot stands in the window below
    recovery_speed_step_mps: float = 0.6  # tuned in MuJoCo; ~βv of Table I at 2 m/s
    # The landing stance takes the landing's momentum; asked to speed up 0.7 m/s as well
    # (a 3.2 m/s bound after a 2.5 m/s jump) its horizontal force pitched the next touchdown
    # 0.37 rad nose-down, 10 cm high (docs/tuning.md, "Speed range"). Below the goal box's
    # lowest speed this never binds: at 2.4 m/s the landing asks for the nominal speed.
    landing_speed_rise_mps: float = 0.1
    max_jump_distance_m: float = 1.1  # measured: the NLP's reach at 3 m/s ends near 1.05 m
    # Where the jump's reach holds at 2.6–3.0 m/s up to 37 cm (docs/tuning.md, "Goal box");
    # the jump NLP decides whether the actual obstacle is feasible.
    fallback_goal_distance_m: tuple[float, float] | None = (0.70, 0.95)
    fallback_goal_speed_mps: tuple[float, float] = (2.3, 3.0)
    hind_reach_margin_m: float = 0.02  # estimate: the foot lands a little before t2
    # The simulated bound touches down higher and pitching down slower than the model's
    # orbit (legs with mass, the foot PD): see planner.tuned.ROBOT_TOUCHDOWN_BIAS.
    touchdown_bias: tuple[float, float, float, float] = ROBOT_TOUCHDOWN_BIAS
    bias_window_strides: int = 8  # estimate: ~8 strides average out the scatter; 0: fixed
    # Tuned in MuJoCo (docs/tuning.md): the front pair lands first and takes the impact.
    landing_front_share: float = 0.55
    # Ours (the paper decides at touchdowns only): a track confirmed after a touchdown was
    # otherwise planned a stride late, where no approach may reach the goal box.
    decide_mid_stride: bool = True
    # The bound's stance-plan weight on the lift-off speed while approaching (its own
    # weight_speed, 10, is kept for running, landing and recovering, where the speed must come
    # back within three strides): at 10 a speed step took the front pair's vertical push
    # down and the next touchdown came low, under the jump stride's plan (docs/tuning.md).
    approach_speed_weight: float | None = 1.0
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
        check_range("bias_window_strides", self.bias_window_strides, 0, 1000)
        bias = check_vector("touchdown_bias", self.touchdown_bias, 4)
        limits = (("z", 0.1), ("pitch", 0.3), ("vz", 1.0), ("pitch rate", 3.0))
        for (name, limit), value in zip(limits, bias, strict=True):
            check_range(f"touchdown_bias ({name})", value, -limit, limit)
        object.__setattr__(self, "touchdown_bias", tuple(float(v) for v in bias))
        check_range("landing_front_share", self.landing_front_share, 0.0, 1.0)
        if not isinstance(self.decide_mid_stride, bool):
            raise ValueError(f"decide_mid_stride must be a bool, got {self.decide_mid_stride!r}")
        check_range("min_mid_stride_budget_s", self.min_mid_stride_budget_s, 0.0, 1.0)
        check_range("refine_strides_after_landing", self.refine_strides_after_landing, 1, 100)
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
        if self.approach_speed_weight is not None:
            check_range(
                "approach_speed_weight", self.approach_speed_weight, 0.0, 1000.0, low_open=True
            )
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


@dataclass
class StrideLog:
    """One stride's decisions (a row of the paper's Fig. 9).

    Attributes:
        index: Stride number.
        time_s: Front touchdown time.
        mode: State machine mode during the decision.
        speed_mps: Measured forward speed at the touchdown.
        x_m: CoM x at the touchdown.
        detected_distance_m: Estimated CoM-to-face distance at the touchdown (None: no track).
        detected_height_m: Estimated obstacle height.
        height_spread_m: Spread of the height over the averaged scans.
        detections: Number of detections in the estimate.
        n_star: Strides to the jump (paper's convention), None without a plan.
        speed_change_mps: First speed change Δv* of the approach plan.
        speed_command_mps: Speed commanded for the next stride.
        approach_solve_s: Compute time of the approach MPC on the loop's clock (charged
            for its QPs by the modelled clock; the wall time on the wall clock).
        approach_wall_s: Its wall time, as measured on this machine.
        approach_reason: Why the approach was infeasible, if it was.
        jump_kind: "final", "precautionary", "emergency" (inside the goal box's near edge) or
            "stretch" (beyond its far edge, too close to approach) when a jump was planned.
        jump_success: Whether the jump NLP succeeded.
        jump_status: Solver status.
        jump_reason: Why the jump failed, if it did.
        jump_solve_s: Compute time of the jump NLP on the loop's clock (what the
            lateness check used).
        jump_wall_s: Its wall time, as measured on this machine.
        jump_distance_m: Obstacle distance the jump was planned for (from the jump stride's CoM).
        predicted_travel_m: Distance the robot is predicted to run until the next
            touchdown (eq. 2).
        start_distance_error_m: On the jump stride: its actual CoM-to-face distance at
            touchdown minus the planned one (the one-stride prediction's error).
        start_speed_error_mps: On the jump stride: actual minus planned touchdown speed.
        decision_delay_s: Time after the touchdown the decision was taken: 0, or when
            the track was confirmed mid-stride (``AutonomyParams.decide_mid_stride``).
        refine_status: The in-flight re-plan of the armed jump (``refine_in_flight``):
            "applied", "late" or "failed" (the touchdown plan is kept), "" if none ran.
        refine_solve_s: Its compute time on the loop's clock.
        refine_wall_s: Its wall time, as measured on this machine.
        refine_budget_s: The compute time it had: the predicted flight time left times
            ``plan_budget_fraction``.
        refined_distance_m: The jump-stride distance it planned for.
        refine_shift_m: Refined minus touchdown-planned jump-stride distance.
        refine_pitch_shift_rad: Predicted minus touchdown-planned jump-stride start pitch.
        note: Free-text event (e.g. "landing profiles armed", "plan late").
    """

    index: int
    time_s: float
    mode: str
    speed_mps: float
    x_m: float
    detected_distance_m: float | None = None
    detected_height_m: float | None = None
    height_spread_m: float | None = None
    detections: int = 0
    n_star: int | None = None
    speed_change_mps: float | None = None
    speed_command_mps: float | None = None
    approach_solve_s: float | None = None
    approach_wall_s: float | None = None
    approach_reason: str = ""
    jump_kind: str = ""
    jump_success: bool | None = None
    jump_status: str = ""
    jump_reason: str = ""
    jump_solve_s: float | None = None
    jump_wall_s: float | None = None
    jump_distance_m: float | None = None
    predicted_travel_m: float | None = None
    start_distance_error_m: float | None = None
    start_speed_error_mps: float | None = None
    decision_delay_s: float = 0.0
    refine_status: str = ""
    refine_solve_s: float | None = None
    refine_wall_s: float | None = None
    refine_budget_s: float | None = None
    refined_distance_m: float | None = None
    refine_shift_m: float | None = None
    refine_pitch_shift_rad: float | None = None
    note: str = ""


@dataclass
class JumpRecord:
    """A jump that was executed.

    Attributes:
        stride_index: Index of the jump stride.
        solution: The NLP solution that drove it.
        obstacle_index: Which obstacle of the course it was for (by face position).
        face_x_m: World x of the near face as estimated when planned.
        predicted_apex_m: Highest CoM height of the planned trajectory.
    """

    stride_index: int
    solution: JumpSolution
    face_x_m: float
    predicted_apex_m: float
    obstacle_index: int | None = None


# Landing force shape (rise, fall) of both stances of the landing stride: the whole stance at
# full force, the most impulse the legs can give (mean 1.0 instead of the running shape's 0.7).
LANDING_SHAPE = ((1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))


def landing_override(
    solution: JumpSolution,
    robot: RobotParams,
    gait: GaitParams,
    speed_mps: float,
    front_share: float = 0.6,
) -> StrideOverride:
    """Controller override for the landing stride from a jump plan (Sec. V-D, adapted).

    The paper returns ż to the bound's with the front stance alone (eq. 35,
    :func:`planner.landing.plan_landing`). Here that needs up to 1.6 F_max: a
    landing at ż ≈ −1.7 m/s asks the stride for m(ż_nom − ż(t4) + g T*) ≈ 150 N·s,
    and a front pair pushing it alone at F_max pitched the nose up by 0.5 rad at
    the next touchdown. So the vertical impulse is shared by both stances of the
    landing stride, both at the full :data:`LANDING_SHAPE`, the front taking
    ``front_share`` of it; the horizontal forces are left to the controller's
    pitch and speed feedback.

    Args:
        solution: The executed jump plan.
        robot: Robot parameters.
        gait: Running gait.
        speed_mps: Speed of the bound to return to.
        front_share: Share of the stride's vertical impulse given to the front stance.

    Returns:
        The override of the landing stride.
    """
    check_range("front_share", front_share, 0.0, 1.0)
    landing_vz = float(solution.trajectory.final_state()[4])
    bound = orbit_touchdown_state(speed_mps, robot, gait)
    needed = robot.mass_kg * (bound.vz_mps - landing_vz + robot.gravity_mps2 * gait.stride_period_s)
    total = needed / gait.stance_duration_s  # Σ α: the full shape's impulse is α·T_stance
    f_max = robot.max_leg_force_n
    alpha_front = float(np.clip(front_share * total, 0.0, f_max))
    alpha_hind = float(np.clip(total - alpha_front, 0.0, f_max))
    shapes = ForceShapes(LANDING_SHAPE, LANDING_SHAPE, LANDING_SHAPE, LANDING_SHAPE)
    return StrideOverride(alpha_z_front=alpha_front, alpha_z_hind=alpha_hind, shapes=shapes)


def predict_front_touchdown(
    state: BodyState,
    swing_end_in_s: float,
    robot: RobotParams = RobotParams(),
    shoulder_height_m: float = 0.41,
    swing_end_lead_s: float = 0.01,
    bias: tuple[float, ...] = (0.0,) * 6,
    max_time_s: float = 0.4,
) -> tuple[BodyState, float]:
    """Predict the front touchdown from a state in the last aerial phase of a stride.

    The whole robot's CoM flies ballistically and the pitch turns at the measured
    rate. The front feet hold their swing curve's end below the shoulder once the
    curve is done, so the touchdown is when the front shoulder descends to
    ``shoulder_height_m``, but not before the curve's end (less ``swing_end_lead_s``:
    a foot meets the ground on the curve's last descent).

    Args:
        state: Measured state (CoM position and velocity, torso pitch and rate).
        swing_end_in_s: Time from now to the end of the front swing curve.
        robot: Robot parameters (the shoulder's place on the body).
        shoulder_height_m: Front shoulder height at touchdown.
        swing_end_lead_s: Earliest touchdown before the swing curve's end.
        bias: Offset (x, z, θ, ẋ, ż, θ̇) added to the prediction.
        max_time_s: Longest flight considered.

    Returns:
        (predicted touchdown state, time from now to it in s).

    Raises:
        ValueError: If the state or times are not finite or out of range.
    """
    values = check_vector("state", state.as_array(), 6)
    check_range("swing_end_in_s", swing_end_in_s, -1.0, 1.0)
    check_range("max_time_s", max_time_s, 1e-3, 2.0)
    offset = check_vector("bias", bias, 6)
    x, z, th, vx, vz, w = values
    g = robot.gravity_mps2
    t = np.linspace(0.0, max_time_s, round(max_time_s / 5e-4) + 1)
    _, zs = shoulder_position(x + vx * t, z + vz * t - 0.5 * g * t * t, th + w * t, "front", robot)
    below = np.flatnonzero(zs <= shoulder_height_m)
    t_cross = float(t[below[0]]) if below.size else max_time_s
    t_td = float(np.clip(max(t_cross, swing_end_in_s - swing_end_lead_s), 0.0, max_time_s))
    predicted = np.array(
        [x + vx * t_td, z + vz * t_td - 0.5 * g * t_td**2, th + w * t_td, vx, vz - g * t_td, w]
    )
    return BodyState.from_array(predicted + offset), t_td


class _Keep:
    """Type of :data:`KEEP`."""

    def __repr__(self) -> str:
        return "KEEP"


KEEP = _Keep()  # Autonomy.update_params: leave this group as it is (None is a value there)


def _fallback_approach(approach: ApproachParams, params: AutonomyParams) -> ApproachParams | None:
    """The approach parameters with the loop's wider fallback box, or None without one."""
    if params.fallback_goal_distance_m is None:
        return None
    return replace(
        approach,
        goal_distance_m=params.fallback_goal_distance_m,
        goal_speed_mps=params.fallback_goal_speed_mps,
    )


def make_jump_planner(
    robot: RobotParams = RobotParams(),
    gait: GaitParams = GaitParams(),
    params: JumpParams = ROBOT_JUMP,
) -> JumpPlanner:
    """Build the jump NLP once and warm it up on a nominal jump.

    Building takes ~1 s and a cold SQP solve can take as long again; a robot
    would do both before it starts running, so the loop never pays them mid-run.
    """
    planner = JumpPlanner(robot, gait, params)
    # Start each solve from the warm-start table built for the loop's starts (the bound's
    # touchdown plus the touchdown bias's prior), when one matches these parameters.
    planner.use_warm_table(AutonomyParams().touchdown_bias)
    start = orbit_touchdown_state(2.4, robot, gait)
    planner.solve(start, Obstacle(0.8, 0.3))
    planner.refine(start, Obstacle(0.8, 0.3), max_iterations=AutonomyParams.refine_max_iterations)
    return planner


class Autonomy:
    """The high-level loop on one simulator.

    Args:
        sim: The simulator to drive (reset by the caller).
        robot: Robot parameters (must be the simulator's).
        gait: Gait parameters (the simulator's).
        approach: Approach MPC parameters; None: the robot's goal box at the nominal speed
            (:func:`planner.tuned.robot_approach`).
        jump: Jump NLP parameters.
        perception: Lidar detection parameters.
        params: Loop parameters (:meth:`AutonomyParams.for_speed` gives the robot's at a
            nominal speed).
        jump_planner: A planner to reuse (built once; building takes ~1 s).
        jump_shapes: Stance force shapes the jump is planned and executed with
            (None: the gait's); may be reassigned between strides.
        clock: The compute clock every lateness decision uses; the modelled one
            (:data:`planner.clock.MODELLED`) when None.
    """

    def __init__(
        self,
        sim: Simulator,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
        approach: ApproachParams | None = None,
        jump: JumpParams = ROBOT_JUMP,
        perception: PerceptionParams = PerceptionParams(),
        params: AutonomyParams = AutonomyParams(),
        jump_planner: JumpPlanner | None = None,
        jump_shapes: ForceShapes | None = None,
        clock: ComputeClock | None = None,
    ):
        if clock is not None and not isinstance(clock, ComputeClock):
            raise ValueError(f"clock must be a ComputeClock, got {clock!r}")
        self.clock = MODELLED if clock is None else clock
        self.sim = sim
        self.jump_shapes = jump_shapes
        self.robot, self.gait = robot, gait
        if approach is None:
            approach = robot_approach(params.nominal_speed_mps)
        self.approach_params = approach
        self.jump_params = jump
        self.perception = perception
        self.params = params
        self.planner = jump_planner or make_jump_planner(robot, gait, jump)
        # Each run starts cold: a warm start from another run's last jump made outcomes
        # depend on which runs came before (the feasibility NLP has many solutions).
        self.planner.reset()
        self.estimator = ObstacleEstimator(perception)
        self.mode = Mode.RUNNING
        self.log: list[StrideLog] = []
        self.events: list[tuple[float, str]] = []
        self.jumps: list[JumpRecord] = []
        self.last_detection: Any = None
        self.last_scan: Any = None
        self._next_scan_s = 0.0
        self._current_record = sim.controller.current
        self._precaution: tuple[JumpSolution, float] | None = None  # (plan, face x)
        self._armed_jump: JumpRecord | None = None
        self._refine_stride: Any = None  # the stride whose hind lift-off re-plans the jump
        self._landing_index: int | None = None  # the last landing stride
        self._recover_left = 0
        # A touchdown that found no confirmed track: (entry, state, travel, time), decided
        # when the track is confirmed later in the same stride.
        self._pending: tuple[StrideLog, BodyState, tuple[float, float], float] | None = None
        # Deviation of the measured touchdown state from the model's orbit (z, θ, ż, θ̇).
        self.touchdown_bias = np.array(params.touchdown_bias, dtype=float)
        # Strides learned but not yet folded into the bias: an orbit solve per stride costs
        # ~40 ms, and the bias is read only when a jump is planned (_jump_start_state).
        self._bias_pending: list[tuple[BodyState, RobotParams, GaitParams, int]] = []
        self._fallback_approach = _fallback_approach(approach, params)
        self.stop_reason = ""
        sim.set_speed(params.nominal_speed_mps)

    def update_params(
        self,
        *,
        approach: ApproachParams | None = None,
        perception: PerceptionParams | None = None,
        jump: JumpParams | None = None,
        jump_planner: JumpPlanner | None = None,
        jump_shapes: ForceShapes | _Keep | None = KEEP,
        params: AutonomyParams | None = None,
    ) -> tuple[str, ...]:
        """Change parameter groups between two :meth:`step` calls; rebuild what derives from them.

        Every argument left out (None; ``KEEP`` for ``jump_shapes``, whose None means the
        gait's shapes) keeps its group. Everything is validated before anything changes,
        so a rejected call leaves the loop as it was.

        "Next" means the next :meth:`step` call on: its scan (if one is due) detects with
        the new perception parameters, and the next decision plans with the new approach,
        jump and loop parameters, whether it is taken at the next front touchdown, mid-stride
        at a later scan (``decide_mid_stride``; still from the touchdown's predicted travel)
        or at the hind lift-off's in-flight re-plan of an armed jump. What was decided
        before stays: a jump armed for the next stride flies as planned (unless re-planned
        in flight), a precautionary plan made earlier may still be used (a caller changing
        the shapes should wait until it is spent), and the current stride's controller
        override is not touched.

        Derived state is rebuilt as at construction: the approach's fallback box (from
        ``approach`` and ``params``); the obstacle estimator, anew (forgetting the track)
        only when the tracking fields ``track_window``, ``track_gate_m`` or
        ``track_switch_count`` change; a new jump planner, which is reset (each planner
        starts cold, as at construction) and built from ``jump`` (~1 s) unless
        ``jump_planner`` is given; the learned touchdown bias, restarted from the new
        prior when ``params.touchdown_bias`` changes. A new ``params.nominal_speed_mps``
        is commanded now while the loop owns the speed (RUNNING, RECOVERING: taken up at
        the next front touchdown, as at construction); otherwise from the landing on.

        Args:
            approach: Approach MPC parameters.
            perception: Lidar detection and tracking parameters.
            jump: Jump NLP parameters; with ``jump_planner`` they must be its parameters.
            jump_planner: A built planner for the loop's robot and gait (its ``params``
                become ``jump_params``).
            jump_shapes: Stance force shapes the jump is planned and executed with (None:
                the gait's).
            params: Loop parameters.

        Returns:
            The names of the groups that changed ("approach", "perception", "jump",
            "jump_shapes", "params"), in that order.

        Raises:
            ValueError: If a group has the wrong type, or the planner does not match
                the loop's robot and gait or ``jump``.
        """
        checks = (
            ("approach", approach, ApproachParams),
            ("perception", perception, PerceptionParams),
            ("jump", jump, JumpParams),
            ("jump_planner", jump_planner, JumpPlanner),
            ("params", params, AutonomyParams),
        )
        for name, value, kind in checks:
            if value is not None and not isinstance(value, kind):
                raise ValueError(f"{name} must be {kind.__name__}, got {value!r}")
        if jump_shapes is not KEEP and not (
            jump_shapes is None or isinstance(jump_shapes, ForceShapes)
        ):
            raise ValueError(f"jump_shapes must be a ForceShapes or None, got {jump_shapes!r}")
        if jump_planner is not None:
            if (jump_planner.robot, jump_planner.gait) != (self.robot, self.gait):
                raise ValueError("jump_planner must be built for the loop's robot and gait")
            if jump is not None and jump != jump_planner.params:
                raise ValueError("jump must be the parameters jump_planner was built with")
        changed: list[str] = []
        approach = self.approach_params if approach is None else approach
        params = self.params if params is None else params
        if approach != self.approach_params:
            changed.append("approach")
        if perception is not None and perception != self.perception:
            changed.append("perception")
            tracking = ("track_window", "track_gate_m", "track_switch_count")
            if any(getattr(perception, f) != getattr(self.perception, f) for f in tracking):
                self.estimator = ObstacleEstimator(perception)
            self.perception = perception
        if jump_planner is None and jump is not None and jump != self.jump_params:
            jump_planner = make_jump_planner(self.robot, self.gait, jump)
        if jump_planner is not None and jump_planner is not self.planner:
            changed.append("jump")
            jump_planner.reset()  # cold, as at construction
            self.planner, self.jump_params = jump_planner, jump_planner.params
        if jump_shapes is not KEEP and jump_shapes is not self.jump_shapes:
            changed.append("jump_shapes")
            self.jump_shapes = jump_shapes
        if params != self.params:
            changed.append("params")
            if params.touchdown_bias != self.params.touchdown_bias:
                self.touchdown_bias = np.array(params.touchdown_bias, dtype=float)
                self._bias_pending.clear()
            if params.nominal_speed_mps != self.params.nominal_speed_mps and self.mode in (
                Mode.RUNNING,
                Mode.RECOVERING,
            ):
                self.sim.set_speed(params.nominal_speed_mps)
        self.approach_params, self.params = approach, params
        self._fallback_approach = _fallback_approach(approach, params)
        return tuple(changed)

    @property
    def armed_jump(self) -> JumpRecord | None:
        """The jump planned for the next stride, if one is armed (for drawing it early)."""
        return self._armed_jump

    # ------------------------------------------------------------------ loop
    def step(self) -> None:
        """One control period: scan when due, decide at a new stride, step the simulator."""
        sim = self.sim
        if sim.time_s + 1e-12 >= self._next_scan_s:
            self._scan()
            self._next_scan_s += self.params.scan_period_s
            if self._pending is not None and self._estimate() is not None:
                self._decide_mid_stride()
        sim.step()
        record = sim.controller.current
        if record is not None and record is not self._current_record:
            self._current_record = record  # a front touchdown started a new stride
            self._on_touchdown()
        elif record is not None and record is self._refine_stride and record.hind_liftoff_s:
            self._refine_stride = None  # aerial II has begun: the rest is ballistic
            self._refine_jump()

    def _event(self, text: str) -> None:
        self.events.append((self.sim.time_s, text))

    def _scan(self) -> None:
        scan = self.sim.scan()
        self.last_scan = scan
        if self.mode in (Mode.JUMPING, Mode.STOPPED):
            # Over the obstacle: the scans would see the box being passed. From the
            # landing on it is behind the fan (+45° to −90°), and the next one may be
            # only 4 m on: the landing stride's scans count.
            return
        try:
            detection = detect_obstacle(
                scan.ranges_m, scan.angles_rad, scan.pitch_rad, self.perception
            )
        except ValueError:  # e.g. the body pitched past ±90° while falling: no usable scan
            detection = None
        self.last_detection = detection
        self.estimator.update(detection, self.sim.state().x_m)

    # ------------------------------------------------------------------ decisions
    def _estimate(self) -> ObstacleEstimate | None:
        est = self.estimator.estimate
        if est is None or est.count < self.params.min_detections:
            return None
        return est

    def _on_touchdown(self) -> None:
        """Decide at the front touchdown that starts a stride."""
        self._pending = None
        self._refine_stride = None
        sim = self.sim
        record = sim.controller.current
        state = sim.state()
        entry = StrideLog(
            index=record.index,
            time_s=sim.time_s,
            mode=str(self.mode),
            speed_mps=state.vx_mps,
            x_m=state.x_m,
        )
        self.log.append(entry)
        command = sim.controller.speed_command if record is None else record.speed_command_mps
        travel = self._predict_travel(state, command)
        if (
            len(self.log) >= 3  # the first strides settle from the start
            and self.log[-2].mode == Mode.RUNNING
            and self.mode == Mode.RUNNING
        ):
            self._learn_touchdown_bias(state)

        if self._armed_jump is not None:  # this touchdown starts the jump stride
            self.mode = Mode.JUMPING
            entry.mode = str(self.mode)
            self.estimator.reset()  # this obstacle is being passed; the next starts afresh
            self._arm_landing(entry)
            return
        if self.mode == Mode.JUMPING:  # the landing touchdown: the landing stride starts
            self._landing_index = entry.index
            self.mode = Mode.LANDING
            entry.mode = str(self.mode)
            entry.note = "landed; landing stance profiles applied"
            return
        if self.mode in (Mode.LANDING, Mode.RECOVERING, Mode.RUNNING):
            self._ramp_to_nominal(entry, state)
        if self.mode == Mode.LANDING:
            self.mode = Mode.RECOVERING
            entry.mode = str(self.mode)
            self._recover_left = self.params.recover_strides
            entry.note = "recovering towards the nominal speed"
            # The next obstacle may already be tracked (seen during the landing stride).
        elif self.mode == Mode.RECOVERING:
            self._recover_left -= 1
            if self._recover_left <= 0:
                self.mode = Mode.RUNNING
                entry.note = "recovered"
            # An obstacle already in view is planned now (a course of obstacles 4 m apart
            # leaves no stride to spare).
        if self.mode == Mode.STOPPED:
            return
        period = self.approach_params.step_period_s
        self._decide(entry, state, travel, period * self.params.plan_budget_fraction)

    def _decide_mid_stride(self) -> None:
        """Take the decision a touchdown could not: the track was confirmed since.

        The plan is for the next stride, as at a touchdown, and from the same
        touchdown state; only its wall-time budget is what is left of the stride.
        """
        entry, state, travel, t_touchdown = self._pending
        self._pending = None
        period = self.approach_params.step_period_s
        left_s = period - (self.sim.time_s - t_touchdown)
        if left_s < self.params.min_mid_stride_budget_s:
            return  # too late in the stride: the next touchdown decides
        entry.decision_delay_s = self.sim.time_s - t_touchdown
        self._event(f"track confirmed {entry.decision_delay_s * 1e3:.0f} ms into the stride")
        self._decide(entry, state, travel, left_s * self.params.plan_budget_fraction)

    def _decide(
        self,
        entry: StrideLog,
        state: BodyState,
        travel: tuple[float, float],
        deadline: float,
    ) -> None:
        """The stride's decision: approach MPC, jump plans or stop (Sec. VI-B).

        Args:
            entry: The stride's log entry, filled in here.
            state: The measured state at the stride's front touchdown.
            travel: Predicted speed at the next touchdown and the distance run until then.
            deadline: Wall-time budget of the jump plan, s.
        """
        est = self._estimate()
        if est is None:
            if self.params.decide_mid_stride and self.mode != Mode.STOPPED:
                self._pending = (entry, state, travel, self.sim.time_s)
            return
        entry.detected_height_m = est.height_m
        entry.height_spread_m = est.height_spread_m
        entry.detections = est.count

        # Predict the next stride's start (eq. 2 with the speed already commanded).
        v_next, travel_m = travel
        # From the CoM now: the estimate's distance_m is from the CoM at the last scan, up
        # to a scan period (~6 cm at 2.6 m/s) ago; that lag put every jump stride too close.
        d_now = est.face_x_m - state.x_m
        entry.detected_distance_m = d_now
        d_next = d_now - travel_m
        entry.predicted_travel_m = travel_m
        watch = self.clock.start()
        lo, hi = self.approach_params.goal_distance_m
        jump_lo = self.params.min_jump_distance_m
        if lo <= d_next <= hi:
            self._plan_final_jump(entry, est, d_next, v_next, watch, deadline, "final")
            return
        if d_next < jump_lo:
            self._stop(entry, f"obstacle seen too late: {d_next:.2f} m left at the next stride")
            return
        if d_next < lo:  # inside the goal box's near edge: jump now or never
            self._plan_final_jump(entry, est, d_next, v_next, watch, deadline, "emergency")
            return

        plan = plan_approach(d_next, max(v_next, 1e-3), self.approach_params)
        self._charge_approach(watch, plan)
        if not plan.feasible and self._fallback_approach is not None:
            # The robot drifted off the plan (it tracks a speed step to ~90 % in one
            # stride) and the goal box is out of reach: aim for the wider box where the
            # jump is still feasible at some heights instead of giving up.
            wide = plan_approach(d_next, max(v_next, 1e-3), self._fallback_approach)
            self._charge_approach(watch, wide)
            if wide.feasible:
                entry.approach_reason = f"goal box out of reach ({plan.reason}); wide box"
                plan = wide
        entry.approach_solve_s = watch.elapsed_s
        entry.approach_wall_s = watch.measured_s
        if plan.feasible:
            self._approaching()
            entry.n_star = plan.n_steps + 1
            entry.speed_change_mps = float(plan.speed_changes_mps[0])
            cmd = float(plan.speeds_mps[0] + plan.speed_changes_mps[0])
            entry.speed_command_mps = cmd
            self.sim.set_speed(cmd)
            if plan.n_steps == 1:
                # Paper's N* = 2: precautionary plan for the stride after next.
                state_j = self._jump_start_state(cmd)
                self._precaution = self._solve_jump(
                    entry,
                    est,
                    state_j,
                    float(plan.distances_m[1]),
                    est.height_m,
                    "precautionary",
                    watch,
                )
                elapsed = watch.elapsed_s
                budget = deadline + self.approach_params.step_period_s * (
                    self.params.plan_budget_fraction
                )
                if self._precaution is not None and elapsed > budget:
                    # Applied two strides later at the earliest: two strides of budget.
                    entry.note = f"precautionary plan late ({elapsed * 1e3:.0f} ms)"
                    self._precaution = None
            return
        entry.approach_reason = plan.reason
        if d_next <= self.params.max_jump_distance_m:
            # Too close for any approach into the goal box (the next stride would start
            # inside its near edge), yet maybe within the jump's reach beyond its far edge
            # (which grows with speed): jump now, or stop before the obstacle.
            self._plan_final_jump(entry, est, d_next, v_next, watch, deadline, "stretch")
        # Otherwise farther than any horizon reaches: keep running; it comes into range.

    def _charge_approach(self, watch: Stopwatch, plan: ApproachPlan) -> None:
        """Charge an approach MPC call to the decision's stopwatch: a call and its QPs."""
        watch.charge("approach_call")
        watch.charge("approach_qp", len(plan.costs_by_horizon))

    def _approaching(self) -> None:
        """Enter APPROACHING: a plan for the tracked obstacle now drives the strides.

        Only a feasible plan does: while the obstacle is out of the horizons' reach
        the robot keeps running or recovering as it was (with the bound's own speed
        weight). Switching on sight changed the recovery strides after a landing, and
        on a course with boxes 4 m apart that moved the next touchdowns off the
        only stride from which the second box could be jumped.
        """
        if self.mode != Mode.APPROACHING:
            self._event(f"approaching (was {self.mode})")
        self.mode = Mode.APPROACHING
        # Speed steps made without giving up the vertical push (see approach_speed_weight).
        self.sim.controller.speed_weight = self.params.approach_speed_weight

    def _ramp_to_nominal(self, entry: StrideLog, state: BodyState) -> None:
        """Command the nominal speed, at most ``recovery_speed_step_mps`` from the speed now.

        The landing stance brakes hard (it cancels the landing's angular momentum);
        asking the bound for the whole 1–1.5 m/s back in one stride took large
        horizontal forces that tipped the robot after some landings.
        """
        nominal, step = self.params.nominal_speed_mps, self.params.recovery_speed_step_mps
        if abs(self.sim.controller.speed_command - nominal) < 1e-9 and self.mode == Mode.RUNNING:
            return
        cmd = float(np.clip(nominal, state.vx_mps - step, state.vx_mps + step))
        cmd = max(cmd, 0.1)
        self.sim.set_speed(cmd)
        entry.speed_command_mps = cmd

    def _learn_touchdown_bias(self, state: BodyState) -> None:
        """Update the touchdown-state bias after a normal running stride.

        An exponential mean over ``bias_window_strides`` strides, started from the
        measured prior ``AutonomyParams.touchdown_bias`` (an episode seldom runs
        more than two or three steady strides before it sees the obstacle).
        """
        if not self.params.bias_window_strides:
            return
        # Deferred to the next read, in the same order with the same inputs: the same bits.
        self._bias_pending.append((state, self.robot, self.gait, self.params.bias_window_strides))

    def _fold_touchdown_bias(self) -> None:
        """Fold the strides learned since the last read into ``touchdown_bias``."""
        for state, robot, gait, window in self._bias_pending:
            orbit = orbit_touchdown_state(max(state.vx_mps, 0.5), robot, gait)
            dev = np.array(
                [
                    state.z_m - orbit.z_m,
                    state.pitch_rad - orbit.pitch_rad,
                    state.vz_mps - orbit.vz_mps,
                    state.pitch_rate_radps - orbit.pitch_rate_radps,
                ]
            )
            if np.all(np.isfinite(dev)):
                self.touchdown_bias += (dev - self.touchdown_bias) / window
        self._bias_pending.clear()

    def _jump_start_state(self, speed_mps: float) -> BodyState:
        """Predicted touchdown state of the jump stride: the orbit at that speed plus the bias."""
        s = orbit_touchdown_state(max(speed_mps, 0.5), self.robot, self.gait)
        self._fold_touchdown_bias()
        b = self.touchdown_bias
        return replace(
            s,
            z_m=s.z_m + b[0],
            pitch_rad=s.pitch_rad + b[1],
            vz_mps=s.vz_mps + b[2],
            pitch_rate_radps=s.pitch_rate_radps + b[3],
        )

    def _predict_travel(self, state: BodyState, command: float) -> tuple[float, float]:
        """Speed at the next touchdown and distance run until then (eq. 2).

        The travel is T*·(v + κ (v_next − v)) as in the approach MPC (κ of
        ``ApproachParams.speed_change_travel``), with v_next the command as far as one
        stride's change |Δv| ≤ βv lets the robot get there from its measured speed
        (after a landing the command is far from the speed).
        """
        p = self.approach_params
        v_now = max(state.vx_mps, 0.1)
        v_next = float(np.clip(command, (1.0 - p.beta) * v_now, (1.0 + p.beta) * v_now))
        dv = v_next - state.vx_mps
        return v_next, p.step_period_s * (state.vx_mps + p.speed_change_travel * dv)

    def _solve_jump(
        self,
        entry: StrideLog,
        est: ObstacleEstimate,
        state: BodyState,
        distance: float,
        height: float,
        kind: str,
        watch: Stopwatch,
    ) -> tuple[JumpSolution, float] | None:
        obstacle = Obstacle(distance_m=max(distance, 0.0), height_m=max(height, 1e-3))
        sol = self.planner.solve(state, obstacle, shapes=self.jump_shapes, clock=self.clock)
        watch.charge_s(sol.compute_time_s)
        entry.jump_kind = kind
        entry.jump_success = sol.success
        entry.jump_status = sol.status
        entry.jump_reason = sol.reason
        entry.jump_solve_s = sol.compute_time_s
        entry.jump_wall_s = sol.solve_time_s
        entry.jump_distance_m = distance
        return (sol, est.face_x_m) if sol.success else None

    def _plan_final_jump(
        self,
        entry: StrideLog,
        est: ObstacleEstimate,
        d_next: float,
        v_next: float,
        watch: Stopwatch,
        deadline: float,
        kind: str,
    ) -> None:
        self._approaching()
        state_j = self._jump_start_state(v_next)
        found = self._solve_jump(entry, est, state_j, d_next, est.height_m, kind, watch)
        elapsed = watch.elapsed_s
        if found is not None and elapsed > deadline:
            entry.note = f"jump plan late ({elapsed * 1e3:.0f} ms > {deadline * 1e3:.0f} ms)"
            found = None
        if found is None and self._precaution is not None:
            found = self._precaution
            entry.note = (entry.note + "; " if entry.note else "") + "using the precautionary plan"
        if found is None:
            why = entry.jump_reason or entry.note
            # The planner's reason already says "no feasible jump over …": don't say it twice.
            self._stop(
                entry, why if why.startswith("no feasible jump") else f"no feasible jump: {why}"
            )
            return
        sol, face_x = found
        self._arm_jump(entry.index + 1, sol, face_x)
        current = self.sim.controller.current
        mode = self.params.refine_in_flight
        after = None if self._landing_index is None else entry.index - self._landing_index
        if mode == RefineMode.ALWAYS or (
            mode == RefineMode.AFTER_LANDING
            and after is not None
            and after <= self.params.refine_strides_after_landing
        ):
            if current is not None and not current.hind_liftoff_s:
                self._refine_stride = current
        self._precaution = None
        entry.n_star = 1
        entry.note = (entry.note + "; " if entry.note else "") + "jump armed for the next stride"
        self._event(f"jump armed ({kind}) for stride {entry.index + 1}")

    def _arm_jump(self, stride_index: int, sol: JumpSolution, face_x: float) -> None:
        """Hand a jump plan to the controller as the override of the next stride."""
        traj = sol.trajectory
        apex = float(np.max(traj.state(np.linspace(0, float(traj.duration_s), 400))[:, 1]))
        self._armed_jump = JumpRecord(stride_index, sol, face_x, apex)
        # The model's hind foot is on the ground at t2 wherever the shoulder is: reach
        # that deep (plus a margin, an early foot waits for t2), not the curve's 0.40 m.
        t2 = float(traj.phase_times[1])
        hind_shoulder_z = float(traj.shoulders(np.array([t2]))[0, 3])
        self.sim.override_next_stride(
            StrideOverride.from_scalings(
                sol.scalings,
                sol.flight_time_s,
                shapes=self.jump_shapes,
                swing_front=sol.swing_front,
                swing_hind=sol.swing_hind,
                hind_reach_m=hind_shoulder_z + self.params.hind_reach_margin_m,
            )
        )

    def _refine_jump(self) -> None:
        """Re-plan the armed jump at the hind lift-off, from the ballistic touchdown state.

        The touchdown plan predicted the jump stride's start from the model's orbit; from
        here the flight is ballistic, so the start is known to about a centimetre (see
        ``AutonomyParams.refine_in_flight``). The new plan replaces the armed one only if
        it is solved within the flight time left (the simulation waits for the solver, so
        its compute time on the loop's clock is compared with it); otherwise the
        touchdown plan flies.
        """
        jump, p, sim = self._armed_jump, self.params, self.sim
        swing_end = sim.controller.swing_end_s("front")
        if jump is None or swing_end is None or not self.log:
            return
        entry = self.log[-1]
        watch = self.clock.start()
        state, t_left = predict_front_touchdown(
            sim.state(),
            swing_end - sim.time_s,
            self.robot,
            p.touchdown_shoulder_height_m,
            p.swing_end_lead_s,
            p.flight_bias,
        )
        est = self._estimate()  # the scans since the touchdown refine the face and height
        face_x = jump.face_x_m if est is None else est.face_x_m
        height = jump.solution.obstacle.height_m if est is None else est.height_m
        distance = face_x - state.x_m
        entry.refined_distance_m = distance
        entry.refine_shift_m = distance - jump.solution.obstacle.distance_m
        entry.refine_pitch_shift_rad = state.pitch_rad - jump.solution.state.pitch_rad
        # Land in the bound's pitch and rate (the touchdown plan's start, predicted on the
        # orbit), not in this off-orbit start's.
        bound = jump.solution.state
        budget = t_left * p.plan_budget_fraction
        entry.refine_budget_s = budget
        # No start begins unless it can end in time.
        clock = self.clock
        reserve = clock.capped_start_s(p.refine_max_iterations)
        starts_until = max(budget - watch.elapsed_s - reserve, 0.0)
        try:
            sol = self.planner.refine(
                state,
                Obstacle(max(distance, 0.0), max(height, 1e-3)),
                shapes=self.jump_shapes,
                landing_target=(bound.pitch_rad, bound.pitch_rate_radps),
                max_iterations=p.refine_max_iterations,
                time_budget_s=starts_until,
                clock=clock,
            )
        except ValueError as err:  # e.g. a state the planner rejects: keep the touchdown plan
            entry.refine_status = f"failed: {err}"
            return
        watch.charge_s(sol.compute_time_s)
        elapsed = watch.elapsed_s
        entry.refine_solve_s = elapsed
        entry.refine_wall_s = watch.measured_s
        if not sol.success:
            entry.refine_status = "failed"
            self._event(f"in-flight re-plan failed ({sol.reason}); the touchdown plan flies")
        elif elapsed > budget:
            entry.refine_status = "late"
            self._event(f"in-flight re-plan late ({elapsed * 1e3:.0f} ms): touchdown plan kept")
        else:
            entry.refine_status = "applied"
            self._arm_jump(jump.stride_index, sol, face_x)
            self._event(f"re-planned in flight: {distance:.3f} m ({entry.refine_shift_m:+.2f})")

    def _arm_landing(self, entry: StrideLog) -> None:
        """The jump stride has begun: prepare the landing stride that follows it."""
        jump = self._armed_jump
        if jump is not None:
            jump.stride_index = entry.index
            planned = jump.solution.obstacle.distance_m
            entry.start_distance_error_m = jump.face_x_m - entry.x_m - planned
            entry.start_speed_error_mps = entry.speed_mps - jump.solution.state.vx_mps
            self.jumps.append(jump)
            landing_speed = self._landing_speed(jump.solution.state.vx_mps)
            override = landing_override(
                jump.solution,
                self.robot,
                self.gait,
                landing_speed,
                self.params.landing_front_share,
            )
            self.sim.override_next_stride(override)
            entry.note = (
                f"jump stride; landing armed (α_z^f = {override.alpha_z_front:.0f} N, "
                f"α_z^h = {override.alpha_z_hind:.0f} N, α_x by feedback)"
            )
        self._armed_jump = None
        start = self.sim.state().vx_mps if jump is None else jump.solution.state.vx_mps
        self.sim.set_speed(self._landing_speed(start))  # from the landing stride on
        self.sim.controller.speed_weight = None  # landing and recovery: the bound's own

    def _landing_speed(self, jump_speed_mps: float) -> float:
        """The landing stride's speed: the nominal one, at most a little above the jump's."""
        return min(
            self.params.nominal_speed_mps, jump_speed_mps + self.params.landing_speed_rise_mps
        )

    def _stop(self, entry: StrideLog, reason: str) -> None:
        self.mode = Mode.STOPPED
        self.sim.controller.speed_weight = None
        self.stop_reason = reason
        entry.note = reason
        self._event(f"stopped: {reason}")
