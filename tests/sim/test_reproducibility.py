"""Episodes are reproducible bit for bit on the modelled compute clock.

The same scenario and seed must give the same stride log and outcome twice in a
row, with CPU-bound processes beside it, on a machine whose wall clock runs 20×
slower than this one's, and in sweeps with one or two worker processes. Only
the measured wall times (``*_wall_s``) may differ. The slow-machine test is the
one with teeth: any decision left on the wall clock makes the in-flight
re-plan late there and changes the episode.
"""

import dataclasses
import itertools
import subprocess
import sys
import time

import pytest

from planner.model import Obstacle
from planner.pipeline import build_jump_planner
from sim.episode import Scenario, run_episode
from sim.evaluate import Sweep, run_sweep, table

# The two-box course: a jump planned at a touchdown, a precautionary plan and an in-flight
# re-plan after the first landing, all of them compared with the time the robot had.
COURSE = Scenario([Obstacle(4.0, 0.30), Obstacle(8.05, 0.30)], seed=2)


@pytest.fixture(scope="module")
def planner():
    return build_jump_planner()


def fingerprint(result):
    """Everything an episode decided and measured in the simulation, without wall times."""
    strides = [
        {k: v for k, v in dataclasses.asdict(e).items() if not k.endswith("_wall_s")}
        for e in result.strides
    ]
    return {
        "outcome": result.outcome,
        "reason": result.reason,
        "strides": strides,
        "min_clearance_m": result.min_clearance_m,
        "apex_error_m": result.apex_error_m,
        "jump_solve_times_s": result.jump_solve_times_s,
        "approach_solve_times_s": result.approach_solve_times_s,
        "sim_time_s": result.sim_time_s,
    }


@pytest.fixture(scope="module")
def baseline(planner):
    return run_episode(COURSE, jump_planner=planner)


def test_the_course_plans_against_the_clock(baseline):
    # The course exercises every lateness check: touchdown plans and an in-flight re-plan.
    assert baseline.timing == "modelled"
    kinds = {e.jump_kind for e in baseline.strides if e.jump_kind}
    assert {"precautionary"} <= kinds and kinds & {"final", "emergency"}
    assert any(e.refine_status for e in baseline.strides)
    # Charged and measured times are both recorded, for every plan.
    for e in baseline.strides:
        if e.jump_solve_s is not None:
            assert e.jump_wall_s is not None and e.jump_wall_s > 0.0
        if e.refine_status:
            assert e.refine_solve_s is not None and e.refine_wall_s is not None


def test_twice_in_a_row(planner, baseline):
    again = run_episode(COURSE, jump_planner=planner)
    assert fingerprint(again) == fingerprint(baseline)


def test_with_two_cpu_hogs_beside_it(planner, baseline):
    hog = "import time\nt = time.monotonic() + 120\nwhile time.monotonic() < t: pass"
    hogs = [subprocess.Popen([sys.executable, "-c", hog]) for _ in range(2)]
    try:
        loaded = run_episode(COURSE, jump_planner=planner)
    finally:
        for p in hogs:
            p.kill()
            p.wait()
    assert fingerprint(loaded) == fingerprint(baseline)


def test_on_a_machine_twenty_times_slower(planner, baseline, monkeypatch):
    """The wall clock runs 20× faster than real time: every plan looks 20× slower.

    On the wall clock that makes every jump plan late (a 60 ms solve reads as 1.2 s); on
    the modelled clock nothing the loop decides may change. Each read of the patched clock
    also steps it 10 s, so that every interval measured on it is at least 10 s however
    fast or loaded this machine is: no real solve takes that long.
    """
    real = time.perf_counter
    t0 = real()
    reads = itertools.count()
    monkeypatch.setattr(
        time, "perf_counter", lambda: t0 + 20.0 * (real() - t0) + 10.0 * next(reads)
    )
    slow = run_episode(COURSE, jump_planner=planner)
    assert fingerprint(slow) == fingerprint(baseline)
    # The wall times were measured on the patched clock: the patch did reach the loop.
    assert slow.jump_wall_times_s and min(slow.jump_wall_times_s) >= 10.0
    assert max(baseline.jump_wall_times_s) < 10.0


def test_a_sweep_with_one_or_two_workers():
    sweep = Sweep(episodes=4, seed=5, second_gap_m=4.0, distance_range_m=(3.0, 5.0))
    one = run_sweep(sweep.scenarios(), workers=1, progress=False)
    two = run_sweep(sweep.scenarios(), workers=2, progress=False)

    def timeless(rows):
        out = []
        for r in rows:
            r = {k: v for k, v in r.items() if "wall" not in k}
            r["refines"] = [{k: v for k, v in f.items() if k != "wall_s"} for f in r["refines"]]
            out.append(r)
        return out

    assert timeless(one) == timeless(two)

    def lines(rows):
        return [line for line in table(rows).splitlines() if "measured wall" not in line]

    assert lines(one) == lines(two)
    assert "Compute clock: modelled" in table(one)
