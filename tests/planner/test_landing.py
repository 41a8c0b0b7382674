"""Landing control (Sec. V-D): eq. 35 and the angular-momentum cancellation, against solve_ivp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from planner.jump import JumpPlanner
from planner.landing import impact_angular_momentum, plan_landing
from planner.model import BodyState, Obstacle, nominal_touchdown_state, periodic_bound
from planner.params import GaitParams, RobotParams

ROBOT, GAIT = RobotParams(), GaitParams()


def bernstein(points, s):
    n = len(points) - 1
    return sum(math.comb(n, i) * s**i * (1 - s) ** (n - i) * points[i] for i in range(n + 1))


def force(alpha, t):
    s = t / GAIT.stance_duration_s
    if s < 0.5:
        return alpha * bernstein(GAIT.shape_rise, 2 * s)
    return alpha * bernstein(GAIT.shape_fall, 2 * s - 1)


def integrate_front_stance(state: BodyState, ax: float, az: float) -> np.ndarray:
    """State at front lift-off from solve_ivp of eqs. 11-13 (independent of planner.bezier)."""
    m, g, alpha = ROBOT.mass_kg, ROBOT.gravity_mps2, ROBOT.inertia_ratio
    # The foot lands at the neutral point ẋ·T_stance/2 plus the swing curve's last x (Fig. 6).
    neutral = 0.5 * GAIT.stance_duration_s * state.vx_mps
    foot_x = state.x_m + 0.3 * math.cos(state.pitch_rad) + neutral + GAIT.swing_front.x_m[-1]

    def rhs(t, y):
        ux, uz = force(ax, t) / m, force(az, t) / m
        return [y[3], y[4], y[5], ux, uz - g, alpha * (-(y[0] - foot_x) * uz + y[1] * ux)]

    y = state.as_array()
    half = GAIT.stance_duration_s / 2
    for a, b in ((0.0, half), (half, 2 * half)):
        y = solve_ivp(rhs, (a, b), y, rtol=1e-12, atol=1e-13, method="DOP853").y[:, -1]
    return y


@pytest.fixture(scope="module")
def landing_state() -> BodyState:
    planner = JumpPlanner(ROBOT, GAIT)
    sol = planner.solve(nominal_touchdown_state(2.4), Obstacle(0.8, 0.34))  # knee-aware reach
    assert sol.success, sol.reason
    x, z, th, vx, vz, w = (float(v) for v in sol.trajectory.final_state())
    return BodyState(x, z, th, vx, vz, w)


def test_landing_returns_vz_and_pitch_rate_to_nominal(landing_state):
    profile = plan_landing(landing_state, ROBOT, GAIT)
    lift = integrate_front_stance(landing_state, profile.alpha_x_front, profile.alpha_z_front)
    assert lift[4] == pytest.approx(profile.target_vz_mps, abs=1e-6)
    assert lift[5] == pytest.approx(profile.target_pitch_rate_radps, abs=1e-6)
    # The targets are the periodic bound's lift-off values.
    bound = periodic_bound(profile.speed_mps)
    nominal = integrate_front_stance(
        bound.state, bound.scalings.alpha_x_front, bound.scalings.alpha_z_front
    )
    assert profile.target_vz_mps == pytest.approx(nominal[4], abs=1e-6)
    assert profile.target_pitch_rate_radps == pytest.approx(nominal[5], abs=1e-6)
    # The landing is harder than running: more vertical force than the bound's.
    assert profile.alpha_z_front > GAIT.nominal_vertical_scaling_n(ROBOT)


def test_impulses_are_coefficient_means(landing_state):
    profile = plan_landing(landing_state, ROBOT, GAIT)
    t = GAIT.stance_duration_s
    for alpha, impulse in (
        (profile.alpha_z_front, profile.vertical_impulse_ns),
        (profile.alpha_x_front, profile.horizontal_impulse_ns),
    ):
        quadrature = quad(lambda s, a=alpha: force(a, s), 0, t / 2)[0]
        quadrature += quad(lambda s, a=alpha: force(a, s), t / 2, t)[0]
        assert impulse == pytest.approx(quadrature, rel=1e-9, abs=1e-9)
    # Eq. 35 in momentum form.
    m, g = ROBOT.mass_kg, ROBOT.gravity_mps2
    assert profile.vertical_impulse_ns / m == pytest.approx(
        profile.target_vz_mps - landing_state.vz_mps + g * t, rel=1e-12
    )


def test_impact_momentum_is_cancelled(landing_state):
    impact = impact_angular_momentum(landing_state, ROBOT, GAIT)
    assert math.isfinite(impact) and impact != 0.0
    profile = plan_landing(landing_state, ROBOT, GAIT, impact_angular_momentum_nms=impact)
    lift = integrate_front_stance(landing_state, profile.alpha_x_front, profile.alpha_z_front)
    # After the impact adds `impact`, the stance leaves the nominal pitch rate.
    nominal = plan_landing(landing_state, ROBOT, GAIT).target_pitch_rate_radps
    assert lift[5] + impact / ROBOT.pitch_inertia_kgm2 == pytest.approx(nominal, abs=1e-6)


def test_impact_momentum_is_r_cross_j(landing_state):
    """The impact's angular momentum about the CoM is r × J of the held foot's stop, by hand.

    3-D vectors in the simulator's axes (x forward, y left, z up), where nose-up pitch is a
    rotation about −y: the shoulder sits d ahead along the body, the foot lands on the
    ground (z = 0) at the neutral point plus the swing curve's last x ahead of the
    shoulder, moving with the shoulder; stopping it takes J = −m_eff v_shoulder (m_eff: one
    leg's mass, the estimate of the two half legs).
    """
    m_eff, d = ROBOT.leg_mass_kg, ROBOT.front_shoulder_in_body_m
    t_stance = GAIT.stance_duration_s

    def by_hand(st: BodyState) -> float:
        com = np.array([st.x_m, 0.0, st.z_m])
        shoulder = com + d * np.array([math.cos(st.pitch_rad), 0.0, math.sin(st.pitch_rad)])
        omega = np.array([0.0, -st.pitch_rate_radps, 0.0])  # nose-up: about −y
        v_shoulder = np.array([st.vx_mps, 0.0, st.vz_mps]) + np.cross(omega, shoulder - com)
        foot = np.array([shoulder[0] + 0.5 * t_stance * st.vx_mps + GAIT.swing_front.x_m[-1], 0, 0])
        angular = np.cross(foot - com, -m_eff * v_shoulder)
        return -angular[1]  # the nose-up component

    falling = BodyState(0.0, 0.4, 0.0, 0.0, -2.0, 0.0)  # straight down, foot ahead of the CoM
    running = BodyState(0.0, 0.4, 0.0, 2.4, 0.0, 0.0)  # level, the foot below the CoM
    for st in (landing_state, falling, running, BodyState(1.0, 0.38, 0.2, 2.0, -1.2, -2.5)):
        assert impact_angular_momentum(st, ROBOT, GAIT) == pytest.approx(by_hand(st), rel=1e-12)
    # The signs a drawing gives: stopping a falling foot ahead of the CoM pushes it up (nose
    # up, m_eff |ż| times the lever); stopping a forward-moving foot below it pushes it back
    # under the CoM (nose down, m_eff ẋ z).
    lever = 0.3 + GAIT.swing_front.x_m[-1]
    assert impact_angular_momentum(falling, ROBOT, GAIT) == pytest.approx(m_eff * 2.0 * lever)
    assert impact_angular_momentum(running, ROBOT, GAIT) == pytest.approx(-m_eff * 2.4 * 0.4)


def test_landing_bad_input(landing_state):
    with pytest.raises(ValueError, match="speed_mps"):
        plan_landing(landing_state, speed_mps=math.nan)
    with pytest.raises(ValueError, match="impact_angular_momentum_nms"):
        plan_landing(landing_state, impact_angular_momentum_nms=math.inf)
    with pytest.raises(ValueError, match="landing_state"):
        plan_landing((0, 0.4, 0, 2.4, -1, 0))


def test_capped_landing_with_other_shapes_still_cancels_the_pitch_rate(landing_state):
    """With a fuller shape and an F_max cap: the peak stays at the cap and θ̇ is nominal."""
    from planner.model import ForceShapes

    full = ((0.6, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 0.6))
    running = (GAIT.shape_rise, GAIT.shape_fall)
    shapes = ForceShapes(full, full, running, running)
    free = plan_landing(landing_state, ROBOT, GAIT, shapes=shapes)
    cap = 0.8 * free.alpha_z_front  # binding
    capped = plan_landing(landing_state, ROBOT, GAIT, shapes=shapes, max_force_n=cap)
    assert capped.alpha_z_front == pytest.approx(cap, rel=1e-12)
    # Independent check: solve_ivp with the full shape (both halves' maximum is 1).
    m, g, alpha = ROBOT.mass_kg, ROBOT.gravity_mps2, ROBOT.inertia_ratio
    s0 = landing_state
    foot_x = s0.x_m + 0.3 * math.cos(s0.pitch_rad)
    foot_x += 0.5 * GAIT.stance_duration_s * s0.vx_mps + GAIT.swing_front.x_m[-1]
    half = GAIT.stance_duration_s / 2

    def shape(t):
        s = t / GAIT.stance_duration_s
        return bernstein(full[0], 2 * s) if s < 0.5 else bernstein(full[1], 2 * s - 1)

    def rhs(t, y):
        ux = capped.alpha_x_front * shape(t) / m
        uz = capped.alpha_z_front * shape(t) / m
        return [y[3], y[4], y[5], ux, uz - g, alpha * (-(y[0] - foot_x) * uz + y[1] * ux)]

    y = s0.as_array()
    for a, b in ((0.0, half), (half, 2 * half)):
        y = solve_ivp(rhs, (a, b), y, rtol=1e-12, atol=1e-13, method="DOP853").y[:, -1]
    assert y[5] == pytest.approx(capped.target_pitch_rate_radps, abs=1e-6)
    # Less vertical impulse than eq. 35 asks: ż stays below the target, by the missing share.
    missing = (free.vertical_impulse_ns - capped.vertical_impulse_ns) / m
    assert y[4] == pytest.approx(capped.target_vz_mps - missing, abs=1e-6)
    with pytest.raises(ValueError, match="max_force_n"):
        plan_landing(landing_state, ROBOT, GAIT, max_force_n=-1.0)
