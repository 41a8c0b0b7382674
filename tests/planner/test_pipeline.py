"""planner.pipeline: the one decision chain, against the same planners chained by hand."""

import threading
from dataclasses import replace

import numpy as np
import pytest

from planner import PlanStatus, paper_defaults, plan_running_jump, robot_defaults
from planner.approach import plan_approach
from planner.jump import JumpPlanner
from planner.model import Obstacle, nominal_touchdown_state
from planner.params import ApproachParams, JumpParams
from planner.pipeline import (
    JUMP_PLANNERS,
    JumpKind,
    PlannerPool,
    jump_kind,
    jump_stride,
    plan_approach_with_fallback,
)
from planner.tuned import (
    ROBOT_APPROACH,
    ROBOT_GOAL_DISTANCE_M,
    ROBOT_JUMP,
    ROBOT_TOUCHDOWN_BIAS,
    Preset,
    defaults,
)


@pytest.fixture(scope="module")
def planner():
    with JUMP_PLANNERS.lease(ROBOT_JUMP) as leased:
        yield leased


def _same_solution(a, b):
    assert a.success == b.success and a.status == b.status
    np.testing.assert_array_equal(a.state.as_array(), b.state.as_array())
    assert a.flight_time_s == b.flight_time_s
    assert a.scalings == b.scalings


def test_the_chain_equals_the_planners_called_by_hand(planner):
    """plan_approach → the jump stride → orbit + bias → Obstacle → JumpPlanner.solve."""
    d0, h, v0 = 3.0, 0.30, 2.4
    planner.reset()
    got = plan_running_jump(d0, h, v0, planner=planner)
    assert got.status == PlanStatus.PLANNED and got.feasible, got.reason
    # By hand, with the tuned parameters.
    approach = plan_approach(d0, v0, ROBOT_APPROACH)
    assert approach.feasible and approach.n_steps >= 2
    n = approach.n_steps
    d_jump = float(approach.distances_m[n])
    v_jump = float(approach.speeds_mps[n - 1] + approach.speed_changes_mps[n - 1])
    orbit = nominal_touchdown_state(v_jump)
    b = ROBOT_TOUCHDOWN_BIAS
    start = replace(
        orbit,
        z_m=orbit.z_m + b[0],
        pitch_rad=orbit.pitch_rad + b[1],
        vz_mps=orbit.vz_mps + b[2],
        pitch_rate_radps=orbit.pitch_rate_radps + b[3],
    )
    planner.reset()
    sol = planner.solve(start, Obstacle(d_jump, h))
    assert got.approach.plan.n_steps == n and not got.approach.used_fallback
    np.testing.assert_array_equal(got.approach.plan.speed_changes_mps, approach.speed_changes_mps)
    assert (got.jump_distance_m, got.jump_speed_mps) == (d_jump, v_jump)
    assert got.start == start and got.obstacle == Obstacle(d_jump, h)
    _same_solution(got.jump, sol)
    # The speed a plan predicts at the jump stride is the last command, to rounding.
    assert v_jump == pytest.approx(float(approach.speeds_mps[-1]), abs=1e-12)


def test_a_box_in_the_goal_box_is_jumped_at_once(planner):
    d = sum(ROBOT_GOAL_DISTANCE_M) / 2
    planner.reset()
    got = plan_running_jump(d, 0.3, 2.5, planner=planner)
    assert got.kind == JumpKind.FINAL and got.approach is None and got.feasible, got.reason
    assert (got.jump_distance_m, got.jump_speed_mps) == (d, 2.5)
    assert got.reason.startswith("0 approach stride(s)")


def test_statuses_say_why(planner):
    too_close = plan_running_jump(0.2, 0.3, 2.4, planner=planner)
    assert too_close.status == PlanStatus.TOO_CLOSE and "0.20 m ahead" in too_close.reason
    wall = plan_running_jump(3.0, 1.0, 2.4, planner=planner)
    assert wall.status == PlanStatus.JUMP_INFEASIBLE and wall.reason.startswith("jump infeasible")
    assert wall.jump is not None and not wall.jump.success
    far = plan_running_jump(40.0, 0.3, 2.4, planner=planner, fallback=None)
    assert far.status == PlanStatus.APPROACH_INFEASIBLE and far.jump is None
    assert far.reason.startswith("approach infeasible")
    with pytest.raises(ValueError, match="preset must be one of 'robot', 'paper', got 'mit'"):
        plan_running_jump(3.0, 0.3, preset="mit")


