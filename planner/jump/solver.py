"""The jump planner: builds the NLP once per process and solves it from many starts.

:class:`JumpPlanner` holds the warm start, the multi-start order (the warm-start table's
guess, the last solution, :data:`COLD_GUESSES`), the time budget on a compute clock, the
in-flight :meth:`JumpPlanner.refine` and the process-wide CasADi lock. The NLP and its
CasADi solvers are built at most once per process for each set of parameters and
shared by every planner of those parameters (:func:`_built_nlp`).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from planner.clock import MODELLED, ComputeClock
from planner.jump.costs import objective_for
from planner.jump.diagnosis import describe_violations, row_labels, tallest_clearable_m
from planner.jump.formulation import JumpNLP, build_jump_nlp
from planner.jump.prediction import _cached_touchdown
from planner.jump.solution import JumpSolution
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


def _solver_options(params: JumpParams, solver: str | None = None) -> tuple[str, dict[str, Any]]:
    """Plugin name and options of ``solver`` (default: the one ``params`` selects)."""
    solver = solver or params.solver
    # Common-subexpression elimination in the NLP's functions: the 1800 constraint rows
    # share the stride's polynomials; it halves the Jacobian evaluation (measured 10.5 →
    # 5.7 ms per SQP solve), which dominates the solve time.
    oracle = {"cse": True}
    if solver == "ipopt":
        return "ipopt", {
            "oracle_options": oracle,
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": params.tolerance,
            "ipopt.constr_viol_tol": params.tolerance,
            # No max_cpu_time: a CPU-time cut would make the plan depend on the machine. The
            # iteration cap bounds a call; the budget (ComputeClock) applies between starts.
            "ipopt.max_iter": params.max_iterations,
            "ipopt.hessian_approximation": params.hessian_approximation,
        }
    return "sqpmethod", {
        "oracle_options": oracle,
        "print_time": False,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol": params.qp_solver,
        "qpsol_options": (
            {"printLevel": "none", "error_on_fail": False}
            if params.qp_solver == "qpoases"
            # DAQP's default primal tolerance (1e-6) left equality (31) 9e-6 off.
            else {"error_on_fail": False, "daqp": {"primal_tol": 1e-9}}
        ),
        "hessian_approximation": params.hessian_approximation,
        "convexify_strategy": "regularize",
        "max_iter": params.max_iterations,
        "tol_pr": params.tolerance,
        "tol_du": 1e-6 if params.objective == "none" else 1e-4,
        "error_on_fail": False,
    }


CASADI_LOCK = threading.RLock()  # see JumpPlanner.__init__


# A failed solve's best point is polished on the plain NLP when its largest violation is at
# most this (a start stopped just short of feasible; farther ones diverge when polished).
POLISH_VIOLATION = 1e-3


# SQP iterations of the warm-start table's start (planner.jump.table): the elastic SQP that
# projects the table's guess onto the constraints (the nearest feasible point).
TABLE_START_ITERATIONS = 8


# Cold-start guesses (scaled α's, T_air2). The first three are the original generic guesses
# (a symmetric strong push with no horizontal force; brake the hind leg and push forward with
# the front for a near obstacle; the paper's Fig. 7 profile): when feasible they give short,
# low jumps that executed best in MuJoCo. The others are solutions found by continuation over
# v0 ∈ {2.4, 2.8} m/s × d ∈ [0.65, 1.2] m × h ∈ [0.25, 0.43] m with the knee-aware swing
# curves, each feasible for several cells of that grid (a near-maximal push of both legs).
COLD_GUESSES: tuple[tuple[float, ...], ...] = (
    (0.0, 0.0, 0.95, 0.95, 0.30),
    (0.2, -0.5, 0.95, 0.8, 0.20),
    (-0.18, -0.178, 0.756, 1.0, 0.30),
    (0.1318, -0.1812, 0.9992, 0.9969, 0.3074),
    (0.0605, -0.0396, 0.9989, 0.9976, 0.3241),
    (0.1029, -0.0464, 0.9988, 0.9984, 0.3516),
    (0.0941, -0.0115, 0.9989, 0.9988, 0.3636),
)


@dataclass
class _BuiltNLP:
    """What building the jump NLP makes: shared by every planner of the same parameters."""

    nlp: JumpNLP
    problem: dict[str, Any]
    bounds: tuple[np.ndarray, ...]
    solver: Any
    robust: Any
    polisher: Any
    g: Any
    quick: dict[int, Any]
    table_solver: Any = None
    reference: tuple[np.ndarray, np.ndarray | None] | None = None


# Built NLPs by (robot, gait, params): each is built at most once per process. CasADi's
# sqpmethod with DAQP keeps no state between calls (so planners may share its functions,
# each keeping its own warm start); with qpOASES every planner builds its own.
_BUILT: dict[tuple[Any, ...], _BuiltNLP] = {}


_BUILT_KEPT = 6


def _progress(message: str) -> None:
    """Report a build step (the builds take seconds; a caller should not wait in silence)."""
    if BUILD_PROGRESS is not None:
        BUILD_PROGRESS(message)


def _print_progress(message: str) -> None:
    print(f"jump planner: {message}", file=sys.stderr, flush=True)


# Called with a line of text at each build step; None: silent.
BUILD_PROGRESS: Any = _print_progress


def _projector(nlp: JumpNLP, problem: dict[str, Any], params: JumpParams) -> Any:
    """The elastic SQP of the warm-start table's start: the feasible point nearest a guess.

    min ½ ‖w − w_ref‖² + 1000 σ over the elastic constraints of ``problem``, with w_ref
    appended to the parameters. The table's guess interpolates optimal plans, so the point
    nearest it that satisfies every constraint is close to optimal; the objective's
    Hessian is the identity the limited-memory BFGS starts from, so from a guess near the
    constraints it converges in a few iterations (measured on the 40 goal-box cases of
    bench_jump.py: ...; the NLP's own objective from the same guess, capped at 6
    iterations, left 3 of 40 starts infeasible, which then took 20-40 more iterations).
    """
    ref = type(nlp.x).sym("w_ref", nlp.x.shape[0])
    sigma = problem["x"][-1]
    projection = {
        "x": problem["x"],
        "p": ca.vertcat(nlp.p, ref),
        "f": 0.5 * ca.sumsqr(nlp.x - ref) + 1e3 * sigma,
        "g": problem["g"],
    }
    plugin, options = _solver_options(params)
    options["max_iter"] = TABLE_START_ITERATIONS
    return ca.nlpsol("jump_table", plugin, projection, options)


def _built_nlp(robot: RobotParams, gait: GaitParams, params: JumpParams) -> _BuiltNLP:
    """The NLP and its solvers for these parameters, built on the first call only."""
    key = (robot, gait, params)
    shareable = params.qp_solver != "qpoases"
    if shareable and key in _BUILT:
        return _BUILT[key]
    t0 = time.perf_counter()
    _progress("building the jump NLP ...")
    nlp = build_jump_nlp(robot, gait, params)
    plugin, options = _solver_options(params)
    problem, bounds = nlp.elastic_problem()
    solver = ca.nlpsol("jump", plugin, problem, options)
    # SQP is fast but stalls when a linearisation is infeasible far from the solution;
    # IPOPT (limited-memory, time-limited) is its last resort. (SQP's elastic mode adds a
    # slack per constraint to the dense QP and took tens of seconds on a failure.)
    robust = polisher = None
    if plugin == "sqpmethod":
        plugin_r, options_r = _solver_options(params, "ipopt")
        options_r["ipopt.hessian_approximation"] = "limited-memory"
        robust = ca.nlpsol("jump_fallback", plugin_r, problem, options_r)
        # The plain (non-elastic) NLP's SQP, which finishes a start the elastic SQP left
        # just short of feasible (see _solve_unlocked); None for IPOPT.
        polisher = ca.nlpsol("jump_polish", plugin, nlp.problem(), options)
    g = ca.Function("g", [nlp.x, nlp.p], [nlp.g], {"cse": True})
    built = _BuiltNLP(nlp, problem, bounds, solver, robust, polisher, g, {})
    if plugin == "sqpmethod":
        built.table_solver = _projector(nlp, problem, params)
    _progress(
        f"built the jump NLP ({nlp.g.shape[0]} constraints) in {time.perf_counter() - t0:.1f} s"
    )
    if shareable:
        _BUILT[key] = built
        while len(_BUILT) > _BUILT_KEPT:
            _BUILT.pop(next(iter(_BUILT)))
    return built


class JumpPlanner:
    """Builds the jump NLP once and solves it for each new start state and obstacle.

    Example:
        >>> planner = JumpPlanner()
        >>> sol = planner.solve(nominal_touchdown_state(2.4), Obstacle(1.0, 0.33))
        >>> sol.success, round(sol.flight_time_s, 2)  # doctest: +SKIP
    """

    COLD_GUESSES: tuple[tuple[float, ...], ...] = COLD_GUESSES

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
        built = _built_nlp(robot, gait, params)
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
                plugin, options = _solver_options(self.params)
                options["max_iter"] = max_iterations
                t0 = time.perf_counter()
                shared[max_iterations] = ca.nlpsol("jump_quick", plugin, self._problem, options)
                _progress(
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

    # ------------------------------------------------------------------ helpers
    def _violation(self, w: np.ndarray, p: np.ndarray) -> float:
        """Largest violation of the plain (non-elastic) constraints and bounds."""
        w = w[: self._n]
        g = np.asarray(self._g(w, p)).ravel()
        viol = np.maximum(self._lbg - g, 0.0) + np.maximum(g - self._ubg, 0.0)
        viol = np.concatenate(
            [viol, np.maximum(self.nlp.lbx - w, 0.0), np.maximum(w - self.nlp.ubx, 0.0)]
        )
        return float(np.max(viol)) if np.all(np.isfinite(g)) else math.inf

    def _violation_of_result(self, res: dict[str, Any]) -> float:
        """:meth:`_violation` of a solver result's point, from the g the solver returned.

        The elastic rows are g + σ (rows with a lower bound) and g − σ (upper bound), so
        the plain g is recovered from them without evaluating it again (0.9 ms a start).
        """
        x = np.asarray(res["x"]).ravel()
        g = np.asarray(res["g"]).ravel()
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(g))):
            return math.inf
        w, sigma = x[: self._n], x[self._n]
        lo, hi = self._elastic_rows
        viol = np.concatenate(
            [
                np.maximum(self._lbg[lo] - (g[: lo.size] - sigma), 0.0),
                np.maximum((g[lo.size :] + sigma) - self._ubg[hi], 0.0),
                np.maximum(self.nlp.lbx - w, 0.0),
                np.maximum(w - self.nlp.ubx, 0.0),
            ]
        )
        return float(np.max(viol))

    def _starts(
        self, warm: bool, first: np.ndarray | None
    ) -> list[tuple[Any, dict[str, np.ndarray]]]:
        """(solver, initial guess) pairs in the order they are tried."""
        variable = objective_for(self.params).variable
        extra = [] if variable is None else [variable.cold_start]
        guesses = ([tuple(first)] if first is not None else []) + list(self.COLD_GUESSES)
        cold = [{"x0": np.array([*g, *extra])} for g in guesses]
        starts = [(self._solver, self._last)] if warm and self._last is not None else []
        starts += [(self._solver, g) for g in cold]
        if self._robust is not None:
            starts += [(self._robust, g) for g in cold[:1]]
        return starts

    def _clear_solver_state(self, solver: Any) -> None:
        """Re-solve the reference problem from its solution so a failed start leaves no trace."""
        if self.params.qp_solver != "qpoases" or solver is not self._solver:
            return  # DAQP keeps no state between calls; only the SQP's qpOASES does
        if self._reference is None or not self._reference[1].size:
            return
        p, w = self._reference
        try:
            solver(p=p, x0=w, lbx=self.nlp.lbx, ubx=self.nlp.ubx, lbg=self._lbg, ubg=self._ubg)
        except RuntimeError:
            pass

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
    ) -> JumpSolution:
        """Plan the jump stride from front touchdown over an obstacle (holds ``CASADI_LOCK``).

        Tries the last solution, then ``initial_guess``, then the cold guesses, until one
        satisfies every constraint or ``JumpParams.max_solve_time_s`` of ``clock``'s time
        has passed (no new start begins after it).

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

        Returns:
            The :class:`JumpSolution`; ``success`` False with a reason when no
            feasible jump was found within the time budget.

        Raises:
            ValueError: If the inputs are of the wrong type or out of range.
        """
        with CASADI_LOCK:
            return self._solve_unlocked(
                state, obstacle, shapes, warm_start, initial_guess, landing_target, clock
            )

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
        near = float(p[PARAMETERS.near_m])
        first = None
        if initial_guess is not None:
            first = np.array(check_vector("initial_guess", initial_guess, 5))
            first[:4] /= self.nlp.force_scale_n

        clock = MODELLED if clock is None else clock
        if not isinstance(clock, ComputeClock):
            raise ValueError(f"clock must be a ComputeClock, got {clock!r}")
        watch = clock.start()
        watch.charge("jump_call")
        reason = self._precheck(state, near)
        iterations, starts = 0, 0
        best: tuple[float, np.ndarray, str] | None = None
        status = "precheck_failed" if reason else "not_solved"
        if not reason:
            budget = self.params.max_solve_time_s if _budget_s is None else _budget_s
            starts_list = list(_starts or self._starts(warm_start, first))
            if _starts is None and self.warm_table is not None:
                guess = self.warm_table.guess(state.vx_mps, obstacle.distance_m, obstacle.height_m)
                if guess is not None:  # the table's start first (capped; the rest as before)
                    starts_list.insert(0, (self._table_solver, {"x0": guess, "ref": guess}))
            known: dict[int, float] = {}  # start index → violation of its point at p
            if _warm_if_closer and len(starts_list) > 1:
                # Single capped starts from goal-box plans (bench/bench_jump.py's cases): the
                # warm start is the better first start after a small move (2 cm, 0.02 rad:
                # 24 of 24 feasible, the first cold guess 15; 4 cm, 0.05 rad: 20 vs 17 of 23)
                # and the worse one after a landing (9 cm, 0.1 rad, 0.1 m/s: 18 vs 38 of 40;
                # the two-box course's seeds 2 and 5: the warm start fails, the guess
                # succeeds). Their violations at the new parameters tell the cases apart:
                # warm/guess ~0.09 and 0.25-0.49 after the small moves, 0.7-1.6 after the
                # landings. The warm start goes first only when it is under half the guess's.
                known = {i: self._violation(starts_list[i][1]["x0"], p) for i in (0, 1)}
                if not known[0] < 0.5 * known[1]:
                    starts_list[:2] = starts_list[1::-1]
                    known = {0: known[1], 1: known[0]}
            if _starts is not None and self.warm_table is not None and starts_list:
                # refine(): the table's guess goes first when it violates the constraints at
                # the new start less than the first two starts do.
                guess = self.warm_table.guess(state.vx_mps, obstacle.distance_m, obstacle.height_m)
                if guess is not None:  # its projection first (as in solve())
                    starts_list.insert(0, (self._table_solver, {"x0": guess, "ref": guess}))
                    known = {i + 1: v for i, v in known.items()}
            tol = 10.0 * self.params.tolerance
            polish = self._polisher if _polish else None
            for index, (solver, guess) in enumerate(starts_list):
                if starts and watch.elapsed_s > budget:
                    break
                starts += 1
                watch.charge("jump_start")
                lbx, ubx, lbg, ubg = self._bounds
                p_start = p
                if "ref" in guess:  # the table's projection: w_ref after the parameters
                    p_start = np.r_[p, guess["ref"]]
                    guess = {"x0": guess["x0"]}
                if guess["x0"].size == self._n:  # a cold guess: start σ at its violation
                    viol0 = known[index] if index in known else self._violation(guess["x0"], p)
                    sigma0 = min(viol0, 9.0) + 1e-3
                    guess = {"x0": np.r_[guess["x0"], sigma0]}
                try:
                    res = solver(p=p_start, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **guess)
                except RuntimeError as err:  # a backend failure on one start is not fatal
                    status = f"solver_error: {err}"
                    continue
                try:
                    stats = solver.stats()
                except RuntimeError as err:  # CasADi cannot report stats after a NaN failure
                    status = f"solver_error: {err}"
                    continue
                n_iter = int(stats.get("iter_count", 0))
                iterations += n_iter
                kind = "ipopt_iteration" if solver is self._robust else "jump_iteration"
                watch.charge(kind, n_iter)
                status = str(stats.get("return_status", "unknown"))
                w = np.asarray(res["x"]).ravel()
                viol = self._violation_of_result(res)
                last = {
                    "x0": w,
                    "lam_x0": np.asarray(res["lam_x"]).ravel(),
                    "lam_g0": np.asarray(res["lam_g"]).ravel(),
                }
                if (
                    polish is not None
                    and tol < viol <= POLISH_VIOLATION
                    and watch.elapsed_s <= budget
                ):
                    # The elastic SQP can stop just short of feasible, where the slack's
                    # weight no longer pays for the objective (measured 1.8e-5 and 5.3e-5 on
                    # two past-box cases of 105); the plain NLP's SQP from there reaches
                    # feasibility (5 and 21 iterations). Charged as one more start, and like
                    # one begun only within the budget.
                    watch.charge("jump_start")
                    w0 = np.clip(w[: self._n], self.nlp.lbx, self.nlp.ubx)
                    try:
                        res = polish(
                            p=p,
                            x0=w0,
                            lbx=self.nlp.lbx,
                            ubx=self.nlp.ubx,
                            lbg=self._lbg,
                            ubg=self._ubg,
                        )
                        n_iter = int(polish.stats().get("iter_count", 0))
                    except RuntimeError:  # as for a start: a backend failure is not fatal
                        res, n_iter = {"x": np.full(self._n, np.nan)}, 0
                    iterations += n_iter
                    watch.charge("jump_iteration", n_iter)
                    polished = np.asarray(res["x"]).ravel()
                    viol_p = (
                        self._violation(polished, p) if np.all(np.isfinite(polished)) else math.inf
                    )
                    if viol_p < viol:
                        status = str(polish.stats().get("return_status", "unknown"))
                        viol, w = viol_p, polished
                        last = {"x0": np.r_[polished, 0.0]}  # for the elastic SQP: σ = 0
                if best is None or viol < best[0]:
                    best = (viol, w, status)
                if viol > tol:
                    self._clear_solver_state(solver)
                else:
                    self._last = last
                    break
        sol = self._finish(state, obstacle, near, shapes, best, status, reason, iterations, starts)
        # Timed after the verification in _finish: the loop waits for that too.
        return replace(
            sol, solve_time_s=watch.measured_s, compute_time_s=watch.elapsed_s, timing=clock.name
        )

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
