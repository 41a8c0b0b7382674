"""Real-time factor of the headless simulation with the bounding controller.

Prints simulated seconds per wall second (median over runs) for physics alone
(the baseline, run in the same process), physics plus the 1 kHz controller, and
that plus a 541-beam lidar scan at 40 Hz; then a profile of the full loop.

    python bench/bench_sim.py [--runs 5] [--seconds 2]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time

import mujoco

from sim.simulator import Simulator


def physics_only(sim: Simulator, seconds: float) -> float:
    """Bound for 0.5 s to get a realistic contact state, then step physics with the last torques."""
    sim.reset(2.4)
    sim.run(0.5)
    m, d = sim.model, sim.data
    n = round(seconds / sim.control_period_s)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d, nstep=sim._substeps)
    return seconds / (time.perf_counter() - t0)


def with_controller(sim: Simulator, seconds: float, lidar_hz: float = 0.0) -> float:
    sim.reset(2.4)
    sim.run(0.5)
    n = round(seconds / sim.control_period_s)
    every = round(1.0 / (lidar_hz * sim.control_period_s)) if lidar_hz else 0
    t0 = time.perf_counter()
    for k in range(n):
        sim.step()
        if every and k % every == 0:
            sim.scan()
    return seconds / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per run")
    args = parser.parse_args()

    sim = Simulator()
    dt = sim.model.opt.timestep
    print(
        f"physics {1 / dt:.0f} Hz, control {1 / sim.control_period_s:.0f} Hz, "
        f"{args.runs} runs x {args.seconds:g} s simulated\n"
    )
    rows = [
        ("physics only (baseline)", lambda: physics_only(sim, args.seconds)),
        ("physics + controller", lambda: with_controller(sim, args.seconds)),
        ("physics + controller + lidar 40 Hz", lambda: with_controller(sim, args.seconds, 40.0)),
    ]
    results = {}
    for name, fn in rows:
        results[name] = statistics.median(fn() for _ in range(args.runs))
    base = results[rows[0][0]]
    print(f"{'configuration':<38} {'RTF (median)':>12} {'vs baseline':>12} {'us / 1 ms sim':>14}")
    for name, rtf in results.items():
        print(f"{name:<38} {rtf:12.1f} {rtf / base:12.2f} {1e3 / rtf:14.1f}")

    # Where the time goes.
    sim.reset(2.4)
    sim.run(0.5)
    prof = cProfile.Profile()
    prof.enable()
    for k in range(round(args.seconds / sim.control_period_s)):
        sim.step()
        if k % 25 == 0:
            sim.scan()
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(12)
    print("\nprofile (tottime; cProfile inflates Python-side costs):")
    print("\n".join(out.getvalue().splitlines()[6:22]))


if __name__ == "__main__":
    main()
