"""Courses: the landing and the strides after it are planned for the next box (docs/design.md).

After a landing the touchdown predictions of eq. 2 miss by up to half a metre; the
loop plans the next box's approach from the landing stride and decides the strides
just after a landing again at their hind lift-off, from the ballistic prediction. A
second box too near for any jump ends with a stop before it, not a fall.
"""

import dataclasses

import pytest

from planner.model import Obstacle
from planner.pipeline import build_jump_planner
from sim.autonomy import AutonomyParams, Mode
from sim.episode import Scenario, run_episode

# Two 30 cm boards, 4 m from the first's far face to the second's near face.
TWO_BOXES = Scenario([Obstacle(4.0, 0.30), Obstacle(8.05, 0.30)], seed=2)


@pytest.fixture(scope="module")
def planner():
    return build_jump_planner()


@pytest.fixture(scope="module")
def two_boxes(planner):
    return run_episode(TWO_BOXES, jump_planner=planner)


def test_the_second_box_is_approached_from_the_landing_stride(two_boxes):
    assert two_boxes.cleared, two_boxes.reason
    log = two_boxes.strides
    landing = next(k for k, e in enumerate(log) if e.mode == Mode.LANDING)
    # The approach is planned in the landing stride (the paper's loop waits for the
    # recovery) and drives the first stride after it.
    assert log[landing].n_star is not None and log[landing].speed_command_mps is not None
    assert log[landing + 1].mode == Mode.APPROACHING


def test_a_stride_decided_again_in_flight_knows_where_the_next_touchdown_lands(two_boxes):
    """The ballistic prediction of the re-decision against the simulated touchdown."""
    face = TWO_BOXES.obstacles[1].distance_m
    log = two_boxes.strides
    again = [k for k, e in enumerate(log) if e.redecided_distance_m is not None]
    assert len(again) >= 2  # the landing stride and the one after it
    for k in again:
        actual = face - log[k + 1].x_m
        # The prediction's ~1 cm and the face estimate's error (1 cm lidar noise).
        assert abs(log[k].redecided_distance_m - actual) < 0.045, (k, actual)
    # What the touchdown's eq. 2 predicted for the same strides was farther off.
    misses = [
        abs(log[k].detected_distance_m - log[k].predicted_travel_m - (face - log[k + 1].x_m))
        for k in again
        if log[k].predicted_travel_m is not None
    ]
    assert max(misses) > 0.08, misses


def test_a_three_box_course_is_cleared(planner):
    # Gaps of 3.1 and 6.4 m (far face to near face; cheetah-jump evaluate --boxes-min 2
    # --boxes-max 4 --seed 3000, episode 15). The loop of session 9 stopped before the
    # second box ("no feasible jump" from the strides after the first landing); with the
    # landing stride at the approach's speed weight (recovery_speed_weight) it clears all.
    course = Scenario(
        [
            Obstacle(3.225438014280475, 0.31363582301973775),
            Obstacle(6.411015242445768, 0.33630094862995946),
            Obstacle(12.819124182988554, 0.2967551277798528),
        ],
        seed=3015,
    )
    result = run_episode(course, jump_planner=planner)
    assert result.cleared, result.reason
    assert all(o.jumped and o.min_clearance_m > 0.0 for o in result.obstacles)
    assert not result.fell


# Courses of `cheetah-jump evaluate --boxes-min 2 --boxes-max 4 --seed 2000` (episodes 23
# and 9) that fell 3 m after their last box: the last landing stride (0.48 s: the landing
# stance pushed the body up) was followed by ever shorter and slower strides at the bound's
# own speed weight. At the approach's weight (AutonomyParams.recovery_speed_weight) the
# robot recovers and runs on.
RECOVERY_COURSES = {
    "two boxes": Scenario(
        [
            Obstacle(5.9534510803610345, 0.3696881646807858),
            Obstacle(11.959566788646468, 0.33366018843700995),
        ],
        seed=2023,
    ),
    "three boxes": Scenario(
        [
            Obstacle(6.111282984923998, 0.2896974409435452),
            Obstacle(12.761250326712435, 0.3977187763780125),
            Obstacle(18.620370509487678, 0.36038536357275935),
        ],
        seed=2009,
    ),
}


@pytest.mark.parametrize("case", list(RECOVERY_COURSES))
def test_the_robot_recovers_from_the_last_landing_of_a_course(planner, case):
    course = RECOVERY_COURSES[case]
    result = run_episode(course, jump_planner=planner)
    assert result.cleared and not result.fell, result.reason
    last = course.obstacles[-1]
    assert result.strides[-1].x_m > last.far_face_m + 3.5  # ran on past where it fell
    assert result.strides[-1].mode == "running"


@pytest.mark.parametrize("gap", [1.5, 3.0])
def test_a_second_gap_too_short_ends_stopped_before_the_box(planner, gap):
    # Without the ballistic re-decisions and the stale-plan checks the robot collided with
    # the second board at 1.5 m and fell at 3.0 m (the touchdown plan, made for a start
    # 0.1-0.9 m off, flew).
    course = Scenario([Obstacle(4.0, 0.30), Obstacle(4.05 + gap, 0.30)], seed=1)
    result = run_episode(course, jump_planner=planner)
    assert result.outcome == "infeasible", result.reason
    assert not result.fell and not result.collided
    assert result.obstacles[0].cleared
    face = course.obstacles[1].distance_m
    assert result.strides[-1].x_m < face - 0.3  # stopped with the box still ahead


@pytest.mark.parametrize(
    "field, value",
    [
        ("ballistic_strides_after_landing", -1),
        ("ballistic_strides_after_landing", 21),
        ("stale_plan_tolerance_m", -0.1),
        ("stale_plan_speed_tolerance_mps", float("nan")),
        ("plan_from_landing", 1),
        ("post_landing_stride_period_s", 0.0),
    ],
)
def test_bad_next_box_parameters_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(AutonomyParams(), **{field: value})


# Courses of `cheetah-jump evaluate --boxes-min 2 --boxes-max 4 --seed 2000` (episodes 88
# and 80) where the in-flight re-plan failed and the touchdown plan, made for a start far
# from the one predicted in flight, would fly: with the distance tolerance loosened to 5 m
# the first fell, with the speed tolerance loosened to 5 m/s the second. The loop stops.
STALE_PLAN_COURSES = {
    "distance": Scenario(
        [
            Obstacle(4.717066025306748, 0.29502744784031626),
            Obstacle(11.220571743932156, 0.38246062022187843),
        ],
        seed=2088,
    ),
    "speed": Scenario(
        [
            Obstacle(5.321112885725485, 0.27879888543547177),
            Obstacle(11.266210895821661, 0.28226730472099976),
            Obstacle(15.107751477662038, 0.3282454245426908),
        ],
        seed=2080,
    ),
}


@pytest.mark.parametrize("case", list(STALE_PLAN_COURSES))
def test_a_plan_made_for_another_start_does_not_fly(planner, case):
    # Found with the landing stride at the bound's own speed weight: at the approach's
    # (the default since) the distance course's strides reach a fresh plan and it is
    # cleared; these courses are kept for the plan that would fly.
    course = STALE_PLAN_COURSES[case]
    loop = AutonomyParams.for_speed(course.speed_mps, recovery_speed_weight=None)
    result = run_episode(course, jump_planner=planner, autonomy=loop)
    assert result.outcome == "infeasible", result.reason
    assert not result.fell and not result.collided
