"""The jump NLP's envelope over a sweep's boxes: which of them any start could jump.

``cheetah-jump evaluate`` says how many boxes the loop clears; this says how many its
planner could jump at all. For each box of the sweep (the same draws as
``cheetah-jump evaluate`` with the same flags), the loop's jump planner
(``planner.pipeline.build_jump_planner``) solves from the bound's touchdown state plus
the loop's touchdown-bias prior at each jump speed of ``--jump-speeds`` and each
distance from ``--start`` to ``--stop`` in ``--step`` steps, for the box's true height
and its true depth plus ``AutonomyParams.depth_margin_m`` (the loop plans for the
lidar's upper bound plus that margin, never less), until one start is feasible. A box
with no feasible start here has none in the loop either, whatever the approach does:
the start is ideal (on the orbit, the face known exactly, the depth known to 2 cm).

The table groups the boxes by height and depth; with ``--results`` (the ``--out`` JSON
of the same ``cheetah-jump evaluate`` sweep) it adds how many of them the loop cleared.

Run: ``python bench/envelope.py [--episodes 100 --seed 5000 ...] [--results FILE.json]``
(the defaults are the issue's single-box target sweep: 1.8–3.2 m/s × 27.5–46 cm ×
5–40 cm deep, seed 5000; ~12 min on two cores with ``--results``, which searches only
the boxes the loop did not clear).
"""

from __future__ import annotations

import argparse
import json
from multiprocessing import Pool

import numpy as np

from planner.clock import MODELLED
from planner.model import Obstacle
from planner.params import GaitParams, RobotParams
from planner.pipeline import build_jump_planner, jump_start_state
from sim.autonomy import AutonomyParams
from sim.evaluate import Sweep
from sim.simulator import orbit_touchdown_state

HEIGHT_BANDS_M = (0.275, 0.35, 0.40, 0.43, 0.46)
# The deep trigger (AutonomyParams.deep_depth_m) splits boards from deep boxes.
DEPTH_BANDS_M = (0.05, 0.12, 0.25, 0.40)

_PLANNER = None


def _start(speed_mps: float):
    """The loop's jump start at a speed: the orbit plus its touchdown-bias prior."""
    orbit = lambda v: orbit_touchdown_state(v, RobotParams(), GaitParams())  # noqa: E731
    return jump_start_state(speed_mps, AutonomyParams().touchdown_bias, orbit)


def _box_envelope(job: tuple[float, float, tuple[float, ...], tuple[float, ...]]) -> list:
    """For one box, the first feasible distance at each jump speed (None: none)."""
    global _PLANNER
    if _PLANNER is None:
        _PLANNER = build_jump_planner()
    height, depth, speeds, distances = job
    found = []
    for v in speeds:
        start, first = _start(v), None
        for d in distances:
            _PLANNER.reset()
            if _PLANNER.solve(start, Obstacle(d, height, depth), clock=MODELLED).success:
                first = d
                break
        found.append(first)
    return found


def _band(value: float, edges: tuple[float, ...]) -> int:
    return int(min(max(np.searchsorted(edges, value, side="right") - 1, 0), len(edges) - 2))


def main() -> None:
    """Print the envelope table of the sweep's boxes."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--speed-range", type=float, nargs=2, default=[1.8, 3.2])
    parser.add_argument("--height-range", type=float, nargs=2, default=[0.275, 0.46])
    parser.add_argument("--depth-range", type=float, nargs=2, default=[0.05, 0.40])
    parser.add_argument("--jump-speeds", type=float, nargs="+", default=[2.4, 2.8, 3.2])
    parser.add_argument("--start", type=float, default=0.60)
    parser.add_argument("--stop", type=float, default=1.20)
    parser.add_argument("--step", type=float, default=0.05)
    parser.add_argument("--results", default="", help="the sweep's --out JSON")
    args = parser.parse_args()

    sweep = Sweep(
        episodes=args.episodes,
        seed=args.seed,
        speed_range_mps=tuple(args.speed_range),
        height_range_m=tuple(args.height_range),
        depth_range_m=tuple(args.depth_range),
    )
    scenarios = sweep.scenarios()
    margin = AutonomyParams().depth_margin_m
    speeds = tuple(args.jump_speeds)
    distances = tuple(np.round(np.arange(args.start, args.stop + 1e-9, args.step), 3).tolist())
    boxes = [s.obstacles[0] for s in scenarios]
    cleared = {}
    if args.results:
        with open(args.results) as fh:
            cleared = {r["scenario"]["seed"]: bool(r["cleared"]) for r in json.load(fh)}
        missing = [s.seed for s in scenarios if s.seed not in cleared]
        if missing:
            raise SystemExit(f"--results has no row for seeds {missing[:5]}: not this sweep's")
    # A box the loop cleared is jumpable; only the others are searched (an infeasible
    # solve runs every start: ~1 s each).
    todo = [i for i, s in enumerate(scenarios) if not cleared.get(s.seed, False)]
    jobs = [(boxes[i].height_m, boxes[i].depth_m + margin, speeds, distances) for i in todo]
    with Pool(2) as pool:
        searched = dict(zip(todo, pool.map(_box_envelope, jobs, chunksize=1), strict=True))
    found = [searched.get(i, [0.0] * len(speeds)) for i in range(len(scenarios))]

    # Per cell: boxes, jumpable at any speed, at each speed, cleared by the loop.
    cells: dict[tuple[int, int], np.ndarray] = {}
    for s, o, f in zip(scenarios, boxes, found, strict=True):
        key = (_band(o.height_m, HEIGHT_BANDS_M), _band(o.depth_m, DEPTH_BANDS_M))
        c = cells.setdefault(key, np.zeros(3 + len(speeds), dtype=int))
        feasible = [d is not None for d in f]
        c += [1, any(feasible), *feasible, cleared.get(s.seed, False)]

    cols = ["boxes", "jumpable", *(f"at {v:.1f}" for v in speeds)]
    cols += ["cleared"] if cleared else []
    print(f"{'height [cm]':>12} {'depth [cm]':>11} " + " ".join(f"{c:>8}" for c in cols))
    total = sum(cells.values())
    for (hi, di), c in [*sorted(cells.items()), ((None, None), total)]:
        if hi is None:
            h, d = "all", ""
        else:
            h = f"{HEIGHT_BANDS_M[hi] * 100:.1f}–{HEIGHT_BANDS_M[hi + 1] * 100:.1f}"
            d = f"{DEPTH_BANDS_M[di] * 100:.0f}–{DEPTH_BANDS_M[di + 1] * 100:.0f}"
        values = c if cleared else c[:-1]
        print(f"{h:>12} {d:>11} " + " ".join(f"{int(v):>8}" for v in values))
    print(
        f"jumpable: a feasible start at some jump speed in {speeds} m/s and distance "
        f"{distances[0]:.2f}–{distances[-1]:.2f} m (every {args.step:.3f} m), planned "
        f"{margin * 100:.0f} cm deeper than the box"
    )
    if cleared:
        print("a box the loop cleared counts as jumpable at every speed (not searched)")


if __name__ == "__main__":
    main()
