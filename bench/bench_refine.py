"""In-flight re-plan: ``JumpPlanner.refine`` (capped SQP starts) against a full warm ``solve``.

Each case solves a random jump from the nominal bound's touchdown state, then re-plans
it from a start moved as the loop's in-flight prediction moves it: after an approach
stride (2 cm, 0.02 rad) or after a landing (9 cm farther, 0.1 rad nose-down, 0.1 m/s
slower). Both re-plans start from the first plan (the planner's warm start); the
baseline is the full ``solve`` (40 iterations per start, 0.3 s budget), run in the same
process on the same cases. The loop gives ``refine`` the flight time left, ~60-90 ms.

Run: ``python bench/bench_refine.py [--n 60] [--seed 0] [--budget 0.06]``.
"""

from __future__ import annotations

import argparse
import copy
from dataclasses import replace

import numpy as np

from planner.jump import JumpPlanner
from planner.model import Obstacle, nominal_touchdown_state
from planner.tuned import ROBOT_JUMP
from sim.autonomy import AutonomyParams

SHIFTS = {  # (Δd m, Δθ rad, Δv m/s) of the re-plan's start
    "approach stride": (-0.02, -0.02, 0.0),
    "after a landing": (0.09, -0.10, -0.10),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=float, default=0.06)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    planner = JumpPlanner(params=ROBOT_JUMP)
    planner.use_warm_table(AutonomyParams().touchdown_bias)  # as build_jump_planner does
    start = nominal_touchdown_state(2.4)
    rows = {k: {"refine": [], "solve": []} for k in SHIFTS}
    n_base = 0
    for _ in range(args.n):
        obstacle = Obstacle(float(rng.uniform(0.74, 0.86)), float(rng.uniform(0.275, 0.40)))
        planner.reset()
        base = planner.solve(start, obstacle)
        if not base.success:
            continue
        n_base += 1
        last = copy.deepcopy(planner._last)  # both re-plans start from this plan
        for name, (dd, dth, dv) in SHIFTS.items():
            moved = replace(start, pitch_rad=start.pitch_rad + dth, vx_mps=start.vx_mps + dv)
            target = (start.pitch_rad, start.pitch_rate_radps)
            far = replace(obstacle, distance_m=obstacle.distance_m + dd)
            planner._last = copy.deepcopy(last)
            quick = planner.refine(moved, far, landing_target=target, time_budget_s=args.budget)
            planner._last = copy.deepcopy(last)
            full = planner.solve(moved, far, landing_target=target)
            rows[name]["refine"].append((quick.success, quick.solve_time_s))
            rows[name]["solve"].append((full.success, full.solve_time_s))
    print(f"\n{n_base} feasible jumps (of {args.n} random), re-planned from two kinds of start")
    print(f"{'start':16s} {'method':7s} {'solved':>8s} {'median ms':>10s} {'p95 ms':>8s}")
    for name, by in rows.items():
        medians = {}
        for method, res in by.items():
            ok = sum(r[0] for r in res)
            t = np.array([r[1] for r in res]) * 1e3
            medians[method] = np.median(t)
            print(
                f"{name:16s} {method:7s} {ok:4d}/{len(res):<3d} {np.median(t):10.2f} "
                f"{np.percentile(t, 95):8.2f}"
            )
        print(f"{name:16s} solve / refine median: {medians['solve'] / medians['refine']:.1f}x")


if __name__ == "__main__":
    main()
