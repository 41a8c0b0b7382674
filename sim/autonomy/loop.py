"""The autonomy loop on one simulator: scans, one decision per stride, the modes."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from planner.approach import ApproachPlan
from planner.clock import MODELLED, ComputeClock, Stopwatch
from planner.jump import JumpPlanner, JumpSolution
from planner.model import BodyState, ForceShapes
from planner.params import ApproachParams, GaitParams, JumpParams, PerceptionParams, RobotParams
from planner.perception import ObstacleEstimate, ObstacleEstimator, detect_obstacle
from planner.pipeline import (
    ApproachChoice,
    JumpKind,
    build_jump_planner,
    fallback_params,
    jump_kind,
    jump_start_state,
    jump_stride,
    plan_approach_with_fallback,
)
from planner.tuned import ROBOT_JUMP, robot_approach
from sim.autonomy.in_flight import InFlightDecisions
from sim.autonomy.jumps import JumpStages
from sim.autonomy.params import AutonomyParams
from sim.autonomy.records import JumpRecord, StrideLog
from sim.autonomy.transitions import Event, Mode, next_mode
from sim.simulator import Simulator, orbit_touchdown_state

DEFAULT_PARAMS = AutonomyParams()  # frozen: safe to share as the default


class _Keep:
    """Type of :data:`KEEP`."""

    def __repr__(self) -> str:
        return "KEEP"


KEEP = _Keep()  # Autonomy.update_params: leave this group as it is (None is a value there)


def _fallback_approach(approach: ApproachParams, params: AutonomyParams) -> ApproachParams | None:
    """The approach parameters with the loop's wider fallback box, or None without one."""
    return fallback_params(
        approach, params.fallback_goal_distance_m, params.fallback_goal_speed_mps
    )


