"""Replanning latency of the studio: parameter change → new plan sent to the browser.

Builds the studio on a free port (no browser needed: the latency ends when the
drawing messages are queued on the server), makes a series of edits through
the panels' own entry points, and prints the median and 90th percentile per
panel, next to the planning pipeline alone (``compute_plan``) timed in the
same process as the baseline. The latency includes the 20 ms debounce.

Run: ``python bench/studio_latency.py [--repeats 8]``
"""

from __future__ import annotations

import argparse
import dataclasses
import socket
import statistics
import time

from planner.params import ApproachParams
from studio import planning
from studio.app import StudioApp
from studio.settings import ApproachSettings, LidarSettings, RobotStart, ShapeParams


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def edits(app: StudioApp, k: int):
    """One edit per panel (value varies with k so every edit is a real change)."""
    base = app.settings
    yield "obstacle height", lambda: app.obstacles.set_height(0, 0.30 + 0.01 * (k % 10))
    yield "obstacle drag", lambda: app.obstacles.drag_to(0, 3.5 + 0.05 * (k % 10))
    yield (
        "robot v0",
        lambda: app.apply_settings(
            dataclasses.replace(base, robot=RobotStart(2.2 + 0.05 * (k % 8), 0.0))
        ),
    )
    yield (
        "approach β",
        lambda: app.apply_settings(
            dataclasses.replace(
                base, approach=ApproachSettings(ApproachParams(beta=0.2 + 0.01 * (k % 10)))
            )
        ),
    )
    rise = (0.0, 0.7 + 0.02 * (k % 5), 1.0, 1.0)
    yield (
        "Bézier shape",
        lambda: app.apply_settings(
            dataclasses.replace(base, shapes=ShapeParams(*(((rise, rise[::-1]),) * 4)))
        ),
    )
    yield (
        "lidar noise",
        lambda: app.apply_settings(
            dataclasses.replace(base, lidar=LidarSettings(noise_m=0.005 + 0.001 * (k % 10)))
        ),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=8)
    args = parser.parse_args()

    app = StudioApp(port=free_port())
    try:
        app.wait_idle(60)
        app.map_worker.wait_idle(60)
        latency: dict[str, list[float]] = {}
        compute: dict[str, list[float]] = {}
        for k in range(args.repeats):
            for name, edit in edits(app, k):
                n_before = len(app.latencies_s)
                edit()
                assert app.wait_idle(60)
                # The N* map recomputes in its own worker after approach edits; let it
                # finish so the next edit is timed on an idle machine, as a user pauses.
                app.map_worker.wait_idle(60)
                if len(app.latencies_s) > n_before:
                    latency.setdefault(name, []).append(app.latencies_s[-1])
                settings = app.settings
                # Baseline: the pipeline alone, from cold caches as the edit saw them
                # (the periodic bound is cached per speed and shape).
                planning._bound.cache_clear()
                t0 = time.perf_counter()
                planning.compute_plan(settings)
                compute.setdefault(name, []).append(time.perf_counter() - t0)
                time.sleep(0.05)
        print(
            f"{'edit':<16} {'n':>3} {'median ms':>10} {'p90 ms':>8} {'plan-only ms':>13} "
            f"{'ratio':>6}"
        )
        all_lat = []
        for name, values in latency.items():
            values = sorted(values)
            all_lat += values
            med = statistics.median(values)
            p90 = values[min(len(values) - 1, int(0.9 * len(values)))]
            base = statistics.median(compute[name])
            print(
                f"{name:<16} {len(values):>3} {1e3 * med:>10.1f} {1e3 * p90:>8.1f} "
                f"{1e3 * base:>13.1f} {med / base:>6.1f}"
            )
        all_lat.sort()
        print(
            f"{'all':<16} {len(all_lat):>3} {1e3 * statistics.median(all_lat):>10.1f} "
            f"{1e3 * all_lat[min(len(all_lat) - 1, int(0.9 * len(all_lat)))]:>8.1f}"
        )
        print("(latency = change → plan drawn and queued to the browser, incl. 20 ms debounce)")
    finally:
        app.stop()


if __name__ == "__main__":
    main()
