"""Approach MPC timing: per-QP solve time and whole decisions (paper Sec. IV-B).

First, the old implementation (``planner/approach.py`` as of a git revision,
``--baseline``, loaded from git into its own module) against this tree's, side
by side in one process and alternating start by start so machine load hits both
alike: CPU time (``time.thread_time``) and wall time of whole ``plan_approach``
decisions (median, p95) on the loop's starts (``ROBOT_APPROACH``, d0 1–8 m, v0
1.8–3.2 m/s, as ``bench/calibrate_clock.py`` draws them) and on the Fig. 4 domain,
the QPs solved per decision, and the time per QP per horizon; every decision of
the two is checked to be identical bit for bit.

Then, per horizon N = 2…10, the identical condensed QPs (``build_approach_qp``) are
solved from Python by

- PIQP dense through :class:`planner.approach.HorizonWorkspace` (set up once,
  then only gradient and bounds updated; what ``plan_approach`` uses),
- qpOASES through CasADi (``casadi.conic(..., "qpoases", ...)``, one Function
  per N, called with the matrices; the paper's solver),
- OSQP (set up once per N, ``update`` + ``solve``, eps 1e-9 with polishing),

round-robin on the same start so machine load hits all three alike (OSQP only
when it is installed: it is no dependency of the project). Then the time of
whole ``plan_approach`` decisions per search, against a qpOASES decision over
the same N̂ ± 1 window. Run: ``python bench/bench_approach.py`` (``--quick``: the
old/new tables only).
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
import scipy.sparse as sp

try:
    import osqp
except ImportError:  # optional: only this benchmark's third solver
    osqp = None

# Run from a checkout: import this tree's planner, not an installed one.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bench.baseline import APPROACH_BASELINE_REV, load_module_at
from planner.approach import (
    HorizonWorkspace,
    build_approach_qp,
    estimate_horizon,
    plan_approach,
)
from planner.params import ApproachParams

BIG = 1e20  # qpOASES and OSQP want finite bounds
# main before the approach speed work (buffers, screening, no per-call validation)
BASELINE_REV = APPROACH_BASELINE_REV


def load_baseline(rev: str = BASELINE_REV):
    """``planner/approach.py`` as of git revision ``rev``, as module ``baseline_approach``.

    It imports only ``planner.params``, which is today's.
    """
    return load_module_at(rev, "planner/approach.py", "baseline_approach")


def same_plan(a, b) -> bool:
    """Whether two ApproachPlans agree bit for bit (solve times aside)."""
    arrays = ("speed_changes_mps", "distances_m", "speeds_mps")
    return (
        a.feasible == b.feasible
        and a.n_steps == b.n_steps
        and all(np.array_equal(getattr(a, k), getattr(b, k)) for k in arrays)
        and (a.cost == b.cost or (math.isinf(a.cost) and math.isinf(b.cost)))
        and a.costs_by_horizon == b.costs_by_horizon
        and (a.search, a.reason, a.pruned_horizons) == (b.search, b.reason, b.pruned_horizons)
    )


def timed(fn, *args):
    """(result, CPU s, wall s) of one call."""
    c, w = time.thread_time(), time.perf_counter()
    out = fn(*args)
    return out, time.thread_time() - c, time.perf_counter() - w


def bench_old_new(old, params, starts):
    """Decisions of both implementations alternating on ``starts``; returns the stats."""
    from planner import approach as new

    for d0, v0 in starts[:100]:  # workspaces and caches of both before timing
        old.plan_approach(d0, v0, params)
        new.plan_approach(d0, v0, params)
    rec = {"old": ([], [], []), "new": ([], [], [])}
    mismatches = 0
    for k, (d0, v0) in enumerate(starts):
        order = (("old", old), ("new", new)) if k % 2 == 0 else (("new", new), ("old", old))
        plans = {}
        for name, mod in order:
            plan, cpu, wall = timed(mod.plan_approach, d0, v0, params)
            plans[name] = plan
            rec[name][0].append(cpu)
            rec[name][1].append(wall)
            rec[name][2].append(len(plan.costs_by_horizon))
        mismatches += not same_plan(plans["old"], plans["new"])
    return rec, mismatches


def bench_old_new_per_qp(old, params, count, rng):
    """CPU µs per QP (HorizonWorkspace.solve, median) of both, per horizon, on feasible starts."""
    from planner import approach as new

    rows = []
    for n in range(2, 11):
        starts = []
        while len(starts) < count:
            v0 = float(rng.uniform(1.8, 3.2))
            d0 = float(params.goal_center[0] + (n + rng.uniform(-0.45, 0.45)) * v0 * 0.33)
            starts.append((d0, v0))
        ws_old, ws_new = old.workspace(params, n), new.workspace(params, n)
        t_old, t_new = [], []
        for d0, v0 in starts:
            for ws, acc in ((ws_old, t_old), (ws_new, t_new)):
                acc.append(timed(ws.solve, d0, v0)[1])
        rows.append((n, np.median(t_old) * 1e6, np.median(t_new) * 1e6))
    return rows


def print_old_new(args) -> None:
    """The old/new tables."""
    from planner.tuned import ROBOT_APPROACH

    old = load_baseline(args.baseline)
    rng = np.random.default_rng(args.seed)
    n = args.decisions
    sets = [
        (
            "loop's starts (ROBOT_APPROACH, d0 1-8 m, v0 1.8-3.2 m/s)",
            ROBOT_APPROACH,
            [(float(rng.uniform(1.0, 8.0)), float(rng.uniform(1.8, 3.2))) for _ in range(n)],
        ),
        (
            "Fig. 4 domain (ApproachParams(), d0 1-8 m, v0 1-4 m/s)",
            ApproachParams(),
            [(float(rng.uniform(1.0, 8.0)), float(rng.uniform(1.0, 4.0))) for _ in range(n)],
        ),
    ]
    print(f"old = planner/approach.py at {args.baseline}, new = this tree; {n} starts per set\n")
    print(
        "| starts | impl. | CPU median µs | CPU p95 µs | wall median µs | wall p95 µs "
        "| QPs / decision | CPU µs / QP (mean) | old / new (CPU median) | identical |"
    )
    print("|---" * 10 + "|")
    for label, params, starts in sets:
        rec, bad = bench_old_new(old, params, starts)
        med = {k: float(np.median(v[0])) * 1e6 for k, v in rec.items()}
        for name in ("old", "new"):
            cpu, wall, qps = (np.asarray(a) for a in rec[name])
            per_qp = cpu.sum() / max(qps.sum(), 1) * 1e6
            ratio = f"{med['old'] / med['new']:.2f}" if name == "new" else ""
            same = f"{len(starts) - bad}/{len(starts)}" if name == "new" else ""
            print(
                f"| {label} | {name} | {med[name]:.1f} | {np.percentile(cpu, 95) * 1e6:.1f} "
                f"| {np.median(wall) * 1e6:.1f} | {np.percentile(wall, 95) * 1e6:.1f} "
                f"| {qps.mean():.2f} | {per_qp:.1f} | {ratio} | {same} |"
            )
    print("\nCPU µs per QP (HorizonWorkspace.solve, median), ROBOT_APPROACH\n")
    print("| N | old | new | old / new |")
    print("|---|---|---|---|")
    for n_steps, t_old, t_new in bench_old_new_per_qp(old, ROBOT_APPROACH, 100, rng):
        print(f"| {n_steps} | {t_old:.1f} | {t_new:.1f} | {t_old / t_new:.2f} |")
    print()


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
        qpo = QpoasesSolver(qp0)
        osq = OsqpSolver(qp0) if osqp is not None else None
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
                if osq is not None:
                    t = time.perf_counter()
                    ok_o, x_o, _ = osq.solve(qp)
                    t_osqp.append(time.perf_counter() - t)
                else:
                    ok_o, x_o = True, sol.speed_changes_mps
                    t_osqp.append(math.nan)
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
    ap.add_argument("--baseline", default=BASELINE_REV, help="git revision of 'old'")
    ap.add_argument("--quick", action="store_true", help="only the old/new tables")
    args = ap.parse_args()
    print_old_new(args)
    if args.quick:
        return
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
