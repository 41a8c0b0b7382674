"""Approach adjustment: multiple-horizon MPC on the stride map (paper Sec. IV).

The state at the start of stride i is x_i = [d_i, v_i] (distance to the
obstacle, forward speed). A speed change Δv_i spread over the stride gives the
average speed v_i + Δv_i/2, so with the nominal stride period T* (eq. 2)

    x_{i+1} = A x_i + B Δv_i,   A = [[1, −T*], [0, 1]],   B = [−T*/2, 1]ᵀ.

For a horizon of N strides the MPC problem is (eq. 6)

    c(N) = min (x_N − x_N^d)ᵀ Q_F (x_N − x_N^d) + (1/N) Σ_{i<N} r_i Δv_i²
    s.t.  x̲_N ≤ x_N ≤ x̄_N,   v̲ ≤ v_i ≤ v̄ (i = 1…N),   |Δv_i| ≤ β v_i (i = 0…N−1),

with x_N^d the middle of the goal box (eq. 5) and c(N) = ∞ when infeasible.
The paper prints the input sum twice in (6); it is one term (printing it
twice would only double the weights, and (7) defines one set of r_i).

Weights (eq. 7): r_i = max(μ^{i−(N−1)}, μ_min). The exponent i − (N−1) is ≤ 0,
so r_{N−1} = 1 for the last stride before the jump and the weights fall
towards the start. The text asks for 0 < μ_min < μ < 1, but with μ < 1 the
weights would *grow* away from the obstacle, the opposite of the stated aim
("penalize gait changes which happen closer to the obstacle"). Table I's
μ = 1.1 > 1 does what the text intends, so it is the default here; the
parameter check only demands 0 < μ_min < μ.

The states are condensed out: the decision vector is z = (Δv_0 … Δv_{N−1})
and every predicted state is affine in z and in (d0, v0). The Hessian and the
constraint matrix depend only on N and the parameters, so one PIQP dense
workspace per horizon is set up once; later calls only update the gradient
and the bounds (:class:`HorizonWorkspace`).

Horizon search (Sec. IV-B): ``"exhaustive"`` evaluates every N that the
speed limits allow (eq. 8), ``"window"`` only N̂ − 1, N̂, N̂ + 1 with
N̂ = round((d0 − d_F^d)/(v0 T*)) (eq. 9), and the default ``"estimate"``
starts from that window and extends it until it brackets the optimum (the
bare window is not enough on our Fig. 4 grid; see :func:`plan_approach`).

Eq. (8) as printed divides by the goal-box speeds v̲_F, v̄_F; that is not a
bound on N when the intermediate speeds may exceed them (v̄ = 4 > v̄_F = 3.2
in Table I): starting at 4 m/s, 8 m away, N = 6 is feasible although (8)
asks N ≥ 7. We therefore write (8) with T* and bound the speed of every
stride by what the limits and β allow from v0 forwards and towards the goal
box backwards; the resulting range contains every feasible N (checked
against brute force in the tests).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import piqp

from planner.params import ApproachParams, check_finite, check_range

SEARCHES = ("estimate", "window", "exhaustive")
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
_CACHE_LIMIT = 256  # workspaces kept (one per parameter set and horizon)
_EMPTY = np.empty(0)
_SOLVED = piqp.PIQP_SOLVED


# --------------------------------------------------------------------------- the condensed QP


def input_weights(n_steps: int, params: ApproachParams) -> np.ndarray:
    """The weights r_i = max(μ^{i−(N−1)}, μ_min), i = 0…N−1 (eq. 7)."""
    i = np.arange(n_steps, dtype=float)
    return np.maximum(params.mu ** (i - (n_steps - 1)), params.mu_min)


@dataclass(frozen=True)
class ApproachQP:
    """The condensed approach QP for one start (d0, v0) and horizon N.

    Solve ``min ½ zᵀ P z + qᵀ z + constant`` subject to ``lower ≤ G z ≤ upper``
    over z = (Δv_0 … Δv_{N−1}); the minimum is c(N). Infinite bounds mark
    one-sided rows. The predicted states are ``distances = distance_offset +
    distance_gain @ z`` and likewise for speeds, N + 1 values each (stride
    starts 0…N).

    Attributes:
        n_steps: Horizon N.
        hessian: P, N×N, symmetric positive definite.
        gradient: q, N.
        constant: The cost with no speed change, so c(N) = ½zᵀPz + qᵀz + constant.
        constraint_matrix: G, (3N + 1)×N.
        lower: Lower row bounds (−∞ for one-sided rows).
        upper: Upper row bounds (+∞ for one-sided rows).
        distance_offset: Predicted d_i with no speed change.
        distance_gain: ∂d_i/∂Δv_j.
        speed_offset: Predicted v_i with no speed change.
        speed_gain: ∂v_i/∂Δv_j.
        row_names: What each row of G constrains.
    """

    n_steps: int
    hessian: np.ndarray
    gradient: np.ndarray
    constant: float
    constraint_matrix: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    distance_offset: np.ndarray
    distance_gain: np.ndarray
    speed_offset: np.ndarray
    speed_gain: np.ndarray
    row_names: tuple[str, ...]

    def objective(self, z: Sequence[float]) -> float:
        """The cost ½zᵀPz + qᵀz + constant of speed changes ``z``."""
        z = np.asarray(z, dtype=float)
        return float(0.5 * z @ self.hessian @ z + self.gradient @ z + self.constant)

    def predict(self, z: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Predicted distances and speeds at the N + 1 stride starts."""
        z = np.asarray(z, dtype=float)
        return (
            self.distance_offset + self.distance_gain @ z,
            self.speed_offset + self.speed_gain @ z,
        )

    def max_violation(self, z: Sequence[float]) -> float:
        """The largest constraint violation of ``z`` (0 when feasible)."""
        g = self.constraint_matrix @ np.asarray(z, dtype=float)
        return float(max(0.0, np.max(self.lower - g), np.max(g - self.upper)))


