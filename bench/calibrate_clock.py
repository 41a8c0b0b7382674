"""Calibrate the modelled compute clock (``planner.clock.CALIBRATED``) on this machine.

Times what the loop runs, with the thread's CPU time (so that other processes on
the machine do not inflate it):

- the loop's jump planner (``build_jump_planner``: ``ROBOT_JUMP``, the nominal-landing
  objective, verification included) on goal-box starts (0.76-0.86 m, 2.40-2.65 m/s,
  27-40.5 cm, the loop's touchdown bias), on starts past the goal box (0.9-1.1 m, where
  several starts fail), and ``refine`` from after-landing starts (9 cm farther,
  0.1 rad nose-down), each call's CPU time against its starts and SQP iterations;
- every solver call alone (the time of one start against its iterations), which
  separates the cost of an iteration from the cost of a start;
- the IPOPT fallback on its own (time per iteration);
- ``plan_approach`` with the loop's ``ROBOT_APPROACH`` from the loop's starts
  (1-8 m, 1.8-3.2 m/s), its CPU time against its number of QPs.

It prints the fitted constants beside the committed ones, their ratio, and how well the
model predicts each call (relative error percentiles). Run it on the CI machine class
when a planner changes and copy the fitted column into ``CALIBRATED``.

Run: ``python bench/calibrate_clock.py [--n 60] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import copy
import time
from dataclasses import fields, replace

import numpy as np

from planner.approach import plan_approach
from planner.clock import CALIBRATED, WORK, LatencyModel, ModelledClock
from planner.model import Obstacle, nominal_touchdown_state
from planner.pipeline import build_jump_planner
from planner.tuned import ROBOT_APPROACH
from sim.autonomy import AutonomyParams


class _Timed:
    """A CasADi solver that records (CPU s, iterations) of every call."""

    def __init__(self, solver, log: list[tuple[float, int]]):
        self._solver, self._log = solver, log

    def __call__(self, **kwargs):
        t0 = time.thread_time()
        try:
            return self._solver(**kwargs)
        finally:
            dt = time.thread_time() - t0
            try:
                n = int(self._solver.stats().get("iter_count", 0))
            except RuntimeError:
                n = 0
            self._log.append((dt, n))

    def stats(self):
        return self._solver.stats()


def _jump_cases(rng: np.random.Generator, n: int) -> list[tuple[str, object, Obstacle]]:
    bias = AutonomyParams().touchdown_bias
    cases = []
    for k in range(n):
        v = float(rng.uniform(2.40, 2.65))
        s = nominal_touchdown_state(v)
        s = replace(
            s,
            z_m=s.z_m + bias[0],
            pitch_rad=s.pitch_rad + bias[1],
            vz_mps=s.vz_mps + bias[2],
            pitch_rate_radps=s.pitch_rate_radps + bias[3],
        )
        far = k % 4 == 3  # a quarter past the goal box: failing starts, more of them
        d = float(rng.uniform(0.9, 1.1) if far else rng.uniform(0.76, 0.86))
        cases.append(("past box" if far else "goal box", s, Obstacle(d, rng.uniform(0.27, 0.405))))
    return cases


def _fit(rows: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Non-negative least squares of y on the columns of rows."""
    from scipy.optimize import nnls

    coef, _ = nnls(rows, y)
    return coef


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=60, help="jump cases (and 5x approach cases)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)

    print("building the loop's jump planner ...", flush=True)
    planner = build_jump_planner()
    calls: list[tuple[float, int]] = []
    planner._solver = _Timed(planner._solver, calls)
    ipopt_calls: list[tuple[float, int]] = []  # the IPOPT fallback's, inside whole calls
    if planner._robust is not None:
        planner._robust = _Timed(planner._robust, ipopt_calls)
    cap = AutonomyParams().refine_max_iterations
    planner.refine(nominal_touchdown_state(2.4), Obstacle(0.8, 0.3), max_iterations=cap)
    planner._quick[cap] = _Timed(planner._quick[cap], calls)
    for name in ("_table_start", "_table_solver"):  # the warm-start table's start, projection
        if getattr(planner, name, None) is not None:
            setattr(planner, name, _Timed(getattr(planner, name), calls))
    if getattr(planner, "_polisher", None) is not None:  # its starts are charged as starts
        planner._polisher = _Timed(planner._polisher, calls)

    # Whole calls: (kind, CPU s, solver calls, iterations, CPU s in the solver calls). The
    # solver calls are counted from the log: a polishing start is charged but not in starts.
    whole: list[tuple[str, float, int, int, float, int]] = []

    def record(kind: str, t0: float, n0: int, k0: int) -> None:
        mine, ipopt = calls[n0:], ipopt_calls[k0:]
        whole.append(
            (
                kind,
                time.thread_time() - t0,
                len(mine) + len(ipopt),
                sum(i for _, i in mine),
                sum(t for t, _ in mine + ipopt),
                sum(i for _, i in ipopt),
            )
        )

    for kind, state, obstacle in _jump_cases(rng, args.n):
        planner.reset()
        t0, n0, k0 = time.thread_time(), len(calls), len(ipopt_calls)
        sol = planner.solve(state, obstacle)
        record(kind, t0, n0, k0)
        if not sol.success:
            continue
        last = copy.deepcopy(planner._last)
        moved = replace(state, pitch_rad=state.pitch_rad - 0.10, vx_mps=state.vx_mps - 0.10)
        far = replace(obstacle, distance_m=obstacle.distance_m + 0.09)
        planner._last = last
        t0, n0, k0 = time.thread_time(), len(calls), len(ipopt_calls)
        planner.refine(
            moved,
            far,
            landing_target=(state.pitch_rad, state.pitch_rate_radps),
            max_iterations=cap,
            time_budget_s=0.2,
        )
        record("refine", t0, n0, k0)

    # One solver call: CPU s = its fixed part + iterations x iteration cost.
    per = np.array(calls)
    a_start, c_iter = _fit(np.c_[np.ones(len(per)), per[:, 1]], per[:, 0])
    # The rest of a call (pre-check, verification, per-start Python) against its starts.
    w = np.array([(t, s, i, ts) for _, t, s, i, ts, _ in whole])
    call_s, b_start = _fit(np.c_[np.ones(len(w)), w[:, 1]], w[:, 0] - w[:, 3])
    start_s = a_start + b_start

    # IPOPT fallback: its own time per iteration.
    ipopt_log: list[tuple[float, int]] = []
    if planner._robust is not None:
        planner._robust = _Timed(planner._robust._solver, ipopt_log)
        for _kind, state, obstacle in _jump_cases(rng, max(args.n // 6, 4)):
            planner.reset()
            fallback = [st for st in planner._starts(False, None) if st[0] is planner._robust]
            planner._solve_unlocked(state, obstacle, _starts=fallback)
    ip = np.array([r for r in ipopt_log + ipopt_calls if r[1] > 0])
    ipopt_s = float(np.median(ip[:, 0] / ip[:, 1])) if ip.size else CALIBRATED.ipopt_iteration_s

    # Approach: CPU s against QPs.
    appr = []
    for _ in range(5 * args.n):
        d, v = float(rng.uniform(1.0, 8.0)), float(rng.uniform(1.8, 3.2))
        t0 = time.thread_time()
        plan = plan_approach(d, v, ROBOT_APPROACH)
        appr.append((time.thread_time() - t0, len(plan.costs_by_horizon)))
    ap = np.array(appr)
    a_call, a_qp = _fit(np.c_[np.ones(len(ap)), ap[:, 1]], ap[:, 0])

    fitted = LatencyModel(
        approach_call_s=round(float(a_call), 6),
        approach_qp_s=round(float(a_qp), 6),
        jump_call_s=round(float(call_s), 5),
        jump_start_s=round(float(start_s), 5),
        jump_iteration_s=round(float(c_iter), 6),
        ipopt_iteration_s=round(ipopt_s, 5),
    )
    print(f"\n{len(whole)} jump calls ({len(per)} solver starts), {len(ap)} approach calls")
    print(f"{'constant':<20} {'committed':>12} {'fitted':>12} {'fitted/committed':>17}")
    for f in fields(LatencyModel):
        old, new = getattr(CALIBRATED, f.name), getattr(fitted, f.name)
        ratio = new / old if old else float("nan")
        print(f"{f.name:<20} {old * 1e3:10.3f}ms {new * 1e3:10.3f}ms {ratio:17.2f}")

    print("\nhow the models predict each call (charged / measured CPU)")
    print(f"{'calls':<10} {'model':<10} {'n':>4} {'p5':>6} {'median':>7} {'p95':>6} {'max':>6}")
    for name, model in (("committed", CALIBRATED), ("fitted", fitted)):
        clock = ModelledClock(model)
        for kind in ("goal box", "past box", "refine"):
            rows = [(t, s, i, j) for k, t, s, i, _, j in whole if k == kind]
            if not rows:
                continue
            ratio = [
                (
                    clock.cost_s("jump_call")
                    + clock.cost_s("jump_start", s)
                    + clock.cost_s("jump_iteration", i)
                    + clock.cost_s("ipopt_iteration", j)
                )
                / t
                for t, s, i, j in rows
            ]
            q = np.percentile(ratio, [5, 50, 95, 100])
            print(
                f"{kind:<10} {name:<10} {len(rows):4d} {q[0]:6.2f} {q[1]:7.2f} {q[2]:6.2f} "
                f"{q[3]:6.2f}"
            )
        ratio = [
            (clock.cost_s("approach_call") + clock.cost_s("approach_qp", n)) / t for t, n in ap
        ]
        q = np.percentile(ratio, [5, 50, 95, 100])
        print(
            f"{'approach':<10} {name:<10} {len(ap):4d} {q[0]:6.2f} {q[1]:7.2f} {q[2]:6.2f} "
            f"{q[3]:6.2f}"
        )
    med = {k: np.median([w[1] for w in whole if w[0] == k]) for k in ("goal box", "refine")}
    print(
        f"\nmeasured CPU per call: goal box median {med['goal box'] * 1e3:.1f} ms, "
        f"refine median {med['refine'] * 1e3:.1f} ms; approach median "
        f"{np.median(ap[:, 0]) * 1e6:.0f} µs ({np.mean(ap[:, 1]):.1f} QPs)"
    )
    print("work units:", ", ".join(WORK))


if __name__ == "__main__":
    main()
