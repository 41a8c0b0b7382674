"""The jump planner: builds the NLP once per process and solves it from many starts.

:class:`JumpPlanner` holds the warm start, the multi-start order (the warm-start table's
guess, the last solution, :data:`COLD_GUESSES`), the time budget on a compute clock, the
in-flight :meth:`JumpPlanner.refine` and the process-wide CasADi lock. The NLP and its
CasADi solvers are built at most once per process for each set of parameters and
shared by every planner of those parameters (:func:`planner.jump.build.built_nlp`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from planner.clock import MODELLED, ComputeClock
from planner.jump.build import (
    built_nlp,
    progress,
    solver_options,
)
from planner.jump.diagnosis import describe_violations, row_labels, tallest_clearable_m
from planner.jump.prediction import _cached_touchdown
from planner.jump.solution import JumpSolution
from planner.jump.starts import (
    MultiStart,
    _Start,
    _Tally,
)
from planner.jump.variables import PARAMETERS, pack_parameters
from planner.model import (
    FRONT,
    BodyState,
    ForceShapes,
    Obstacle,
    StanceScalings,
    build_stride,
    touchdown_offset_x,
)
from planner.params import (
    GaitParams,
    JumpParams,
    RobotParams,
    check_range,
    check_vector,
)


class PlannerError(RuntimeError):
    """A broken call into the jump solver (not an infeasible obstacle, which is a status)."""


CASADI_LOCK = threading.RLock()  # see JumpPlanner.__init__


class JumpPlanner(MultiStart):
    """Builds the jump NLP once and solves it for each new start state and obstacle.

    Example:
        >>> planner = JumpPlanner()
        >>> sol = planner.solve(nominal_touchdown_state(2.4), Obstacle(1.0, 0.33))
        >>> sol.success, round(sol.flight_time_s, 2)  # doctest: +SKIP
    """

    def __init__(
        self,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
        params: JumpParams = JumpParams(),
    ):
        # CasADi's symbolic core is not thread-safe (SX node reference counts): two planners
        # built at once in two threads (the studio's replanning worker and its simulation
        # runner) crashed the process. Building and solving hold one process-wide lock.
        with CASADI_LOCK:
            self._build(robot, gait, params)

    def _build(self, robot: RobotParams, gait: GaitParams, params: JumpParams) -> None:
        for name, value, kind in (
            ("robot", robot, RobotParams),
            ("gait", gait, GaitParams),
            ("params", params, JumpParams),
        ):
            if not isinstance(value, kind):
                raise ValueError(f"{name} must be a {kind.__name__}, got {value!r}")
        self.robot, self.gait, self.params = robot, gait, params
        self.jump_gait = params.jump_gait(gait)
        built = built_nlp(robot, gait, params)
        self._shared = built
        self.nlp = built.nlp
        self._bounds = built.bounds
        self._solver, self._robust, self._polisher = built.solver, built.robust, built.polisher
        self._problem = built.problem
        # Iteration-capped SQPs of refine(), built on first use (into the shared build too).
        self._quick: dict[int, Any] = dict(built.quick)
        self._g = built.g
        self._lbg, self._ubg = self.nlp.lbg, self.nlp.ubg
        # The plain rows behind the elastic ones, in elastic_problem()'s order.
        self._elastic_rows = (
            np.flatnonzero(np.isfinite(self._lbg)),
            np.flatnonzero(np.isfinite(self._ubg)),
        )
        self._n = int(self.nlp.x.shape[0])
        self._labels = None  # diagnosis.row_labels, on the first failure
        self._last: dict[str, np.ndarray] | None = None
        # The warm-start table of use_warm_table() and the capped SQP of its start.
        self.warm_table = None
        self._table_solver = built.table_solver
        # A solved reference problem. CasADi's SQP keeps state between calls: after a failed
        # start every later cold start failed too (measured: a 30 cm / 0.8 m solve that takes 3
        # iterations on a fresh planner hit the iteration limit after one failed 0.6 m solve).
        # Re-solving a known solution (0 iterations) after each failed start cleared it then;
        # DAQP (the default QP solver) keeps no such state, so only qpOASES does this. Solved
        # once per build (it doubles as the build's warm-up).
        if built.reference is None:
            ref_p = pack_parameters(
                _cached_touchdown(2.4, robot, gait),
                Obstacle(0.8, 0.275),
                ForceShapes.from_gait(gait),
            )
            self._reference = (ref_p, np.array([]))
            ref = self.solve(_cached_touchdown(2.4, robot, gait), Obstacle(0.8, 0.275))
            x0 = self._last["x0"] if ref.success and self._last else None
            built.reference = (ref_p, x0) if x0 is not None else (ref_p, None)
        ref_p, x0 = built.reference
        self._reference = (ref_p, x0) if x0 is not None else None
        self._last = None

    def _capped_solver(self, max_iterations: int) -> Any:
        """The elastic SQP capped at ``max_iterations``, built once per shared build."""
        if max_iterations not in self._quick:
            shared = self._shared.quick
            if max_iterations not in shared:
                plugin, options = solver_options(self.params)
                options["max_iter"] = max_iterations
                t0 = time.perf_counter()
                shared[max_iterations] = ca.nlpsol("jump_quick", plugin, self._problem, options)
                progress(
                    f"built the {max_iterations}-iteration SQP in {time.perf_counter() - t0:.1f} s"
                )
            self._quick[max_iterations] = shared[max_iterations]
        return self._quick[max_iterations]

    def table_key(self, offset: Sequence[float]) -> str:
        """The :func:`planner.jump.table.table_key` of this planner for a start offset."""
        from planner.jump import table as jump_table

        return jump_table.table_key(
            self.robot, self.gait, self.params, tuple(offset), jump_table.grid()
        )

    def use_warm_table(self, offset: Sequence[float]) -> bool:
        """Use the warm-start table built for starts at the bound's touchdown plus ``offset``.

        The table (:mod:`planner.jump.table`) is looked up by its key; when there is none
        for this planner the solves start as without one. Returns whether one was found.
        """
        from planner.jump import table as jump_table

        table = jump_table.find_table(self.table_key(offset)) if self._n == 5 else None
        with CASADI_LOCK:
            self.warm_table = table if self._table_solver is not None else None
        return self.warm_table is not None

    def reset(self) -> None:
        """Forget the last solution (the next solve starts cold).

        With ``qp_solver="daqp"`` the solver keeps no state of its own between calls, so
        the next solve is a fresh planner's. qpOASES hot-starts each QP from the last one
        solved, which nothing here undoes.
        """
        self._last = None

    def _precheck(self, state: BodyState, near: float) -> str:
        """Reasons that make the NLP hopeless before solving (fast failure)."""
        foot_x = state.x_m + self.robot.front_shoulder_in_body_m * math.cos(state.pitch_rad)
        foot_x += touchdown_offset_x(state.vx_mps, FRONT, self.gait)
        window_start = near - 0.5 * self.params.window_m
        if foot_x >= window_start - 1.0 / self.params.sigmoid_sharpness_per_m:
            return (
                f"the front foot stands at x = {foot_x:.3f} m, inside the clearance window that "
                f"starts at {window_start:.3f} m: the obstacle is too close to jump"
            )
        return ""

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        state: BodyState,
        obstacle: Obstacle,
        shapes: ForceShapes | None = None,
        warm_start: bool = True,
        initial_guess: Sequence[float] | None = None,
        landing_target: tuple[float, float] | None = None,
        clock: ComputeClock | None = None,
        time_budget_s: float | None = None,
    ) -> JumpSolution:
        """Plan the jump stride from front touchdown over an obstacle (holds ``CASADI_LOCK``).

        Tries the last solution, then ``initial_guess``, then the cold guesses, until one
        satisfies every constraint or ``time_budget_s`` of ``clock``'s time has passed (no
        new start begins after it; a start begun may end after it).

        Args:
            state: State at front touchdown (the start of the jump stride).
            obstacle: Obstacle with ``distance_m`` measured from the CoM in
                ``state`` to the near face, and its sensed height.
            shapes: Stance force shapes; the gait's common shape when None.
            warm_start: Start from the last successful solution first.
            initial_guess: (α_x^f, α_x^h, α_z^f, α_z^h in N, T_air2 in s) to try
                before the built-in cold guesses (after the warm start).
            landing_target: (pitch in rad, pitch rate in rad/s) the "nominal_landing"
                objective lands in; None: the start state's (a bound's touchdown).
            clock: The compute clock of the budget; the modelled one when None, so the
                result does not depend on the machine (:mod:`planner.clock`).
            time_budget_s: Compute time after which no new start begins, 0–60 s;
                ``JumpParams.max_solve_time_s`` when None.

        Returns:
            The :class:`JumpSolution`; ``success`` False with a reason when no
            feasible jump was found within the time budget.

        Raises:
            ValueError: If the inputs are of the wrong type or out of range.
        """
        if time_budget_s is not None:
            check_range("time_budget_s", time_budget_s, 0.0, 60.0)
        with CASADI_LOCK:
            return self._solve_unlocked(
                state, obstacle, shapes, warm_start, initial_guess, landing_target, clock,
                _budget_s=time_budget_s,
            )  # fmt: skip

    def refine(
        self,
        state: BodyState,
        obstacle: Obstacle,
        shapes: ForceShapes | None = None,
        landing_target: tuple[float, float] | None = None,
        max_iterations: int = 12,
        time_budget_s: float | None = None,
        clock: ComputeClock | None = None,
    ) -> JumpSolution:
        """Re-plan quickly, for a start state or obstacle a little off the last plan's.

        For when time is short (the loop's in-flight re-plan has the ~70 ms of the last
        flight). Every start, the last solution and then the cold guesses, runs an SQP
        capped at ``max_iterations`` and its point is accepted when it satisfies every
        constraint, optimal or not; no new start begins after ``time_budget_s``. The first
        cold guess goes before the last solution unless the last solution's constraint
        violation at the new start is under half the guess's (after a landing the guess
        is the better start: 38 of 40 single starts feasible, the last solution 18).
        Measured: a capped start takes 12–18 ms; from a start 2–3 cm and 0.03 rad off
        the last plan's the first one is feasible wherever the full solve is, and where
        the last plan is 9 cm off it often fails but a cold guess succeeds.

        Args:
            state: As for :meth:`solve`.
            obstacle: As for :meth:`solve`.
            shapes: As for :meth:`solve`.
            landing_target: As for :meth:`solve`.
            max_iterations: SQP iteration cap of each start, 1–100 (an SQP built for it
                on first use, ~1 s; IPOPT planners run :meth:`solve` instead).
            time_budget_s: Compute time (on ``clock``) after which no new start begins;
                ``JumpParams.max_solve_time_s`` when None.
            clock: As for :meth:`solve`.

        Returns:
            The :class:`JumpSolution`.

        Raises:
            ValueError: If the inputs are of the wrong type or out of range.
        """
        if not isinstance(max_iterations, int) or not 1 <= max_iterations <= 100:
            raise ValueError(
                f"max_iterations must be an integer in [1, 100], got {max_iterations!r}"
            )
        if time_budget_s is not None:
            check_range("time_budget_s", time_budget_s, 0.0, 60.0)
        with CASADI_LOCK:
            if self._robust is None:  # IPOPT: no SQP to cap
                return self._solve_unlocked(
                    state, obstacle, shapes, landing_target=landing_target, clock=clock
                )
            quick = self._capped_solver(max_iterations)
            # The last solution first, then the cold guesses, the continuation solutions (the
            # most widely feasible) first: on the in-flight re-plans of a two-box course,
            # 9 cm off the last plan, guesses 4-6 succeeded in 13 of 15 cases and 0-2 in 5.
            # The last solution and the first guess swap unless the last is much closer to
            # feasible (_solve_unlocked's _warm_if_closer). No IPOPT fallback (too slow).
            starts = [
                (quick, g) for solver, g in self._starts(True, None) if solver is self._solver
            ]
            warm = starts[:1] if self._last is not None else []
            starts = warm + starts[len(warm) :][::-1]
            return self._solve_unlocked(
                state,
                obstacle,
                shapes,
                landing_target=landing_target,
                clock=clock,
                _starts=starts,
                _budget_s=time_budget_s,
                _warm_if_closer=bool(warm),
                _polish=False,
            )

    def _solve_unlocked(
        self,
        state: BodyState,
        obstacle: Obstacle,
        shapes: ForceShapes | None = None,
        warm_start: bool = True,
        initial_guess: Sequence[float] | None = None,
        landing_target: tuple[float, float] | None = None,
        clock: ComputeClock | None = None,
        _starts: list[tuple[Any, dict[str, np.ndarray]]] | None = None,
        _budget_s: float | None = None,
        _warm_if_closer: bool = False,
        _polish: bool = True,
    ) -> JumpSolution:
        """:meth:`solve` without the lock; the underscored arguments are :meth:`refine`'s.

        With ``_warm_if_closer`` the first of ``_starts`` (the warm start) is tried first
        only if its constraint violation at the new parameters is under half that of the
        second (the first cold guess); otherwise the two swap. ``_polish`` False: no
        polishing start (refine: its time is better spent on the next capped start).
        """
        p, shapes, first = self._parameters(state, obstacle, shapes, landing_target, initial_guess)
        near = float(p[PARAMETERS.near_m])
        clock = MODELLED if clock is None else clock
        if not isinstance(clock, ComputeClock):
            raise ValueError(f"clock must be a ComputeClock, got {clock!r}")
        watch = clock.start()
        watch.charge("jump_call")
        reason = self._precheck(state, near)
        tally = _Tally(status="precheck_failed" if reason else "not_solved")
        if not reason:
            budget = self.params.max_solve_time_s if _budget_s is None else _budget_s
            starts, known = self._start_order(
                state, obstacle, p, _starts, warm_start, first, _warm_if_closer
            )
            polish = self._polisher if _polish else None
            for index, (solver, guess) in enumerate(starts):
                if tally.starts and watch.elapsed_s > budget:
                    break
                start = _Start(solver, guess, known.get(index), p)
                if self._run_start(start, polish, watch, budget, tally):
                    break
        sol = self._finish(
            state, obstacle, near, shapes, tally.best, tally.status, reason, tally.iterations,
            tally.starts,
        )  # fmt: skip
        # Timed after the verification in _finish: the loop waits for that too.
        return replace(
            sol, solve_time_s=watch.measured_s, compute_time_s=watch.elapsed_s, timing=clock.name
        )

    def _parameters(
        self,
        state: BodyState,
        obstacle: Obstacle,
        shapes: ForceShapes | None,
        landing_target: tuple[float, float] | None,
        initial_guess: Sequence[float] | None,
    ) -> tuple[np.ndarray, ForceShapes, np.ndarray | None]:
        """The checked inputs as the NLP's parameter vector, the shapes and the scaled guess.

        Raises:
            ValueError: If the inputs are of the wrong type or out of range.
        """
        if not isinstance(state, BodyState):
            raise ValueError(f"state must be a BodyState, got {state!r}")
        if not isinstance(obstacle, Obstacle):
            raise ValueError(f"obstacle must be an Obstacle, got {obstacle!r}")
        check_range("state.z_m", state.z_m, 0.05, 2.0)
        check_range("state.vx_mps", state.vx_mps, 0.0, 10.0)
        check_range("state.pitch_rad", state.pitch_rad, -math.pi / 2, math.pi / 2)
        check_range("obstacle.distance_m", obstacle.distance_m, 0.0, 20.0)
        shapes = shapes or ForceShapes.from_gait(self.gait)
        if landing_target is not None:
            target = check_vector("landing_target", landing_target, 2)
            check_range("landing_target pitch", target[0], -math.pi / 2, math.pi / 2)
            check_range("landing_target pitch rate", target[1], -50.0, 50.0)
            landing_target = (float(target[0]), float(target[1]))
        p = pack_parameters(state, obstacle, shapes, landing_target)
        if not np.all(np.isfinite(p)):
            raise ValueError(f"shapes must contain only finite numbers, got {shapes!r}")
        first = None
        if initial_guess is not None:
            first = np.array(check_vector("initial_guess", initial_guess, 5))
            first[:4] /= self.nlp.force_scale_n
        return p, shapes, first

    def _explain(self, state, obstacle, shapes, w, flight, starts) -> str:
        """Why the best point of a failed solve is infeasible, in words and numbers."""
        p = pack_parameters(state, obstacle, shapes)
        if self._labels is None:
            self._labels = row_labels(self.params)
        g = np.asarray(self._g(w, p)).ravel()
        box = f"the {obstacle.height_m * 100:.0f} cm box {obstacle.distance_m:.2f} m ahead"
        text = f"no feasible jump over {box} ({starts} start(s))"
        if np.all(np.isfinite(g)) and len(self._labels) == g.size:
            phrases = describe_violations(
                g, self._lbg, self._ubg, self._labels, flight, self.jump_gait
            )
            if phrases:
                text += ": the closest plan has " + "; ".join(phrases)
            bounds = np.r_[self.nlp.lbx - w, w - self.nlp.ubx]
            if phrases == [] and np.max(bounds) > 1e-6:
                text += ": the closest plan is outside the variable bounds"
        tallest = tallest_clearable_m(self.warm_table, state.vx_mps, obstacle.distance_m)
        if tallest is not None:
            text += (
                f". The tallest box cleared from a start like this one is {tallest * 100:.1f} cm"
                if math.isfinite(tallest)
                else ". No box of the warm-start table's heights is cleared from a start like this"
            )
            text += " (warm-start table, 2.5 cm steps)"
        return text

    def _finish(
        self, state, obstacle, near, shapes, best, status, reason, iterations, starts
    ) -> JumpSolution:
        common = {
            "iterations": iterations,
            "starts": starts,
            "state": state,
            "obstacle": obstacle,
            "gait": self.jump_gait,
            "solve_time_s": math.nan,
            "knees_backward": (self.params.front_knee_backward, self.params.hind_knee_backward),
        }
        if best is None:
            nan = math.nan
            return JumpSolution(
                success=False,
                status=status,
                reason=reason or "the solver returned no point",
                alpha_x_front=nan,
                alpha_x_hind=nan,
                alpha_z_front=nan,
                alpha_z_hind=nan,
                flight_time_s=nan,
                trajectory=None,
                max_violation=math.inf,
                **common,
            )
        viol, w, status = best
        w = np.clip(w[: self._n], self.nlp.lbx, self.nlp.ubx)  # drop σ; stay in the bounds
        a = self.nlp.force_scale_n * w[:4]
        flight = float(w[4])
        traj = build_stride(
            state,
            StanceScalings(a[0], a[2], a[1], a[3]),
            flight,
            self.robot,
            self.jump_gait,
            shapes,
        )
        success = viol <= 10.0 * self.params.tolerance
        if not success:
            reason = self._explain(state, obstacle, shapes, w, flight, starts)
        return JumpSolution(
            success=success,
            status=status,
            reason="" if success else reason,
            alpha_x_front=float(a[0]),
            alpha_x_hind=float(a[1]),
            alpha_z_front=float(a[2]),
            alpha_z_hind=float(a[3]),
            flight_time_s=flight,
            trajectory=traj,
            max_violation=viol,
            **common,
        )
