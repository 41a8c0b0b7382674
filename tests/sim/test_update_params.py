"""Autonomy.update_params: a mid-run parameter change rebuilds everything derived from it.

The studio's live runner changes the loop's parameters between strides. Each group is
changed mid-run here and the state derived from it is checked; and a run whose
parameters are set by ``update_params`` before its first step is the same, to the bit,
as a run constructed with them.
"""

from dataclasses import asdict, replace

import numpy as np
import pytest

from planner.model import ForceShapes, Obstacle
from planner.params import GaitParams, PerceptionParams
from planner.pipeline import build_jump_planner
from planner.tuned import ROBOT_APPROACH, ROBOT_JUMP
from sim.autonomy import KEEP, Autonomy, AutonomyParams, Mode
from sim.simulator import Simulator

SEED = 3


@pytest.fixture(scope="module")
def planner():
    return build_jump_planner()


@pytest.fixture(scope="module")
def other_planner():
    """A second planner: other jump parameters (a wider body margin)."""
    return build_jump_planner(params=replace(ROBOT_JUMP, body_safety_margin_m=0.05))


BOX = (Obstacle(4.0, 0.30),)


def _loop(planner, obstacles=BOX, **kwargs) -> Autonomy:
    sim = Simulator(seed=SEED)
    sim.reset(2.4, seed=SEED)
    sim.place_obstacles(list(obstacles), relative_to_x_m=sim.state().x_m)
    return Autonomy(sim, jump_planner=planner, **kwargs)


def _run(loop: Autonomy, duration_s: float) -> Autonomy:
    while loop.sim.time_s < duration_s and not loop.sim.fell and loop.mode != Mode.STOPPED:
        loop.step()
    return loop


def _trace(loop: Autonomy) -> tuple:
    """Everything an episode's outcome is read from: the stride log, jumps and the state.

    The wall times measured on this machine are left out (they differ from run to run).
    """
    log = [[(k, v) for k, v in asdict(e).items() if not k.endswith("_wall_s")] for e in loop.log]
    jumps = [(j.stride_index, j.face_x_m, j.predicted_apex_m) for j in loop.jumps]
    return repr(log), jumps, loop.sim.data.qpos.tobytes(), loop.sim.data.qvel.tobytes()


# Changed groups: every one differs from the defaults in a field the run depends on.
APPROACH = replace(ROBOT_APPROACH, q_final=((10.0, 0.0), (0.0, 1.0)))
PERCEPTION = PerceptionParams(track_window=8)
PARAMS = AutonomyParams(
    landing_front_share=0.6,
    touchdown_bias=(0.012, 0.008, 0.07, 0.35),
    fallback_goal_distance_m=(0.72, 0.95),
)
SHAPES = ForceShapes.from_gait(replace(GaitParams(), shape_fall=(1.0, 1.0, 0.6, 0.0)))


def test_update_before_the_first_step_equals_construction(planner, other_planner):
    """Set at construction or by update_params before the first step: the same run, bit for bit.

    The planner is the one another run has just warmed: update_params must start it cold.
    """
    groups = dict(approach=APPROACH, perception=PERCEPTION, params=PARAMS, jump_shapes=SHAPES)
    built = _run(_loop(other_planner, jump=other_planner.params, **groups), 3.5)
    assert built.jumps, built.stop_reason  # the run reaches the box and jumps it
    updated = _loop(planner)
    changed = updated.update_params(jump_planner=other_planner, **groups)
    assert changed == ("approach", "perception", "jump", "jump_shapes", "params")
    _run(updated, 3.5)
    assert _trace(updated) == _trace(built)
    default = _run(_loop(planner), 3.5)
    assert _trace(default) != _trace(built)  # the groups do change the run


def _mid_run(planner) -> Autonomy:
    """A loop two strides into the run, the box in view."""
    loop = _loop(planner)
    while len(loop.log) < 2:
        loop.step()
    return loop


