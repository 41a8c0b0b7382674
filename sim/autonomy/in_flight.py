"""Strides decided again in flight, just after a landing (docs/design.md, "Courses").

At a front touchdown the loop predicts the next one with eq. 2 (the stride period times
the speed): on the bound's orbit that misses by 2 cm, but the landing stride and the
stride after it are off the orbit (the landing stance brakes; the flight after it is
long) and there it misses by 14–17 cm (σ), up to half a metre. With a second box 3–4 m
beyond the first, that is the difference between the goal box and "seen too late".

So in those strides (``AutonomyParams.ballistic_strides_after_landing``) the touchdown
takes only a feasible approach, and the stride is decided again at its hind lift-off,
where the rest of the flight is ballistic and the next touchdown is predicted to about a
centimetre (:func:`~sim.autonomy.flight.predict_front_touchdown`, the in-flight re-plan's
prediction). Then the whole decision is taken: an approach, a jump for the next stride
(planned from the predicted start, within the flight time left, as the in-flight re-plan
is), or a stop before the box.
"""

from __future__ import annotations

from planner.clock import Stopwatch
from planner.model import BodyState
from planner.perception import ObstacleEstimate
from planner.pipeline import JumpKind, jump_kind, jump_obstacle, plan_approach_with_fallback
from sim.autonomy.jumps import log_jump
from sim.autonomy.records import StrideLog
from sim.autonomy.transitions import Mode


class InFlightDecisions:
    """The in-flight decisions of :class:`~sim.autonomy.Autonomy`, which they are part of.

    A mixin only to keep each module under ~600 lines: the methods use the loop's state.
    """

    def _redecide_in_flight(self) -> None:
        """Decide the stride again at its hind lift-off, from the ballistic prediction."""
        entry = self._redecide
        self._redecide = None
        if self.mode == Mode.STOPPED or self._armed_jump is not None:
            return
        sim, p = self.sim, self.params
        swing_end = sim.controller.swing_end_s("front")
        est = self._estimate()
        if swing_end is None or est is None:
            return  # no box tracked: the next touchdown decides
        try:
            start, t_left = self._predict_touchdown(swing_end)
        except ValueError:  # e.g. a state past the prediction's range: the touchdown decides
            return
        watch = self.clock.start()
        d_next, v_next = est.face_x_m - start.x_m, start.vx_mps
        entry.redecided_distance_m = d_next
        entry.decision_delay_s = sim.time_s - entry.time_s
        budget = t_left * p.plan_budget_fraction
        approach, fallback = self._approach_for(est)
        kind = jump_kind(d_next, approach.goal_distance_m, p.min_jump_distance_m)
        if kind == JumpKind.APPROACH:
            d_plan = d_next - self._long_stride_extra_m(entry, v_next)
            choice = plan_approach_with_fallback(d_plan, v_next, approach, fallback)
            if self._take_approach(entry, est, choice, d_plan, v_next, watch, budget):
                entry.note = _joined(entry.note, f"re-decided in flight: {d_next:.2f} m")
                return
            entry.approach_reason = choice.plan.reason
            if d_next > p.max_jump_distance_m:
                return  # out of every horizon's reach: keep running, it comes into range
            kind = JumpKind.STRETCH
        if kind == JumpKind.TOO_CLOSE:
            self._stop(entry, f"obstacle seen too late: {d_next:.2f} m left at the next stride")
            return
        self._jump_in_flight(entry, est, start, d_next, str(kind), watch, budget)

    def _jump_in_flight(
        self,
        entry: StrideLog,
        est: ObstacleEstimate,
        start: BodyState,
        distance: float,
        kind: str,
        watch: Stopwatch,
        budget: float,
    ) -> None:
        """Plan the next stride's jump from its predicted start in the flight left, or stop.

        As the in-flight re-plan: capped SQP starts that end within ``budget``, landing
        in the bound's pitch and rate at the jump's speed (not the off-orbit start's).
        """
        p = self.params
        bound = self._jump_start_state(start.vx_mps)
        reserve = self.clock.capped_start_s(p.refine_max_iterations)
        try:
            sol = self.planner.refine(
                start,
                jump_obstacle(distance, est.height_m, self._plan_depth(est)),
                shapes=self.jump_shapes,
                landing_target=(bound.pitch_rad, bound.pitch_rate_radps),
                max_iterations=p.refine_max_iterations,
                time_budget_s=max(budget - watch.elapsed_s - reserve, 0.0),
                clock=self.clock,
            )
        except ValueError as err:  # a start the planner rejects: no jump
            self._stop(entry, f"no feasible jump: {err}")
            return
        watch.charge_s(sol.compute_time_s)
        log_jump(entry, sol, kind, distance, watch.elapsed_s, watch.measured_s)
        self._approaching()
        if sol.success and watch.elapsed_s <= budget:
            self._arm_jump(entry.index + 1, sol, est.face_x_m)
            self._precaution = None
            entry.n_star = 1
            entry.note = _joined(entry.note, "jump armed in flight for the next stride")
            self._event(f"jump armed in flight ({kind}) for stride {entry.index + 1}")
            return
        if sol.success:
            why = f"jump plan late ({watch.elapsed_s * 1e3:.0f} ms > {budget * 1e3:.0f} ms)"
        else:
            why = sol.reason
        self._stop(entry, why if why.startswith("no feasible jump") else f"no feasible jump: {why}")


def _joined(note: str, text: str) -> str:
    return f"{note}; {text}" if note else text