@dataclass(frozen=True)
class _Template:
    """The parts of the QP that do not depend on the start, and affine maps for the rest.

    With θ = (d0, v0, 1): gradient = grad_map θ, row bounds = bound_map θ +
    bound_inf, constant = θᵀ const_map θ, states = state_map θ + gain z.
    """

    n_steps: int
    hessian: np.ndarray
    constraint_matrix: np.ndarray
    row_names: tuple[str, ...]
    # One stacked map so an update is a single small matvec: rows are
    # [gradient (N); lower (m); upper (m); −lower (m); upper (m)].
    stacked_map: np.ndarray
    stacked_inf: np.ndarray
    residual_matrix: np.ndarray  # [G; −G]: residual = this @ z + stacked[N + 2m:] ≥ 0
    const_map: np.ndarray
    const_coeffs: tuple[float, ...]  # θᵀCθ = (c0 d + c1 v + c2) d + (c3 v + c4) v + c5
    bound_coeffs: tuple[float, ...]  # the same for the unconstrained minimum (a lower bound)
    distance_map: np.ndarray
    distance_gain: np.ndarray
    speed_map: np.ndarray
    speed_gain: np.ndarray


@lru_cache(maxsize=_CACHE_LIMIT)
def _template(params: ApproachParams, n_steps: int) -> _Template:
    n = n_steps
    t = params.step_period_s
    beta = params.beta
    q_f = np.asarray(params.q_final, dtype=float)
    d_goal, v_goal = params.goal_center
    (d_lo, d_hi), (vf_lo, vf_hi) = params.goal_distance_m, params.goal_speed_mps
    v_min, v_max = params.speed_bounds_mps

    # States at stride starts 0…N: v_i = v0 + Σ_{j<i} Δv_j and
    # d_i = d0 − T* i v0 − T* Σ_{j<i} (i − j − 1 + κ) Δv_j (eq. 2 unrolled; paper κ = ½).
    kappa = params.speed_change_travel
    i = np.arange(n + 1, dtype=float)[:, None]
    j = np.arange(n, dtype=float)[None, :]
    below = j < i
    speed_gain = below.astype(float)
    distance_gain = np.where(below, -t * (i - j - 1.0 + kappa), 0.0)
    distance_map = np.column_stack([np.ones(n + 1), -t * i[:, 0], np.zeros(n + 1)])
    speed_map = np.column_stack([np.zeros(n + 1), np.ones(n + 1), np.zeros(n + 1)])

    # Terminal error e = x_N − x_N^d = E θ + H z.
    h_term = np.vstack([distance_gain[n], speed_gain[n]])
    e_map = np.array([[1.0, -t * n, -d_goal], [0.0, 1.0, -v_goal]])
    r = input_weights(n, params)
    hessian = 2.0 * (h_term.T @ q_f @ h_term + np.diag(r) / n)
    grad_map = 2.0 * h_term.T @ q_f @ e_map
    const_map = e_map.T @ q_f @ e_map

    rows: list[np.ndarray] = []
    lo_maps: list[np.ndarray] = []
    up_maps: list[np.ndarray] = []
    lo_inf: list[float] = []
    up_inf: list[float] = []
    names: list[str] = []

    def add(row, lo_map, up_map, name, lo_is_inf=False, up_is_inf=False):
        rows.append(row)
        lo_maps.append(np.zeros(3) if lo_is_inf else np.asarray(lo_map, dtype=float))
        up_maps.append(np.zeros(3) if up_is_inf else np.asarray(up_map, dtype=float))
        lo_inf.append(-math.inf if lo_is_inf else 0.0)
        up_inf.append(math.inf if up_is_inf else 0.0)
        names.append(name)

    # Goal box on x_N (eqs. 3-4): bounds minus the free response.
    add(distance_gain[n], [-1.0, t * n, d_lo], [-1.0, t * n, d_hi], "goal distance d_N")
    # v_N has the goal speeds and the speed bounds: one row with the tighter of each.
    v_n_lo, v_n_hi = max(vf_lo, v_min), min(vf_hi, v_max)
    add(speed_gain[n], [0.0, -1.0, v_n_lo], [0.0, -1.0, v_n_hi], "goal speed and bounds v_N")
    for k in range(1, n):
        add(speed_gain[k], [0.0, -1.0, v_min], [0.0, -1.0, v_max], f"speed bounds v_{k}")
    # |Δv_k| ≤ β v_k  ⇔  Δv_k − β(v_k − v0) ≤ β v0  and  Δv_k + β(v_k − v0) ≥ −β v0.
    for k in range(n):
        unit = np.zeros(n)
        unit[k] = 1.0
        add(unit - beta * speed_gain[k], None, [0.0, beta, 0.0], f"Δv_{k} ≤ β v_{k}", True)
        add(unit + beta * speed_gain[k], [0.0, -beta, 0.0], None, f"Δv_{k} ≥ −β v_{k}", False, True)

    lo_maps, up_maps = np.array(lo_maps), np.array(up_maps)
    lo_inf, up_inf = np.array(lo_inf), np.array(up_inf)
    stacked_map = np.vstack([grad_map, lo_maps, up_maps, -lo_maps, up_maps])
    stacked_inf = np.concatenate([np.zeros(n), lo_inf, up_inf, -lo_inf, up_inf])
    g_rows = np.array(rows)

    def coeffs(c):
        return tuple(
            float(v) for v in (c[0, 0], 2 * c[0, 1], 2 * c[0, 2], c[1, 1], 2 * c[1, 2], c[2, 2])
        )

    # Without constraints the minimum is constant − ½ qᵀP⁻¹q, a lower bound on c(N).
    bound_map = const_map - 0.5 * grad_map.T @ np.linalg.solve(hessian, grad_map)
    for arr in (hessian, stacked_map, const_map, distance_gain, speed_gain):
        arr.setflags(write=False)
    return _Template(
        n_steps=n,
        hessian=np.asfortranarray(hessian),
        constraint_matrix=np.asfortranarray(g_rows),
        row_names=tuple(names),
        stacked_map=stacked_map,
        stacked_inf=stacked_inf,
        residual_matrix=np.vstack([g_rows, -g_rows]),
        const_map=const_map,
        const_coeffs=coeffs(const_map),
        bound_coeffs=coeffs(bound_map),
        distance_map=distance_map,
        distance_gain=distance_gain,
        speed_map=speed_map,
        speed_gain=speed_gain,
    )