def test_approach_change_rebuilds_the_fallback(planner):
    loop = _mid_run(planner)
    assert loop.update_params(approach=APPROACH) == ("approach",)
    assert loop.approach_params is APPROACH
    assert loop._fallback_approach.q_final == APPROACH.q_final
    assert loop._fallback_approach.goal_distance_m == loop.params.fallback_goal_distance_m
    assert loop.update_params(approach=APPROACH) == ()  # the same again: nothing changes


def test_params_change_rebuilds_fallback_bias_and_speed(planner):
    loop = _mid_run(planner)
    assert loop.mode == Mode.APPROACHING  # the approach MPC commands the speed
    command = loop.sim.controller.speed_command
    new = replace(PARAMS, nominal_speed_mps=2.6)
    assert loop.update_params(params=new) == ("params",)
    assert loop.params is new
    assert loop._fallback_approach.goal_distance_m == (0.72, 0.95)
    assert loop._fallback_approach.q_final == ROBOT_APPROACH.q_final
    np.testing.assert_array_equal(loop.touchdown_bias, new.touchdown_bias)
    assert loop.sim.controller.speed_command == command  # the nominal speed: after landing
    running = _loop(planner, obstacles=())
    assert running.mode == Mode.RUNNING
    running.update_params(params=new)
    while not running.log:
        running.step()
    # Commanded by update_params and taken up at this touchdown: the loop had none to give.
    assert running.sim.controller.speed_command == 2.6
    assert running.log[0].speed_command_mps is None
    no_fallback = replace(new, fallback_goal_distance_m=None)
    loop.update_params(params=no_fallback)
    assert loop._fallback_approach is None


def test_perception_change_restarts_the_track_only_for_tracking_fields(planner):
    loop = _mid_run(planner)
    assert loop.estimator.estimate is not None  # the box is tracked
    kept = loop.estimator
    wider = replace(loop.perception, max_range_m=loop.perception.max_range_m + 1.0)
    assert loop.update_params(perception=wider) == ("perception",)
    assert loop.perception is wider and loop.estimator is kept
    assert loop.update_params(perception=PERCEPTION) == ("perception",)
    assert loop.estimator is not kept and loop.estimator.estimate is None
    loop.step()  # the next scan is tracked with the new window
    assert loop.estimator._faces.maxlen == PERCEPTION.track_window


def test_jump_change_swaps_and_resets_the_planner(planner, other_planner):
    loop = _mid_run(planner)
    other_planner._last = "a previous solution"  # a warm start left by another run
    assert loop.update_params(jump_planner=other_planner) == ("jump",)
    assert loop.planner is other_planner and loop.jump_params == other_planner.params
    assert other_planner._last is None
    assert loop.update_params(jump=other_planner.params) == ()  # already those parameters


def test_jump_shapes_change_and_keep(planner):
    loop = _mid_run(planner)
    assert loop.update_params(jump_shapes=SHAPES) == ("jump_shapes",)
    assert loop.jump_shapes is SHAPES
    assert loop.update_params(jump_shapes=KEEP) == ()
    assert loop.update_params(jump_shapes=None) == ("jump_shapes",)
    assert loop.jump_shapes is None


def test_a_rejected_change_leaves_the_loop_as_it_was(planner, other_planner):
    loop = _mid_run(planner)
    before = (loop.approach_params, loop.params, loop.planner, loop.estimator)
    with pytest.raises(ValueError, match="params must be AutonomyParams"):
        loop.update_params(approach=APPROACH, params="fast")
    with pytest.raises(ValueError, match="jump must be the parameters"):
        loop.update_params(approach=APPROACH, jump=ROBOT_JUMP, jump_planner=other_planner)
    with pytest.raises(ValueError, match="jump_shapes must be"):
        loop.update_params(jump_shapes=(1.0, 0.0))
    assert (loop.approach_params, loop.params, loop.planner, loop.estimator) == before
