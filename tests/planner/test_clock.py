"""The compute clocks: what they charge, and that the planner's budget obeys them."""

import math
import time

import pytest

from planner.clock import (
    CALIBRATED,
    MODELLED,
    WORK,
    LatencyModel,
    ModelledClock,
    WallClock,
    make_clock,
)
from planner.jump import JumpPlanner
from planner.model import Obstacle, nominal_touchdown_state
from planner.params import JumpParams


def test_the_modelled_clock_charges_work_by_the_constants():
    clock = ModelledClock(scale=2.5)
    watch = clock.start()
    watch.charge("jump_call")
    watch.charge("jump_start", 3)
    watch.charge("jump_iteration", 17)
    watch.charge_s(0.004)
    m = CALIBRATED
    expected = 2.5 * (m.jump_call_s + 3 * m.jump_start_s + 17 * m.jump_iteration_s) + 0.004
    assert watch.elapsed_s == pytest.approx(expected, rel=1e-12)
    # The refine reserve is a start at its cap.
    assert clock.capped_start_s(12) == pytest.approx(
        2.5 * (m.jump_start_s + 12 * m.jump_iteration_s), rel=1e-12
    )


def test_the_modelled_clock_ignores_the_wall_time():
    watch = MODELLED.start()
    watch.charge("approach_qp", 2)
    before = watch.elapsed_s
    time.sleep(0.01)  # wall time passes; the charge does not change
    assert watch.elapsed_s == before == 2 * CALIBRATED.approach_qp_s
    assert watch.measured_s >= 0.01


def test_the_wall_clock_is_the_wall_time():
    watch = WallClock().start()
    watch.charge("jump_iteration", 1000)  # charges are nothing on the wall clock
    time.sleep(0.01)
    elapsed = watch.elapsed_s
    assert 0.01 <= elapsed <= watch.measured_s


@pytest.mark.parametrize(
    ("timing", "scale", "message"),
    [
        ("fast", 1.0, "timing must be one of"),
        ("modelled", 0.0, "scale must be in"),
        ("modelled", math.nan, "scale must be in"),
        ("modelled", 101.0, "scale must be in"),
        ("modelled", True, "scale must be a number"),
        ("wall", 2.0, "modelled clock only"),
    ],
)
def test_bad_clocks_are_refused(timing, scale, message):
    with pytest.raises(ValueError, match=message):
        make_clock(timing, scale)


def test_bad_work_and_models_are_refused():
    with pytest.raises(ValueError, match="work must be one of"):
        MODELLED.cost_s("coffee")
    with pytest.raises(ValueError, match="count must be"):
        MODELLED.cost_s("jump_start", -1)
    values = {f"{w}_s": 0.001 for w in WORK}
    with pytest.raises(ValueError, match="jump_call_s must be in"):
        LatencyModel(**{**values, "jump_call_s": math.inf})
    with pytest.raises(ValueError, match="approach_qp_s must be a number"):
        LatencyModel(**{**values, "approach_qp_s": "0.1"})


@pytest.fixture(scope="module")
def planner():
    return JumpPlanner(params=JumpParams())


def test_the_jump_budget_is_kept_on_the_given_clock(planner):
    """An infeasible jump tries starts until the budget: how many depends on the clock only."""
    start = nominal_touchdown_state(2.4)
    wall_of_a_box = Obstacle(1.0, 1.0)
    planner.reset()
    every = planner.solve(start, wall_of_a_box, clock=ModelledClock(scale=0.01))
    planner.reset()
    one = planner.solve(start, wall_of_a_box, clock=ModelledClock(scale=100.0))
    planner.reset()
    default = planner.solve(start, wall_of_a_box)
    assert not (every.success or one.success or default.success)
    assert one.starts == 1  # the first start alone exceeds the budget on a slow computer
    assert every.starts == len(planner._starts(True, None))  # all fit on a fast one
    assert 1 <= default.starts <= every.starts
    assert default.timing == "modelled" and one.timing == "modelled"
    # Charged: the modelled time of the work done, a hundred times more at scale 100.
    m = CALIBRATED
    assert one.compute_time_s >= 100 * (m.jump_call_s + m.jump_start_s)
