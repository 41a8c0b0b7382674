"""The whole speed range, 1.8-3.2 m/s: the goal box, the loop's reach and the bound's gains
as functions of the nominal speed, and boards cleared in MuJoCo at both ends.

The episodes are physical outcomes on the modelled compute clock (the same bits on any
machine); nothing here is timed.
"""

from dataclasses import replace

import pytest

from planner.model import Obstacle
from planner.pipeline import build_jump_planner
from planner.tuned import ROBOT_APPROACH, ROBOT_GOAL_BOXES, robot_approach, robot_goal_box
from sim.autonomy import AutonomyParams
from sim.bounding import BoundingParams
from sim.episode import Scenario, run_episode
from sim.simulator import Simulator


@pytest.fixture(scope="module")
def planner():
    return build_jump_planner()  # built and warmed up once for the module


# ----------------------------------------------------------------------------- schedules


def test_the_goal_box_at_2_4_mps_is_the_one_tuned_there():
    assert robot_approach(2.4) == ROBOT_APPROACH
    assert AutonomyParams.for_speed(2.4) == AutonomyParams()


def test_a_slow_bound_speeds_up_into_the_2_4_mps_box():
    # Below 2.4 m/s the jump's reach collapses: the 1.8 m/s loop jumps from the 2.4 m/s box.
    assert robot_approach(1.8).goal_speed_mps == ROBOT_APPROACH.goal_speed_mps
    assert robot_approach(1.8).goal_distance_m == ROBOT_APPROACH.goal_distance_m


def test_the_goal_box_moves_with_the_speed_between_its_rows():
    rows = {r.nominal_speed_mps: r for r in ROBOT_GOAL_BOXES}
    assert robot_goal_box(3.2).speed_mps == rows[3.2].speed_mps
    mid = robot_goal_box(2.6)
    lo, hi = rows[2.4], rows[2.8]
    for a, b, m in zip(
        lo.speed_mps + lo.distance_m,
        hi.speed_mps + hi.distance_m,
        mid.speed_mps + mid.distance_m,
        strict=True,
    ):
        assert m == pytest.approx(0.5 * (a + b))
    # A fast bound jumps faster and from farther than the 2.4 m/s box, never above its speed.
    fast = robot_approach(3.2)
    assert fast.goal_speed_mps[0] > ROBOT_APPROACH.goal_speed_mps[1] - 0.01
    assert fast.goal_distance_m[0] > ROBOT_APPROACH.goal_distance_m[0]
    assert fast.goal_speed_mps[1] < 3.2
    params = AutonomyParams.for_speed(3.2)
    assert params.max_jump_distance_m > AutonomyParams().max_jump_distance_m
    assert AutonomyParams.for_speed(3.2, recover_strides=3).recover_strides == 3


@pytest.mark.parametrize("speed", [0.3, 4.5, float("nan")])
def test_a_speed_outside_the_loops_range_has_no_goal_box(speed):
    with pytest.raises(ValueError, match="nominal_speed_mps"):
        robot_goal_box(speed)


def test_the_vertical_weight_rises_with_the_speed():
    p = BoundingParams()
    assert p.vertical_weight(1.8) == p.vertical_weight(2.6) == p.weight_vertical
    assert p.vertical_weight(3.2) == p.weight_vertical_fast > p.weight_vertical
    assert p.weight_vertical < p.vertical_weight(2.7) < p.weight_vertical_fast


@pytest.mark.parametrize(
    "change",
    [
        {"weight_vertical_fast": 0.0},
        {"weight_vertical_speeds_mps": (2.8, 2.6)},
        {"weight_vertical_speeds_mps": (2.6,)},
        {"weight_vertical_speeds_mps": (-1.0, 2.8)},
    ],
)
def test_bad_vertical_weight_schedules_raise(change):
    name = next(iter(change))
    with pytest.raises(ValueError, match=name):
        BoundingParams(**change)


def test_a_negative_landing_speed_rise_raises():
    with pytest.raises(ValueError, match="landing_speed_rise_mps"):
        AutonomyParams(landing_speed_rise_mps=-0.1)


