"""The planner.jump package (issue 17): its layout, the shared build, the warm-start
table, and failures a user can act on.

No timed assertions: speed is ``bench/bench_jump.py``'s business.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import planner
from planner.jump import JumpPlanner, build_jump_nlp, pack_parameters, unpack_parameters
from planner.jump.costs import OBJECTIVES
from planner.jump.diagnosis import row_labels, sample_time_s
from planner.jump.table import WarmStartTable, find_table
from planner.model import BodyState, ForceShapes, Obstacle, nominal_touchdown_state
from planner.params import JUMP_OBJECTIVES, GaitParams, JumpParams
from planner.pipeline import build_jump_planner
from planner.tuned import ROBOT_JUMP
from sim.autonomy import AutonomyParams


def test_the_public_names_stay():
    for name in ("JumpPlanner", "JumpSolution", "PlannerError", "TouchdownPrediction"):
        assert getattr(planner, name) is getattr(planner.jump, name)
    assert planner.build_jump_nlp is planner.jump.build_jump_nlp
    assert planner.predict_touchdown_state is planner.jump.predict_touchdown_state


def test_every_objective_of_the_params_is_registered():
    assert set(JUMP_OBJECTIVES) == set(OBJECTIVES)


def test_the_parameter_layout_round_trips():
    state = nominal_touchdown_state(2.5)
    obstacle = Obstacle(0.8, 0.33, 0.07)
    shapes = ForceShapes.from_gait(GaitParams())
    p = pack_parameters(state, obstacle, shapes, (0.05, -0.4))
    par = unpack_parameters(p)
    assert np.allclose(par.state, state.as_array())
    assert par.near_m == pytest.approx(state.x_m + 0.8)
    assert par.far_m == pytest.approx(state.x_m + 0.87)
    assert par.height_m == 0.33
    assert np.allclose(par.shapes.hind_z[1], shapes.hind_z[1])
    assert (par.landing_pitch_rad, par.landing_pitch_rate_radps) == (0.05, -0.4)


@pytest.mark.parametrize(
    "params",
    [
        ROBOT_JUMP,
        JumpParams(),
        JumpParams(check_legs=False, check_body=False, samples_per_phase=10),
        dataclasses.replace(ROBOT_JUMP, hind_leg_past_at_landing=False, objective="min_peak_force"),
    ],
)
def test_every_constraint_row_has_a_label(params):
    """The diagnosis names every row; its blocks follow the NLP's, row for row."""
    nlp = build_jump_nlp(params=params)
    labels = row_labels(params)
    blocks = [b.number for b in nlp.blocks for _ in range(b.size)]
    n = sum(b.size for b in nlp.blocks if b.number != "objective")
    assert [lab.block for lab in labels] == blocks[:n]
    # The samples' times lie in the stride.
    for lab in labels:
        t = sample_time_s(lab, 0.3, params.jump_gait(GaitParams()))
        assert t is None or 0.0 <= t <= 0.3 + 2 * GaitParams().stance_duration_s + 0.2


def test_planners_of_the_same_parameters_share_one_build():
    a = JumpPlanner(params=ROBOT_JUMP)
    b = JumpPlanner(params=ROBOT_JUMP)
    assert a._solver is b._solver and a.nlp is b.nlp
    start = nominal_touchdown_state(2.5)
    assert a.solve(start, Obstacle(0.8, 0.3)).success
    assert a._last is not None and b._last is None  # the warm starts are their own


def test_the_loop_planner_has_its_table():
    planner_ = build_jump_planner()
    assert planner_.warm_table is not None
    assert find_table(planner_.table_key(AutonomyParams().touchdown_bias)) is not None
    assert find_table(planner_.table_key((0.0, 0.0, 0.0, 0.0))) is None  # another offset


def test_the_table_interpolates_its_nodes_and_skips_missing_corners():
    axes = (np.array([2.0, 2.5]), np.array([0.6, 0.8]), np.array([0.2, 0.3]))
    sol = np.zeros((2, 2, 2, 5))
    sol[1, :, :, :] = 1.0
    table = WarmStartTable(*axes, sol, "k")
    assert np.allclose(table.guess(2.5, 0.6, 0.2), 1.0)
    assert np.allclose(table.guess(2.25, 0.7, 0.25), 0.5)
    assert table.guess(3.5, 0.7, 0.25) is None  # more than a cell outside
    sol[1] = np.nan  # the upper corners have no solution: the lower ones are used
    assert np.allclose(WarmStartTable(*axes, sol, "k").guess(2.4, 0.7, 0.25), 0.0)


def test_an_infeasible_jump_says_what_blocks_it():
    planner_ = build_jump_planner()
    start = nominal_touchdown_state(2.5)
    sol = planner_.solve(start, Obstacle(0.8, 0.55))
    assert not sol.success
    assert "solver status" not in sol.reason and "Solve_Succeeded" not in sol.reason
    assert "55 cm box 0.80 m ahead" in sol.reason
    assert "(" in sol.reason and " cm " in sol.reason  # a block and an amount
    assert "tallest box cleared from a start like this one is" in sol.reason
    tallest = float(sol.reason.split("is ")[-1].split(" cm")[0]) / 100
    assert 0.3 <= tallest < 0.55
    # The tallest box named is one the planner does clear from this start.
    assert planner_.solve(start, Obstacle(0.8, tallest)).success


def test_the_solution_is_built_with_keywords_and_verifies_on_reading():
    planner_ = build_jump_planner()
    sol = planner_.solve(nominal_touchdown_state(2.5), Obstacle(0.8, 0.3))
    assert sol.success
    assert "clearance_by_part_m" not in sol.__dict__  # not verified in the solve
    assert sol.clearance_m == min(sol.clearance_by_part_m.values()) > 0.0
    state = BodyState(**{f.name: getattr(sol.state, f.name) for f in dataclasses.fields(BodyState)})
    assert state == sol.state
    failed = planner_.solve(nominal_touchdown_state(2.5), Obstacle(0.3, 0.3))  # too close
    assert not failed.success and math.isnan(failed.clearance_m)
