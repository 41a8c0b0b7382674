"""The autonomy loop's jump stages: plan, arm, re-plan in flight, land, or stop."""

from __future__ import annotations

import numpy as np

from planner.clock import Stopwatch
from planner.jump import JumpSolution
from planner.model import BodyState
from planner.perception import ObstacleEstimate
from planner.pipeline import jump_obstacle, solve_jump
from sim.autonomy.flight import landing_override, predict_front_touchdown
from sim.autonomy.params import RefineMode
from sim.autonomy.records import JumpRecord, StrideLog
from sim.autonomy.transitions import Event, next_mode
from sim.bounding import StrideOverride


class JumpStages:
    """The jump stages of :class:`~sim.autonomy.Autonomy`, which they are part of.

    A mixin only to keep each module under ~600 lines: the methods use the loop's
    state (its simulator, parameters, planner, log and armed jump).
    """

    def _solve_jump(
        self,
        entry: StrideLog,
        est: ObstacleEstimate,
        state: BodyState,
        distance: float,
        height: float,
        kind: str,
        watch: Stopwatch,
        depth: float | None = None,
        time_budget_s: float | None = None,
    ) -> tuple[JumpSolution, float] | None:
        depth = self._plan_depth(est) if depth is None else depth
        obstacle = jump_obstacle(distance, height, depth)
        sol = solve_jump(self.planner, state, obstacle, self.jump_shapes, self.clock, time_budget_s)
        watch.charge_s(sol.compute_time_s)
        log_jump(entry, sol, kind, distance, sol.compute_time_s, sol.solve_time_s)
        return (sol, est.face_x_m) if sol.success else None

    def _plan_depth(self, est: ObstacleEstimate) -> float:
        """The depth the jump plans for: the board, or the lidar's bound on a deep box.

        A box is deep once beams hit its top ``deep_depth_m`` from the face (the lower
        bound); it is then planned for the upper bound plus ``depth_margin_m``, clamped.
        Every other box is planned as the paper's board (``min_plan_depth_m``): at the
        decision the upper bound is still loose for a board (a 42 cm board bounded at
        60 cm had no feasible jump), and a top the lidar cannot see gives none.
        """
        p = self.params
        if (
            p.deep_depth_m is None
            or est.depth_seen_m < p.deep_depth_m
            or not np.isfinite(est.depth_bound_m)
        ):
            return p.min_plan_depth_m
        bound = est.depth_bound_m + p.depth_margin_m
        return min(max(bound, p.min_plan_depth_m), p.max_plan_depth_m)

    def _provisional_depth(self, est: ObstacleEstimate, planned_m: float) -> float | None:
        """A shallower depth to plan a deep box for at the touchdown, or None.

        At the touchdown (~1.6 m from the face) the upper bound is still 7–27 cm long, and
        a jump for it is often infeasible where one for the true depth is not. The lower
        bound plus ``provisional_depth_margin_m`` is planned instead, and the in-flight
        re-plan (for the bound then, within 3–6 cm of the depth) replaces it; if that
        fails, it flies only if it is at least as deep as the bound then, else the loop
        stops. Only where the stride's hind lift-off, and so the re-plan, is still to come.
        """
        p = self.params
        current = self.sim.controller.current
        if (
            p.provisional_depth_margin_m is None
            or planned_m <= p.min_plan_depth_m
            or current is None
            or current.hind_liftoff_s
        ):
            return None
        depth = max(est.depth_seen_m + p.provisional_depth_margin_m, p.min_plan_depth_m)
        return depth if depth < planned_m - 1e-9 else None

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
        provisional = self._provisional_depth(est, self._plan_depth(est))
        found = self._solve_jump(
            entry, est, state_j, d_next, est.height_m, kind, watch, depth=provisional
        )
        elapsed = watch.elapsed_s
        if found is not None and provisional is not None and elapsed < deadline:
            # Armed now; the plan for the lidar's bound replaces it if it is found in time
            # (then nothing waits for the re-plan). A late or infeasible one is dropped.
            firm = self._solve_jump(
                entry, est, state_j, d_next, est.height_m, kind, watch,
                time_budget_s=deadline - elapsed,
            )  # fmt: skip
            if firm is not None and watch.elapsed_s <= deadline:
                found, provisional, elapsed = firm, None, watch.elapsed_s
            else:
                sol = found[0]
                log_jump(entry, sol, kind, d_next, sol.compute_time_s, sol.solve_time_s)
        if found is not None and elapsed > deadline:
            entry.note = f"jump plan late ({elapsed * 1e3:.0f} ms > {deadline * 1e3:.0f} ms)"
            found = None
        off = None if self._precaution is None else self._precaution[0].obstacle.distance_m - d_next
        dv = None if self._precaution is None else self._precaution[0].state.vx_mps - v_next
        p = self.params
        near = off is not None and abs(off) <= p.stale_plan_tolerance_m
        if found is None and near and abs(dv) <= p.stale_plan_speed_tolerance_mps:
            found = self._precaution
            entry.note = (entry.note + "; " if entry.note else "") + "using the precautionary plan"
        elif found is None and off is not None:
            # Planned a stride ago for a start this far off: it would fly into the box.
            entry.note = (entry.note + "; " if entry.note else "") + (
                f"the precautionary plan is {off:+.2f} m, {dv:+.2f} m/s off this start: not used"
            )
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
        if found is not self._precaution and provisional is not None:
            self._armed_jump.provisional = True
            entry.note = f"planned {sol.obstacle.depth_m * 100:.0f} cm deep until the re-plan"
        if (
            self._armed_jump.provisional
            or mode == RefineMode.ALWAYS
            or (
                mode == RefineMode.AFTER_LANDING
                and after is not None
                and after <= self.params.refine_strides_after_landing
            )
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
        if jump is None or not self.log:
            return
        entry = self.log[-1]
        est = self._estimate()  # the scans since the touchdown refine the face and height
        if jump.provisional and (swing_end is None or est is None):
            self._stop(entry, "no feasible jump: the provisional deep plan could not be re-planned")
            return
        if swing_end is None:
            return
        watch = self.clock.start()
        state, t_left = self._predict_touchdown(swing_end)
        face_x = jump.face_x_m if est is None else est.face_x_m
        depth = jump.solution.obstacle.depth_m if est is None else self._plan_depth(est)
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
                jump_obstacle(distance, height, depth),
                shapes=self.jump_shapes,
                landing_target=(bound.pitch_rad, bound.pitch_rate_radps),
                max_iterations=p.refine_max_iterations,
                time_budget_s=starts_until,
                clock=clock,
            )
        except ValueError as err:  # e.g. a state the planner rejects: keep the touchdown plan
            entry.refine_status = f"failed: {err}"
            if jump.provisional:
                self._stop(entry, f"no feasible jump: the in-flight re-plan failed ({err})")
            return
        watch.charge_s(sol.compute_time_s)
        elapsed = watch.elapsed_s
        entry.refine_solve_s = elapsed
        entry.refine_wall_s = watch.measured_s
        if not sol.success or elapsed > budget:
            entry.refine_status = "failed" if not sol.success else "late"
            why = sol.reason if not sol.success else f"{elapsed * 1e3:.0f} ms"
            dv = state.vx_mps - jump.solution.state.vx_mps
            planned = jump.solution.obstacle.depth_m
            if planned < depth - 1e-9:
                # Made for a shallower box than the lidar now bounds: the hind leg would
                # land on its far part.
                self._stop(
                    entry,
                    f"no feasible jump: the in-flight re-plan {entry.refine_status} ({why}) "
                    f"and the touchdown plan is for a {planned * 100:.0f} cm deep box, the "
                    f"lidar's bound now {depth * 100:.0f} cm",
                )
                return
            if abs(entry.refine_shift_m) > p.stale_plan_tolerance_m or (
                abs(dv) > p.stale_plan_speed_tolerance_mps
            ):
                # The touchdown plan was made for a start this far off: it would fly into
                # the box (after a landing the touchdown prediction misses by up to 0.5 m).
                self._stop(
                    entry,
                    f"no feasible jump: the in-flight re-plan {entry.refine_status} ({why}) "
                    f"and the touchdown plan is {entry.refine_shift_m:+.2f} m, {dv:+.2f} m/s "
                    "off this start",
                )
                return
            if jump.provisional:
                # Say why a provisional plan may fly: the bound has come down to it.
                entry.note = (
                    f"{entry.note}; the {planned * 100:.0f} cm plan flies (bound + margin "
                    f"now {depth * 100:.0f} cm)"
                )
            self._event(f"in-flight re-plan {entry.refine_status} ({why}): touchdown plan flies")
        else:
            entry.refine_status = "applied"
            self._arm_jump(jump.stride_index, sol, face_x)
            self._event(f"re-planned in flight: {distance:.3f} m ({entry.refine_shift_m:+.2f})")

    def _predict_touchdown(self, swing_end_s: float) -> tuple[BodyState, float]:
        """The next front touchdown and the time to it, predicted ballistically from now."""
        p, sim = self.params, self.sim
        return predict_front_touchdown(
            sim.state(),
            swing_end_s - sim.time_s,
            self.robot,
            p.touchdown_shoulder_height_m,
            p.swing_end_lead_s,
            p.flight_bias,
        )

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
        # Landing and recovery: the approach's weight until "recovered" (recovery_speed_weight).
        self.sim.controller.set_speed_weight(self.params.recovery_speed_weight)

    def _landing_speed(self, jump_speed_mps: float) -> float:
        """The landing stride's speed: the nominal one, at most a little above the jump's."""
        return min(
            self.params.nominal_speed_mps, jump_speed_mps + self.params.landing_speed_rise_mps
        )

    def _stop(self, entry: StrideLog, reason: str) -> None:
        self.mode = next_mode(self.mode, Event.NO_JUMP)
        self.sim.controller.set_speed_weight(None)
        self.stop_reason = reason
        entry.note = reason
        self._event(f"stopped: {reason}")


def log_jump(
    entry: StrideLog, sol: JumpSolution, kind: str, distance: float, solve_s: float, wall_s: float
) -> None:
    """Record a jump plan in the stride's log entry."""
    entry.jump_kind = kind
    entry.jump_success = sol.success
    entry.jump_status = sol.status
    entry.jump_reason = sol.reason
    entry.jump_solve_s = solve_s
    entry.jump_wall_s = wall_s
    entry.jump_distance_m = distance
    entry.jump_depth_m = sol.obstacle.depth_m