def _check_start(distance_m: float, speed_mps: float) -> tuple[float, float]:
    d0 = check_range("distance_m", distance_m, 0.0, math.inf, low_open=True)
    v0 = check_range("speed_mps", speed_mps, 0.0, math.inf, low_open=True)
    return d0, v0


def _check_params(params: ApproachParams) -> ApproachParams:
    if not isinstance(params, ApproachParams):
        raise ValueError(f"params must be an ApproachParams, got {params!r}")
    return params


def _check_steps(n_steps: int, params: ApproachParams) -> int:
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)):
        raise ValueError(f"n_steps must be an integer in [1, {params.max_steps}], got {n_steps!r}")
    n = int(n_steps)
    if not 1 <= n <= params.max_steps:
        raise ValueError(f"n_steps must be an integer in [1, {params.max_steps}], got {n_steps!r}")
    return n


def build_approach_qp(
    d0: float, v0: float, n_steps: int, params: ApproachParams = ApproachParams()
) -> ApproachQP:
    """The condensed QP of an N-stride approach from (d0, v0) (eqs. 2-7).

    Args:
        d0: Distance to the obstacle at the start of the current stride, m (> 0).
        v0: Forward speed at the start of the current stride, m/s (> 0).
        n_steps: Horizon N, in [1, ``params.max_steps``].
        params: Approach parameters (Table I).

    Returns:
        The QP's matrices, bounds and state predictions, ready for any solver.

    Raises:
        ValueError: On a non-finite or non-positive start or an invalid horizon.
    """
    params = _check_params(params)
    d0, v0 = _check_start(d0, v0)
    n = _check_steps(n_steps, params)
    tpl = _template(params, n)
    theta = np.array([d0, v0, 1.0])
    stacked = tpl.stacked_map @ theta + tpl.stacked_inf
    m = tpl.constraint_matrix.shape[0]
    return ApproachQP(
        n_steps=n,
        hessian=np.array(tpl.hessian),
        gradient=stacked[:n].copy(),
        constant=float(theta @ tpl.const_map @ theta),
        constraint_matrix=np.array(tpl.constraint_matrix),
        lower=stacked[n : n + m].copy(),
        upper=stacked[n + m : n + 2 * m].copy(),
        distance_offset=tpl.distance_map @ theta,
        distance_gain=np.array(tpl.distance_gain),
        speed_offset=tpl.speed_map @ theta,
        speed_gain=np.array(tpl.speed_gain),
        row_names=tpl.row_names,
    )


# --------------------------------------------------------------------------- PIQP workspace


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