def test_the_paper_preset_warns_when_its_plan_leaves_the_robots_box():
    """Table I's goal box (0.5–0.9 m) lets a plan end where this robot cannot jump from."""
    paper = paper_defaults()
    assert paper.approach == ApproachParams() and paper.jump == JumpParams()
    assert paper.touchdown_bias == (0.0, 0.0, 0.0, 0.0) and defaults("paper") == paper
    robot = robot_defaults()
    assert robot.preset == Preset.ROBOT == "robot"
    assert (robot.approach, robot.jump) == (ROBOT_APPROACH, ROBOT_JUMP)
    # Planned up to the jump stride (no jump NLP: the paper's planner is built elsewhere).
    seen = []

    def stop(so_far):
        seen.append(so_far)
        raise StopIteration

    with pytest.raises(StopIteration):
        plan_running_jump(3.0, 0.3, 2.4, preset="paper", on_approach=stop)
    (so_far,) = seen
    lo, hi = ROBOT_GOAL_DISTANCE_M
    assert not lo <= so_far.jump_distance_m <= hi  # ends in Table I's box, outside the robot's
    assert so_far.warnings and "outside the box this robot can jump from" in so_far.warnings[0]


def test_jump_kinds_and_the_fallback_box():
    lo, hi = ROBOT_GOAL_DISTANCE_M
    assert jump_kind(lo, (lo, hi)) == JumpKind.FINAL == "final"
    assert jump_kind(lo - 0.1, (lo, hi)) == JumpKind.EMERGENCY
    assert jump_kind(0.3, (lo, hi)) == JumpKind.TOO_CLOSE
    assert jump_kind(hi + 0.01, (lo, hi)) == JumpKind.APPROACH
    # Braking from 3.5 m/s into the goal box in 1.3 m is out of reach; the wider box is not.
    wide = replace(ROBOT_APPROACH, goal_distance_m=(0.70, 0.95), goal_speed_mps=(2.3, 3.0))
    choice = plan_approach_with_fallback(1.6, 3.0, ROBOT_APPROACH, wide)
    assert len(choice.tried) == 2 and not choice.tried[0].feasible
    assert choice.used_fallback == choice.plan.feasible
    single = plan_approach_with_fallback(3.0, 2.4, ROBOT_APPROACH, wide)
    assert len(single.tried) == 1 and single.plan.feasible and not single.used_fallback
    assert jump_stride(None, 0.8, 2.5) == (0.8, 2.5)


class FakePlanner:
    def __init__(self, params):
        self.params = params


def test_the_pool_lends_each_planner_to_one_user_at_a_time():
    built = []
    pool = PlannerPool(kept=2, build=lambda r, g, p: built.append(p) or FakePlanner(p))
    with pool.lease(ROBOT_JUMP) as a:
        assert pool.ready(ROBOT_JUMP)  # built, though lent
        with pool.lease(ROBOT_JUMP) as b:  # a second user meanwhile: another planner
            assert b is not a
    with pool.lease(ROBOT_JUMP) as c:
        assert c is a  # the most recently returned (b went back first)
    assert len(built) == 2
    other = replace(ROBOT_JUMP, max_solve_time_s=1.0)
    assert not pool.ready(other)
    pool.prepare(other)
    assert pool.ready(other) and len(built) == 3
    # Kept: the two most recently returned (a, other); the oldest (b) was dropped.
    with pool.lease(ROBOT_JUMP) as d:
        assert d is a
    with pool.lease(ROBOT_JUMP) as e, pool.lease(ROBOT_JUMP) as f:
        assert e is a and f is not b and len(built) == 4
    # Threads never share a planner.
    users, lock = [], threading.Lock()

    def use():
        with pool.lease(ROBOT_JUMP) as planner:
            with lock:
                assert planner not in users
                users.append(planner)
            threading.Event().wait(0.01)
            with lock:
                users.remove(planner)

    threads = [threading.Thread(target=use) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def test_the_shared_pool_builds_the_loops_planner():
    with JUMP_PLANNERS.lease(ROBOT_JUMP) as planner:
        assert isinstance(planner, JumpPlanner) and planner.params == ROBOT_JUMP
        assert planner.warm_table is not None  # the loop's warm-start table
