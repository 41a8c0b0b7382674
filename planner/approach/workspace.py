"""PIQP dense workspaces, one per horizon, set up once and updated per start.

P and G of a horizon's QP depend only on N and the parameters (:mod:`.qp`), so after
the first solve only the gradient and the row bounds are passed to PIQP. The
workspaces of one parameter set are kept by horizon (:func:`workspaces_of`) with the
per-parameter tables the horizon tests use.
"""

from __future__ import annotations

import math
import threading
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import piqp

from planner.approach.qp import CACHE_LIMIT, check_params, check_steps, template
from planner.params import ApproachParams

# PIQP tolerances, tighter than its defaults: residuals so plans meet the goal
# box to ~1e-9, and the duality gap because away from the two terminal
# directions the Hessian is only 2 r_i / N (≈ 0.04 at N = 20), so Δv is off by
# about sqrt(gap / 0.04): 2e-4 at 1e-9 (PIQP's default relative gap), 1e-7 at 1e-13 (measured
# against qpOASES on 300 random feasible QPs, N ≤ 22), for ~1.5 more iterations.
PIQP_EPS_ABS = 1e-9
PIQP_EPS_REL = 1e-10
PIQP_EPS_GAP = 1e-13
# A "solved" answer that violates a constraint by more than this is rejected.
FEASIBILITY_TOL = 1e-7
EMPTY = np.empty(0)
_SOLVED = piqp.PIQP_SOLVED


class HorizonSolution(NamedTuple):
    """One horizon's QP answer.

    A named tuple rather than a frozen dataclass: one is built per QP, and a
    frozen dataclass's ``__init__`` costs several µs (bench/bench_approach.py).

    Attributes:
        n_steps: Horizon N.
        feasible: Whether PIQP solved it within tolerance.
        speed_changes_mps: Δv_0 … Δv_{N−1} (empty when infeasible).
        cost: c(N), ∞ when infeasible.
        status: PIQP's status name ("SCREENED_INFEASIBLE" when the horizon test
            ruled it out without a QP, see :meth:`HorizonWorkspace.solve`).
        iterations: Interior-point iterations (0 when screened).
    """

    n_steps: int
    feasible: bool
    speed_changes_mps: np.ndarray
    cost: float
    status: str
    iterations: int


def solution(*fields: object) -> HorizonSolution:
    """A :class:`HorizonSolution` of the fields in order, without the keyword parsing (µs)."""
    return _TUPLE_NEW(HorizonSolution, fields)


_TUPLE_NEW = tuple.__new__


class HorizonWorkspace:
    """A PIQP dense solver for one horizon N, set up once and updated per start.

    P and G depend only on N and the parameters, so after the first call only
    the gradient and the row bounds are passed to PIQP (``update``).
    """

    def __init__(self, params: ApproachParams, n_steps: int) -> None:
        """Prepare the workspace; the PIQP setup itself happens at the first solve."""
        self.params = check_params(params)
        self.n_steps = n = check_steps(n_steps, params)
        self._tpl = self.template = tpl = template(self.params, self.n_steps)
        self._m = m = tpl.constraint_matrix.shape[0]
        self._solver = piqp.DenseSolver()
        s = self._solver.settings
        s.eps_abs = PIQP_EPS_ABS
        s.eps_rel = PIQP_EPS_REL
        s.eps_duality_gap_abs = PIQP_EPS_GAP
        s.eps_duality_gap_rel = PIQP_EPS_GAP
        # No Ruiz scaling: the QP is tiny and well scaled, and on our starts
        # skipping it saves ~1.5 of ~9.5 iterations (bench/bench_approach.py).
        s.preconditioner_iter = 0
        self._is_setup = False
        self._lock = threading.Lock()  # a PIQP workspace (and the buffers below) is not re-entrant
        self.solves = 0
        # Buffers reused by every solve (PIQP copies what ``update`` is given), with views
        # for the gradient, both row bounds and the residual offsets: no allocation per
        # QP but the answer's own copy.
        self._theta = np.array([0.0, 0.0, 1.0])
        self._stacked = np.empty(tpl.stacked_map.shape[0])
        self._grad = self._stacked[:n]
        self._lower = self._stacked[n : n + m]
        self._upper = self._stacked[n + m : n + 2 * m]
        self._offsets = self._stacked[n + 2 * m :]
        self._residual = np.empty(2 * m)

    def solve(self, d0: float, v0: float) -> HorizonSolution:
        """Solve the QP of this horizon from a validated start (d0, v0)."""
        tpl, n = self._tpl, self.n_steps
        with self._lock:
            # One matvec gives the gradient, both row bounds and the offsets of the
            # feasibility residual [G z − lower; upper − G z] (small numpy calls cost µs).
            theta, stacked = self._theta, self._stacked
            theta[0] = d0
            theta[1] = v0
            tpl.stacked_map.dot(theta, stacked)
            np.add(stacked, tpl.stacked_inf, out=stacked)  # `+=` costs twice as much
            solver = self._solver
            if self._is_setup:
                # Positional (P, c, A, b, G, h_l, h_u): keywords cost PIQP's binding ~2 µs.
                solver.update(None, self._grad, None, None, None, self._lower, self._upper)
            else:
                solver.setup(
                    tpl.hessian,
                    self._grad,
                    None,
                    None,
                    tpl.constraint_matrix,
                    self._lower,
                    self._upper,
                    None,
                    None,
                )
                self._is_setup = True
                # PIQP's result, its info and x are live views of the solver's own
                # storage (set up once, never reallocated): fetched once, not per QP.
                self._result = solver.result
                self._info, self._x = self._result.info, self._result.x
            status = solver.solve()
            info = self._info
            iterations = info.iter
            self.solves += 1
            if status != _SOLVED:
                return solution(n, False, EMPTY, math.inf, status.name, iterations)
            z = self._x.copy()  # the answer's own copy: the view changes with the next solve
            objective = info.primal_obj
            # PIQP keeps its slacks ≥ 0, so a row's violation is at most its primal
            # residual (∞-norm, unscaled: no preconditioner): below half the tolerance
            # (it is ~1e-13) the answer is feasible without evaluating the rows.
            violation = 0.0
            if not info.primal_res <= 0.5 * FEASIBILITY_TOL:
                residual = self._residual
                tpl.residual_matrix.dot(z, residual)
                np.add(residual, self._offsets, out=residual)
                violation = -float(residual.min())
        if not violation <= FEASIBILITY_TOL:
            name = f"{status.name}, violation {violation:.1e}"
            return HorizonSolution(n, False, EMPTY, math.inf, name, iterations)
        c = tpl.const_coeffs  # constant term θᵀCθ, in plain floats
        constant = (c[0] * d0 + c[1] * v0 + c[2]) * d0 + (c[3] * v0 + c[4]) * v0 + c[5]
        return solution(n, True, z, objective + constant, "PIQP_SOLVED", iterations)