def _solution(*fields: object) -> HorizonSolution:
    # The fields in order, without the named tuple's keyword-parsing __new__ (µs per QP).
    return _TUPLE_NEW(HorizonSolution, fields)


_TUPLE_NEW = tuple.__new__


class HorizonWorkspace:
    """A PIQP dense solver for one horizon N, set up once and updated per start.

    P and G depend only on N and the parameters, so after the first call only
    the gradient and the row bounds are passed to PIQP (``update``).
    """

    def __init__(self, params: ApproachParams, n_steps: int) -> None:
        """Prepare the workspace; the PIQP setup itself happens at the first solve."""
        self.params = _check_params(params)
        self.n_steps = n = _check_steps(n_steps, params)
        self._tpl = self.template = tpl = _template(self.params, self.n_steps)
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
                return _solution(n, False, _EMPTY, math.inf, status.name, iterations)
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
            return HorizonSolution(n, False, _EMPTY, math.inf, name, iterations)
        c = tpl.const_coeffs  # constant term θᵀCθ, in plain floats
        constant = (c[0] * d0 + c[1] * v0 + c[2]) * d0 + (c[3] * v0 + c[4]) * v0 + c[5]
        return _solution(n, True, z, objective + constant, "PIQP_SOLVED", iterations)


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
                if len(_WORKSPACES) >= _CACHE_LIMIT:
                    _WORKSPACES.clear()  # a studio session sweeping parameters
                ws = _WORKSPACES[key] = HorizonWorkspace(params, n_steps)
    return ws


class _Workspaces:
    """The workspaces of one parameter set by horizon, without hashing the params per QP."""

    def __init__(self, params: ApproachParams) -> None:
        self.params = params
        self._by_n: list[HorizonWorkspace | None] = [None] * (params.max_steps + 1)
        self.powers = _scalar_powers(params)
        self.goal_distance = float(params.goal_center[0])
        self._limits: dict[int, tuple[tuple[float, ...], tuple[float, ...]]] = {}
        self.range_tables: tuple[np.ndarray, ...] | None = None  # see _range_tables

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
_LAST_TABLE: _Workspaces | None = None


def _workspaces(params: ApproachParams) -> _Workspaces:
    global _LAST_TABLE
    table = _LAST_TABLE
    if table is None or table.params is not params:
        table = _LAST_TABLE = _Workspaces(params)
    return table


# --------------------------------------------------------------------------- horizon range


@lru_cache(maxsize=64)
def _power_tables(params: ApproachParams) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(params.max_steps + 1, dtype=float)
    return (1.0 + params.beta) ** k, (1.0 - params.beta) ** k


def horizon_range(
    distance_m: float, speed_mps: float, params: ApproachParams = ApproachParams()
) -> tuple[list[int], str]:
    """Every horizon N ≤ ``max_steps`` that the speed limits do not rule out (eq. 8).

    Eq. (8) with T*: the distance covered in N strides lies between T* times the
    sums of the smallest and largest possible stride speeds. Speeds are bounded
    by the limits v̲, v̄, by β from v0 forwards (v0 (1 ± β)^i) and by β from the
    goal speeds backwards (v_F / (1 ± β)^{N−i}); each stride's average speed is
    (v_i + v_{i+1})/2. This is a necessary condition, so the range holds every
    feasible N (and possibly a few infeasible ones, which the QP rejects).

    Args:
        distance_m: d0, m (> 0).
        speed_mps: v0, m/s (> 0).
        params: Approach parameters.

    Returns:
        The candidate horizons in increasing order, and a reason when there are none.
    """
    params = _check_params(params)
    d0, v0 = _check_start(distance_m, speed_mps)
    return _horizon_range(d0, v0, params)


def _range_tables(params: ApproachParams) -> tuple[np.ndarray, ...]:
    """The parts of :func:`horizon_range`'s arrays free of (d0, v0), computed once.

    Rows: horizon N = 1…n_max; columns: stride start i = 0…n_max. max and min are
    exact, so bounds grouped differently from the per-call expression are the same bits.
    """
    t_max = params.max_steps
    (vf_lo, vf_hi), (v_min, v_max) = params.goal_speed_mps, params.speed_bounds_mps
    up, down = _power_tables(params)
    n = np.arange(1, t_max + 1)[:, None]
    i = np.arange(t_max + 1)[None, :]
    valid = i <= n
    back = np.clip(n - i, 0, t_max)
    floor = np.maximum(v_min, vf_lo / up[back])
    ceiling = np.minimum(v_max, vf_hi / down[back])
    floor = np.where(i == n, np.maximum(floor, vf_lo), floor)
    ceiling = np.where(i == n, np.minimum(ceiling, vf_hi), ceiling)
    last = (np.arange(t_max), np.arange(1, t_max + 1))
    return down[i], up[i], floor, ceiling, valid, ~valid, last