class Autonomy(JumpStages, InFlightDecisions):
    """The high-level loop on one simulator.

    Its jump stages (planning, arming, the in-flight re-plan, the landing) are
    :class:`~sim.autonomy.jumps.JumpStages`, in their own module.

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
        params: AutonomyParams = DEFAULT_PARAMS,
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
        self.planner = jump_planner or build_jump_planner(robot, gait, jump)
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
        self._redecide: StrideLog | None = None  # the stride to decide again in flight
        self._landing_index: int | None = None  # the last landing stride
        self._recover_left = 0
        # A touchdown that found no confirmed track: (entry, state, travel, time, from the
        # landing), decided when the track is confirmed later in the same stride.
        self._pending: tuple[StrideLog, BodyState, tuple[float, float], float, bool] | None = None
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
        self._check_update(approach, perception, jump, jump_planner, jump_shapes, params)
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
            jump_planner = build_jump_planner(self.robot, self.gait, jump)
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

    def _check_update(
        self,
        approach: ApproachParams | None,
        perception: PerceptionParams | None,
        jump: JumpParams | None,
        jump_planner: JumpPlanner | None,
        jump_shapes: ForceShapes | _Keep | None,
        params: AutonomyParams | None,
    ) -> None:
        """Raise ValueError if :meth:`update_params` is given a group it cannot take."""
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
        elif record is not None and self._redecide is not None and record.hind_liftoff_s:
            self._redecide_in_flight()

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
    def _approach_for(self, est: ObstacleEstimate) -> tuple[ApproachParams, ApproachParams | None]:
        """The approach's goal box (and fallback) for the obstacle's depth.

        A deep box is jumped from nearer: the flight must carry the hind leg past the far
        face, and from the board's goal box it cannot (``AutonomyParams.deep_goal_distance_m``).
        A box is deep when beams hit its top that far from the face (the lower bound: the
        upper one is still loose for a board at the decision, and moved boards too).
        """
        p = self.params
        deep = p.deep_depth_m is not None and est.depth_seen_m >= p.deep_depth_m
        if p.deep_goal_distance_m is None or not deep:
            return self.approach_params, self._fallback_approach
        speed = p.deep_goal_speed_mps or self.approach_params.goal_speed_mps
        deep = replace(
            self.approach_params, goal_distance_m=p.deep_goal_distance_m, goal_speed_mps=speed
        )
        return deep, None

    def _estimate(self) -> ObstacleEstimate | None:
        est = self.estimator.estimate
        if est is None or est.count < self.params.min_detections:
            return None
        return est

    def _on_touchdown(self) -> None:
        """Decide at the front touchdown that starts a stride."""
        self._pending = None
        self._refine_stride = None
        self._redecide = None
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
            self.mode = next_mode(self.mode, Event.JUMP_STRIDE)
            entry.mode = str(self.mode)
            self.estimator.reset()  # this obstacle is being passed; the next starts afresh
            self._arm_landing(entry)
            return
        before = self.mode
        if before == Mode.JUMPING:  # the landing touchdown: the landing stride starts
            self._landing_index = entry.index
            self.mode = next_mode(before, Event.TOUCHDOWN)
            entry.mode = str(self.mode)
            entry.note = "landed; landing stance profiles applied"
            if self.params.plan_from_landing:
                # The next box may be 3 m on: its approach starts at this stride, not at the
                # first recovery stride, which found it out of every horizon's reach.
                self._decide_stride(entry, state, travel)
            return
        if before in (Mode.LANDING, Mode.RECOVERING, Mode.RUNNING):
            self._ramp_to_nominal(entry, state)
        if before == Mode.RECOVERING:
            self._recover_left -= 1
        self.mode = next_mode(before, Event.TOUCHDOWN, recovered=self._recover_left <= 0)
        if before == Mode.LANDING:
            entry.mode = str(self.mode)
            self._recover_left = self.params.recover_strides
            entry.note = "recovering towards the nominal speed"
            # The next obstacle may already be tracked (seen during the landing stride).
        elif before == Mode.RECOVERING and self.mode == Mode.RUNNING:
            entry.note = "recovered"
            self.sim.controller.set_speed_weight(None)
            # An obstacle already in view is planned now (a course of obstacles 4 m apart
            # leaves no stride to spare).
        if self.mode == Mode.STOPPED:
            return
        self._decide_stride(entry, state, travel)

    def _decide_stride(
        self, entry: StrideLog, state: BodyState, travel: tuple[float, float]
    ) -> None:
        """The touchdown's decision; in the strides just after a landing, again in flight.

        Their touchdown predictions miss by up to half a metre (the landing stance and the
        long flight after it are off the bound's orbit), so there the touchdown takes only
        an approach and the stride is decided again at its hind lift-off, from the
        ballistic prediction of the next touchdown (:mod:`sim.autonomy.in_flight`).
        """
        after = None if self._landing_index is None else entry.index - self._landing_index
        ballistic = after is not None and after < self.params.ballistic_strides_after_landing
        if ballistic:
            self._redecide = entry
        period = self.approach_params.step_period_s
        budget = period * self.params.plan_budget_fraction
        self._decide(entry, state, travel, budget, approach_only=ballistic)

    def _decide_mid_stride(self) -> None:
        """Take the decision a touchdown could not: the track was confirmed since.

        The plan is for the next stride, as at a touchdown, and from the same
        touchdown state; only its wall-time budget is what is left of the stride.
        """
        entry, state, travel, t_touchdown, approach_only = self._pending
        self._pending = None
        period = self.approach_params.step_period_s
        left_s = period - (self.sim.time_s - t_touchdown)
        if left_s < self.params.min_mid_stride_budget_s:
            return  # too late in the stride: the next touchdown decides
        entry.decision_delay_s = self.sim.time_s - t_touchdown
        self._event(f"track confirmed {entry.decision_delay_s * 1e3:.0f} ms into the stride")
        budget = left_s * self.params.plan_budget_fraction
        self._decide(entry, state, travel, budget, approach_only=approach_only)

    def _decide(
        self,
        entry: StrideLog,
        state: BodyState,
        travel: tuple[float, float],
        deadline: float,
        approach_only: bool = False,
    ) -> None:
        """The stride's decision: approach MPC, jump plans or stop (Sec. VI-B).

        Args:
            entry: The stride's log entry, filled in here.
            state: The measured state at the stride's front touchdown.
            travel: Predicted speed at the next touchdown and the distance run until then.
            deadline: Wall-time budget of the jump plan, s.
            approach_only: Take only a feasible approach (a stride re-decided at its hind
                lift-off, ``AutonomyParams.ballistic_strides_after_landing``, whose
                touchdown prediction is off by up to half a metre): a jump, a stop or no
                reach is left to the re-decision.
        """
        est = self._estimate()
        if est is None:
            if self.params.decide_mid_stride and self.mode != Mode.STOPPED:
                self._pending = (entry, state, travel, self.sim.time_s, approach_only)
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
        approach, fallback = self._approach_for(est)
        kind = jump_kind(d_next, approach.goal_distance_m, self.params.min_jump_distance_m)
        if approach_only and kind != JumpKind.APPROACH:
            return  # jumps and stops wait for the ballistic prediction
        if kind in (JumpKind.FINAL, JumpKind.EMERGENCY):  # emergency: jump now or never
            self._plan_final_jump(entry, est, d_next, v_next, watch, deadline, kind)
            return
        if kind == JumpKind.TOO_CLOSE:
            self._stop(entry, f"obstacle seen too late: {d_next:.2f} m left at the next stride")
            return

        d_plan = d_next - self._long_stride_extra_m(entry, v_next)
        choice = plan_approach_with_fallback(d_plan, v_next, approach, fallback)
        plan = choice.plan
        if self._take_approach(entry, est, choice, d_plan, v_next, watch, deadline):
            return
        entry.approach_reason = plan.reason
        if approach_only:
            return
        if d_next <= self.params.max_jump_distance_m:
            # Too close for any approach into the goal box (the next stride would start
            # inside its near edge), yet maybe within the jump's reach beyond its far edge
            # (which grows with speed): jump now, or stop before the obstacle.
            self._plan_final_jump(entry, est, d_next, v_next, watch, deadline, JumpKind.STRETCH)
        # Otherwise farther than any horizon reaches: keep running; it comes into range.

    def _long_stride_extra_m(self, entry: StrideLog, v_next: float) -> float:
        """How much farther than the approach's model the next stride runs, if it is long.

        The stride after the landing stride lasts ``post_landing_stride_period_s``, not
        T*: its flight is long. The approach plans from the landing stride as if the next
        stride were a normal one starting this much nearer (κ = 0: a stride covers T*·v).
        """
        period = self.params.post_landing_stride_period_s
        if period is None or entry.index != self._landing_index:
            return 0.0
        return (period - self.approach_params.step_period_s) * max(v_next, 0.0)

    def _take_approach(
        self,
        entry: StrideLog,
        est: ObstacleEstimate,
        choice: ApproachChoice,
        d_next: float,
        v_next: float,
        watch: Stopwatch,
        deadline: float,
    ) -> bool:
        """Charge an approach decision and, if it is feasible, command its first speed.

        With N* = 2 (the paper's convention) the jump of the stride after next is planned
        now as the precautionary plan. Returns whether the plan was feasible (and taken).
        """
        for tried in choice.tried:
            self._charge_approach(watch, tried)
        plan = choice.plan
        if choice.used_fallback:
            entry.approach_reason = f"goal box out of reach ({choice.tried[0].reason}); wide box"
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
                d_jump, v_jump = jump_stride(plan, d_next, v_next)  # v_jump is cmd
                state_j = self._jump_start_state(v_jump)
                self._precaution = self._solve_jump(
                    entry, est, state_j, d_jump, est.height_m, JumpKind.PRECAUTIONARY, watch
                )
                elapsed = watch.elapsed_s
                budget = deadline + self.approach_params.step_period_s * (
                    self.params.plan_budget_fraction
                )
                if self._precaution is not None and elapsed > budget:
                    # Applied two strides later at the earliest: two strides of budget.
                    entry.note = f"precautionary plan late ({elapsed * 1e3:.0f} ms)"
                    self._precaution = None
            return True
        return False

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
        self.mode = next_mode(self.mode, Event.PLANNED)
        # Speed steps made without giving up the vertical push (see approach_speed_weight).
        self.sim.controller.set_speed_weight(self.params.approach_speed_weight)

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

    def _orbit(self, speed_mps: float) -> BodyState:
        """The periodic orbit's touchdown state at a speed (cached by the simulator)."""
        return orbit_touchdown_state(speed_mps, self.robot, self.gait)

    def _jump_start_state(self, speed_mps: float) -> BodyState:
        """Predicted touchdown state of the jump stride: the orbit at that speed plus the bias."""
        self._fold_touchdown_bias()
        return jump_start_state(speed_mps, self.touchdown_bias, self._orbit)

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
