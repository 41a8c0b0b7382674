"""The ``cheetah-jump`` command line (tyro subcommands).

Each subcommand (``studio``, ``run``, ``evaluate``, ``stride``) is a plain function
with typed keyword arguments; tyro turns them into ``cheetah-jump <name> --flag value``.
"""

from __future__ import annotations

import json

import numpy as np
import tyro

from planner.model import build_stride, periodic_bound
from planner.params import GaitParams, RobotParams, check_range
from sim.commands import evaluate, run, usage_error


def stride(speed: float = 2.4, samples: int = 12, json_output: bool = False) -> None:
    """Plan one nominal bounding stride with the analytic model and print it.

    Finds the periodic bound at ``speed`` (touchdown state and force scalings)
    and prints the closed-form CoM, pitch and foot trajectory at evenly spaced
    times, without numerical integration.

    Args:
        speed: Forward speed in m/s.
        samples: Number of evenly spaced times to print (>= 2).
        json_output: Print JSON instead of a table.
    """
    if samples < 2 or samples > 10000:
        usage_error(f"--samples must be in [2, 10000], got {samples}")
    try:
        check_range("speed", speed, 0.5, 5.0)
    except ValueError as err:
        usage_error(str(err))
    robot, gait = RobotParams(), GaitParams()
    try:
        bound = periodic_bound(speed, robot, gait)
    except (ValueError, RuntimeError) as err:
        raise SystemExit(f"error: {err}") from None
    traj = build_stride(bound.state, bound.scalings, bound.flight_time_s, robot, gait)
    t = np.linspace(0.0, float(traj.duration_s), samples)
    state, feet = traj.state(t), traj.feet(t)
    if json_output:
        print(
            json.dumps(
                {
                    "speed_mps": speed,
                    "touchdown_state": vars(bound.state),
                    "scalings_n": vars(bound.scalings),
                    "phase_times_s": [float(v) for v in traj.phase_times],
                    "t_s": t.tolist(),
                    "state": state.tolist(),
                    "feet": feet.tolist(),
                },
                indent=2,
            )
        )
        return
    s0 = bound.state
    print(f"Periodic bound at {speed:.2f} m/s (stride T* = {gait.stride_period_s:.3f} s)")
    print(
        f"  touchdown state: z = {s0.z_m:.4f} m, θ = {np.degrees(s0.pitch_rad):.2f}°, "
        f"ż = {s0.vz_mps:.4f} m/s, θ̇ = {s0.pitch_rate_radps:.4f} rad/s"
    )
    sc = bound.scalings
    print(
        f"  scalings: α_z^f = α_z^h = {sc.alpha_z_front:.1f} N, "
        f"α_x^f = {sc.alpha_x_front:.2e} N, α_x^h = {sc.alpha_x_hind:.2e} N"
    )
    print("  phases t1..t4 [s]: " + ", ".join(f"{float(v):.3f}" for v in traj.phase_times))
    print(
        f"{'t [s]':>7} {'phase':>13} {'x [m]':>7} {'z [m]':>7} {'θ [deg]':>8} "
        f"{'front foot (x, z)':>19} {'hind foot (x, z)':>19}"
    )
    for ti, st, ft in zip(t, state, feet, strict=True):
        print(
            f"{ti:7.3f} {traj.phase_at(ti):>13} {st[0]:7.3f} {st[1]:7.3f} "
            f"{np.degrees(st[2]):8.2f} ({ft[0]:7.3f}, {ft[1]:7.3f}) ({ft[2]:7.3f}, {ft[3]:7.3f})"
        )


def studio(host: str = "127.0.0.1", port: int = 8080, data_dir: str = "cheetah-jump-data") -> None:
    """Launch the Cheetah Jump Studio (viser) and print its URL; Ctrl-C stops it.

    Args:
        host: Interface to bind; 127.0.0.1 keeps it on this machine. Any other (0.0.0.0
            exposes it) prints a warning, and every connection then needs the token of
            the printed URL.
        port: Port to ask for (1024-65535); when it is busy the next free one is used
            (and printed).
        data_dir: The folder every preset and run is read from and written to (created
            on first use); the studio's file fields take names in it, never paths.
    """
    if isinstance(port, bool) or not 1024 <= port <= 65535:
        usage_error(f"--port must be in [1024, 65535], got {port}")
    if not host.strip():
        usage_error("--host must name an interface, got ''")
    from studio.datafiles import DataFolder
    from studio.guard import bind_problem

    why = bind_problem(host, port)  # viser would retry port after port on a foreign host
    if why:
        usage_error(f"--host: {why}")
    why = DataFolder(data_dir).problem()
    if why:
        usage_error(f"--data-dir: {why}")
    from studio.app import serve  # viser is imported only for this subcommand

    serve(host=host, port=port, data_dir=data_dir)


COMMANDS = {"studio": studio, "stride": stride, "run": run, "evaluate": evaluate}


def entrypoint() -> None:
    """Run the ``cheetah-jump`` command line."""
    tyro.extras.subcommand_cli_from_dict(COMMANDS, prog="cheetah-jump")


if __name__ == "__main__":
    entrypoint()