def _horizon_range(d0: float, v0: float, params: ApproachParams) -> tuple[list[int], str]:
    t, n_max = params.step_period_s, params.max_steps
    d_lo, d_hi = params.goal_distance_m
    table = _workspaces(params)
    if table.range_tables is None:
        table.range_tables = _range_tables(params)
    down_i, up_i, floor, ceiling, valid, invalid, last = table.range_tables
    low = np.maximum(v0 * down_i, floor)
    high = np.minimum(v0 * up_i, ceiling)
    low[:, 0] = high[:, 0] = v0  # the current speed is given
    speeds_ok = np.all((low <= high + 1e-12) | invalid, axis=1)
    low = np.where(valid, low, 0.0)
    high = np.where(valid, high, 0.0)
    # Σ_{k<N} ((1 − κ) v_k + κ v_{k+1}) = Σ_{k≤N} v_k − κ v_0 − (1 − κ) v_N; with
    # 0 ≤ κ ≤ 1 every weight is ≥ 0, so the bounds of the speeds bound the distance.
    kappa = params.speed_change_travel
    v_n_low = low[last]
    v_n_high = high[last]
    shortest = t * (low.sum(axis=1) - kappa * v0 - (1.0 - kappa) * v_n_low)
    longest = t * (high.sum(axis=1) - kappa * v0 - (1.0 - kappa) * v_n_high)
    tol = 1e-9
    not_too_close = shortest <= d0 - d_lo + tol
    not_too_far = longest >= d0 - d_hi - tol
    ok = speeds_ok & not_too_close & not_too_far
    horizons = [int(k) for k in np.flatnonzero(ok) + 1]
    if horizons:
        return horizons, ""
    if not not_too_close[0]:
        reason = (
            f"too close: d0 = {d0:.3f} m at v0 = {v0:.3f} m/s; even braking by β = "
            f"{params.beta:g} per stride the robot covers {shortest[0]:.3f} m in one stride "
            f"and cannot stop in the goal box d_F ≥ {d_lo:g} m"
        )
    elif not not_too_far[-1]:
        reason = (
            f"too far for the horizon range: d0 = {d0:.3f} m needs more than max_steps = "
            f"{n_max} strides at v0 = {v0:.3f} m/s (at most {longest[-1]:.3f} m reachable)"
        )
    else:
        reason = (
            f"no horizon N ≤ {n_max} satisfies the speed limits and the goal box from "
            f"d0 = {d0:.3f} m, v0 = {v0:.3f} m/s"
        )
    return [], reason


def horizon_possible(n_steps: int, d0: float, v0: float, params: ApproachParams) -> bool:
    """Whether horizon N passes the test of :func:`horizon_range` (one N, plain floats).

    The same necessary condition, for walking the horizon one step at a time
    without building the whole range. Inputs are not validated.
    """
    return _horizon_test(n_steps, d0, v0, params, 1e-12, 1e-9)


# A window horizon failing the test of horizon_range by more than these margins is
# infeasible by more than anything PIQP's tolerances (FEASIBILITY_TOL on each row) could
# accept, so plan_approach records it as infeasible without a QP: the same c(N) = ∞ that
# PIQP would return, in a few µs instead of ~5 interior-point iterations.
_SCREEN_SPEED_TOL = 1e-5  # m/s
_SCREEN_DISTANCE_TOL = 1e-3  # m


@lru_cache(maxsize=64)
def _scalar_powers(params: ApproachParams) -> tuple[tuple[float, ...], tuple[float, ...]]:
    # Python's float ** (not NumPy's), so the test is bit for bit the per-stride one.
    k = range(params.max_steps + 1)
    return tuple((1.0 + params.beta) ** i for i in k), tuple((1.0 - params.beta) ** i for i in k)


def _horizon_test(
    n_steps: int, d0: float, v0: float, params: ApproachParams, speed_tol: float, dist_tol: float
) -> bool:
    """The test of :func:`horizon_possible` with the given margins (speeds, distance)."""
    table = _workspaces(params)
    up, down = table.powers
    floor, ceiling = table.speed_limits(n_steps)
    kappa = params.speed_change_travel
    k1 = 1.0 - kappa
    shortest = longest = 0.0
    prev_low = prev_high = v0
    for i in range(1, n_steps + 1):
        # max(v_min, v0 (1 − β)^i, v̲_F / (1 + β)^(N−i)) with the part free of v0 cached
        # (max and min are exact, so grouping them differently changes no bit).
        low = v0 * down[i]
        a = floor[i]
        if a > low:
            low = a
        high = v0 * up[i]
        a = ceiling[i]
        if a < high:
            high = a
        if low > high + speed_tol:
            return False
        shortest += k1 * prev_low + kappa * low
        longest += k1 * prev_high + kappa * high
        prev_low, prev_high = low, high
    t = params.step_period_s
    d_lo, d_hi = params.goal_distance_m
    return t * shortest <= d0 - d_lo + dist_tol and t * longest >= d0 - d_hi - dist_tol


