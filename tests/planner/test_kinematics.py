"""The two-link leg kinematics and the stance shape against independent constructions."""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import BPoly

from planner.kinematics import knee_offset, knee_sign, leg_fk, leg_ik, leg_jacobian, leg_points
from planner.model import StanceScalings, build_stride, stance_shape_value
from planner.params import GaitParams, RobotParams

ROBOT = RobotParams()
L1, L2 = ROBOT.thigh_length_m, ROBOT.shank_length_m
REACHABLE = [(0.05, -0.35), (-0.12, -0.30), (0.20, -0.25), (0.0, -0.45), (0.3, -0.1)]


def knee_from_angles(hip: float) -> tuple[float, float]:
    """Knee relative to the hip: the thigh's end, (l1 sin q1, −l1 cos q1)."""
    return L1 * math.sin(hip), -L1 * math.cos(hip)


@pytest.mark.parametrize("foot", REACHABLE)
@pytest.mark.parametrize("backward", [True, False])
def test_ik_then_fk_returns_the_foot_with_the_knee_on_its_side(foot, backward):
    hip, knee = leg_ik(foot, ROBOT, knee_sign(backward))
    assert np.allclose(leg_fk(hip, knee, ROBOT), foot, atol=1e-12)
    assert (knee > 0) == backward  # a positive knee angle bends the knee backward
    # The knee lies behind the hip-foot line for a backward knee: cross(p, k) > 0 with p
    # the foot and k the knee, both from the hip (z up, x forward, foot below).
    kx, kz = knee_from_angles(hip)
    cross = foot[0] * kz - foot[1] * kx
    assert (cross < 0) == backward


def test_ik_clips_an_unreachable_target_to_the_stretched_leg():
    hip, knee = leg_ik((0.0, -2.0), ROBOT, 1.0)
    assert abs(knee) < 1e-2 and abs(hip) < 1e-2
    x, z = leg_fk(hip, knee, ROBOT)
    assert math.hypot(x, z) == pytest.approx(L1 + L2, abs=1e-5)


@pytest.mark.parametrize("angles", [(0.3, 0.9), (-0.5, 1.4), (1.1, -0.7)])
def test_jacobian_matches_central_differences(angles):
    hip, knee = angles
    h = 1e-6
    fd = []
    for dq in ((h, 0.0), (0.0, h)):
        plus = leg_fk(hip + dq[0], knee + dq[1], ROBOT)
        minus = leg_fk(hip - dq[0], knee - dq[1], ROBOT)
        fd += [(plus[0] - minus[0]) / (2 * h), (plus[1] - minus[1]) / (2 * h)]
    assert np.allclose(leg_jacobian(hip, knee, ROBOT), fd, atol=1e-8)


@pytest.mark.parametrize("foot", REACHABLE)
@pytest.mark.parametrize("backward", [True, False])
def test_knee_offset_is_the_thighs_end_of_the_ik(foot, backward):
    hip, _ = leg_ik(foot, ROBOT, knee_sign(backward))
    assert np.allclose(knee_offset(*foot, ROBOT, backward), knee_from_angles(hip), atol=1e-9)


def test_knee_offset_numpy_and_casadi_agree():
    dx, dz = ca.SX.sym("dx"), ca.SX.sym("dz")
    f = ca.Function("knee", [dx, dz], list(knee_offset(dx, dz, ROBOT, True)))
    xs = np.array([p[0] for p in REACHABLE])
    zs = np.array([p[1] for p in REACHABLE])
    kx, kz = knee_offset(xs, zs, ROBOT, True)
    for i in range(len(xs)):
        sx, sz = f(xs[i], zs[i])
        assert float(sx) == pytest.approx(kx[i], abs=1e-14)
        assert float(sz) == pytest.approx(kz[i], abs=1e-14)


def test_leg_points_put_the_mid_points_half_way():
    hip, foot = (1.0, 0.5), (1.1, 0.15)
    pts = leg_points(hip, foot, ROBOT, True)
    (kx, kz), (fx, fz) = pts["knee"], foot
    assert math.hypot(kx - hip[0], kz - hip[1]) == pytest.approx(L1, abs=1e-9)
    assert math.hypot(fx - kx, fz - kz) == pytest.approx(L2, abs=1e-9)
    assert np.allclose(pts["thigh_mid"], ((hip[0] + kx) / 2, (hip[1] + kz) / 2))
    assert np.allclose(pts["shank_mid"], ((kx + fx) / 2, (kz + fz) / 2))


def test_stance_shape_value_is_the_piecewise_bernstein_curve():
    rise, fall = (0.0, 0.7, 1.0, 0.9), (0.95, 1.0, 0.6, 0.0)
    s = np.linspace(0.0, 1.0, 41)
    ref = np.where(
        s < 0.5,
        BPoly(np.array(rise)[:, None], [0.0, 0.5])(np.clip(s, 0.0, 0.5)),
        BPoly(np.array(fall)[:, None], [0.5, 1.0])(np.clip(s, 0.5, 1.0)),
    )
    assert np.allclose(stance_shape_value((rise, fall), s), ref, atol=1e-14)


def test_stance_shape_value_is_the_strides_force_over_alpha():
    gait = GaitParams()
    alpha = StanceScalings(150.0, 900.0, 120.0, 800.0)
    stride = build_stride((0.0, 0.3, 0.0, 2.0, 0.0, 0.0), alpha, 0.2, ROBOT, gait)
    pair = (gait.shape_rise, gait.shape_fall)
    t = np.linspace(0.0, gait.stance_duration_s, 23, endpoint=False)
    fz_front = stride.forces(t)[:, 1]
    assert np.allclose(fz_front, 900.0 * stance_shape_value(pair, t / gait.stance_duration_s))
