"""The condensed approach QP of one horizon N (eqs. 2-7).

The states are condensed out: the decision vector is z = (Δv_0 … Δv_{N−1})
and every predicted state is affine in z and in θ = (d0, v0, 1). The Hessian and
the constraint matrix depend only on N and the parameters, so they are built once
per horizon (:func:`template`), with affine maps that give the gradient, the row
bounds, the constant and the states of any start in one small product each.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from planner.params import ApproachParams, check_range

CACHE_LIMIT = 256  # templates and workspaces kept (one per parameter set and horizon)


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
class Template:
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


def _state_maps(n: int, params: ApproachParams) -> tuple[np.ndarray, ...]:
    """(distance_gain, speed_gain, distance_map, speed_map) of the stride starts 0…N.

    v_i = v0 + Σ_{j<i} Δv_j and d_i = d0 − T* i v0 − T* Σ_{j<i} (i − j − 1 + κ) Δv_j
    (eq. 2 unrolled; paper κ = ½).
    """
    t = params.step_period_s
    kappa = params.speed_change_travel
    i = np.arange(n + 1, dtype=float)[:, None]
    j = np.arange(n, dtype=float)[None, :]
    below = j < i
    speed_gain = below.astype(float)
    distance_gain = np.where(below, -t * (i - j - 1.0 + kappa), 0.0)
    distance_map = np.column_stack([np.ones(n + 1), -t * i[:, 0], np.zeros(n + 1)])
    speed_map = np.column_stack([np.zeros(n + 1), np.ones(n + 1), np.zeros(n + 1)])
    return distance_gain, speed_gain, distance_map, speed_map


def _cost_maps(
    n: int, params: ApproachParams, distance_gain: np.ndarray, speed_gain: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(hessian, grad_map, const_map) of the cost, with terminal error e = E θ + H z."""
    t = params.step_period_s
    q_f = np.asarray(params.q_final, dtype=float)
    d_goal, v_goal = params.goal_center
    h_term = np.vstack([distance_gain[n], speed_gain[n]])
    e_map = np.array([[1.0, -t * n, -d_goal], [0.0, 1.0, -v_goal]])
    r = input_weights(n, params)
    hessian = 2.0 * (h_term.T @ q_f @ h_term + np.diag(r) / n)
    grad_map = 2.0 * h_term.T @ q_f @ e_map
    const_map = e_map.T @ q_f @ e_map
    return hessian, grad_map, const_map


class _Rows:
    """The constraint rows being collected, with the affine maps of their bounds."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []
        self.lo_maps: list[np.ndarray] = []
        self.up_maps: list[np.ndarray] = []
        self.lo_inf: list[float] = []
        self.up_inf: list[float] = []
        self.names: list[str] = []

    def add(self, row, lo_map, up_map, name, lo_is_inf=False, up_is_inf=False) -> None:
        """One row: G row, lower and upper bound maps of θ, name, one-sided flags."""
        self.rows.append(row)
        self.lo_maps.append(np.zeros(3) if lo_is_inf else np.asarray(lo_map, dtype=float))
        self.up_maps.append(np.zeros(3) if up_is_inf else np.asarray(up_map, dtype=float))
        self.lo_inf.append(-math.inf if lo_is_inf else 0.0)
        self.up_inf.append(math.inf if up_is_inf else 0.0)
        self.names.append(name)


def _constraint_rows(
    n: int, params: ApproachParams, distance_gain: np.ndarray, speed_gain: np.ndarray
) -> _Rows:
    """The rows of G: goal box on x_N (eqs. 3-4), speed bounds, |Δv_k| ≤ β v_k.

    Each bound is the constraint's bound minus the free response, an affine map of θ.
    """
    t, beta = params.step_period_s, params.beta
    (d_lo, d_hi), (vf_lo, vf_hi) = params.goal_distance_m, params.goal_speed_mps
    v_min, v_max = params.speed_bounds_mps
    rows = _Rows()
    add = rows.add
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
    return rows


def _quadratic_coeffs(c: np.ndarray) -> tuple[float, ...]:
    """θᵀCθ as the plain-float coefficients of (c0 d + c1 v + c2) d + (c3 v + c4) v + c5."""
    return tuple(
        float(v) for v in (c[0, 0], 2 * c[0, 1], 2 * c[0, 2], c[1, 1], 2 * c[1, 2], c[2, 2])
    )


@lru_cache(maxsize=CACHE_LIMIT)
def template(params: ApproachParams, n_steps: int) -> Template:
    """The start-free parts of horizon ``n_steps``'s QP (built once per parameters and N)."""
    n = n_steps
    distance_gain, speed_gain, distance_map, speed_map = _state_maps(n, params)
    hessian, grad_map, const_map = _cost_maps(n, params, distance_gain, speed_gain)
    rows = _constraint_rows(n, params, distance_gain, speed_gain)

    lo_maps, up_maps = np.array(rows.lo_maps), np.array(rows.up_maps)
    lo_inf, up_inf = np.array(rows.lo_inf), np.array(rows.up_inf)
    stacked_map = np.vstack([grad_map, lo_maps, up_maps, -lo_maps, up_maps])
    stacked_inf = np.concatenate([np.zeros(n), lo_inf, up_inf, -lo_inf, up_inf])
    g_rows = np.array(rows.rows)

    # Without constraints the minimum is constant − ½ qᵀP⁻¹q, a lower bound on c(N).
    bound_map = const_map - 0.5 * grad_map.T @ np.linalg.solve(hessian, grad_map)
    for arr in (hessian, stacked_map, const_map, distance_gain, speed_gain):
        arr.setflags(write=False)
    return Template(
        n_steps=n,
        hessian=np.asfortranarray(hessian),
        constraint_matrix=np.asfortranarray(g_rows),
        row_names=tuple(rows.names),
        stacked_map=stacked_map,
        stacked_inf=stacked_inf,
        residual_matrix=np.vstack([g_rows, -g_rows]),
        const_map=const_map,
        const_coeffs=_quadratic_coeffs(const_map),
        bound_coeffs=_quadratic_coeffs(bound_map),
        distance_map=distance_map,
        distance_gain=distance_gain,
        speed_map=speed_map,
        speed_gain=speed_gain,
    )


def check_start(distance_m: float, speed_mps: float) -> tuple[float, float]:
    """The start (d0, v0) as floats, each finite and > 0."""
    d0 = check_range("distance_m", distance_m, 0.0, math.inf, low_open=True)
    v0 = check_range("speed_mps", speed_mps, 0.0, math.inf, low_open=True)
    return d0, v0


def check_params(params: ApproachParams) -> ApproachParams:
    """``params``, which must be an :class:`~planner.params.ApproachParams`."""
    if not isinstance(params, ApproachParams):
        raise ValueError(f"params must be an ApproachParams, got {params!r}")
    return params


def check_steps(n_steps: int, params: ApproachParams) -> int:
    """The horizon as an int in [1, ``params.max_steps``]."""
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
    params = check_params(params)
    d0, v0 = check_start(d0, v0)
    n = check_steps(n_steps, params)
    tpl = template(params, n)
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
