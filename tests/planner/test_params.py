"""Every invalid parameter raises a ValueError naming the field, the value and the range."""

import math
from dataclasses import replace

import numpy as np
import pytest

from planner.params import ApproachParams, GaitParams, JumpParams, RobotParams, SwingCurve

CASES = [
    (RobotParams, "mass_kg", -33.0),
    (RobotParams, "mass_kg", math.nan),
    (RobotParams, "pitch_inertia_kgm2", 0.0),
    (RobotParams, "shoulder_spacing_m", math.inf),
    (RobotParams, "thigh_length_m", -0.25),
    (RobotParams, "shank_length_m", "long"),
    (RobotParams, "leg_mass_kg", 9.0),
    (RobotParams, "leg_mass_kg", -0.1),
    (RobotParams, "body_length_m", 0.3),
    (RobotParams, "max_leg_force_n", 0.0),
    (GaitParams, "stance_duration_s", 0.0),
    (GaitParams, "aerial_duration_s", math.nan),
    (GaitParams, "shape_rise", (0.0, 0.8, 1.0)),
    (GaitParams, "shape_rise", (0.0, 0.8, math.nan, 1.0)),
    (GaitParams, "shape_fall", "abcd"),
    (GaitParams, "swing_fraction", 1.5),
    (GaitParams, "swing_front", (0.1, 0.2)),
    (SwingCurve, "x_m", ()),
    (SwingCurve, "z_m", (0.1, math.inf, 0.2)),
    (ApproachParams, "beta", 1.0),
    (ApproachParams, "beta", 0.0),
    (ApproachParams, "mu", -1.0),
    (ApproachParams, "mu_min", 2.0),
    (ApproachParams, "q_final", ((1.0, 2.0), (0.0, 1.0))),
    (ApproachParams, "q_final", ((-1.0, 0.0), (0.0, 1.0))),
    (ApproachParams, "q_final", ((1.0, 0.0, 0.0),)),
    (ApproachParams, "goal_distance_m", (0.9, 0.5)),
    (ApproachParams, "goal_speed_mps", (1.8, math.nan)),
    (ApproachParams, "speed_bounds_mps", (4.0, 1.0)),
    (ApproachParams, "step_period_s", -0.33),
]


@pytest.mark.parametrize(("cls", "name", "value"), CASES)
def test_invalid_value_raises_naming_field_and_value(cls, name, value):
    with pytest.raises(ValueError) as err:
        cls(**{name: value})
    message = str(err.value)
    assert name in message
    assert repr(value)[:10] in message or str(value)[:10] in message


def test_range_is_named():
    with pytest.raises(ValueError, match=r"mass_kg must be in \(0, inf\], got -1"):
        RobotParams(mass_kg=-1)


def test_mismatched_swing_curve():
    with pytest.raises(ValueError, match="same length"):
        SwingCurve(x_m=(0.1, 0.2), z_m=(0.1,))


def test_defaults_and_derived_values():
    robot, gait = RobotParams(), GaitParams()
    assert robot.leg_length_m == pytest.approx(0.5)
    assert 4 * robot.leg_mass_kg == pytest.approx(0.1 * robot.mass_kg)
    assert gait.stride_period_s == pytest.approx(0.33)
    # Vertical impulse scaling: two stances supply m g T* (Sec. V-D: impulse = mean coeffs × T).
    az = gait.nominal_vertical_scaling_n(robot)
    impulse = 2 * az * np.mean([*gait.shape_rise, *gait.shape_fall]) * gait.stance_duration_s
    assert impulse == pytest.approx(robot.mass_kg * robot.gravity_mps2 * gait.stride_period_s)
    assert 700 < az < 800  # Fig. 7's front scaling is 756 N
    np.testing.assert_allclose(ApproachParams().goal_center, [0.7, 2.5])


def test_params_are_frozen():
    with pytest.raises(AttributeError):
        RobotParams().mass_kg = 10.0  # type: ignore[misc]


def test_jump_choices_are_enums_equal_to_their_strings():
    """objective, solver and qp_solver: enums that equal, hash and print as their strings."""
    import json

    from planner.params import JumpObjective, JumpQPSolver, JumpSolver

    p = JumpParams(objective="nominal_landing", solver="ipopt", qp_solver="qpoases")
    assert p.objective is JumpObjective.NOMINAL_LANDING and p.objective == "nominal_landing"
    assert p.solver is JumpSolver.IPOPT and p.qp_solver is JumpQPSolver.QPOASES
    plain = JumpParams()
    assert plain.objective is JumpObjective.NONE and plain.solver == "sqpmethod"
    # A string-built and an enum-built parameter set are one cache key, with one repr
    # (the warm-start table's key is a hash of the repr).
    q = JumpParams(objective=JumpObjective.NOMINAL_LANDING, solver=JumpSolver.IPOPT)
    q = replace(q, qp_solver="qpoases")
    assert q == p and hash(q) == hash(p) and repr(q) == repr(p)
    assert "objective='nominal_landing'" in repr(p)
    assert json.dumps([p.objective, p.solver]) == '["nominal_landing", "ipopt"]'
    assert f"{p.objective}" == "nominal_landing"
    for field_name, bad in (("objective", "fastest"), ("solver", "snopt"), ("qp_solver", 3)):
        with pytest.raises(ValueError, match=f"{field_name} must be one of .*got {bad!r}"):
            JumpParams(**{field_name: bad})
    with pytest.raises(ValueError, match="'none', 'min_peak_force', 'max_clearance'"):
        JumpParams(objective="fastest")
