"""Which horizons can reach the goal box: the range of eq. (8) and the estimate of eq. (9).

Eq. (8) as printed divides by the goal-box speeds v̲_F, v̄_F; that is not a bound on
N when the intermediate speeds may exceed them, so :func:`horizon_range` writes it
with T* and bounds the speed of every stride by what the limits and β allow from v0
forwards and towards the goal box backwards (see :mod:`planner.approach`).
:func:`horizon_test` is the same necessary condition for one N in plain floats, with
margins; the search screens window horizons with it.
"""

from __future__ import annotations

import math

import numpy as np

from planner.approach.qp import check_params, check_start
from planner.approach.workspace import power_tables, workspaces_of
from planner.params import ApproachParams, check_range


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
    params = check_params(params)
    d0, v0 = check_start(distance_m, speed_mps)
    return candidate_horizons(d0, v0, params)


def range_tables(params: ApproachParams) -> tuple[np.ndarray, ...]:
    """The parts of :func:`horizon_range`'s arrays free of (d0, v0), computed once.

    Rows: horizon N = 1…n_max; columns: stride start i = 0…n_max. max and min are
    exact, so bounds grouped differently from the per-call expression are the same bits.
    """
    t_max = params.max_steps
    (vf_lo, vf_hi), (v_min, v_max) = params.goal_speed_mps, params.speed_bounds_mps
    up, down = power_tables(params)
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


def candidate_horizons(d0: float, v0: float, params: ApproachParams) -> tuple[list[int], str]:
    """:func:`horizon_range` of a validated start, its (d0, v0)-free arrays cached."""
    t, n_max = params.step_period_s, params.max_steps
    d_lo, d_hi = params.goal_distance_m
    table = workspaces_of(params)
    if table.range_tables is None:
        table.range_tables = range_tables(params)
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
    return horizon_test(n_steps, d0, v0, params, 1e-12, 1e-9)


# A window horizon failing the test of horizon_range by more than these margins is
# infeasible by more than anything PIQP's tolerances (FEASIBILITY_TOL on each row) could
# accept, so plan_approach records it as infeasible without a QP: the same c(N) = ∞ that
# PIQP would return, in a few µs instead of ~5 interior-point iterations.
SCREEN_SPEED_TOL = 1e-5  # m/s
SCREEN_DISTANCE_TOL = 1e-3  # m


def horizon_test(
    n_steps: int, d0: float, v0: float, params: ApproachParams, speed_tol: float, dist_tol: float
) -> bool:
    """The test of :func:`horizon_possible` with the given margins (speeds, distance)."""
    table = workspaces_of(params)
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
    params = check_params(params)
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
    d0, v0 = check_start(distance_m, speed_mps)
    return horizon_estimate(d0, v0, params)


def horizon_estimate(d0: float, v0: float, params: ApproachParams) -> int:
    """:func:`estimate_horizon` of a validated start."""
    n_hat = math.floor(
        (d0 - workspaces_of(params).goal_distance) / (v0 * params.step_period_s) + 0.5
    )
    return min(max(n_hat, 1), params.max_steps)