# ----------------------------------------------------------------------------- the bound


def _kicked_bound(speed: float, params: BoundingParams) -> Simulator:
    """Bound six strides, then kick the pitch rate and vertical speed in aerial II, run 3 s."""
    sim = Simulator(controller_params=params)
    sim.reset(speed, seed=0)
    sim.set_speed(speed)
    for _ in range(6):
        sim.run_until_touchdown()
    sim.run(0.27)
    sim.data.qvel[2] -= 3.0  # rad/s, nose down: about what a landing leaves
    sim.data.qvel[1] += 0.5  # m/s, up
    sim.run(3.0)
    return sim


def test_a_3_2_mps_bound_survives_a_landing_sized_kick():
    sim = _kicked_bound(3.2, BoundingParams())
    assert not sim.fell
    assert abs(sim.strides[-1].mean_speed_mps - 3.2) < 0.15


def test_a_3_2_mps_bound_at_the_low_speed_weight_loses_the_same_kick():
    # What the vertical-weight schedule is for: the weight tuned at 2.4 m/s falls here.
    slow = BoundingParams()
    sim = _kicked_bound(3.2, replace(slow, weight_vertical_fast=slow.weight_vertical))
    assert sim.fell


# ----------------------------------------------------------------------------- episodes


def _cleared_and_back_to_speed(result, speed: float) -> None:
    ob = result.obstacles[0]
    assert result.cleared and not result.collided and not result.fell, result.reason
    assert ob.jumped and ob.min_clearance_m > 0.0
    # Running on at the nominal speed: a touchdown of the five after the landing within
    # 0.2 m/s. (At the approach's speed weight, AutonomyParams.recovery_speed_weight, a
    # 3.2 m/s bound is back at its speed a stride later than at its own weight: the fourth
    # or fifth touchdown, not the third.)
    jump = next(k for k, e in enumerate(result.strides) if e.mode == "jumping")
    after = [e.speed_mps for e in result.strides[jump + 2 : jump + 7]]
    assert len(after) >= 4 and any(abs(v - speed) < 0.2 for v in after), after


@pytest.mark.parametrize(
    ("distance", "height", "seed"), [(6.0, 0.30, 1), (6.0, 0.30, 2), (5.0, 0.38, 2)]
)
def test_a_board_is_cleared_at_3_2_mps(planner, distance, height, seed):
    """At 3.2 m/s the robot brakes to the fast goal box, jumps, lands and runs on at 3.2 m/s.

    Before the speed range (the 2.4 m/s box, the 2.4 m/s gains) these three fell after
    the landing or touched the box; 18 of 18 boards of 30-38 cm at 5-6 m, seeds 1-3,
    are cleared now (11 before).
    """
    scenario = Scenario([Obstacle(distance, height)], speed_mps=3.2, seed=seed)
    result = run_episode(scenario, jump_planner=planner)
    assert result.timing == "modelled"
    _cleared_and_back_to_speed(result, 3.2)
    jump = next(e for e in result.strides if e.mode == "jumping")
    # It jumped from the fast box: faster than the 2.4 m/s box allows.
    assert jump.speed_mps > ROBOT_APPROACH.goal_speed_mps[1] - 0.1, jump.speed_mps


@pytest.mark.parametrize(("distance", "height", "seed"), [(5.0, 0.38, 2), (6.0, 0.34, 1)])
def test_a_board_is_cleared_at_1_8_mps(planner, distance, height, seed):
    """At 1.8 m/s the robot speeds up into the 2.4 m/s box, jumps, and slows back to 1.8."""
    scenario = Scenario([Obstacle(distance, height)], speed_mps=1.8, seed=seed)
    result = run_episode(scenario, jump_planner=planner)
    _cleared_and_back_to_speed(result, 1.8)
    jump = next(e for e in result.strides if e.mode == "jumping")
    assert jump.speed_mps > 2.2, jump.speed_mps  # the jump's reach collapses below 2.3 m/s
