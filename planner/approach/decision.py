"""The multiple-horizon decision (Sec. IV-B): which N, and the plan it gives.

:func:`plan_approach` solves the QP of a few horizons (:mod:`.workspace`) and keeps
the cheapest; the searches are described there. :func:`approach_map` runs it over a
grid of starts (the data of Fig. 4).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from planner.approach.plan import ApproachPlan
from planner.approach.qp import check_params, check_start, template
from planner.approach.reach import (
    SCREEN_DISTANCE_TOL,
    SCREEN_SPEED_TOL,
    candidate_horizons,
    horizon_estimate,
    horizon_possible,
    horizon_range,
    horizon_test,
)
from planner.approach.workspace import EMPTY, HorizonSolution, workspaces_of
from planner.params import ApproachParams, check_range

SEARCHES = ("estimate", "window", "exhaustive")


@lru_cache(maxsize=64)
def _bound_table(params: ApproachParams) -> tuple[tuple[float, ...], ...]:
    """The lower-bound coefficients of every horizon 1…max_steps."""
    return tuple(template(params, n).bound_coeffs for n in range(1, params.max_steps + 1))


def _lower_bound(params: ApproachParams, n: int, d0: float, v0: float) -> float:
    """The unconstrained minimum of horizon n's QP, a lower bound on c(N)."""
    c = _bound_table(params)[n - 1]
    return (c[0] * d0 + c[1] * v0 + c[2]) * d0 + (c[3] * v0 + c[4]) * v0 + c[5]


class _Search:
    """The horizons solved so far, the best of them, and (optionally) pruning."""

    def __init__(self, d0: float, v0: float, params: ApproachParams, prune: bool) -> None:
        self.d0, self.v0, self.params, self.prune = d0, v0, params, prune
        self.workspaces = workspaces_of(params)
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
        if screen and not horizon_test(
            n, self.d0, self.v0, self.params, SCREEN_SPEED_TOL, SCREEN_DISTANCE_TOL
        ):
            self.solutions[n] = HorizonSolution(n, False, EMPTY, math.inf, "SCREENED_INFEASIBLE", 0)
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
    params = check_params(params)
    d0, v0 = distance_m, speed_mps
    # The loop's plain positive floats skip the general checks (µs each); NaN fails both.
    plain = type(d0) is float and type(v0) is float
    if not (plain and 0.0 < d0 < math.inf and 0.0 < v0 < math.inf):
        d0, v0 = check_start(distance_m, speed_mps)
    if search not in SEARCHES:
        raise ValueError(f"search must be one of {SEARCHES}, got {search!r}")
    run = _Search(d0, v0, params, bool(prune))
    if search != "exhaustive":
        done = _search_window(run, search)
        if done is not None:
            reason, used = done
            return _plan(d0, v0, params, run, reason, start, used)
    used = "estimate→exhaustive" if search == "estimate" else search
    return _plan(d0, v0, params, run, _search_all(run), start, used)


def _search_window(run: _Search, search: str) -> tuple[str, str] | None:
    """The window N̂ − 1, N̂, N̂ + 1 of eq. (9), walked on from its edge for ``"estimate"``.

    Returns:
        (reason, search used) when the window decides, None when the estimate
        search must fall back to every horizon (nothing feasible in the window).
    """
    d0, v0, params = run.d0, run.v0, run.params
    n_hat = horizon_estimate(d0, v0, params)
    lo, hi = max(n_hat - 1, 1), min(n_hat + 1, params.max_steps)
    # N̂ first: with pruning, the likeliest optimum makes the best incumbent.
    run.solve_all([n_hat] + [n for n in (n_hat - 1, n_hat + 1) if lo <= n <= hi], True)
    if search == "window" and run.best is None:
        reason = (
            f"no feasible horizon in the window N = {lo}…{hi} of eq. (9) from "
            f"d0 = {d0:.3f} m, v0 = {v0:.3f} m/s"
        )
        return reason, search
    if search == "window" or (run.best is not None and run.best.n_steps == n_hat):
        return "", search
    if run.best is None:
        return None
    # The window's best is on its edge, so c(N) may keep falling outside
    # it: extend one horizon at a time until the optimum is bracketed.
    step = -1 if run.best.n_steps == lo else 1
    n = run.best.n_steps + step
    while 1 <= n <= params.max_steps and horizon_possible(n, d0, v0, params):
        before = run.best
        run.solve(n)
        if run.best is before:
            break
        n += step
    return "", "estimate+walk"


def _search_all(run: _Search) -> str:
    """Every horizon of eq. (8) (best bound first when pruning); why none is feasible."""
    d0, v0, params = run.d0, run.v0, run.params
    if run.prune:
        run.branch_and_bound()
        horizons, reason = ([], "") if run.best is not None else horizon_range(d0, v0, params)
    else:
        horizons, reason = candidate_horizons(d0, v0, params)
        run.solve_all(horizons)
    if run.best is None and not reason:
        tried = sorted(run.solutions)
        reason = (
            f"every horizon tried (N = {tried[0]}…{tried[-1]}) is infeasible "
            f"from d0 = {d0:.3f} m, v0 = {v0:.3f} m/s"
        )
    return reason


def _plan(
    d0: float,
    v0: float,
    params: ApproachParams,
    run: _Search,
    reason: str,
    start: float,
    used: str,
) -> ApproachPlan:
    """The plan of the search's best horizon, or the infeasible plan with its reason."""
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
