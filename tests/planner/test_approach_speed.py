"""The approach MPC's fast paths against the implementation they replaced and an LP.

The speed work (reused buffers, positional PIQP updates, screening of window
horizons, no per-call validation of plain floats) must not change a decision:

- against ``planner/approach.py`` as of the last revision before it (loaded from
  git by ``bench/baseline.py``, as ``bench/bench_approach.py`` loads it), every plan
  agrees bit for bit (tolerance 0) on random starts, for all three searches and two
  parameter sets;
- every horizon the screen records as infeasible without a QP is infeasible for
  an independent LP (HiGHS) over the speed changes, with eq. (2) simulated
  stride by stride;
- a workspace's shared buffers give the same answers when two threads use it.
"""

from __future__ import annotations

import math
import subprocess
import threading

import numpy as np
import pytest
import scipy.optimize as so

from bench.baseline import APPROACH_BASELINE_REV, load_module_at
from planner import approach
from planner.approach import HorizonWorkspace, plan_approach, reach
from planner.params import ApproachParams

BASELINE_REV = APPROACH_BASELINE_REV  # main before the approach speed work
ROBOT = ApproachParams(
    speed_change_travel=0.0, goal_distance_m=(0.76, 0.86), goal_speed_mps=(2.4, 2.65)
)
PARAM_SETS = pytest.mark.parametrize("p", [ApproachParams(), ROBOT], ids=["paper", "robot"])


@pytest.fixture(scope="module")
def baseline():
    """The old module, or a skip when git or the revision is not at hand."""
    try:
        return load_module_at(BASELINE_REV, "planner/approach.py", "baseline_approach_test")
    except (OSError, subprocess.CalledProcessError) as err:
        pytest.skip(f"baseline revision {BASELINE_REV} not available from git: {err}")


def same_plan(a, b) -> bool:
    arrays = ("speed_changes_mps", "distances_m", "speeds_mps")
    return (
        a.feasible == b.feasible
        and a.n_steps == b.n_steps
        and all(np.array_equal(getattr(a, k), getattr(b, k)) for k in arrays)
        and (a.cost == b.cost or (math.isinf(a.cost) and math.isinf(b.cost)))
        and a.costs_by_horizon == b.costs_by_horizon
        and (a.search, a.reason, a.pruned_horizons) == (b.search, b.reason, b.pruned_horizons)
    )


@PARAM_SETS
def test_decisions_identical_to_the_baseline_revision_bit_for_bit(baseline, p):
    rng = np.random.default_rng(21)
    old_p = baseline.ApproachParams(**{k: getattr(p, k) for k in p.__dataclass_fields__})
    compared = feasible = 0
    for _ in range(700):
        d0, v0 = float(rng.uniform(0.3, 12.0)), float(rng.uniform(0.5, 4.5))
        for search in ("estimate", "window", "exhaustive"):
            new = plan_approach(d0, v0, p, search)
            old = baseline.plan_approach(d0, v0, old_p, search)
            assert same_plan(new, old), (d0, v0, search, new, old)
            compared += 1
            feasible += new.feasible
    # Both kinds of start were compared, with the screen active on many of them.
    assert compared == 2100 and 300 < feasible < compared - 300


@PARAM_SETS
def test_prune_and_numpy_inputs_identical_to_the_baseline(baseline, p):
    rng = np.random.default_rng(5)
    old_p = baseline.ApproachParams(**{k: getattr(p, k) for k in p.__dataclass_fields__})
    for _ in range(150):
        d0, v0 = rng.uniform(0.5, 9.0), rng.uniform(0.8, 4.2)  # np.float64: the checked path
        for search in ("estimate", "exhaustive"):
            new = plan_approach(d0, v0, p, search, prune=True)
            old = baseline.plan_approach(d0, v0, old_p, search, prune=True)
            assert same_plan(new, old), (d0, v0, search)
    assert same_plan(plan_approach(4, 2, p), baseline.plan_approach(4, 2, old_p))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0, 0.0])
def test_the_fast_path_still_rejects_bad_starts(bad):
    with pytest.raises(ValueError, match="distance_m"):
        plan_approach(bad, 2.4)
    with pytest.raises(ValueError, match="speed_mps"):
        plan_approach(4.0, bad)


