"""The Ray backend runs the same episodes as the local one, for the same seed.

A local Ray instance of 2 CPUs (two actors) against the local backend in this
process: the rows must be equal except for the measured wall times.
"""

import pytest

from sim.evaluate import Sweep, run_sweep, table

ray = pytest.importorskip("ray", reason="ray is not installed (pip install -e '.[cluster]')")

# Short courses (3-4 m): three episodes of a few seconds each.
SWEEP = Sweep(episodes=3, seed=11, distance_range_m=(3.0, 4.0))


def timeless(rows):
    """The rows without what is measured on the wall clock (it varies from run to run)."""
    out = []
    for r in rows:
        r = {k: v for k, v in r.items() if "wall" not in k}
        r["refines"] = [{k: v for k, v in f.items() if k != "wall_s"} for f in r["refines"]]
        out.append(r)
    return out


@pytest.fixture(scope="module")
def local_rows():
    return run_sweep(SWEEP.scenarios(), workers=1, progress=False)


def test_ray_rows_equal_the_local_rows(local_rows):
    rows = run_sweep(SWEEP.scenarios(), workers=2, progress=False, backend="ray")
    assert not ray.is_initialized()  # the instance it started was shut down
    assert [r["scenario"]["seed"] for r in rows] == [11, 12, 13]  # in order
    assert all("error" not in r for r in rows), [r.get("error") for r in rows]
    assert timeless(rows) == timeless(local_rows)

    def lines(rows):
        return [line for line in table(rows).splitlines() if "measured wall" not in line]

    assert lines(rows) == lines(local_rows)


def test_a_running_ray_instance_is_used_and_left_running(local_rows):
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rows = run_sweep(SWEEP.scenarios()[:1], workers=1, progress=False, backend="ray")
        assert ray.is_initialized()
        assert timeless(rows) == timeless(local_rows[:1])
    finally:
        ray.shutdown()
