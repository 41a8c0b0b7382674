"""What the autonomy loop records: a StrideLog per stride, a JumpRecord per jump."""

from __future__ import annotations

from dataclasses import dataclass

from planner.jump import JumpSolution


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
        jump_depth_m: Obstacle depth the jump was planned for: the paper's 5 cm board, or on
            a box the lidar saw deep its upper depth bound plus a margin.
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
        redecided_distance_m: In a stride decided again at its hind lift-off (after a
            landing): the next stride's CoM-to-face distance from the ballistic prediction.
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
    jump_depth_m: float | None = None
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
    redecided_distance_m: float | None = None
    note: str = ""


@dataclass
class JumpRecord:
    """A jump that was executed.

    Attributes:
        stride_index: Index of the jump stride.
        solution: The NLP solution that drove it.
        face_x_m: World x of the near face as estimated when planned.
        predicted_apex_m: Highest CoM height of the planned trajectory.
        obstacle_index: Which obstacle of the course it was for (by face position).
        provisional: Planned at the touchdown for a deep box's lower depth bound (plus
            ``AutonomyParams.provisional_depth_margin_m``): it flies only once re-planned.
    """

    stride_index: int
    solution: JumpSolution
    face_x_m: float
    predicted_apex_m: float
    obstacle_index: int | None = None
    provisional: bool = False
