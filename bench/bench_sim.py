"""Real-time factor of the headless simulation with the bounding controller.

Prints simulated seconds per wall second (median over runs) for physics alone
(the baseline, run in the same process), physics plus the 1 kHz controller, that
plus a 541-beam lidar scan at 40 Hz, and a whole episode (``run_episode``:
controller, lidar, perception, autonomy, contact and clearance monitors, records;
``--episode-seconds`` of plain bounding with the only box 40 m away, beyond the
lidar, so no jump is solved; the jump planner built beforehand), each beside the
bare ``mj_step`` baseline; CPU-time RTFs (``time.process_time``) too, since wall
time on a shared machine measures the neighbours. Then a profile of the loop, and
why the controller keeps its own 1 kHz copies: the time per control tick of each
specialised copy (both legs' kinematics, four stance force shapes, two swing
curves) beside the shared implementation it equals (planner.kinematics,
planner.model.stance_shape_value, planner.bezier.evaluate; tests/sim/
test_sim_fast_copies.py holds them equal to 1e-12).

    python bench/bench_sim.py [--runs 5] [--seconds 2] [--tree DIR]

``--tree DIR`` imports ``sim`` and ``planner`` from another checkout (e.g. an
older revision exported with ``git archive``), to time it with this same script.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import os
import pstats
import statistics
import sys
import time

import mujoco
import numpy as np

if "--tree" in sys.argv:  # before the project's imports
    sys.path.insert(0, os.path.abspath(sys.argv[sys.argv.index("--tree") + 1]))
else:
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sim.simulator import Simulator


def _rtf(seconds: float, fn) -> tuple[float, float]:
    """(wall RTF, CPU RTF) of ``fn`` simulating ``seconds``."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return seconds / (time.perf_counter() - w), seconds / (time.process_time() - c)


def physics_only(sim: Simulator, seconds: float) -> tuple[float, float]:
    """Bound for 0.5 s to get a realistic contact state, then step physics with the last torques."""
    sim.reset(2.4)
    sim.run(0.5)
    m, d = sim.model, sim.data
    n = round(seconds / sim.control_period_s)

    def go():
        for _ in range(n):
            mujoco.mj_step(m, d, nstep=sim._substeps)

    return _rtf(seconds, go)


def with_controller(sim: Simulator, seconds: float, lidar_hz: float = 0.0) -> tuple[float, float]:
    sim.reset(2.4)
    sim.run(0.5)
    n = round(seconds / sim.control_period_s)
    every = round(1.0 / (lidar_hz * sim.control_period_s)) if lidar_hz else 0

    def go():
        for k in range(n):
            sim.step()
            if every and k % every == 0:
                sim.scan()

    return _rtf(seconds, go)


def whole_episode(planner, seconds: float) -> tuple[float, float]:
    """``run_episode`` of plain bounding (the box beyond the lidar), the planner prebuilt."""
    from planner.model import Obstacle
    from sim.episode import Scenario, run_episode

    far = Obstacle(distance_m=40.0, height_m=0.3, depth_m=0.05)
    scenario = Scenario((far,), speed_mps=2.4, seed=0, duration_s=seconds)
    return _rtf(seconds, lambda: run_episode(scenario, jump_planner=planner))


def _shared_kinematics(legs, q, qd, robot) -> list[tuple[float, ...]]:
    """Both legs' foot kinematics from planner.kinematics' leg_fk and leg_jacobian."""
    from planner.kinematics import leg_fk, leg_jacobian

    c, s = math.cos(q[2]), math.sin(q[2])
    out = []
    for leg in legs:
        hip, knee = q[leg.hip_qpos], q[leg.knee_qpos]
        fx, fz = leg_fk(hip, knee, robot)
        a1, b1, a2, b2 = leg_jacobian(hip, knee, robot)
        bx = fx + leg.shoulder_x_body
        rx, rz = c * bx - s * fz, s * bx + c * fz
        jx1, jz1 = c * a1 - s * b1, s * a1 + c * b1
        jx2, jz2 = c * a2 - s * b2, s * a2 + c * b2
        d1, d2 = qd[leg.hip_dof], qd[leg.knee_dof]
        vx = qd[0] - qd[2] * rz + jx1 * d1 + jx2 * d2
        vz = qd[1] + qd[2] * rx + jz1 * d1 + jz2 * d2
        out.append((q[0] + rx, q[1] + rz, vx, vz, jx1, jz1, jx2, jz2))
    return out


