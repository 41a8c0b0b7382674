"""Jump NLP solve times: SQP (DAQP, qpOASES) vs IPOPT, cold vs warm, closed form vs RK4.

Random obstacles (heights 0.25-0.43 m, distances 0.5-1.2 m from the CoM at
touchdown, start speeds 1.8-3.2 m/s: the nominal bound's touchdown state). A
"feasible" obstacle is one that a closed-form solver solved; statistics are over those.
Warm: solved in sequence with the planner's warm start from the previous
obstacle; cold: ``warm_start=False``. The baseline is the same NLP with the
stride integrated by RK4 (one step per constraint sample) instead of the
paper's closed form.

Run: ``python bench/bench_jump.py [--n 100] [--seed 0] [--skip-rk4]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

from planner.jump import JumpPlanner
from planner.model import Obstacle, nominal_touchdown_state
from planner.params import GaitParams, JumpParams, RobotParams


def random_cases(n: int, seed: int):
    rng = np.random.default_rng(seed)
    speeds = rng.uniform(1.8, 3.2, n)
    heights = rng.uniform(0.25, 0.43, n)
    distances = rng.uniform(0.5, 1.2, n)
    states = {}
    cases = []
    for v, h, d in zip(speeds, heights, distances, strict=True):
        key = round(float(v), 3)
        if key not in states:
            states[key] = nominal_touchdown_state(key)
        cases.append((states[key], Obstacle(float(d), float(h))))
    return cases


def run(planner: JumpPlanner, cases, warm: bool):
    planner.reset()
    out = []
    for state, obstacle in cases:
        sol = planner.solve(state, obstacle, warm_start=warm)
        out.append((sol.success, sol.solve_time_s, sol.iterations))
    return out


def stats(results, mask):
    t = np.array([r[1] for r, m in zip(results, mask, strict=True) if m]) * 1e3
    ok = sum(r[0] for r, m in zip(results, mask, strict=True) if m)
    return ok, t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-rk4", action="store_true")
    args = parser.parse_args()
    cases = random_cases(args.n, args.seed)
    robot, gait = RobotParams(), GaitParams()

    configs = {
        "sqpmethod": JumpParams(solver="sqpmethod"),  # with DAQP, the default
        "sqp-qpoases": JumpParams(solver="sqpmethod", qp_solver="qpoases"),
        "ipopt": JumpParams(solver="ipopt"),
    }
    results = {}
    for name, params in configs.items():
        t0 = time.perf_counter()
        planner = JumpPlanner(robot, gait, params)
        build = time.perf_counter() - t0
        for warm in (True, False):
            results[(name, warm)] = run(planner, cases, warm)
        print(f"built {name} in {build:.2f} s", flush=True)
    if not args.skip_rk4:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run as a script
        from bench.rk4_jump import RK4JumpPlanner

        t0 = time.perf_counter()
        planner = RK4JumpPlanner(robot, gait, JumpParams(solver="sqpmethod"))
        print(f"built RK4 sqpmethod in {time.perf_counter() - t0:.2f} s", flush=True)
        for warm in (True, False):
            results[("rk4-sqpmethod", warm)] = run(planner, cases, warm)

    # Feasible: solved by a closed-form solver (the RK4 NLP is a different, approximate problem).
    closed = [v for k, v in results.items() if not k[0].startswith("rk4")]
    feasible = [any(r[i][0] for r in closed) for i in range(len(cases))]
    n_feas = sum(feasible)
    print(f"\n{len(cases)} random obstacles, {n_feas} feasible (solved by a closed-form solver)\n")
    print(
        f"{'solver':16s} {'start':5s} {'solved':>8s} {'median ms':>10s} "
        f"{'p95 ms':>8s} {'mean ms':>8s}"
    )
    medians = {}
    for (name, warm), res in results.items():
        ok, t = stats(res, feasible)
        medians[(name, warm)] = np.median(t)
        print(
            f"{name:16s} {'warm' if warm else 'cold':5s} {ok:4d}/{n_feas:<3d} "
            f"{np.median(t):10.2f} {np.percentile(t, 95):8.2f} {np.mean(t):8.2f}"
        )
    if ("rk4-sqpmethod", True) in medians:
        for warm in (True, False):
            ratio = medians[("rk4-sqpmethod", warm)] / medians[("sqpmethod", warm)]
            print(f"RK4 / closed form, sqpmethod {'warm' if warm else 'cold'}: {ratio:.1f}x")
    for other in ("sqp-qpoases", "ipopt"):
        for warm in (True, False):
            ratio = medians[(other, warm)] / medians[("sqpmethod", warm)]
            print(f"{other} / sqpmethod {'warm' if warm else 'cold'}: {ratio:.1f}x")
    _ = ca  # casadi is imported so its banner prints before the table


if __name__ == "__main__":
    main()
