"""``cheetah-jump run`` and ``cheetah-jump evaluate``: episodes from the command line."""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys

from planner.params import check_range
from sim.autonomy import StrideLog
from sim.episode import EpisodeResult, Scenario, run_episode
from sim.evaluate import Sweep, course, run_sweep, table, write_results


def _fmt(value: float | None, scale: float = 1.0, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value * scale:.{digits}f}"


def _refine_note(e: StrideLog) -> str:
    if not e.refine_status:
        return ""
    return (
        f"; in-flight re-plan {e.refine_status} (start {_fmt(e.refine_shift_m, 100, 1)} cm "
        f"off, {_fmt(e.refine_solve_s, 1e3, 0)} of {_fmt(e.refine_budget_s, 1e3, 0)} ms)"
    )


def print_result(result: EpisodeResult) -> None:
    """Print an episode's outcome and its stride log (the paper's Fig. 9 as a table)."""
    print(f"outcome: {result.outcome} — {result.reason}")
    for i, ob in enumerate(result.obstacles):
        o = ob.obstacle
        after = ", ".join(f"{v:.2f}" for v in ob.speed_after_mps) or "-"
        print(
            f"  obstacle {i}: {o.height_m * 100:.1f} cm at {o.distance_m:.2f} m: "
            f"{'cleared' if ob.cleared else 'NOT cleared'}, min clearance "
            f"{_fmt(ob.min_clearance_m, 100, 1)} cm, jumped {ob.jumped}, apex planned "
            f"{_fmt(ob.predicted_apex_m)} m / simulated {_fmt(ob.simulated_apex_m)} m, "
            f"speeds after landing {after} m/s"
        )
    print(
        f"  simulated {result.sim_time_s:.2f} s in {result.wall_time_s:.2f} s wall; "
        f"{len(result.jump_solve_times_s)} jump solves"
    )
    print(
        f"{'stride':>6} {'t [s]':>6} {'mode':>11} {'v [m/s]':>7} {'d [m]':>6} {'h [cm]':>6} "
        f"{'N*':>3} {'Δv':>6} {'v cmd':>6} {'jump':>13} {'solve [ms]':>10}  note"
    )
    for e in result.strides:
        jump = f"{e.jump_kind}:{'ok' if e.jump_success else 'fail'}" if e.jump_kind else ""
        print(
            f"{e.index:6d} {e.time_s:6.2f} {e.mode:>11} {e.speed_mps:7.2f} "
            f"{_fmt(e.detected_distance_m):>6} {_fmt(e.detected_height_m, 100, 1):>6} "
            f"{e.n_star if e.n_star is not None else '-':>3} {_fmt(e.speed_change_mps):>6} "
            f"{_fmt(e.speed_command_mps):>6} {jump:>13} {_fmt(e.jump_solve_s, 1e3, 1):>10}  "
            f"{e.note or e.approach_reason}{_refine_note(e)}"
        )


@contextlib.contextmanager
def stdout_to_stderr():
    """Send C-level stdout to stderr (qpOASES prints a licence banner on first use).

    Keeps ``--json`` output parseable; Python-level prints are unaffected
    because they are made after the block.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def run(
    height: float = 0.33,
    distance: float = 5.0,
    speed: float = 2.4,
    depth: float = 0.05,
    noise: float = 0.01,
    dropout: float = 0.0,
    seed: int = 0,
    gap: float = 0.0,
    json: bool = False,
) -> None:
    """Run one autonomous running-jump episode in MuJoCo and print what happened.

    The robot bounds at ``speed``, is told nothing about the obstacle, detects
    it with its lidar, adjusts its approach, jumps and lands.

    Args:
        height: Obstacle height in m.
        distance: Distance from the robot's initial CoM to the obstacle's near face, m.
        speed: Running speed in m/s.
        depth: Obstacle depth along the track, m.
        noise: Lidar range noise σ, m.
        dropout: Lidar drop-out probability per beam.
        seed: Random seed.
        gap: Gap from the obstacle's far face to a second obstacle of the same size, m
            (0: one obstacle).
        json: Print the full result as JSON instead of a table.
    """
    try:
        check_range("gap", gap, 0.0, 50.0)
        scenario = Scenario(
            course(distance, height, depth, gap),
            speed_mps=speed,
            lidar_noise_m=noise,
            lidar_dropout=dropout,
            seed=seed,
        )
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    with stdout_to_stderr():
        result = run_episode(scenario)
    if json:
        print(_json.dumps(result.to_dict(), indent=1))
    else:
        print_result(result)


_json = json  # the ``json`` flag shadows the module inside run()


def evaluate(
    episodes: int = 100,
    height_min: float = 0.275,
    height_max: float = 0.40,
    distance_min: float = 3.0,
    distance_max: float = 7.0,
    speeds: tuple[float, ...] = (2.4,),
    noise: float = 0.01,
    dropout: float = 0.0,
    seed: int = 0,
    gap: float = 0.0,
    workers: int = 0,
    out: str = "",
) -> None:
    """Monte Carlo sweep of episodes; prints success rates, clearance and solve times.

    Args:
        episodes: Episodes per speed.
        height_min: Lowest obstacle height, m (uniform sampling).
        height_max: Highest obstacle height, m.
        distance_min: Nearest start distance, m.
        distance_max: Farthest start distance, m.
        speeds: Running speeds, m/s.
        noise: Lidar range noise σ, m.
        dropout: Lidar drop-out probability.
        seed: Seed of the sweep.
        gap: Courses of two: a second obstacle of the same size this far beyond the
            first's far face, m (0: one obstacle).
        workers: Parallel processes (0: one per core).
        out: Write raw results to this .json or .csv file.
    """
    try:
        sweep = Sweep(
            episodes=episodes,
            height_range_m=(height_min, height_max),
            distance_range_m=(distance_min, distance_max),
            speeds_mps=tuple(speeds),
            lidar_noise_m=noise,
            lidar_dropout=dropout,
            seed=seed,
            second_gap_m=gap,
        )
        scenarios = sweep.scenarios()
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    with stdout_to_stderr():
        rows = run_sweep(scenarios, workers=workers or None)
    print(table(rows))
    if out:
        write_results(rows, out)
        print(f"raw results written to {out}")
