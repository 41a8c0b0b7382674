"""Approach MPC timing: per-QP solve time and whole decisions (paper Sec. IV-B).

Per horizon N = 2…10, the identical condensed QPs (``build_approach_qp``) are
solved from Python by

- PIQP dense through :class:`planner.approach.HorizonWorkspace` (set up once,
  then only gradient and bounds updated; what ``plan_approach`` uses),
- qpOASES through CasADi (``casadi.conic(..., "qpoases", ...)``, one Function
  per N, called with the matrices; the paper's solver),
- OSQP (set up once per N, ``update`` + ``solve``, eps 1e-9 with polishing),

round-robin on the same start so machine load hits all three alike. Then the
time of whole ``plan_approach`` decisions per search, against a qpOASES
decision over the same N̂ ± 1 window. Run: ``python bench/bench_approach.py``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sp

# Run from a checkout: import this tree's planner, not an installed one.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from planner.approach import (
    HorizonWorkspace,
    build_approach_qp,
    estimate_horizon,
    plan_approach,
)
from planner.params import ApproachParams

BIG = 1e20  # qpOASES and OSQP want finite bounds


@contextlib.contextmanager
def quiet_stdout():
    """Silence C-level stdout (qpOASES prints its licence banner per instance)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(devnull)
        os.close(saved)


class QpoasesSolver:
    """qpOASES through CasADi's conic interface, one Function per horizon."""

    def __init__(self, qp):
        self.h = ca.DM(qp.hessian)
        self.a = ca.DM(qp.constraint_matrix)
        with quiet_stdout():
            self.fn = ca.conic(
                "approach",
                "qpoases",
                {"h": self.h.sparsity(), "a": self.a.sparsity()},
                {"printLevel": "none", "error_on_fail": False},
            )
            self.solve(qp)  # the banner comes with the first call

    def solve(self, qp):
        """Solve ``qp``; returns (success, x, cost)."""
        sol = self.fn(
            h=self.h,
            g=qp.gradient,
            a=self.a,
            lba=np.maximum(qp.lower, -BIG),
            uba=np.minimum(qp.upper, BIG),
        )
        ok = bool(self.fn.stats()["success"])
        return ok, np.array(sol["x"]).ravel(), float(sol["cost"]) + qp.constant


class OsqpSolver:
    """OSQP set up once per horizon; each call updates q, l, u."""

    def __init__(self, qp):
        self.m = osqp.OSQP()
        self.m.setup(
            P=sp.triu(sp.csc_matrix(qp.hessian), format="csc"),
            q=qp.gradient,
            A=sp.csc_matrix(qp.constraint_matrix),
            l=np.maximum(qp.lower, -BIG),
            u=np.minimum(qp.upper, BIG),
            eps_abs=1e-9,
            eps_rel=1e-9,
            polishing=True,  # OSQP ≥ 1.0 name
            verbose=False,
            max_iter=200000,
        )

    def solve(self, qp):
        """Solve ``qp``; returns (success, x, cost)."""
        self.m.update(q=qp.gradient, l=np.maximum(qp.lower, -BIG), u=np.minimum(qp.upper, BIG))
        res = self.m.solve()
        ok = res.info.status == "solved"
        return ok, res.x, (qp.objective(res.x) if ok else math.inf)


def stats_us(samples):
    arr = np.asarray(samples) * 1e6
    return float(np.median(arr)), float(np.percentile(arr, 95))


def bench_per_qp(params, count, rng):
    rows = []
    for n in range(2, 11):
        starts = []
        ws = HorizonWorkspace(params, n)
        while len(starts) < count:
            v0 = rng.uniform(1.8, 3.2)
            d0 = params.goal_center[0] + (n + rng.uniform(-0.45, 0.45)) * v0 * params.step_period_s
            if ws.solve(d0, v0).feasible:
                starts.append((d0, v0))
        qp0 = build_approach_qp(*starts[0], n, params)
        qpo, osq = QpoasesSolver(qp0), OsqpSolver(qp0)
        t_piqp, t_qpo, t_osqp = [], [], []
        err_qpo = err_osqp = 0.0
        for d0, v0 in starts:
            qp = build_approach_qp(d0, v0, n, params)  # outside the timed region
            for _ in range(3):
                t = time.perf_counter()
                sol = ws.solve(d0, v0)
                t_piqp.append(time.perf_counter() - t)
                t = time.perf_counter()
                ok_q, x_q, _ = qpo.solve(qp)
                t_qpo.append(time.perf_counter() - t)
                t = time.perf_counter()
                ok_o, x_o, _ = osq.solve(qp)
                t_osqp.append(time.perf_counter() - t)
            assert sol.feasible and ok_q and ok_o
            err_qpo = max(err_qpo, float(np.max(np.abs(sol.speed_changes_mps - x_q))))
            err_osqp = max(err_osqp, float(np.max(np.abs(sol.speed_changes_mps - x_o))))
        rows.append((n, stats_us(t_piqp), stats_us(t_qpo), stats_us(t_osqp), err_qpo, err_osqp))
    return rows