def paper_horizon_bounds(distance_m: float, params: ApproachParams = ApproachParams()) -> tuple:
    """Eq. (8) exactly as printed, with T*: ⌈(d0 − d̄_F)/(v̄_F T*)⌉ … ⌊(d0 − d̲_F)/(v̲_F T*)⌋.

    Kept for comparison only; see the module docstring for why the planner
    uses :func:`horizon_range` instead.
    """
    params = _check_params(params)
    d0 = check_range("distance_m", distance_m, 0.0, math.inf, low_open=True)
    t = params.step_period_s
    (d_lo, d_hi), (vf_lo, vf_hi) = params.goal_distance_m, params.goal_speed_mps
    return (
        max(1, math.ceil((d0 - d_hi) / (vf_hi * t))),
        math.floor((d0 - d_lo) / (vf_lo * t)),
    )


def estimate_horizon(
    distance_m: float, speed_mps: float, params: ApproachParams = ApproachParams()
) -> int:
    """N̂ = round((d0 − d_F^d)/(v0 T*)) (eq. 9), clipped to [1, max_steps]; halves round up."""
    d0, v0 = _check_start(distance_m, speed_mps)
    return _estimate(d0, v0, params)


def _estimate(d0: float, v0: float, params: ApproachParams) -> int:
    n_hat = math.floor((d0 - _workspaces(params).goal_distance) / (v0 * params.step_period_s) + 0.5)
    return min(max(n_hat, 1), params.max_steps)


# --------------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class ApproachPlan:
    """The approach chosen by the multiple-horizon MPC (Sec. IV).

    Attributes:
        feasible: Whether some horizon has a feasible approach.
        n_steps: N*, strides until the jump stride starts (0 when infeasible).
        speed_changes_mps: Δv*_0 … Δv*_{N*−1}.
        distances_m: Predicted distance to the obstacle at stride starts 0…N*.
        speeds_mps: Predicted speed at stride starts 0…N*.
        cost: c(N*), ∞ when infeasible.
        costs_by_horizon: c(N) for every horizon tried, ∞ when infeasible.
        reason: Why there is no plan ("" when feasible).
        solve_time_s: Wall time of the whole decision.
        search: How the plan was found: "window", "estimate" (N̂ was best),
            "estimate+walk" (the window was extended), "estimate→exhaustive"
            (nothing feasible in the window) or "exhaustive".
        pruned_horizons: Horizons skipped with ``prune=True`` because their
            unconstrained minimum already exceeds the best c(N) found.
    """

    feasible: bool
    n_steps: int
    speed_changes_mps: np.ndarray
    distances_m: np.ndarray
    speeds_mps: np.ndarray
    cost: float
    costs_by_horizon: dict[int, float] = field(default_factory=dict)
    reason: str = ""
    solve_time_s: float = 0.0
    search: str = "estimate"
    pruned_horizons: tuple[int, ...] = ()

    @property
    def next_distance_m(self) -> float:
        """Predicted distance at the next stride start, d0 − T*(v0 + Δv*_0/2) (Sec. V-C)."""
        return float(self.distances_m[1]) if self.feasible else math.nan

    @property
    def next_speed_mps(self) -> float:
        """Speed commanded for the next stride start, v0 + Δv*_0."""
        return float(self.speeds_mps[1]) if self.feasible else math.nan

    @property
    def jump_next(self) -> bool:
        """The paper plans a jump when N* ≤ 2 (precautionary at N* = 2, Sec. V-C)."""
        return self.feasible and self.n_steps <= 2


def predict_next_state(
    distance_m: float,
    speed_mps: float,
    speed_change_mps: float,
    params: ApproachParams = ApproachParams(),
) -> tuple[float, float]:
    """One stride of eq. (2): (d0 − T*(v0 + κ Δv), v0 + Δv), κ = ``speed_change_travel``.

    This is the state the jump planner starts from (Sec. V-C passes
    d0 − v0 T* − ½ Δv0* T*, κ = ½); ``ApproachPlan.next_distance_m`` is the same number.
    """
    d0 = check_finite("distance_m", distance_m)
    v0 = check_finite("speed_mps", speed_mps)
    dv = check_finite("speed_change_mps", speed_change_mps)
    t = params.step_period_s
    return d0 - t * (v0 + params.speed_change_travel * dv), v0 + dv


@lru_cache(maxsize=64)
def _bound_table(params: ApproachParams) -> tuple[tuple[float, ...], ...]:
    return tuple(_template(params, n).bound_coeffs for n in range(1, params.max_steps + 1))


def _lower_bound(params: ApproachParams, n: int, d0: float, v0: float) -> float:
    c = _bound_table(params)[n - 1]
    return (c[0] * d0 + c[1] * v0 + c[2]) * d0 + (c[3] * v0 + c[4]) * v0 + c[5]


