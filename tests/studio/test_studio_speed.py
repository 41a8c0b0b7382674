"""The studio plans at any running speed as ``cheetah-jump evaluate`` does.

The approach's goal box follows v0 (the robot's box there, planner.tuned.robot_approach)
until it is edited by hand; a run uses the loop's parameters at its speed
(AutonomyParams.for_speed), and the preview the fallback box at that speed.
"""

import dataclasses

import pytest
from studio_testing import relaxed_defaults

from planner.tuned import robot_approach, robot_goal_box
from sim.autonomy import AutonomyParams
from studio.settings import RobotStart, paper_defaults, robot_defaults


def goal(params):
    return (params.goal_distance_m, params.goal_speed_mps, params.speed_bounds_mps)


def replan(app):
    assert app.wait_idle(60)
    return app.last.plan


def test_the_goal_box_follows_v0_until_it_is_set_by_hand(app):
    app.apply_settings(robot_defaults())
    assert app.approach.follows_speed  # the robot's box at 2.4 m/s
    app.robot._speed.value = 3.0  # as the slider does
    assert goal(app.approach.params.params) == goal(robot_approach(3.0))
    plan = replan(app)
    assert goal(plan.settings.approach.params) == goal(robot_approach(3.0))
    assert goal(robot_approach(3.0)) != goal(robot_approach(2.4))
    # Edited by hand: the box is the user's, and v0 no longer moves it.
    app.approach._goal_d.value = (0.7, 0.9)
    assert not app.approach.follows_speed
    app.robot._speed.value = 2.6
    assert app.approach.params.params.goal_distance_m == (0.7, 0.9)
    assert replan(app).settings.approach.params.goal_distance_m == (0.7, 0.9)


def test_a_loaded_box_is_kept_and_follows_only_if_it_is_the_robots(app):
    app.apply_settings(paper_defaults())  # Table I's box: not this robot's
    assert not app.approach.follows_speed
    at_3 = robot_defaults()
    at_3 = dataclasses.replace(
        at_3,
        robot=RobotStart(3.0),
        approach=dataclasses.replace(at_3.approach, params=robot_approach(3.0)),
    )
    app.apply_settings(at_3)
    assert app.approach.follows_speed
    app.apply_settings(dataclasses.replace(relaxed_defaults(), robot=RobotStart(3.0)))
    assert not app.approach.follows_speed  # the 2.4 m/s box at 3 m/s: kept as loaded


@pytest.mark.parametrize("speed", [2.8, 3.2])
def test_a_run_uses_the_loops_parameters_at_its_speed(monkeypatch, speed):
    import studio.runner.thread as thread
    from studio.runner import LiveRunner

    seen = {}

    def fake_episode(scenario, **kw):
        seen.update(kw)
        raise RuntimeError("stop here")  # the runner reports it as the run's error

    monkeypatch.setattr(thread, "run_episode", fake_episode)
    settings = dataclasses.replace(relaxed_defaults(), robot=RobotStart(speed))
    runner = LiveRunner(lambda: settings)
    assert runner.start() and runner.wait(120)
    assert "stop here" in runner.record.error
    assert seen["autonomy"] == AutonomyParams.for_speed(speed)
    assert seen["autonomy"] != AutonomyParams(nominal_speed_mps=speed)  # the 2.4 m/s reach


def test_the_preview_falls_back_to_the_box_at_its_speed(monkeypatch):
    import studio.planning as planning

    seen = {}
    real = planning.plan_running_jump

    def spy(*args, **kw):
        seen.update(kw)
        return real(*args, **kw)

    monkeypatch.setattr(planning, "plan_running_jump", spy)
    planning.compute_plan(dataclasses.replace(relaxed_defaults(), robot=RobotStart(3.0)))
    box = robot_goal_box(3.0)
    assert seen["fallback"].goal_distance_m == box.fallback_distance_m
    assert seen["fallback"].goal_speed_mps == box.fallback_speed_mps


def test_the_resets_show_each_presets_jump_parameters(tmp_path):
    # Started with the robot's defaults, the body margin's field was a number field, which
    # could not show the paper preset's None: "reset to paper's Table I" failed half-way.
    from studio_testing import free_port

    from studio.app import StudioApp

    app = StudioApp(
        port=free_port(), debounce_s=0.005, settings=robot_defaults(), data_dir=tmp_path
    )
    try:
        assert app.wait_idle(180)
        app.presets.reset(paper=True)
        assert app.jump.params == paper_defaults().jump
        assert app.approach.params == paper_defaults().approach
        app.presets.reset(paper=False)
        assert app.jump.params == robot_defaults().jump
        assert app.wait_idle(180)
    finally:
        app.stop()