def qpoases_window_decision(d0, v0, params, solvers):
    """The paper's decision with qpOASES: best of N̂ − 1, N̂, N̂ + 1."""
    n_hat = estimate_horizon(d0, v0, params)
    best = (math.inf, 0)
    for n in range(max(n_hat - 1, 1), n_hat + 2):
        qp = build_approach_qp(d0, v0, n, params)
        if n not in solvers:
            solvers[n] = QpoasesSolver(qp)
        ok, _, cost = solvers[n].solve(qp)
        if ok and cost < best[0]:
            best = (cost, n)
    return best[1]


def bench_decisions(params, count, rng):
    starts = [(rng.uniform(1.0, 8.0), rng.uniform(1.0, 4.0)) for _ in range(count)]
    nominal = [(rng.uniform(2.0, 8.0), rng.uniform(2.2, 2.6)) for _ in range(count)]
    variants = [
        ("window (N̂ ± 1, paper)", dict(search="window")),
        ("estimate (default)", dict(search="estimate")),
        ("estimate, prune", dict(search="estimate", prune=True)),
        ("exhaustive", dict(search="exhaustive")),
        ("exhaustive, prune", dict(search="exhaustive", prune=True)),
    ]
    for d0, v0 in starts[:50] + nominal[:50]:  # create every workspace before timing
        for _, kw in variants:
            plan_approach(d0, v0, params, **kw)
    out = []
    for label, pts in (("Fig. 4 domain", starts), ("near 2.4 m/s", nominal)):
        solvers = {}
        for d0, v0 in pts[:20]:
            qpoases_window_decision(d0, v0, params, solvers)
        times = {name: [] for name, _ in variants}
        qps = {name: [] for name, _ in variants}
        t_qpo = []
        for d0, v0 in pts:
            for name, kw in variants:
                t = time.perf_counter()
                plan = plan_approach(d0, v0, params, **kw)
                times[name].append(time.perf_counter() - t)
                qps[name].append(len(plan.costs_by_horizon))
            t = time.perf_counter()
            qpoases_window_decision(d0, v0, params, solvers)
            t_qpo.append(time.perf_counter() - t)
        base = stats_us(t_qpo)
        rows = [(name, stats_us(times[name]), float(np.mean(qps[name]))) for name, _ in variants]
        out.append((label, rows, base))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--qps", type=int, default=150, help="starts per horizon")
    ap.add_argument("--decisions", type=int, default=400, help="starts per decision table")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    params = ApproachParams()
    rng = np.random.default_rng(args.seed)

    print(f"per-QP solve time from Python, µs ({args.qps} starts × 3 calls per N)\n")
    print(
        "| N | PIQP median | PIQP p95 | qpOASES (CasADi) median | p95 | OSQP median | p95 "
        "| qpOASES / PIQP | OSQP / PIQP | max |Δv − qpOASES| | max |Δv − OSQP| |"
    )
    print("|---" * 11 + "|")
    ratios = []
    for n, piqp_t, qpo_t, osqp_t, eq, eo in bench_per_qp(params, args.qps, rng):
        ratios.append(qpo_t[0] / piqp_t[0])
        print(
            f"| {n} | {piqp_t[0]:.1f} | {piqp_t[1]:.1f} | {qpo_t[0]:.1f} | {qpo_t[1]:.1f} "
            f"| {osqp_t[0]:.1f} | {osqp_t[1]:.1f} | {qpo_t[0] / piqp_t[0]:.2f} "
            f"| {osqp_t[0] / piqp_t[0]:.2f} | {eq:.1e} | {eo:.1e} |"
        )
    print(f"\nqpOASES/PIQP median ratio over N = 2…10: {np.median(ratios):.2f}\n")

    for label, rows, base in bench_decisions(params, args.decisions, rng):
        print(f"whole plan_approach decision, {label} ({args.decisions} starts), µs\n")
        print("| search | median | p95 | QPs solved (mean) | qpOASES window / this (median) |")
        print("|---|---|---|---|---|")
        for name, (med, p95), nq in rows:
            print(f"| {name} | {med:.1f} | {p95:.1f} | {nq:.2f} | {base[0] / med:.2f} |")
        print(f"| qpOASES (CasADi) N̂ ± 1 window | {base[0]:.1f} | {base[1]:.1f} | 3 | 1.00 |\n")


if __name__ == "__main__":
    main()