def fast_copies(sim: Simulator, ticks: int) -> list[tuple[str, float, float]]:
    """(what, specialised µs, shared µs) per control tick, CPU time, one process."""
    from planner import bezier
    from planner.model import stance_shape_value
    from sim.bounding.legs import both_kinematics
    from sim.bounding.stance import shape_value
    from sim.bounding.swing import bezier_to_power, horner

    ctrl, robot = sim.controller, sim.robot
    legs = tuple(ctrl.legs.values())
    l1, l2 = robot.thigh_length_m, robot.shank_length_m
    q, qd = sim.data.qpos.tolist(), sim.data.qvel.tolist()
    gait = sim.gait
    pair = tuple(tuple(float(v) for v in half) for half in (gait.shape_rise, gait.shape_fall))
    curve = np.array([0.05, 0.3, -0.2, 0.1, 0.12])  # a swing curve's five points
    poly = bezier_to_power(tuple(curve))
    rate = 5.0
    ss = [(k % 200) / 200.0 for k in range(ticks)]

    def per_tick(fn) -> float:
        t0 = time.process_time()
        for k in range(ticks):
            fn(ss[k])
        return 1e6 * (time.process_time() - t0) / ticks

    def swing_shared(u):  # value and rate of x and z, as the swing PD needs them
        for _ in range(2):
            bezier.evaluate(curve, u)
            bezier.evaluate(bezier.derivative(curve), u) * rate

    def swing_fast(u):
        for _ in range(2):
            horner(poly, u)

    rows = [
        (
            "both legs' kinematics",
            lambda s: both_kinematics(legs, q, qd, l1, l2),
            lambda s: _shared_kinematics(legs, q, qd, robot),
        ),
        (
            "4 stance force shapes",
            lambda s: [shape_value(pair, s) for _ in range(4)],
            lambda s: [stance_shape_value(pair, s) for _ in range(4)],
        ),
        ("2 swing curves (value, rate)", swing_fast, swing_shared),
    ]
    return [(name, per_tick(fast), per_tick(shared)) for name, fast, shared in rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument(
        "--episode-seconds", type=float, default=6.0, help="simulated seconds of the episode"
    )
    parser.add_argument("--tree", default="", help="import sim/planner from this checkout")
    args = parser.parse_args()

    try:
        from planner.pipeline import build_jump_planner
    except ImportError:  # a --tree from before planner/pipeline.py
        from sim.autonomy import make_jump_planner as build_jump_planner

    planner = build_jump_planner()  # built before timing, as a sweep worker does
    sim = Simulator()
    print(f"sim from {sys.modules['sim.simulator'].__file__}")
    dt = sim.model.opt.timestep
    print(
        f"physics {1 / dt:.0f} Hz, control {1 / sim.control_period_s:.0f} Hz, "
        f"{args.runs} runs x {args.seconds:g} s simulated\n"
    )
    rows = [
        ("physics only (baseline)", lambda: physics_only(sim, args.seconds)),
        ("physics + controller", lambda: with_controller(sim, args.seconds)),
        ("physics + controller + lidar 40 Hz", lambda: with_controller(sim, args.seconds, 40.0)),
        (
            f"whole episode ({args.episode_seconds:g} s bounding)",
            lambda: whole_episode(planner, args.episode_seconds),
        ),
    ]
    samples = {name: [] for name, _ in rows}
    for _ in range(args.runs):  # round-robin, so load changes hit every row alike
        for name, fn in rows:
            samples[name].append(fn())
    results = {
        name: tuple(statistics.median(v[i] for v in vals) for i in (0, 1))
        for name, vals in samples.items()
    }
    base = results[rows[0][0]]
    print(
        f"{'configuration':<38} {'RTF wall':>9} {'vs base':>8} {'RTF CPU':>9} {'vs base':>8} "
        f"{'CPU us / 1 ms sim':>18}"
    )
    for name, (wall, cpu) in results.items():
        print(
            f"{name:<38} {wall:9.1f} {wall / base[0]:8.3f} {cpu:9.1f} {cpu / base[1]:8.3f} "
            f"{1e3 / cpu:18.1f}"
        )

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

    print("\nspecialised 1 kHz copies vs the shared implementations (CPU us per control tick):")
    try:
        rows = fast_copies(sim, 20000)
    except ImportError as err:  # a --tree from before sim/bounding/ was a package
        print(f"not in this tree ({err})")
        return
    print(f"{'per tick':<30} {'specialised':>12} {'shared':>10} {'shared / specialised':>21}")
    for name, fast, shared in rows:
        print(f"{name:<30} {fast:12.2f} {shared:10.2f} {shared / fast:21.1f}")


if __name__ == "__main__":
    main()
