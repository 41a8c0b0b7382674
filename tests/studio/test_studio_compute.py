"""The studio's compute-clock choice reaches the runs and the presets."""

import dataclasses
import math

import numpy as np
import pytest

from studio.presets import from_toml, to_toml
from studio.runner import scenario_from_settings
from studio.settings import ComputeSettings, StudioSettings


def test_the_runs_use_the_chosen_clock():
    default, _ = scenario_from_settings(StudioSettings())
    assert (default.timing, default.compute_scale) == ("modelled", 1.0)
    slow = dataclasses.replace(StudioSettings(), compute=ComputeSettings("modelled", 3.0))
    scenario, _ = scenario_from_settings(slow)
    assert (scenario.timing, scenario.compute_scale) == ("modelled", 3.0)
    assert scenario.clock().cost_s("jump_start") == 3.0 * default.clock().cost_s("jump_start")
    wall = dataclasses.replace(StudioSettings(), compute=ComputeSettings("wall"))
    assert scenario_from_settings(wall)[0].clock().name == "wall"


def test_the_choice_is_kept_in_presets():
    settings = dataclasses.replace(StudioSettings(), compute=ComputeSettings("modelled", 2.5))
    assert from_toml(to_toml(settings)).compute == ComputeSettings("modelled", 2.5)


@pytest.mark.parametrize(
    ("timing", "scale", "match"),
    [("fast", 1.0, "timing"), ("wall", 2.0, "modelled clock only"), ("modelled", 0.0, "scale")],
)
def test_bad_choices_are_refused(timing, scale, match):
    with pytest.raises(ValueError, match=match):
        ComputeSettings(timing, scale)


def test_the_preview_plans_what_the_run_plans():
    """The preview's chain and the loop's decision agree for the same scene.

    The loop decides from a track 1.625 m ahead at 2.5 m/s (one approach stride, then a
    precautionary jump plan, the paper's N* = 2); the preview plans the same box from
    the same distance and speed (its lidar set to ignore the box, so it plans from the
    true distance). The approach is the same to the bit, the jump starts from the same
    biased touchdown state (the preview interpolates the orbit between grid speeds:
    within 1e-5 m, 5e-5 rad, 2e-3 rad/s) and the jump NLP lands on the same plan.
    """
    from types import SimpleNamespace

    from planner.model import BodyState, Obstacle
    from planner.pipeline import JUMP_PLANNERS
    from planner.tuned import ROBOT_JUMP
    from sim.autonomy import Autonomy, StrideLog
    from sim.simulator import Simulator
    from studio.planning import compute_plan
    from studio.settings import ObstacleSet, RobotStart

    d, v, h = 1.625, 2.5, 0.3125  # binary-exact: the track's mean of equal scans is exact
    with JUMP_PLANNERS.lease(ROBOT_JUMP) as planner:
        loop = Autonomy(Simulator(seed=1), jump_planner=planner)
        for _ in range(loop.params.min_detections):
            loop.estimator.update(
                SimpleNamespace(
                    com_distance_m=d,
                    height_m=h,
                    top_seen=True,
                    depth_seen_m=0.0,
                    depth_bound_m=math.inf,
                ),
                0.0,
            )
        entry = StrideLog(index=0, time_s=0.0, mode="running", speed_mps=v, x_m=0.0)
        loop._decide(entry, BodyState(0.0, 0.45, 0.0, v, 0.0, 0.0), (v, 0.0), 0.3)
        assert entry.jump_kind == "precautionary" and entry.n_star == 2, entry
        ran = loop._precaution[0]
        planner.reset()  # the preview's planner (the pool's, returned last) starts cold too
    blind = dataclasses.replace(StudioSettings().perception, max_distance_m=1.0)
    scene = dataclasses.replace(
        StudioSettings(),
        obstacles=ObstacleSet((Obstacle(d, h, 0.05),)),
        robot=RobotStart(v, 0.0),
        perception=blind,
    )
    preview = compute_plan(scene)
    assert preview.d0_source == "ground truth" and preview.d0_m == d
    assert preview.feasible, preview.reason
    assert preview.n_star + 1 == entry.n_star
    assert float(preview.approach.speed_changes_mps[0]) == entry.speed_change_mps
    assert preview.chain.jump_speed_mps == entry.speed_command_mps
    assert preview.jump_obstacle.distance_m == entry.jump_distance_m
    got, want = preview.chain.start.as_array(), ran.state.as_array()
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-3)
    np.testing.assert_allclose(got[1:3], want[1:3], rtol=0, atol=5e-5)  # z and pitch
    assert ran.success and preview.jump.success
    assert preview.jump.flight_time_s == pytest.approx(ran.flight_time_s, rel=1e-3)
