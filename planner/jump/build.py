"""The jump NLP and its CasADi solvers, built at most once per process and parameter set.

Building takes seconds (the NLP's 1800 constraint rows, then one CasADi solver per
role), so :func:`built_nlp` keeps what it makes for every planner of the same
parameters: the elastic SQP of the solves, the IPOPT fallback, the polishing SQP of
the plain NLP, the constraint function, the iteration-capped SQPs of
:meth:`~planner.jump.JumpPlanner.refine` and the projection of the warm-start
table's start. :data:`BUILD_PROGRESS` reports each build step.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.jump.formulation import JumpNLP, build_jump_nlp
from planner.params import GaitParams, JumpParams, RobotParams


def solver_options(params: JumpParams, solver: str | None = None) -> tuple[str, dict[str, Any]]:
    """Plugin name and options of ``solver`` (default: the one ``params`` selects)."""
    solver = solver or params.solver
    # Common-subexpression elimination in the NLP's functions: the 1800 constraint rows
    # share the stride's polynomials; it halves the Jacobian evaluation (measured 10.5 →
    # 5.7 ms per SQP solve), which dominates the solve time.
    oracle = {"cse": True}
    # A start from which the model overflows (a long flight of a far box) fails with an
    # Inf the solver reports: the start is dropped and the plan's reason names the closest
    # one (planner.jump.diagnosis). CasADi would also print a warning per evaluation, and
    # one more when the parameters' multipliers (never used) cannot be computed after it.
    quiet = {"show_eval_warnings": False, "calc_lam_p": False}
    if solver == "ipopt":
        return "ipopt", {
            **quiet,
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
        **quiet,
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


# SQP iterations of the warm-start table's start (planner.jump.table): the elastic SQP that
# projects the table's guess onto the constraints (the nearest feasible point).
TABLE_START_ITERATIONS = 8


@dataclass
class BuiltNLP:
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
_BUILT: dict[tuple[Any, ...], BuiltNLP] = {}


_BUILT_KEPT = 6


def progress(message: str) -> None:
    """Report a build step (the builds take seconds; a caller should not wait in silence)."""
    if BUILD_PROGRESS is not None:
        BUILD_PROGRESS(message)


def _print_progress(message: str) -> None:
    """Print a build step on stderr (the default :data:`BUILD_PROGRESS`)."""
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
    plugin, options = solver_options(params)
    options["max_iter"] = TABLE_START_ITERATIONS
    return ca.nlpsol("jump_table", plugin, projection, options)


def built_nlp(robot: RobotParams, gait: GaitParams, params: JumpParams) -> BuiltNLP:
    """The NLP and its solvers for these parameters, built on the first call only."""
    key = (robot, gait, params)
    shareable = params.qp_solver != "qpoases"
    if shareable and key in _BUILT:
        return _BUILT[key]
    t0 = time.perf_counter()
    progress("building the jump NLP ...")
    nlp = build_jump_nlp(robot, gait, params)
    plugin, options = solver_options(params)
    problem, bounds = nlp.elastic_problem()
    solver = ca.nlpsol("jump", plugin, problem, options)
    # SQP is fast but stalls when a linearisation is infeasible far from the solution;
    # IPOPT (limited-memory, time-limited) is its last resort. (SQP's elastic mode adds a
    # slack per constraint to the dense QP and took tens of seconds on a failure.)
    robust = polisher = None
    if plugin == "sqpmethod":
        plugin_r, options_r = solver_options(params, "ipopt")
        options_r["ipopt.hessian_approximation"] = "limited-memory"
        robust = ca.nlpsol("jump_fallback", plugin_r, problem, options_r)
        # The plain (non-elastic) NLP's SQP, which finishes a start the elastic SQP left
        # just short of feasible (see JumpPlanner._solve_unlocked); None for IPOPT.
        polisher = ca.nlpsol("jump_polish", plugin, nlp.problem(), options)
    g = ca.Function("g", [nlp.x, nlp.p], [nlp.g], {"cse": True})
    built = BuiltNLP(nlp, problem, bounds, solver, robust, polisher, g, {})
    if plugin == "sqpmethod":
        built.table_solver = _projector(nlp, problem, params)
    progress(
        f"built the jump NLP ({nlp.g.shape[0]} constraints) in {time.perf_counter() - t0:.1f} s"
    )
    if shareable:
        _BUILT[key] = built
        while len(_BUILT) > _BUILT_KEPT:
            _BUILT.pop(next(iter(_BUILT)))
    return built
