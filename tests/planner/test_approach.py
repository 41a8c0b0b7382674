"""Approach MPC (Sec. IV): condensation, PIQP vs an independent solver, searches, sanity.

The reference solver never sees the condensed matrices: it builds the QP with
the states as variables straight from eq. (2) and Table I, classifies
feasibility with an LP (HiGHS) and solves with qpOASES (an active-set method,
exact at its optimum) through CasADi.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import scipy.optimize as so
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.approach import (
    ApproachPlan,
    HorizonWorkspace,
    approach_map,
    build_approach_qp,
    estimate_horizon,
    horizon_possible,
    horizon_range,
    input_weights,
    paper_horizon_bounds,
    plan_approach,
    predict_next_state,
    workspace,
)
from planner.params import ApproachParams

PARAMS = ApproachParams()
# The MuJoCo robot's stride model (sim.autonomy.ROBOT_APPROACH): a speed change does not count
# in its own stride's travel (κ = 0), with the robot's goal box.
KAPPA0 = ApproachParams(
    speed_change_travel=0.0, goal_distance_m=(0.76, 0.86), goal_speed_mps=(2.4, 2.65)
)
STRIDE_MODELS = pytest.mark.parametrize("p", [PARAMS, KAPPA0], ids=["kappa=0.5", "kappa=0"])
FIG4_D0 = np.round(np.arange(1.0, 8.0 + 1e-9, 0.1), 6)  # Fig. 4 axes, 0.1 m
FIG4_V0 = np.round(np.arange(1.0, 4.0 + 1e-9, 0.1), 6)  # 0.1 m/s
BIG = 1e20  # qpOASES wants finite bounds


# --------------------------------------------------------------------------- reference


def simulate(d0, v0, dv, t, kappa=0.5):
    """Eq. (2) stride by stride: d ← d − T*(v + κ Δv), v ← v + Δv."""
    d, v = [d0], [v0]
    for u in dv:
        d.append(d[-1] - t * v[-1] - kappa * t * u)
        v.append(v[-1] + u)
    return np.array(d), np.array(v)


def direct_cost(d0, v0, dv, p):
    """Eq. (6) with one input sum, weights from eq. (7), evaluated on simulated states."""
    d, v = simulate(d0, v0, dv, p.step_period_s, p.speed_change_travel)
    n = len(dv)
    e = np.array([d[-1], v[-1]]) - np.array([sum(p.goal_distance_m) / 2, sum(p.goal_speed_mps) / 2])
    r = [max(p.mu ** (i - (n - 1)), p.mu_min) for i in range(n)]
    return float(
        e @ np.asarray(p.q_final) @ e + sum(ri * u**2 for ri, u in zip(r, dv, strict=True)) / n
    )


def direct_violation(d0, v0, dv, p):
    """Largest violation of the constraints of (6), on simulated states."""
    d, v = simulate(d0, v0, dv, p.step_period_s, p.speed_change_travel)
    (dl, dh), (vl, vh), (sl, sh) = p.goal_distance_m, p.goal_speed_mps, p.speed_bounds_mps
    terms = [dl - d[-1], d[-1] - dh, vl - v[-1], v[-1] - vh]
    terms += list(sl - v[1:]) + list(v[1:] - sh)
    terms += [abs(u) - p.beta * vi for u, vi in zip(dv, v[:-1], strict=True)]
    return max(0.0, max(terms))


_REF_SOLVERS: dict = {}


def reference_solve(d0, v0, n, p):
    """Uncondensed QP in y = (d_0…d_N, v_0…v_N, Δv_0…Δv_{N−1}).

    Returns (feasible, Δv, cost); feasibility from a HiGHS LP on the same constraints.
    """
    t, b = p.step_period_s, p.beta
    nd, nv = n + 1, 3 * n + 2

    def dd(i):
        return i

    def vv(i):
        return nd + i

    def uu(i):
        return 2 * nd + i

    rows, lb, ub = [], [], []

    def row(coefs, lo, hi):
        r = np.zeros(nv)
        for k, c in coefs:
            r[k] += c
        rows.append(r)
        lb.append(lo)
        ub.append(hi)

    row([(dd(0), 1.0)], d0, d0)
    row([(vv(0), 1.0)], v0, v0)
    for i in range(n):
        row(
            [(dd(i + 1), 1.0), (dd(i), -1.0), (vv(i), t), (uu(i), t * p.speed_change_travel)],
            0.0,
            0.0,
        )
        row([(vv(i + 1), 1.0), (vv(i), -1.0), (uu(i), -1.0)], 0.0, 0.0)
        row([(uu(i), 1.0), (vv(i), -b)], -math.inf, 0.0)
        row([(uu(i), -1.0), (vv(i), -b)], -math.inf, 0.0)
    lbx, ubx = np.full(nv, -math.inf), np.full(nv, math.inf)
    lbx[vv(1) : vv(n) + 1], ubx[vv(1) : vv(n) + 1] = p.speed_bounds_mps
    lbx[dd(n)], ubx[dd(n)] = p.goal_distance_m
    lbx[vv(n)] = max(lbx[vv(n)], p.goal_speed_mps[0])
    ubx[vv(n)] = min(ubx[vv(n)], p.goal_speed_mps[1])
    a, lb, ub = np.array(rows), np.array(lb), np.array(ub)
    eq = lb == ub
    lp = so.linprog(
        np.zeros(nv),
        A_ub=np.vstack([a[~eq & np.isfinite(ub)]]),
        b_ub=ub[~eq & np.isfinite(ub)],
        A_eq=a[eq],
        b_eq=lb[eq],
        bounds=list(zip(lbx, ubx, strict=True)),
        method="highs",
    )
    if lp.status == 2:
        return False, None, math.inf
    assert lp.status == 0, lp.message
    q, xd = np.asarray(p.q_final), p.goal_center
    h, g = np.zeros((nv, nv)), np.zeros(nv)
    idx = [dd(n), vv(n)]
    h[np.ix_(idx, idx)] = 2.0 * q
    g[idx] = -2.0 * q @ xd
    for i in range(n):
        h[uu(i), uu(i)] = 2.0 * max(p.mu ** (i - (n - 1)), p.mu_min) / n
    key = (n,)
    if key not in _REF_SOLVERS:
        _REF_SOLVERS[key] = ca.conic(
            "ref",
            "qpoases",
            {"h": ca.DM(h).sparsity(), "a": ca.DM(a).sparsity()},
            {"printLevel": "none", "error_on_fail": False, "hessian_type": "semidef"},
        )
    solver = _REF_SOLVERS[key]
    sol = solver(
        h=h,
        g=g,
        a=a,
        lba=np.maximum(lb, -BIG),
        uba=np.minimum(ub, BIG),
        lbx=np.maximum(lbx, -BIG),
        ubx=np.minimum(ubx, BIG),
    )
    assert solver.stats()["success"], solver.stats()["return_status"]
    y = np.array(sol["x"]).ravel()
    return True, y[2 * nd :], float(sol["cost"]) + float(xd @ q @ xd)


def random_starts(count, seed, d_range=(1.0, 8.0), v_range=(1.0, 4.0)):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(*d_range), rng.uniform(*v_range)) for _ in range(count)]


# --------------------------------------------------------------------------- the QP itself


@STRIDE_MODELS
def test_condensed_qp_reproduces_stride_map_cost_and_constraints(p):
    rng = np.random.default_rng(3)
    for d0, v0 in random_starts(40, 1):
        n = int(rng.integers(1, 15))
        qp = build_approach_qp(d0, v0, n, p)
        assert qp.hessian.shape == (n, n) and qp.constraint_matrix.shape == (3 * n + 1, n)
        assert np.allclose(qp.hessian, qp.hessian.T, atol=0)
        assert np.linalg.eigvalsh(qp.hessian).min() > 0
        for _ in range(5):
            dv = rng.normal(0.0, 0.3, n)
            d, v = simulate(d0, v0, dv, p.step_period_s, p.speed_change_travel)
            dq, vq = qp.predict(dv)
            assert np.allclose(dq, d, atol=1e-12) and np.allclose(vq, v, atol=1e-12)
            assert qp.objective(dv) == pytest.approx(direct_cost(d0, v0, dv, p), abs=1e-11)
            assert qp.max_violation(dv) == pytest.approx(direct_violation(d0, v0, dv, p), abs=1e-11)


@STRIDE_MODELS
def test_piqp_matches_independent_solver_on_200_feasible_starts(p):
    compared = feasible_starts = 0
    worst_dv = worst_cost = worst_violation = 0.0
    for d0, v0 in random_starts(400, 7):
        plan = plan_approach(d0, v0, p, search="estimate")
        if not plan.feasible:
            continue
        feasible_starts += 1
        for n, cost in plan.costs_by_horizon.items():
            ok, dv_ref, cost_ref = reference_solve(d0, v0, n, p)
            assert ok == math.isfinite(cost), (d0, v0, n, cost)
            if not ok:
                continue
            sol = workspace(p, n).solve(d0, v0)
            worst_dv = max(worst_dv, float(np.max(np.abs(sol.speed_changes_mps - dv_ref))))
            worst_cost = max(worst_cost, abs(sol.cost - cost_ref), abs(cost - cost_ref))
            worst_violation = max(
                worst_violation, direct_violation(d0, v0, sol.speed_changes_mps, p)
            )
            compared += 1
        assert plan.cost == pytest.approx(direct_cost(d0, v0, plan.speed_changes_mps, p))
        if feasible_starts >= 200:
            break
    print(
        f"\n{feasible_starts} feasible starts, {compared} QPs: max |Δv − ref| = {worst_dv:.2e}, "
        f"max |c − ref| = {worst_cost:.2e}, max violation = {worst_violation:.2e}"
    )
    assert feasible_starts >= 200
    assert worst_dv <= 1e-5 and worst_cost <= 1e-5
    assert worst_violation <= 1e-7


@STRIDE_MODELS
def test_feasibility_of_every_horizon_matches_reference_and_range_contains_it(p):
    # Brute force over all horizons: PIQP's status agrees with the LP, and the
    # exhaustive range (eq. 8 with reachable speeds) holds every feasible N.
    for d0, v0 in random_starts(25, 11, d_range=(0.5, 10.0), v_range=(0.8, 4.5)):
        horizons, _ = horizon_range(d0, v0, p)
        for n in range(1, 26):
            ok, _, _ = reference_solve(d0, v0, n, p)
            sol = workspace(p, n).solve(d0, v0)
            assert sol.feasible == ok, (d0, v0, n, sol.status)
            if ok:
                assert n in horizons, (d0, v0, n, horizons)


@STRIDE_MODELS
def test_scalar_horizon_test_matches_range(p):
    for d0, v0 in random_starts(200, 13, d_range=(0.3, 45.0), v_range=(0.5, 5.0)):
        horizons, reason = horizon_range(d0, v0, p)
        scalar = [n for n in range(1, p.max_steps + 1) if horizon_possible(n, d0, v0, p)]
        assert horizons == scalar, (d0, v0)
        assert bool(reason) == (not horizons)


def test_paper_eq8_with_goal_speeds_cuts_a_feasible_horizon():
    # Why the planner does not use (8) as printed: at 4 m/s, 8 m away, N = 6 is feasible.
    lo, _ = paper_horizon_bounds(8.0, PARAMS)
    assert lo == 7
    ok, _, _ = reference_solve(8.0, 4.0, 6, PARAMS)
    assert ok and 6 in horizon_range(8.0, 4.0, PARAMS)[0]


def test_workspace_is_set_up_once_and_updated():
    ws = HorizonWorkspace(PARAMS, 5)
    first = ws.solve(4.0, 2.4)
    solver_id = id(ws._solver)
    others = [ws.solve(d, 2.4) for d in (3.9, 4.1, 4.2)]
    again = ws.solve(4.0, 2.4)
    assert id(ws._solver) == solver_id and ws.solves == 5
    # Updating gives the same answer as a fresh setup on the same start.
    for d, sol in zip((3.9, 4.1, 4.2), others, strict=True):
        fresh = HorizonWorkspace(PARAMS, 5).solve(d, 2.4)
        assert np.allclose(sol.speed_changes_mps, fresh.speed_changes_mps, atol=1e-9)
    assert np.allclose(first.speed_changes_mps, again.speed_changes_mps, atol=1e-9)
    assert workspace(PARAMS, 5) is workspace(PARAMS, 5)


# --------------------------------------------------------------------------- infeasible starts


@pytest.mark.parametrize(
    ("d0", "v0", "words"),
    [
        (0.3, 2.4, "too close"),  # already past the goal box
        (0.7, 2.4, "too close"),  # inside the box but one stride overshoots it
        (1.2, 4.0, "too close"),  # too fast to brake into the box
        (60.0, 2.4, "too far"),  # beyond max_steps strides
        (1.0, 1.0, "no horizon"),  # too slow to reach v_F ≥ 1.8 m/s in the distance
    ],
)
@pytest.mark.parametrize("search", ["estimate", "window", "exhaustive"])
def test_infeasible_starts_return_a_reason(d0, v0, words, search):
    plan = plan_approach(d0, v0, PARAMS, search=search)
    assert isinstance(plan, ApproachPlan)
    assert not plan.feasible and plan.n_steps == 0 and plan.cost == math.inf
    assert plan.reason
    if search != "window":
        assert words in plan.reason
    assert all(c == math.inf for c in plan.costs_by_horizon.values())
    assert plan.distances_m.tolist() == [d0] and plan.speeds_mps.tolist() == [v0]
    assert math.isnan(plan.next_distance_m) and not plan.jump_next
    # Independent check: no horizon at all is feasible.
    if d0 < 2.0:
        for n in range(1, 6):
            assert not reference_solve(d0, v0, n, PARAMS)[0]


# --------------------------------------------------------------------------- horizon searches


def test_estimate_search_agrees_with_exhaustive_on_fig4_grid():
    window_misses, pruned_qps = [], []
    for d0 in FIG4_D0:
        for v0 in FIG4_V0:
            ex = plan_approach(d0, v0, PARAMS, search="exhaustive")
            win = plan_approach(d0, v0, PARAMS, search="window")
            others = [
                plan_approach(d0, v0, PARAMS, search="estimate"),
                plan_approach(d0, v0, PARAMS, search="estimate", prune=True),
                plan_approach(d0, v0, PARAMS, search="exhaustive", prune=True),
            ]
            for other in others:
                assert other.feasible == ex.feasible, (d0, v0)
                if not ex.feasible:
                    continue
                assert other.n_steps == ex.n_steps, (d0, v0)
                assert other.cost == pytest.approx(ex.cost, abs=1e-12)
                assert np.allclose(other.speed_changes_mps, ex.speed_changes_mps, atol=1e-12)
            if not ex.feasible:
                continue
            pruned_qps.append(len(others[1].costs_by_horizon))
            # A pruned horizon really cannot beat N*: its c(N) is no lower.
            for n in others[2].pruned_horizons:
                assert ex.costs_by_horizon.get(n, math.inf) >= ex.cost
            if win.n_steps != ex.n_steps:
                window_misses.append((d0, v0, ex.n_steps, win.n_steps))
    speeds = sorted({v for _, v, _, _ in window_misses})
    print(
        f"\nbare N̂±1 window misses N* at {len(window_misses)} cells, v0 in {speeds}; "
        f"worst |ΔN| = {max(abs(a - b) for *_, a, b in window_misses if b)}; "
        f"estimate with pruning solves {np.mean(pruned_qps):.2f} QPs on average"
    )
    # The documented finding: the paper's bare window fails only where the goal box
    # forces a speed change (slow or fast starts), never around the 2.4 m/s gait.
    assert all(v <= 2.0 + 1e-9 or v >= 3.3 - 1e-9 for v in speeds)


def test_exhaustive_search_is_the_global_optimum():
    for d0, v0 in random_starts(15, 5, d_range=(1.5, 8.0)):
        ex = plan_approach(d0, v0, PARAMS, search="exhaustive")
        brute = []
        for n in range(1, 26):
            ok, _, cost = reference_solve(d0, v0, n, PARAMS)
            brute.append(cost if ok else math.inf)
        n_best = int(np.argmin(brute)) + 1
        if math.isfinite(min(brute)):
            assert ex.feasible and ex.n_steps == n_best
            assert ex.cost == pytest.approx(min(brute), abs=1e-6)
        else:
            assert not ex.feasible


def test_estimate_formula_eq9():
    t = PARAMS.step_period_s
    assert estimate_horizon(0.7 + 4 * 2.4 * t, 2.4, PARAMS) == 4
    assert estimate_horizon(0.7 + 4.49 * 2.4 * t, 2.4, PARAMS) == 4
    assert estimate_horizon(0.7 + 4.51 * 2.4 * t, 2.4, PARAMS) == 5
    assert estimate_horizon(0.2, 2.4, PARAMS) == 1  # clipped to ≥ 1


def test_approach_map_matches_plans():
    d0s, v0s = [1.0, 2.5, 4.0, 7.0], [1.2, 2.4, 3.6]
    n_star, cost = approach_map(d0s, v0s, PARAMS)
    assert n_star.shape == cost.shape == (4, 3)
    for i, d in enumerate(d0s):
        for j, v in enumerate(v0s):
            plan = plan_approach(d, v, PARAMS, search="exhaustive")
            assert n_star[i, j] == plan.n_steps
            assert cost[i, j] == (plan.cost if plan.feasible else math.inf)
    assert n_star[0, 0] == 0 and cost[0, 0] == math.inf  # 1 m at 1.2 m/s: infeasible
    # Farther means more strides at a given speed, faster means fewer at a given distance.
    assert np.all(np.diff(n_star[1:, 1]) > 0) and n_star[3, 0] >= n_star[3, 2]


# --------------------------------------------------------------------------- physical sanity


def test_four_metres_at_nominal_speed_lands_in_goal_box():
    plan = plan_approach(4.0, 2.4, PARAMS)
    assert plan.feasible and plan.reason == ""
    assert len(plan.distances_m) == len(plan.speeds_mps) == plan.n_steps + 1
    assert len(plan.speed_changes_mps) == plan.n_steps
    lo, hi = PARAMS.goal_distance_m
    assert lo - 1e-9 <= plan.distances_m[-1] <= hi + 1e-9
    lo, hi = PARAMS.goal_speed_mps
    assert lo - 1e-9 <= plan.speeds_mps[-1] <= hi + 1e-9
    # The prediction is eq. (2) applied to the plan's own speed changes.
    d, v = simulate(4.0, 2.4, plan.speed_changes_mps, PARAMS.step_period_s)
    assert np.allclose(plan.distances_m, d, atol=1e-12) and np.allclose(plan.speeds_mps, v)
    # Sec. V-C: the jump planner gets d0 − v0 T* − ½ Δv0 T* for the next stride.
    t = PARAMS.step_period_s
    d1 = 4.0 - 2.4 * t - 0.5 * plan.speed_changes_mps[0] * t
    assert plan.next_distance_m == pytest.approx(d1)
    assert predict_next_state(4.0, 2.4, plan.speed_changes_mps[0], PARAMS) == pytest.approx(
        (plan.distances_m[1], plan.speeds_mps[1])
    )
    assert plan.solve_time_s > 0


def test_weights_follow_eq7_and_make_early_changes_cheaper():
    for n in (1, 2, 5, 12):
        r = input_weights(n, PARAMS)
        expected = [max(1.1 ** (i - (n - 1)), 0.4) for i in range(n)]
        assert np.allclose(r, expected, rtol=0, atol=1e-15)
        assert r[-1] == 1.0 and np.all(np.diff(r) >= 0)  # cheapest far from the obstacle
        assert r.min() >= PARAMS.mu_min
    # In the QP: the same speed change costs less in the first stride than in the last.
    n = 6
    qp = build_approach_qp(4.0, 2.4, n, PARAMS)
    r = input_weights(n, PARAMS)
    h_term = qp.hessian - 2.0 * np.diag(r) / n
    assert np.allclose(h_term, h_term.T) and np.linalg.eigvalsh(h_term).min() > -1e-12
    assert qp.hessian[0, 0] - h_term[0, 0] < qp.hessian[-1, -1] - h_term[-1, -1]
    # The Fig. 9 pattern: slowing down for an obstacle, the first change is the largest.
    plan = plan_approach(3.6, 2.4, PARAMS)
    dv = plan.speed_changes_mps
    assert plan.feasible and dv[0] < 0 and abs(dv[0]) >= abs(dv[1])


@pytest.mark.parametrize("search", ["estimate", "exhaustive"])
@pytest.mark.parametrize(("d0", "v0"), [(4.0, 2.4), (7.5, 2.4), (6.0, 1.5), (8.0, 3.8), (3.0, 2.0)])
def test_replanning_along_own_prediction_stays_feasible(d0, v0, search):
    plan = plan_approach(d0, v0, PARAMS, search=search)
    assert plan.feasible
    d, v, steps = d0, v0, plan.n_steps
    for _ in range(40):
        assert plan.feasible, (d, v, plan.reason)
        assert plan.n_steps <= steps  # never further from the jump than promised
        steps = plan.n_steps
        if plan.n_steps == 1:
            break
        d, v = plan.next_distance_m, plan.next_speed_mps
        plan = plan_approach(d, v, PARAMS, search=search)
        assert plan.n_steps == steps - 1  # the principle of optimality on this model
    d_end, v_end = plan.distances_m[-1], plan.speeds_mps[-1]
    assert PARAMS.goal_distance_m[0] - 1e-7 <= d_end <= PARAMS.goal_distance_m[1] + 1e-7
    assert PARAMS.goal_speed_mps[0] - 1e-7 <= v_end <= PARAMS.goal_speed_mps[1] + 1e-7


@settings(max_examples=150, deadline=None)
@given(
    d0=st.floats(1e-6, 80.0, allow_nan=False),
    v0=st.floats(1e-6, 8.0, allow_nan=False),
    search=st.sampled_from(["estimate", "window", "exhaustive"]),
    prune=st.booleans(),
)
def test_any_positive_start_gives_a_plan_that_keeps_every_constraint(d0, v0, search, prune):
    plan = plan_approach(d0, v0, PARAMS, search=search, prune=prune)
    assert isinstance(plan, ApproachPlan) and np.isfinite(plan.solve_time_s)
    if plan.feasible:
        assert plan.reason == "" and 1 <= plan.n_steps <= PARAMS.max_steps
        assert np.all(np.isfinite(plan.speed_changes_mps)) and math.isfinite(plan.cost)
        assert direct_violation(d0, v0, plan.speed_changes_mps, PARAMS) <= 1e-7
    else:
        assert plan.reason and plan.cost == math.inf


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("d0", "v0"),
    [
        (math.nan, 2.4),
        (4.0, math.nan),
        (-1.0, 2.4),
        (0.0, 2.4),
        (4.0, 0.0),
        (4.0, -2.0),
        (math.inf, 2.4),
        (4.0, math.inf),
        ("4", None),
    ],
)
def test_bad_start_raises(d0, v0):
    with pytest.raises(ValueError, match=r"distance_m|speed_mps"):
        plan_approach(d0, v0, PARAMS)
    with pytest.raises(ValueError, match=r"distance_m|speed_mps"):
        build_approach_qp(d0, v0, 3, PARAMS)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="search"):
        plan_approach(4.0, 2.4, PARAMS, search="greedy")
    with pytest.raises(ValueError, match="params"):
        plan_approach(4.0, 2.4, {"beta": 0.3})
    for n in (0, -1, 2.5, True, PARAMS.max_steps + 1):
        with pytest.raises(ValueError, match="n_steps"):
            build_approach_qp(4.0, 2.4, n, PARAMS)
    with pytest.raises(ValueError, match=r"d0_grid\[1\]"):
        approach_map([1.0, math.nan], [2.0], PARAMS)
    with pytest.raises(ValueError, match=r"v0_grid\[0\]"):
        approach_map([1.0], [0.0], PARAMS)
    with pytest.raises(ValueError, match="non-empty"):
        approach_map([], [2.0], PARAMS)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("beta", 0.0),
        ("beta", 1.0),
        ("beta", math.nan),
        ("mu", 0.0),
        ("mu_min", 0.0),
        ("mu_min", 1.1),  # must be < μ
        ("q_final", ((1.0, 2.0), (2.0, 1.0))),  # indefinite
        ("q_final", ((1.0, 0.5), (0.0, 1.0))),  # not symmetric
        ("goal_distance_m", (0.9, 0.5)),
        ("goal_speed_mps", (3.2, 1.8)),
        ("speed_bounds_mps", (0.0, 4.0)),
        ("step_period_s", 0.0),
        ("speed_change_travel", -0.1),  # the horizon range's distance bounds need 0 ≤ κ ≤ 1
        ("speed_change_travel", 1.5),
        ("speed_change_travel", math.nan),
        ("max_steps", 0),
        ("max_steps", 2.5),
    ],
)
def test_params_validation(field, value):
    with pytest.raises(ValueError, match=field):
        ApproachParams(**{field: value})


def test_table1_defaults():
    p = ApproachParams()
    assert (p.beta, p.mu, p.mu_min) == (0.3, 1.1, 0.4)
    assert p.q_final == ((2.5, 0.0), (0.0, 1.0))
    assert p.goal_distance_m == (0.5, 0.9) and p.goal_speed_mps == (1.8, 3.2)
    assert p.speed_bounds_mps == (1.0, 4.0)
    assert p.step_period_s == pytest.approx(0.33)
    assert np.allclose(p.goal_center, [0.7, 2.5])
