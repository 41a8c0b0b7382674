"""Replanning latency of the studio: parameter change → new plan sent to the browser.

Builds the studio on a free port (no browser needed: the latency ends when the
drawing messages are queued on the server), makes a series of edits through
the panels' own entry points, and prints the median and 90th percentile per
panel (a jump-parameter edit switches between two NLPs built beforehand; a new
set of jump parameters builds its NLP once, ~1 s), next to the planning
pipeline alone (``compute_plan``) timed in the same process as the baseline.
The latency includes the 10 ms debounce. Prints median and 95th percentile.

Run: ``python bench/studio_latency.py [--repeats 20] [--only "robot v0,Bézier new"]``
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import socket
import statistics
import time

from studio.app import StudioApp
from studio.settings import (
    LidarSettings,
    RobotStart,
    ShapeParams,
)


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
    # β alone, as its slider does (the goal box stays the robot's).
    beta = dataclasses.replace(base.approach.params, beta=0.2 + 0.01 * (k % 10))
    yield (
        "approach β",
        lambda: app.apply_settings(
            dataclasses.replace(base, approach=dataclasses.replace(base.approach, params=beta))
        ),
    )
    # Two jump parameter sets whose NLPs were built before timing (a first build takes ~1 s).
    yield (
        "jump margin",
        lambda: app.apply_settings(dataclasses.replace(base, jump=jump_variant(base, k % 2))),
    )
    # Five shapes in turn (b1 = 0.70 makes the jump infeasible: the NLP's 1 s budget).
    rise = (0.0, 0.7 + 0.02 * (k % 5), 1.0, 1.0)
    yield (
        "Bézier shape",
        lambda: app.apply_settings(
            dataclasses.replace(base, shapes=ShapeParams(*(((rise, rise[::-1]),) * 4)))
        ),
    )
    # A shape never seen before (a slider being dragged): its periodic orbits are new.
    fresh = (0.0, 0.8 + 0.004 * k, 1.0, 1.0)
    yield (
        "Bézier new",
        lambda: app.apply_settings(
            dataclasses.replace(base, shapes=ShapeParams(*(((fresh, fresh[::-1]),) * 4)))
        ),
    )
    yield (
        "lidar noise",
        lambda: app.apply_settings(
            dataclasses.replace(base, lidar=LidarSettings(noise_m=0.005 + 0.001 * (k % 10)))
        ),
    )


def jump_variant(settings, which: int):
    """The jump parameters with the safety margin 3 cm (Sec. VI) or 3.5 cm."""
    return dataclasses.replace(settings.jump, safety_margin_m=(0.03, 0.035)[which])


def p95(values: list[float]) -> float:
    """95th percentile, nearest rank."""
    ordered = sorted(values)
    return ordered[max(0, math.ceil(0.95 * len(ordered)) - 1)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--only", default="", help="comma-separated edit names to time")
    args = parser.parse_args()
    only = {name.strip() for name in args.only.split(",") if name.strip()}

    app = StudioApp(port=free_port())
    try:
        app.wait_idle(120)
        app.map_worker.wait_idle(120)
        base = app.settings
        for which in (1, 0):  # build both jump NLPs of the "jump margin" edit
            app.apply_settings(dataclasses.replace(base, jump=jump_variant(base, which)))
            app.wait_idle(120)
        time.sleep(2.0)  # the orbits of the jump start are being found in the background
        rows: dict[str, list[tuple[float, float, float]]] = {}
        for k in range(args.repeats):
            for name, edit in edits(app, k):
                if only and name not in only:
                    continue
                n_before = len(app.latencies_s)
                n_first = len(app.first_response_s)
                edit()
                assert app.wait_idle(60)
                # The N* map recomputes in its own worker after approach edits; let it
                # finish so the next edit is timed on an idle machine, as a user pauses.
                app.map_worker.wait_idle(60)
                if len(app.latencies_s) > n_before:
                    plan = app.last.plan
                    first = (
                        app.first_response_s[-1]
                        if len(app.first_response_s) > n_first
                        else app.last.latency_s
                    )
                    rows.setdefault(name, []).append(
                        (
                            app.last.latency_s,
                            plan.total_time_s,
                            plan.timings_s.get("jump", 0.0),
                            first,
                        )
                    )
                time.sleep(0.05)
        print(
            f"{'edit':<16} {'n':>3} {'median ms':>10} {'p95 ms':>7} {'pipeline ms':>12} "
            f"{'of it jump ms':>14} {'draw+debounce ms':>17} {'first status ms':>16}"
        )
        every = []
        for name, values in [*rows.items(), ("all", None)]:
            values = every if values is None else values
            if name != "all":
                every = every + values
            lat = [v[0] for v in values]
            med = statistics.median(lat)
            pipe = statistics.median(v[1] for v in values)
            jump = statistics.median(v[2] for v in values)
            first = statistics.median(v[3] for v in values)
            print(
                f"{name:<16} {len(values):>3} {1e3 * med:>10.1f} {1e3 * p95(lat):>7.1f} "
                f"{1e3 * pipe:>12.1f} {1e3 * jump:>14.1f} {1e3 * (med - pipe):>17.1f} "
                f"{1e3 * first:>16.1f}"
            )
        print(
            "latency = change → plan drawn and queued to the browser (incl. the 10 ms debounce);\n"
            "pipeline = compute_plan in the worker (perception, approach, jump), the baseline;\n"
            "first status = change → status line with perception and approach (jump solving)."
        )
    finally:
        app.stop()


if __name__ == "__main__":
    main()
