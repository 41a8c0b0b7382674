"""The jump NLP's reach map: where the loop's jump is feasible, by speed, height and depth.

For each jump-stride speed v and box height h, the loop's jump planner
(``sim.autonomy.build_jump_planner``) solves from the bound's touchdown state at v plus
the loop's touchdown-bias prior (what ``Autonomy`` plans from) for box distances on a
2.5 cm grid, and prints the feasible distances and the modelled compute time. A row
stops two cells after its feasible run ends (the infeasible cells beyond are slow and
stay infeasible). The goal boxes of ``planner.tuned.ROBOT_GOAL_BOXES`` sit inside it
(docs/tuning.md, "Speed range").

Run: ``python bench/reach_map.py [--speeds 2.4 2.8 3.2] [--heights 0.30 0.35 0.40 0.43 0.46]
[--depths 0.05] [--start 0.6] [--stop 1.35]``. A depth is the one the NLP plans for (the
loop plans a deep box for the lidar's upper bound plus ``depth_margin_m``).
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import replace

import numpy as np

from planner.clock import MODELLED
from planner.model import Obstacle
from planner.params import GaitParams, RobotParams
from planner.pipeline import build_jump_planner
from sim.autonomy import AutonomyParams
from sim.simulator import orbit_touchdown_state


def main() -> None:
    """Print one line per (speed, height): the feasible distances and the solve times."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[2.4, 2.6, 2.8, 3.0, 3.2])
    parser.add_argument("--heights", type=float, nargs="+", default=[0.30, 0.35, 0.40, 0.43, 0.46])
    parser.add_argument("--depths", type=float, nargs="+", default=[0.05])
    parser.add_argument("--start", type=float, default=0.6)
    parser.add_argument("--stop", type=float, default=1.35)
    args = parser.parse_args()
    planner = build_jump_planner()
    bias = AutonomyParams().touchdown_bias
    distances = np.round(np.arange(args.start, args.stop + 1e-9, 0.025), 3)
    for v in args.speeds:
        s = orbit_touchdown_state(v, RobotParams(), GaitParams())
        start = replace(
            s,
            z_m=s.z_m + bias[0],
            pitch_rad=s.pitch_rad + bias[1],
            vz_mps=s.vz_mps + bias[2],
            pitch_rate_radps=s.pitch_rate_radps + bias[3],
        )
        for depth, h in itertools.product(args.depths, args.heights):
            marks, feasible, times = [], [], []
            failures, seen = 0, False
            for d in distances:
                if seen and failures >= 2:
                    marks.append(" ")
                    continue
                planner.reset()
                sol = planner.solve(start, Obstacle(float(d), h, depth), clock=MODELLED)
                marks.append("#" if sol.success else ".")
                if sol.success:
                    seen, failures = True, 0
                    feasible.append(float(d))
                    times.append(sol.compute_time_s * 1e3)
                else:
                    failures += 1
            span = f"{feasible[0]:.3f}-{feasible[-1]:.3f} m" if feasible else "none"
            timing = f"median {np.median(times):.0f} ms, max {max(times):.0f} ms" if times else ""
            where = f"v = {v:.2f} m/s, h = {h:.3f} m, depth {depth:.2f} m"
            print(f"{where}: {span:16s} {''.join(marks)}  {timing}")


if __name__ == "__main__":
    main()
