"""The closed-form bounding model against numerical integration with scipy's solve_ivp."""

import itertools
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.interpolate import BPoly

from planner.model import (
    BodyState,
    ForceShapes,
    Obstacle,
    StanceScalings,
    build_stride,
    nominal_touchdown_state,
    periodic_bound,
    shoulder_position,
)
from planner.params import GaitParams, RobotParams

ROBOT, GAIT = RobotParams(), GaitParams()


def reference_stride(state, scalings, flight_time, t=(), shapes=None, robot=ROBOT, gait=GAIT):
    """Integrate the model's ODE phase by phase with solve_ivp (rtol 1e-13, atol 1e-16).

    Returns the states at the times ``t`` and the state at the end of the stride. Every
    phase boundary, mid-stance (where the two Bézier halves of a force meet, with a kink
    or a jump) and every requested time ends an integration, so the integrator never steps
    across a non-smooth force and no value comes from its dense-output interpolant (which
    is ~1e-10 off between steps). Independent of planner.bezier: forces come from scipy's
    BPoly, and each stance foot is placed from the *integrated* state at touchdown.
    """
    shapes = shapes or ForceShapes.from_gait(gait)
    m, g, alpha = robot.mass_kg, robot.gravity_mps2, robot.inertia_ratio
    t_st, t_air = gait.stance_duration_s, gait.aerial_duration_s
    stance_channels = {
        "front": (scalings.alpha_x_front, scalings.alpha_z_front, shapes.front_x, shapes.front_z),
        "hind": (scalings.alpha_x_hind, scalings.alpha_z_hind, shapes.hind_x, shapes.hind_z),
    }
    phases = [("front", t_st), (None, t_air), ("hind", t_st), (None, flight_time)]
    t = np.asarray(t, dtype=float)
    order = np.argsort(t)
    out = np.full((len(t), 6), np.nan)
    y = np.asarray(state, dtype=float)
    t0, i = 0.0, 0
    for leg, duration in phases:
        if leg is None:
            ux = uz = None
            foot = 0.0
            knots = [t0, t0 + duration]
        else:
            ax, az, sx, sz = stance_channels[leg]
            knots = [t0, t0 + duration / 2, t0 + duration]
            ux = BPoly(ax / m * np.column_stack(sx), knots)
            uz = BPoly(az / m * np.column_stack(sz), knots)
            xs, _ = shoulder_position(y[0], y[1], y[2], leg, robot)
            curve = gait.swing_front if leg == "front" else gait.swing_hind
            foot = xs + 0.5 * y[3] * gait.stance_duration_s + curve.x_m[-1]  # neutral point

        def rhs(t, q, ux=ux, uz=uz, foot=foot):
            fx = float(ux(t)) if ux is not None else 0.0
            fz = float(uz(t)) if uz is not None else 0.0
            return [q[3], q[4], q[5], fx, fz - g, alpha * (-(q[0] - foot) * fz + q[1] * fx)]

        for a, b in itertools.pairwise(knots):
            # Integrate from sample to sample inside [a, b]; a sample on a knot takes the
            # state reached there (the state is continuous, only the force is not).
            while a < b:
                nxt = min(t[order[i]], b) if i < len(t) else b
                if nxt > a:
                    sol = solve_ivp(rhs, (a, nxt), y, method="DOP853", rtol=1e-13, atol=1e-16)
                    assert sol.success
                    y = sol.y[:, -1]
                    a = nxt
                while i < len(t) and t[order[i]] <= a:
                    out[order[i]] = y
                    i += 1
                if nxt == b:
                    break
        t0 += duration
    # Samples past the end by a rounding of the phase sums take the final state.
    assert np.all(t[order[i:]] <= t0 + 1e-12), "sample times beyond the stride"
    out[order[i:]] = y
    return out, y


floats = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)  # noqa: E731
states = st.tuples(
    floats(-1, 1), floats(0.3, 0.6), floats(-0.3, 0.3), floats(0.5, 4), floats(-1, 1), floats(-3, 3)
)
scalings = st.builds(
    StanceScalings, floats(-300, 300), floats(0, 1200), floats(-300, 300), floats(0, 1200)
)
shape4 = st.lists(floats(-0.5, 1.5), min_size=4, max_size=4).map(np.array)
shape_sets = st.builds(
    ForceShapes,
    *[st.tuples(shape4, shape4) for _ in range(4)],
)


