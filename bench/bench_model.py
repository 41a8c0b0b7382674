"""Closed-form stride vs numerical integration: the speed-up the paper's model buys.

Queries one full jump stride (state at 400 times) three ways in the same
process and prints a table of medians and the ratio to the ``solve_ivp``
baseline:

- ``solve_ivp``: scipy's DOP853 (rtol 1e-10) on the same ODE, phase by phase,
  with ``t_eval`` at the 400 times — what the closed form replaces;
- ``closed form (numpy)``: ``build_stride`` + ``StrideTrajectory.state(t)``;
- ``closed form (CasADi)``: the same expressions built once on symbols and
  compiled into a ``casadi.Function`` (how the jump NLP evaluates them).

Run: ``python bench/bench_model.py [--repeats 30]``.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import BPoly

from planner.model import StanceScalings, build_stride, nominal_touchdown_state, shoulder_position
from planner.params import GaitParams, RobotParams

ROBOT, GAIT = RobotParams(), GaitParams()
SCALINGS = StanceScalings(-180.0, 756.0, -178.0, 1000.0)  # Fig. 7
FLIGHT_S = 0.30
N_TIMES = 400


def integrate(state: np.ndarray, t_eval: np.ndarray) -> np.ndarray:
    """The baseline: solve_ivp on each phase with forces from scipy's BPoly."""
    m, g, alpha = ROBOT.mass_kg, ROBOT.gravity_mps2, ROBOT.inertia_ratio
    t_st = GAIT.stance_duration_s
    phases = [
        ("front", t_st, SCALINGS.alpha_x_front, SCALINGS.alpha_z_front),
        (None, GAIT.aerial_duration_s, 0.0, 0.0),
        ("hind", t_st, SCALINGS.alpha_x_hind, SCALINGS.alpha_z_hind),
        (None, FLIGHT_S, 0.0, 0.0),
    ]
    y, t0, out = state.copy(), 0.0, []
    shape = np.column_stack([GAIT.shape_rise, GAIT.shape_fall])
    for leg, dur, ax, az in phases:
        breaks = [t0, t0 + dur / 2, t0 + dur]
        ux, uz = BPoly(ax / m * shape, breaks), BPoly(az / m * shape, breaks)
        foot = 0.0
        if leg is not None:
            foot = shoulder_position(y[0], y[1], y[2], leg, ROBOT)[0] + 0.5 * y[3] * t_st

        def rhs(t, q, ux=ux, uz=uz, foot=foot, on=leg is not None):
            fx, fz = (float(ux(t)), float(uz(t))) if on else (0.0, 0.0)
            return [q[3], q[4], q[5], fx, fz - g, alpha * (-(q[0] - foot) * fz + q[1] * fx)]

        mask = (t_eval >= t0) & (t_eval <= t0 + dur)
        sol = solve_ivp(rhs, (t0, t0 + dur), y, "DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
        out.append(sol.sol(t_eval[mask]).T)
        y = sol.y[:, -1]
        t0 += dur
    return np.vstack(out)


def median_time(fn, repeats: int) -> tuple[float, float]:
    """Median and 95th percentile wall time of fn() in seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), float(np.percentile(times, 95))


def main() -> None:
    """Print the benchmark table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()

    state = nominal_touchdown_state(2.4)
    t4 = float(build_stride(state, SCALINGS, FLIGHT_S).duration_s)
    t = np.linspace(0.0, t4, N_TIMES)

    def closed_form():
        return build_stride(state, SCALINGS, FLIGHT_S, ROBOT, GAIT).state(t)

    # The CasADi path: symbols for state, scalings and flight time; samples on a fixed s-grid.
    xs, al, tf = ca.SX.sym("x", 6), ca.SX.sym("a", 4), ca.SX.sym("T")
    sym = build_stride(
        tuple(xs[i] for i in range(6)), StanceScalings(*(al[i] for i in range(4))), tf
    )
    s_grid = np.linspace(0.0, 1.0, N_TIMES // 6)
    fun = ca.Function(
        "stride",
        [xs, al, tf],
        [ca.vertcat(*[e for k in range(6) for e in sym.sample_state(k, s_grid)])],
    )
    alphas = [
        SCALINGS.alpha_x_front,
        SCALINGS.alpha_z_front,
        SCALINGS.alpha_x_hind,
        SCALINGS.alpha_z_hind,
    ]
    x0 = state.as_array()

    built = build_stride(state, SCALINGS, FLIGHT_S, ROBOT, GAIT)
    ref = integrate(x0, t)
    err = np.max(np.abs(closed_form() - ref))
    rows = [
        (
            "solve_ivp (DOP853, rtol 1e-10)",
            *median_time(lambda: integrate(x0, t), max(5, args.repeats // 3)),
        ),
        ("closed form, numpy (build + query)", *median_time(closed_form, args.repeats)),
        ("closed form, numpy (query only)", *median_time(lambda: built.state(t), args.repeats)),
        (
            "closed form, compiled CasADi",
            *median_time(lambda: fun(x0, alphas, FLIGHT_S), args.repeats * 10),
        ),
    ]
    base = rows[0][1]
    print(f"Full jump stride, state at {N_TIMES} times (T_air2 = {FLIGHT_S} s)")
    print(f"max |closed form − solve_ivp| over all states: {err:.2e}")
    print(f"{'method':<36} {'median [ms]':>12} {'p95 [ms]':>10} {'speed-up':>9}")
    for name, med, p95 in rows:
        print(f"{name:<36} {med * 1e3:12.3f} {p95 * 1e3:10.3f} {base / med:9.1f}x")


if __name__ == "__main__":
    main()