class _Search:
    """The horizons solved so far, the best of them, and (optionally) pruning."""

    def __init__(self, d0: float, v0: float, params: ApproachParams, prune: bool) -> None:
        self.d0, self.v0, self.params, self.prune = d0, v0, params, prune
        self.workspaces = _workspaces(params)
        self.solutions: dict[int, HorizonSolution] = {}
        self.pruned: set[int] = set()
        self.best: HorizonSolution | None = None

    def solve(self, n: int, screen: bool = False) -> None:
        """Solve horizon n unless done already or, pruning, it cannot beat the best.

        With ``screen``, a horizon the test of :func:`horizon_range` rules out (with
        margins) is recorded as infeasible without solving its QP.
        """
        if n in self.solutions or n in self.pruned:
            return
        if self.prune and self.best is not None:
            bound = _lower_bound(self.params, n, self.d0, self.v0)
            if bound - 1e-9 * (1.0 + abs(bound)) >= self.best.cost:  # margin for rounding
                self.pruned.add(n)
                return
        if screen and not _horizon_test(
            n, self.d0, self.v0, self.params, _SCREEN_SPEED_TOL, _SCREEN_DISTANCE_TOL
        ):
            self.solutions[n] = HorizonSolution(
                n, False, _EMPTY, math.inf, "SCREENED_INFEASIBLE", 0
            )
            return
        sol = self.workspaces[n].solve(self.d0, self.v0)
        self.solutions[n] = sol
        if sol.feasible and (self.best is None or sol.cost < self.best.cost):
            self.best = sol

    def solve_all(self, horizons: Sequence[int], screen: bool = False) -> None:
        """Solve every horizon, pruning (when on) in the given order."""
        for n in horizons:
            self.solve(n, screen)

    def branch_and_bound(self) -> None:
        """Every horizon 1…max_steps best bound first; skip those eq. (8) rules out."""
        p, d0, v0 = self.params, self.d0, self.v0
        bounds = sorted(
            ((c[0] * d0 + c[1] * v0 + c[2]) * d0 + (c[3] * v0 + c[4]) * v0 + c[5], n)
            for n, c in enumerate(_bound_table(p), start=1)
        )
        for bound, n in bounds:
            if n in self.solutions or n in self.pruned:
                continue
            if self.best is not None and bound - 1e-9 * (1.0 + abs(bound)) >= self.best.cost:
                self.pruned.update(m for _, m in bounds if m not in self.solutions)
                return  # sorted: no later horizon can beat the best either
            if horizon_possible(n, d0, v0, p):
                self.solve(n)


def plan_approach(
    distance_m: float,
    speed_mps: float,
    params: ApproachParams = ApproachParams(),
    search: str = "estimate",
    *,
    prune: bool = False,
) -> ApproachPlan:
    """Choose the number of strides and the speed changes before the jump (Sec. IV-B).

    Searches:

    - ``"window"``: exactly the paper's N̂ − 1, N̂, N̂ + 1 (eq. 9).
    - ``"estimate"`` (default): the same window; when its best horizon is on
      the window's edge, the window is extended one horizon at a time in that
      direction until c(N) rises again (or leaves :func:`horizon_range`), and
      when none of the three is feasible every horizon of the range is tried.
      The bare window misses N* on 430 of the 2064 feasible cells of the
      Fig. 4 grid (d0 = 1…8 m, v0 = 1…4 m/s in 0.1 steps): slow (v0 ≤ 2 m/s)
      and fast (v0 ≥ 3.3 m/s) starts, where the goal box forces a speed change
      that (9), using v0 alone, ignores (off by up to 9 strides). The extended
      search agrees with the exhaustive one on every cell, with 3.8 QPs on
      average.
    - ``"exhaustive"``: every horizon of :func:`horizon_range` (eq. 8).

    Args:
        distance_m: d0, distance to the obstacle at the current stride start, m (> 0).
        speed_mps: v0, forward speed at the current stride start, m/s (> 0).
        params: Approach parameters (Table I).
        search: ``"estimate"``, ``"window"`` or ``"exhaustive"``.
        prune: Skip a horizon whose unconstrained minimum (a closed-form lower
            bound on c(N)) is no better than the best c(N) already found; the
            exhaustive search then runs best-bound first over 1…max_steps
            (branch and bound), testing eq. (8) only for horizons it solves. N*, Δv* and c(N*) are
            unchanged (tested on the Fig. 4 grid); fewer QPs are solved, and the
            skipped horizons are listed in ``pruned_horizons`` instead of
            ``costs_by_horizon``.

    Returns:
        The plan; an infeasible start gives ``feasible=False`` with a reason.

    Raises:
        ValueError: On a non-finite or non-positive start, bad params or search.
    """
    start = time.perf_counter()
    params = _check_params(params)
    d0, v0 = distance_m, speed_mps
    # The loop's plain positive floats skip the general checks (µs each); NaN fails both.
    plain = type(d0) is float and type(v0) is float
    if not (plain and 0.0 < d0 < math.inf and 0.0 < v0 < math.inf):
        d0, v0 = _check_start(distance_m, speed_mps)
    if search not in SEARCHES:
        raise ValueError(f"search must be one of {SEARCHES}, got {search!r}")
    run = _Search(d0, v0, params, bool(prune))
    used = search
    if search != "exhaustive":
        n_hat = _estimate(d0, v0, params)
        lo, hi = max(n_hat - 1, 1), min(n_hat + 1, params.max_steps)
        # N̂ first: with pruning, the likeliest optimum makes the best incumbent.
        run.solve_all([n_hat] + [n for n in (n_hat - 1, n_hat + 1) if lo <= n <= hi], True)
        if search == "window" and run.best is None:
            reason = (
                f"no feasible horizon in the window N = {lo}…{hi} of eq. (9) from "
                f"d0 = {d0:.3f} m, v0 = {v0:.3f} m/s"
            )
            return _plan(d0, v0, params, run, reason, start, used)
        if search == "window" or (run.best is not None and run.best.n_steps == n_hat):
            return _plan(d0, v0, params, run, "", start, used)
        if run.best is not None:
            # The window's best is on its edge, so c(N) may keep falling outside
            # it: extend one horizon at a time until the optimum is bracketed.
            used = "estimate+walk"
            step = -1 if run.best.n_steps == lo else 1
            n = run.best.n_steps + step
            while 1 <= n <= params.max_steps and horizon_possible(n, d0, v0, params):
                before = run.best
                run.solve(n)
                if run.best is before:
                    break
                n += step
            return _plan(d0, v0, params, run, "", start, used)
    if search == "estimate":
        used = "estimate→exhaustive"
    if prune:
        run.branch_and_bound()
        horizons, reason = ([], "") if run.best is not None else horizon_range(d0, v0, params)
    else:
        horizons, reason = _horizon_range(d0, v0, params)
        run.solve_all(horizons)
    if run.best is None and not reason:
        tried = sorted(run.solutions)
        reason = (
            f"every horizon tried (N = {tried[0]}…{tried[-1]}) is infeasible "
            f"from d0 = {d0:.3f} m, v0 = {v0:.3f} m/s"
        )
    return _plan(d0, v0, params, run, reason, start, used)


