"""Single-box episodes drawn one seed each: the deep-box sweeps of docs/tuning.md.

Run: ``python bench/box_grid.py [--board] SEED0 N HMIN HMAX DMIN DMAX [SPEED_MIN SPEED_MAX]``

Episode k uses ``numpy.random.default_rng(SEED0 + k)`` to draw, in this order, the
box's height in [HMIN, HMAX] m, its depth in [DMIN, DMAX] m, the speed in
[SPEED_MIN, SPEED_MAX] m/s (2.4 when not given) and the start distance in [3, 7] m,
and runs it with lidar seed SEED0 + k on the modelled clock (reproducible); ``--board``
turns off the loop's deep-box trigger (``AutonomyParams.deep_depth_m``: every box is then
planned as the paper's 5 cm board; docs/design.md, "Deep boxes"). It prints
one line per episode (outcome, contacts, clearance, reason) and the total.
``cheetah-jump evaluate --depth-min/--depth-max`` samples courses the same way in
spirit but from its own stream; this script is what the tuning tables were made with.
"""

import argparse

import numpy as np

from planner.model import Obstacle
from sim.autonomy import DEEP_DEPTH_M, AutonomyParams
from sim.episode import Scenario, run_episode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--board", action="store_true", help="the deep-box trigger off")
    parser.add_argument("seed0", type=int)
    parser.add_argument("n", type=int)
    for name in ("hmin", "hmax", "dmin", "dmax"):
        parser.add_argument(name, type=float)
    parser.add_argument("speeds", type=float, nargs="*", help="SPEED_MIN SPEED_MAX (m/s)")
    args = parser.parse_args()
    if len(args.speeds) not in (0, 2):
        parser.error(f"give both SPEED_MIN and SPEED_MAX or neither, got {args.speeds}")
    smin, smax = args.speeds or (2.4, 2.4)
    cleared = 0
    for k in range(args.n):
        seed = args.seed0 + k
        rng = np.random.default_rng(seed)
        h = rng.uniform(args.hmin, args.hmax)
        depth = rng.uniform(args.dmin, args.dmax)
        v = rng.uniform(smin, smax)
        dist = rng.uniform(3.0, 7.0)
        loop = AutonomyParams.for_speed(v, deep_depth_m=None if args.board else DEEP_DEPTH_M)
        scenario = Scenario([Obstacle(dist, h, depth)], speed_mps=v, seed=seed)
        r = run_episode(scenario, autonomy=loop)
        o = r.obstacles[0]
        cleared += r.cleared
        print(
            f"seed={seed} v={v:.2f} h={h:.3f} depth={depth:.3f} d={dist:.2f} "
            f"cleared={r.cleared} fell={r.fell} collided={o.collided} geoms={o.contact_geoms} "
            f"min_clearance={o.min_clearance_m:.3f} reason={r.reason}",
            flush=True,
        )
    print(f"TOTAL {cleared}/{args.n}")


if __name__ == "__main__":
    main()
