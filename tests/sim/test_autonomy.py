"""The autonomous running jump in MuJoCo: physical outcomes of whole episodes.

Each episode is a real simulation: the robot is told nothing, detects the
obstacle with its lidar, adjusts its approach, jumps and lands; contacts,
clearances and speeds are measured in MuJoCo.
"""

import itertools
import time

import pytest

from planner.model import Obstacle
from sim.autonomy import AutonomyParams, Mode, make_jump_planner
from sim.episode import Scenario, run_episode


@pytest.fixture(scope="module")
def planner():
    return make_jump_planner()  # built and warmed up once for the module


def _speeds_recover(outcome, target=2.4, tol=0.2, strides=3):
    return any(abs(v - target) <= tol for v in outcome.speed_after_mps[:strides])


@pytest.fixture(scope="module")
def paper_runs(planner):
    """The paper's three obstacles at 5 m, 2.4 m/s, 1 cm lidar noise (Sec. VI)."""
    out = {}
    for height in (0.275, 0.34, 0.40):
        planner.reset()
        out[height] = run_episode(
            Scenario([Obstacle(5.0, height)], speed_mps=2.4, lidar_noise_m=0.01, seed=1),
            jump_planner=planner,
        )
    return out


@pytest.mark.parametrize("height", [0.275, 0.34, 0.40])
def test_paper_obstacles_are_cleared(paper_runs, height):
    result = paper_runs[height]
    ob = result.obstacles[0]
    assert result.cleared, result.reason
    assert not result.collided and not result.fell
    assert ob.jumped and ob.min_clearance_m > 0.0
    # The detected height matches the box (the paper: 28.1 ± 1.6 cm for 27.5 cm).
    heights = [e.detected_height_m for e in result.strides if e.detected_height_m is not None]
    assert abs(heights[-1] - height) < 0.02
    # Planned and simulated apex agree (the model is what the plan means).
    assert abs(ob.simulated_apex_m - ob.predicted_apex_m) < 0.05


@pytest.mark.parametrize("height", [0.275, 0.34, 0.40])
def test_speed_recovers_within_three_strides(paper_runs, height):
    assert _speeds_recover(paper_runs[height].obstacles[0])


@pytest.mark.xfail(
    strict=True,
    reason="known: the landing stride brakes to ~1 m/s; the second obstacle, 4 m on, is "
    "tracked from ~2.4 m while the robot is still slow, and no approach reaches the goal "
    "box's speed (≥ 2.4 m/s) in time: stopped as infeasible before it",
)
def test_two_obstacles_four_metres_apart(planner):
    result = run_episode(
        Scenario([Obstacle(4.0, 0.30), Obstacle(8.05, 0.30)], seed=2), jump_planner=planner
    )
    assert result.cleared, result.reason
    assert all(o.jumped for o in result.obstacles)


def test_a_one_metre_wall_is_reported_infeasible(planner):
    result = run_episode(Scenario([Obstacle(5.0, 1.0, 0.3)], seed=3), jump_planner=planner)
    assert result.infeasible and result.outcome == "infeasible"
    assert "no feasible jump" in result.reason or "too" in result.reason
    assert not result.collided  # stopped before impact


def test_obstacle_seen_too_late_ends_in_a_documented_outcome(planner):
    result = run_episode(Scenario([Obstacle(1.5, 0.30)], seed=4), jump_planner=planner)
    assert result.outcome in {"cleared", "infeasible", "collided"}
    assert result.reason


def test_flat_ground_keeps_running():
    result = run_episode(Scenario([], duration_s=3.0, seed=5))
    assert result.cleared and not result.fell
    assert all(e.mode == Mode.RUNNING for e in result.strides)
    assert not any(e.detected_height_m for e in result.strides)


def test_approach_decisions_follow_the_paper(planner):
    """N* counts down one per stride; jump planned at N* = 2 (precaution) and N* = 1."""
    planner.reset()  # a cold first solve, as in a fresh run (the warm start is history)
    result = run_episode(Scenario([Obstacle(6.5, 0.32)], seed=22), jump_planner=planner)
    assert result.cleared, result.reason
    plans = [e for e in result.strides if e.n_star is not None]
    n = [e.n_star for e in plans]
    assert n == sorted(n, reverse=True) and n[-1] == 1
    assert all(a - b == 1 for a, b in itertools.pairwise(n))
    kinds = [e.jump_kind for e in result.strides if e.jump_kind]
    assert kinds[-2:] == ["precautionary", "final"]
    assert all(e.approach_solve_s < 0.05 for e in plans if e.approach_solve_s is not None)


class SlowPlanner:
    """A jump planner whose solves take longer than a stride."""

    def __init__(self, planner, delay_s):
        self.planner, self.delay_s = planner, delay_s

    def reset(self):
        self.planner.reset()

    def solve(self, *args, **kwargs):
        time.sleep(self.delay_s)
        return self.planner.solve(*args, **kwargs)


def test_a_plan_slower_than_a_stride_is_not_applied(planner):
    """Compute time is real: a jump plan that misses its stride is discarded."""
    slow = SlowPlanner(planner, delay_s=0.7)  # > 2 × 0.9 × 0.33 s: even the precaution is late
    result = run_episode(
        Scenario([Obstacle(4.0, 0.30)], seed=7),
        jump_planner=slow,
        autonomy=AutonomyParams(),
    )
    assert not result.cleared
    assert any("late" in e.note for e in result.strides)


def test_bad_scenarios_raise():
    with pytest.raises(ValueError, match="speed_mps"):
        Scenario([], speed_mps=0.0)
    with pytest.raises(ValueError, match="apart"):
        Scenario([Obstacle(3.0, 0.3), Obstacle(3.2, 0.3)])
    with pytest.raises(ValueError, match="distance_m"):
        Scenario([Obstacle(0.1, 0.3)])
    with pytest.raises(ValueError, match="scenario"):
        run_episode("not a scenario")  # type: ignore[arg-type]