def _plan(
    d0: float,
    v0: float,
    params: ApproachParams,
    run: _Search,
    reason: str,
    start: float,
    used: str,
) -> ApproachPlan:
    costs = {n: run.solutions[n].cost for n in sorted(run.solutions)}
    pruned = tuple(sorted(run.pruned))
    best = run.best
    if best is None:
        return ApproachPlan(
            feasible=False,
            n_steps=0,
            speed_changes_mps=np.empty(0),
            distances_m=np.array([d0]),
            speeds_mps=np.array([v0]),
            cost=math.inf,
            costs_by_horizon=costs,
            reason=reason,
            solve_time_s=time.perf_counter() - start,
            search=used,
            pruned_horizons=pruned,
        )
    tpl = run.workspaces[best.n_steps].template
    theta = np.array([d0, v0, 1.0])
    z = best.speed_changes_mps
    return ApproachPlan(
        feasible=True,
        n_steps=best.n_steps,
        speed_changes_mps=z,
        distances_m=tpl.distance_map @ theta + tpl.distance_gain @ z,
        speeds_mps=tpl.speed_map @ theta + tpl.speed_gain @ z,
        cost=best.cost,
        costs_by_horizon=costs,
        reason="",
        solve_time_s=time.perf_counter() - start,
        search=used,
        pruned_horizons=pruned,
    )


def approach_map(
    d0_grid: Sequence[float],
    v0_grid: Sequence[float],
    params: ApproachParams = ApproachParams(),
    search: str = "exhaustive",
) -> tuple[np.ndarray, np.ndarray]:
    """N* and c(N*) over a grid of starts: the data of Fig. 4.

    Args:
        d0_grid: Distances d0, m (each > 0).
        v0_grid: Speeds v0, m/s (each > 0).
        params: Approach parameters.
        search: The horizon search, as in :func:`plan_approach`.

    Returns:
        ``(n_star, cost)``, each of shape (len(d0_grid), len(v0_grid)) with
        ``[i, j]`` the start (d0_grid[i], v0_grid[j]); n_star is 0 and cost ∞
        where no approach is feasible.

    Raises:
        ValueError: On an empty grid or an invalid entry.
    """
    d0s = np.asarray(d0_grid, dtype=float).ravel()
    v0s = np.asarray(v0_grid, dtype=float).ravel()
    if d0s.size == 0 or v0s.size == 0:
        raise ValueError(f"d0_grid and v0_grid must be non-empty, got {d0s.size} and {v0s.size}")
    for name, values in (("d0_grid", d0s), ("v0_grid", v0s)):
        for k, value in enumerate(values):
            check_range(f"{name}[{k}]", value, 0.0, math.inf, low_open=True)
    n_star = np.zeros((d0s.size, v0s.size), dtype=int)
    cost = np.full((d0s.size, v0s.size), math.inf)
    for a, d in enumerate(d0s):
        for b, v in enumerate(v0s):
            # Pruning leaves N* and c(N*) unchanged and skips most QPs.
            plan = plan_approach(d, v, params, search, prune=True)
            if plan.feasible:
                n_star[a, b] = plan.n_steps
                cost[a, b] = plan.cost
    return n_star, cost
