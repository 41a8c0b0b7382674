"""The controller's 1 kHz copies against the shared implementations they specialise.

The bounding controller keeps fused, pure-float copies of the two-link leg
kinematics (:mod:`planner.kinematics`), of the stance force shape
(:func:`planner.model.stance_shape_value`) and of the swing Bézier curve
(:func:`planner.bezier.evaluate`), because they run twice per control tick
(bench/bench_sim.py times them against the shared path). Each is held to the
shared one over a grid, to 1e-12 (values of order 1).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from planner import bezier
from planner.kinematics import leg_fk, leg_jacobian
from planner.model import ForceShapes, stance_shape_value
from planner.params import GaitParams, RobotParams
from sim.bounding.legs import both_kinematics, foot_kinematics
from sim.bounding.stance import shape_value
from sim.bounding.swing import bezier_to_power, horner
from sim.simulator import Simulator

TOL = 1e-12


def shared_foot_kinematics(leg, q, qd, robot: RobotParams):
    """Foot position, velocity and Jacobian in the world from planner.kinematics.

    The foot relative to the hip (``leg_fk``) plus the shoulder's body x, rotated by
    the pitch R(θ) = [[c, −s], [s, c]] and moved with the torso; the velocity adds
    θ̇ R'(θ) b and the rotated joint Jacobian times the joint rates.
    """
    th = q[2]
    c, s = math.cos(th), math.sin(th)
    hip, knee = q[leg.hip_qpos], q[leg.knee_qpos]
    fx, fz = leg_fk(hip, knee, robot)
    bx, bz = fx + leg.shoulder_x_body, fz
    rot = np.array([[c, -s], [s, c]])
    r = rot @ [bx, bz]
    dr = np.array([[-s, -c], [c, -s]]) @ [bx, bz]
    j = np.array(leg_jacobian(hip, knee, robot)).reshape(2, 2).T  # columns: hip, knee
    jw = rot @ j
    v = np.array([qd[0], qd[1]]) + qd[2] * dr + jw @ [qd[leg.hip_dof], qd[leg.knee_dof]]
    return (q[0] + r[0], q[1] + r[1], v[0], v[1], jw[0, 0], jw[1, 0], jw[0, 1], jw[1, 1])


def test_controller_kinematics_equal_planner_kinematics_over_a_grid():
    robot = RobotParams()
    ctrl = Simulator(robot).controller
    legs = tuple(ctrl.legs.values())
    rng = np.random.default_rng(5)
    grid = itertools.product(
        np.linspace(-2.7, 2.7, 7),  # hip (the MJCF's range)
        np.linspace(-2.8, 2.8, 7),  # knee, both branches
        np.linspace(-1.0, 1.0, 5),  # pitch
    )
    n = 0
    for hip, knee, pitch in grid:
        q = [rng.normal(), 0.4 + 0.1 * rng.normal(), pitch, hip, knee, -hip, knee]
        qd = rng.normal(0.0, 3.0, 7).tolist()
        both_kinematics(legs, q, qd, robot.thigh_length_m, robot.shank_length_m)
        for leg in legs:
            ref = shared_foot_kinematics(leg, q, qd, robot)
            one = foot_kinematics(leg, q, qd, robot.thigh_length_m, robot.shank_length_m)
            assert one == leg.kin  # the two fused copies: the same bits
            assert np.max(np.abs(np.subtract(leg.kin, ref))) < TOL, (hip, knee, pitch)
            n += 1
    assert n == 2 * 7 * 7 * 5


@pytest.mark.parametrize("seed", [None, 0, 1, 2])
def test_shape_value_equals_stance_shape_value(seed):
    if seed is None:
        pair = ForceShapes.from_gait(GaitParams()).front_z
    else:
        rng = np.random.default_rng(seed)
        pair = (rng.uniform(-0.5, 1.5, 4), rng.uniform(-0.5, 1.5, 4))
    key = tuple(float(v) for v in pair[0]), tuple(float(v) for v in pair[1])
    s = np.concatenate([np.linspace(0.0, 1.0, 1001), [0.5 - 1e-12, 0.5, 0.5 + 1e-12, 1.0]])
    ref = stance_shape_value(pair, s)
    fast = np.array([shape_value(key, float(v)) for v in s])
    assert np.max(np.abs(fast - ref)) < TOL


def test_swing_polynomial_equals_the_bezier_curve():
    rng = np.random.default_rng(7)
    u = np.linspace(0.0, 1.0, 501)
    for n in (3, 4, 5, 6):
        pts = rng.uniform(-0.5, 0.5, n + 1)
        poly = bezier_to_power(tuple(pts))
        fast = np.array([horner(poly, float(v)) for v in u])
        assert np.max(np.abs(fast[:, 0] - bezier.evaluate(pts, u))) < TOL
        rate = bezier.evaluate(bezier.derivative(pts), u)
        assert np.max(np.abs(fast[:, 1] - rate)) < 10.0 * TOL  # derivative: n × the values