def relative_error(got, ref, scale_from=None):
    """Error relative to each state's magnitude over the stride (floor 1e-3)."""
    scale = np.maximum(np.max(np.abs(ref if scale_from is None else scale_from), axis=0), 1e-3)
    return np.max(np.abs(got - ref) / scale)


@settings(
    max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(states, scalings, floats(0.02, 0.5), st.one_of(st.none(), shape_sets), st.integers(0, 999))
def test_closed_form_matches_solve_ivp(state, sc, flight, shapes, seed):
    traj = build_stride(state, sc, flight, ROBOT, GAIT, shapes)
    t = np.random.default_rng(seed).uniform(0.0, float(traj.duration_s), 200)
    expected, end = reference_stride(state, sc, flight, t, shapes)
    # The reference itself is good to ~1e-12 here (target-guided searches of this space
    # found 1.6e-12 at worst; rtol 1e-12 gave up to 3e-10, so the reference is the limit).
    assert relative_error(traj.state(t), expected) <= 1e-11
    final = np.array(traj.final_state(), dtype=float)[None]
    assert relative_error(final, end[None], scale_from=expected) <= 1e-11


def test_degrees_match_the_paper():
    pb = periodic_bound(2.4)
    traj = build_stride(pb.state, pb.scalings, pb.flight_time_s)
    p = traj.pieces[0]
    assert (len(p.ux) - 1, len(p.x) - 1, len(p.z) - 1, len(p.pitch) - 1) == (3, 5, 5, 10)


def test_phase_times():
    traj = build_stride(nominal_touchdown_state(2.4), StanceScalings(0, 700, 0, 700), 0.2)
    t1, t2, t3, t4 = traj.phase_times
    assert (t1, t2, t3, t4) == pytest.approx((0.1, 0.165, 0.265, 0.465))
    assert traj.phase_at(0.05) == "front_stance" and traj.phase_at(0.3) == "aerial_2"


def test_periodic_bound_is_periodic_under_solve_ivp():
    for speed in (1.8, 2.4, 3.2):
        pb = periodic_bound(speed)
        _, end = reference_stride(pb.state.as_array(), pb.scalings, pb.flight_time_s)
        start = pb.state.as_array()
        np.testing.assert_allclose(end[1:], start[1:], atol=1e-8)
        # Neutral-point foot placement keeps the bound near-symmetric: small horizontal forces.
        assert abs(pb.scalings.alpha_x_front) < 0.02 * pb.scalings.alpha_z_front
        assert abs(pb.scalings.alpha_x_hind) < 0.02 * pb.scalings.alpha_z_hind
        assert end[0] == pytest.approx(speed * GAIT.stride_period_s, rel=0.01)
        # Both feet touch down with the shoulder at the swing curve's touchdown height.
        _, zf = shoulder_position(*start[:3], "front", ROBOT)
        assert zf == pytest.approx(-GAIT.swing_front.z_m[-1], abs=1e-9)


def test_feet_are_continuous_and_on_the_ground_in_stance():
    pb = periodic_bound(2.4)
    traj = build_stride(pb.state, pb.scalings, 0.2)
    t1, t2, t3, t4 = traj.phase_times
    eps = 1e-7
    for tb in (t1, t2, t3):
        before, after = traj.feet([tb - eps]), traj.feet([tb + eps])
        np.testing.assert_allclose(before, after, atol=1e-5)
    feet = traj.feet(np.linspace(0, t1, 20))
    np.testing.assert_allclose(feet[:, 1], 0.0, atol=1e-15)
    assert np.ptp(feet[:, 0]) == 0.0  # stance foot does not slide
    hind = traj.feet(np.linspace(t2, t3, 20))
    np.testing.assert_allclose(hind[:, 3], 0.0, atol=1e-15)
    # Front swing ends at the curve's touchdown offset from the shoulder and is held.
    t_end = t1 + GAIT.swing_fraction * (t4 - t1)
    for t in (t_end + 1e-6, t4):
        foot, sh = traj.feet([t])[0], traj.shoulders([t])[0]
        vx = traj.state([t4])[0, 3]
        want = GAIT.swing_front.touchdown_offset_m(vx, GAIT.stance_duration_s)
        np.testing.assert_allclose(foot[:2] - sh[:2], want, atol=1e-9)


def test_forces_follow_shapes_and_scalings():
    sc = StanceScalings(-180.0, 756.0, -178.0, 1000.0)  # Fig. 7's scalings
    traj = build_stride(nominal_touchdown_state(2.4), sc, 0.3)
    t1, t2, t3, _ = traj.phase_times
    f = traj.forces([0.0, t1 / 2, t2 + (t3 - t2) / 2, 0.5 * (t1 + t2)])
    np.testing.assert_allclose(f[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(f[1], [-180.0, 756.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(f[2], [0.0, 0.0, -178.0, 1000.0], atol=1e-9)
    np.testing.assert_allclose(f[3], 0.0, atol=1e-12)


def test_symbolic_and_numeric_trajectories_agree():
    """build_stride on CasADi symbols gives the numbers of the numeric path."""
    xs = ca.SX.sym("x0", 6)
    alphas = ca.SX.sym("a", 4)
    flight = ca.SX.sym("T")
    traj = build_stride(
        tuple(xs[i] for i in range(6)),
        StanceScalings(alphas[0], alphas[1], alphas[2], alphas[3]),
        flight,
    )
    assert traj.symbolic
    s = np.linspace(0.0, 1.0, 9)
    outs = []
    for k in range(6):
        outs += list(traj.sample_state(k, s))
        outs += list(traj.sample_foot(k, s, "front")) + list(traj.sample_foot(k, s, "hind"))
        outs += [v for c in traj.sample_body_corners(k, s) for v in c]
    fun = ca.Function("stride", [xs, alphas, flight], [ca.vertcat(*outs)])
    state = nominal_touchdown_state(2.4)
    values = [-150.0, 800.0, -120.0, 950.0]
    num = build_stride(state, StanceScalings(*values), 0.25)
    want = []
    for k in range(6):
        want += list(num.sample_state(k, s))
        want += list(num.sample_foot(k, s, "front")) + list(num.sample_foot(k, s, "hind"))
        want += [v for c in num.sample_body_corners(k, s) for v in c]
    got = np.array(fun(state.as_array(), values, 0.25)).reshape(-1)
    np.testing.assert_allclose(got, np.concatenate(want), rtol=1e-12, atol=1e-12)


def test_time_queries_refuse_symbolic_and_bad_times():
    traj = build_stride(nominal_touchdown_state(2.4), StanceScalings(0, 700, 0, 700), 0.1)
    with pytest.raises(ValueError, match="finite"):
        traj.state([0.1, math.nan])
    sym = build_stride(nominal_touchdown_state(2.4), StanceScalings(0, 700, 0, 700), ca.SX.sym("T"))
    with pytest.raises(TypeError):
        sym.state([0.1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"flight_time_s": math.nan}, "flight_time_s"),
        ({"flight_time_s": -0.1}, "flight_time_s"),
        ({"scalings": StanceScalings(math.inf, 1, 1, 1)}, "alpha_x_front"),
        ({"state": (0, 0.4, 0, 2.4, 0)}, "6 entries"),
        ({"state": (0, 0.4, math.nan, 2.4, 0, 0)}, "state"),
    ],
)
def test_build_stride_rejects_bad_input(kwargs, match):
    args = {
        "state": nominal_touchdown_state(2.4),
        "scalings": StanceScalings(0, 700, 0, 700),
        "flight_time_s": 0.1,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        build_stride(args["state"], args["scalings"], args["flight_time_s"])


def test_body_state_and_obstacle_validation():
    with pytest.raises(ValueError, match="pitch_rad"):
        BodyState(0, 0.4, math.nan, 2.4, 0, 0)
    with pytest.raises(ValueError, match="height_m"):
        Obstacle(1.0, -0.3)
    with pytest.raises(ValueError, match="depth_m"):
        Obstacle(1.0, 0.3, 0.0)
    with pytest.raises(ValueError, match="speed_mps"):
        periodic_bound(0.0)
    assert BodyState.from_array(BodyState(1, 2, 3, 4, 5, 6).as_array()) == BodyState(
        1, 2, 3, 4, 5, 6
    )