_WORKSPACES: dict[tuple[ApproachParams, int], HorizonWorkspace] = {}
_WORKSPACES_LOCK = threading.Lock()


def workspace(params: ApproachParams, n_steps: int) -> HorizonWorkspace:
    """The shared PIQP workspace of ``params`` and horizon ``n_steps`` (created once)."""
    key = (params, n_steps)
    ws = _WORKSPACES.get(key)
    if ws is None:
        with _WORKSPACES_LOCK:
            ws = _WORKSPACES.get(key)
            if ws is None:
                if len(_WORKSPACES) >= CACHE_LIMIT:
                    _WORKSPACES.clear()  # a studio session sweeping parameters
                ws = _WORKSPACES[key] = HorizonWorkspace(params, n_steps)
    return ws


class Workspaces:
    """The workspaces of one parameter set by horizon, without hashing the params per QP."""

    def __init__(self, params: ApproachParams) -> None:
        self.params = params
        self._by_n: list[HorizonWorkspace | None] = [None] * (params.max_steps + 1)
        self.powers = scalar_powers(params)
        self.goal_distance = float(params.goal_center[0])
        self._limits: dict[int, tuple[tuple[float, ...], tuple[float, ...]]] = {}
        self.range_tables: tuple[np.ndarray, ...] | None = None  # see planner.approach.reach

    def speed_limits(self, n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Per stride start i of horizon n, the speed bounds that do not depend on v0.

        ``floor[i] = max(v̲, v̲_F / (1 + β)^(n−i))`` and ``ceiling[i] = min(v̄, v̄_F /
        (1 − β)^(n−i))``, the goal speeds added at i = n (index 0 unused).
        """
        limits = self._limits.get(n)
        if limits is None:
            p = self.params
            (vf_lo, vf_hi), (v_min, v_max) = p.goal_speed_mps, p.speed_bounds_mps
            up, down = self.powers
            floor = [0.0] + [max(v_min, vf_lo / up[n - i]) for i in range(1, n + 1)]
            ceiling = [0.0] + [min(v_max, vf_hi / down[n - i]) for i in range(1, n + 1)]
            floor[n], ceiling[n] = max(floor[n], vf_lo), min(ceiling[n], vf_hi)
            limits = self._limits[n] = (tuple(floor), tuple(ceiling))
        return limits

    def __getitem__(self, n: int) -> HorizonWorkspace:
        ws = self._by_n[n]
        if ws is None:
            ws = self._by_n[n] = workspace(self.params, n)
        return ws


# The last parameter set's table, compared by identity: the loop passes the same
# ApproachParams object every stride, and hashing a frozen dataclass costs µs.
_LAST_TABLE: Workspaces | None = None


def workspaces_of(params: ApproachParams) -> Workspaces:
    """The workspaces of ``params`` by horizon (the last set's, kept by identity)."""
    global _LAST_TABLE
    table = _LAST_TABLE
    if table is None or table.params is not params:
        table = _LAST_TABLE = Workspaces(params)
    return table


@lru_cache(maxsize=64)
def power_tables(params: ApproachParams) -> tuple[np.ndarray, np.ndarray]:
    """(1 + β)^k and (1 − β)^k, k = 0…max_steps, as arrays."""
    k = np.arange(params.max_steps + 1, dtype=float)
    return (1.0 + params.beta) ** k, (1.0 - params.beta) ** k


@lru_cache(maxsize=64)
def scalar_powers(params: ApproachParams) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(1 + β)^k and (1 − β)^k, k = 0…max_steps, as plain floats.

    Python's float ** (not NumPy's), so the horizon test is bit for bit the per-stride one.
    """
    k = range(params.max_steps + 1)
    return tuple((1.0 + params.beta) ** i for i in k), tuple((1.0 - params.beta) ** i for i in k)