def lp_feasible(d0, v0, n, p):
    """Whether some Δv meets every constraint of horizon n: HiGHS on eq. (2) unrolled."""
    t, beta, kappa = p.step_period_s, p.beta, p.speed_change_travel

    # States are affine in Δv: build the maps by simulating unit responses.
    def states(dv):
        d, v = [d0], [v0]
        for u in dv:
            d.append(d[-1] - t * v[-1] - kappa * t * u)
            v.append(v[-1] + u)
        return np.array(d), np.array(v)

    d_free, v_free = states(np.zeros(n))
    d_gain = np.column_stack([states(np.eye(n)[j])[0] - d_free for j in range(n)])
    v_gain = np.column_stack([states(np.eye(n)[j])[1] - v_free for j in range(n)])
    rows, rhs = [], []

    def le(a, b):  # a·Δv + constant part folded into b: a Δv ≤ b
        rows.append(a)
        rhs.append(b)

    (d_lo, d_hi), (vf_lo, vf_hi) = p.goal_distance_m, p.goal_speed_mps
    v_min, v_max = p.speed_bounds_mps
    le(d_gain[n], d_hi - d_free[n])
    le(-d_gain[n], d_free[n] - d_lo)
    le(v_gain[n], min(vf_hi, v_max) - v_free[n])
    le(-v_gain[n], v_free[n] - max(vf_lo, v_min))
    for k in range(1, n):
        le(v_gain[k], v_max - v_free[k])
        le(-v_gain[k], v_free[k] - v_min)
    for k in range(n):
        unit = np.eye(n)[k]
        le(unit - beta * v_gain[k], beta * v_free[k])  # Δv_k ≤ β v_k
        le(-unit - beta * v_gain[k], beta * v_free[k])  # −Δv_k ≤ β v_k
    res = so.linprog(
        np.zeros(n), A_ub=np.array(rows), b_ub=np.array(rhs), bounds=[(None, None)] * n
    )
    assert res.status in (0, 2), res.message
    return res.status == 0


@PARAM_SETS
def test_screened_horizons_are_infeasible_for_an_independent_lp(p):
    rng = np.random.default_rng(8)
    screened = kept = 0
    for _ in range(120):
        d0, v0 = float(rng.uniform(0.5, 9.0)), float(rng.uniform(0.8, 4.2))
        n_hat = reach.horizon_estimate(d0, v0, p)
        for n in {max(n_hat - 1, 1), n_hat, min(n_hat + 1, p.max_steps)}:
            passes = reach.horizon_test(
                n, d0, v0, p, reach.SCREEN_SPEED_TOL, reach.SCREEN_DISTANCE_TOL
            )
            if not passes:
                assert not lp_feasible(d0, v0, n, p), (d0, v0, n)
                screened += 1
            else:
                kept += 1
    assert screened >= 40 and kept >= 100  # the screen had work to do


def test_shared_buffers_are_safe_across_threads():
    params = ApproachParams()
    starts = [(3.0 + 0.01 * k, 2.0 + 0.005 * k) for k in range(150)]
    ws = HorizonWorkspace(params, 6)
    sequential = [ws.solve(d, v) for d, v in starts]
    results: dict[int, list] = {0: [], 1: []}

    def worker(i):
        for d, v in starts:
            results[i].append(ws.solve(d, v))

    threads = [threading.Thread(target=worker, args=(i,)) for i in (0, 1)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for i in (0, 1):
        for a, b in zip(sequential, results[i], strict=True):
            assert a.feasible == b.feasible and a.cost == b.cost  # inf == inf too
            assert np.array_equal(a.speed_changes_mps, b.speed_changes_mps)


@PARAM_SETS
def test_horizon_range_identical_to_the_baseline(baseline, p):
    rng = np.random.default_rng(17)
    old_p = baseline.ApproachParams(**{k: getattr(p, k) for k in p.__dataclass_fields__})
    for _ in range(400):
        d0, v0 = float(rng.uniform(0.3, 45.0)), float(rng.uniform(0.5, 5.0))
        assert reach.horizon_range(d0, v0, p) == baseline.horizon_range(d0, v0, old_p)


@PARAM_SETS
def test_a_solved_qps_violation_is_within_its_primal_residual(p):
    # HorizonWorkspace.solve skips evaluating the rows when PIQP's primal residual is
    # below half FEASIBILITY_TOL: that relies on violation ≤ residual (slacks ≥ 0).
    # The violation here comes from the QP's own rows (build_approach_qp), not PIQP.
    rng = np.random.default_rng(12)
    solved = 0
    for _ in range(1500):
        d0, v0 = float(rng.uniform(0.5, 10.0)), float(rng.uniform(0.8, 4.2))
        n = int(rng.integers(1, 20))
        sol = approach.workspace(p, n).solve(d0, v0)
        if not sol.feasible:
            continue
        residual = approach.workspace(p, n)._solver.result.info.primal_res
        violation = approach.build_approach_qp(d0, v0, n, p).max_violation(sol.speed_changes_mps)
        assert violation <= residual * (1.0 + 1e-9) + 1e-15, (d0, v0, n)
        assert residual <= 0.5 * approach.FEASIBILITY_TOL  # the shortcut is the path taken
        solved += 1
    assert solved >= 300
