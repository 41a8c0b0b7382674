"""Jump NLP: grid of obstacles re-simulated independently, Fig. 7, failures, bad input.

The independent check integrates the model ODE (eqs. 11-13) with
scipy.integrate.solve_ivp from the same start, with forces and swing-foot
curves evaluated here from their definitions (not with planner.bezier), and
checks every Table II constraint on a grid 10× finer than the NLP's, with the
feet and the torso above the true, sharp-edged box.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from planner.clock import MODELLED
from planner.jump import (
    JumpPlanner,
    SampleGrid,
    build_jump_nlp,
    predict_touchdown_state,
    segment_in_slab,
)
from planner.jump.verify import box_clearance
from planner.kinematics import knee_offset
from planner.model import (
    BodyState,
    ForceShapes,
    Obstacle,
    nominal_touchdown_state,
)
from planner.params import GaitParams, JumpParams, RobotParams

ROBOT, GAIT, PARAMS = RobotParams(), GaitParams(), JumpParams()
F_MAX = ROBOT.max_leg_force_n
SPEED = 2.4
# Grid of the issue at its four heights, over the distances where the jump is feasible for all
# of them at 2.4 m/s: measured on a 2.5 cm grid, 0.625-0.975 m at 27.5 cm, 0.725-0.875 m at
# 40 cm. Table II's feet-only set (check_body=False, check_legs=False) reaches no farther on a
# 5 cm grid (27.5 cm: 0.65-1.0 m, 40 cm: 0.75-0.85 m): with F_max = 1000 N per pair and the
# gait's fixed 0.1 s stances this robot cannot throw itself over a 40 cm box from 0.6 or 1.1 m,
# which the 0.6-1.1 m asks. Ordered so each cell warm-starts from a solved neighbour.
GRID = [(h, d) for h in (0.275, 0.30, 0.34, 0.40) for d in (0.8, 0.75, 0.85)]


def bernstein(points, s):
    n = len(points) - 1
    s = np.asarray(s, dtype=float)
    return sum(math.comb(n, i) * s**i * (1 - s) ** (n - i) * points[i] for i in range(n + 1))


def stance_force(alpha, t, t0, duration):
    """Paper's force: α [0 .8 1 1] then α [1 1 .8 0] over the two halves of a stance."""
    s = (t - t0) / duration
    if s < 0.5:
        return alpha * bernstein(GAIT.shape_rise, 2 * s)
    return alpha * bernstein(GAIT.shape_fall, 2 * s - 1)


def shoulder(q, sign):
    return q[0] + sign * 0.3 * np.cos(q[2]), q[1] + sign * 0.3 * np.sin(q[2])


def resimulate(state: BodyState, sol, per_phase: int):
    """Integrate the ODE phase by phase; return times, states and the phase boundaries."""
    ts, ta = GAIT.stance_duration_s, GAIT.aerial_duration_s
    bounds = [0.0, ts, ts + ta, 2 * ts + ta, 2 * ts + ta + sol.flight_time_s]
    m, g, alpha = ROBOT.mass_kg, ROBOT.gravity_mps2, ROBOT.inertia_ratio
    legs = [
        (sol.alpha_x_front, sol.alpha_z_front, +1),
        None,
        (sol.alpha_x_hind, sol.alpha_z_hind, -1),
    ]
    q = state.as_array()
    times, states = [], []
    for k in range(4):
        t0, t1 = bounds[k], bounds[k + 1]
        leg = legs[k] if k < 3 else None
        if leg is not None:
            ax, az, sign = leg
            foot_x = shoulder(q, sign)[0] + 0.5 * ts * q[3]  # neutral point, x̃ = 0

            def rhs(t, y, ax=ax, az=az, foot_x=foot_x, t0=t0):
                ux = stance_force(ax, t, t0, ts) / m
                uz = stance_force(az, t, t0, ts) / m
                return [y[3], y[4], y[5], ux, uz - g, alpha * (-(y[0] - foot_x) * uz + y[1] * ux)]

            t_eval = np.linspace(t0, t1, per_phase + 1)
            # Two halves so the integrator never steps across the kink at mid-stance.
            mid = t0 + 0.5 * ts
            parts = []
            y0 = q
            for a, b in ((t0, mid), (mid, t1)):
                te = t_eval[(t_eval >= a) & (t_eval <= b)]
                r = solve_ivp(
                    rhs,
                    (a, b),
                    y0,
                    t_eval=np.unique(np.r_[a, te, b]),
                    rtol=1e-11,
                    atol=1e-12,
                    method="DOP853",
                )
                parts.append((r.t, r.y.T))
                y0 = r.y[:, -1]
            tt = np.concatenate([parts[0][0], parts[1][0]])
            yy = np.concatenate([parts[0][1], parts[1][1]])
        else:
            tt = np.linspace(t0, t1, per_phase + 1)
            dt = tt - t0
            yy = np.column_stack(
                [
                    q[0] + q[3] * dt,
                    q[1] + q[4] * dt - 0.5 * g * dt**2,
                    q[2] + q[5] * dt,
                    q[3] + 0 * dt,
                    q[4] - g * dt,
                    q[5] + 0 * dt,
                ]
            )
        times.append(tt)
        states.append(yy)
        q = yy[-1]
    return np.concatenate(times), np.concatenate(states), bounds


def feet_positions(t, y, bounds, sol):
    """Feet from the swing curves' definition (foot relative to shoulder, Fig. 6)."""
    front_curve, hind_curve = sol.gait.swing_front, sol.gait.swing_hind
    t1, t2, t3, t4 = bounds[1:]
    q_t1 = y[np.argmin(np.abs(t - t1))]
    q_t3 = y[np.argmin(np.abs(t - t3))]
    q0 = sol.state.as_array()
    front_foot_ground = shoulder(q0, +1)[0] + 0.5 * GAIT.stance_duration_s * q0[3]
    xs1, zs1 = shoulder(q_t1, +1)
    f_dx0, f_dz0 = front_foot_ground - xs1, -zs1
    # Hind stance foot: placed at t2 from the hind shoulder.
    q_t2 = y[np.argmin(np.abs(t - t2))]
    hind_foot_ground = shoulder(q_t2, -1)[0] + 0.5 * GAIT.stance_duration_s * q_t2[3]
    xs3, zs3 = shoulder(q_t3, -1)
    h_dx0, h_dz0 = hind_foot_ground - xs3, -zs3
    out = {}
    land = 0.5 * GAIT.stance_duration_s * y[-1, 3]  # last x: beyond the neutral point
    xs_f, zs_f = shoulder(y.T, +1)
    tau = np.clip((t - t1) / (0.9 * (t4 - t1)), 0, 1)
    out["front"] = (
        xs_f + bernstein((f_dx0, *front_curve.x_m[:-1], land + front_curve.x_m[-1]), tau),
        zs_f + bernstein((f_dz0, *front_curve.z_m), tau),
    )
    xs_h, zs_h = shoulder(y.T, -1)
    t_land_h = t4 + GAIT.stance_duration_s + GAIT.aerial_duration_s
    tau_h = np.clip((t - t3) / (0.9 * (t_land_h - t3)), 0, 1)
    out["hind"] = (
        xs_h + bernstein((h_dx0, *hind_curve.x_m[:-1], land + hind_curve.x_m[-1]), tau_h),
        zs_h + bernstein((h_dz0, *hind_curve.z_m), tau_h),
    )
    out["front_ground"] = front_foot_ground
    return out


def sim_knee(dx, dz, pitch, leg):
    """Knee minus hip, world axes, from the simulator's IK and link directions."""
    from planner.kinematics import leg_ik
    from sim.model import ModelParams, knee_sign

    c, s = math.cos(pitch), math.sin(pitch)
    q1, _ = leg_ik((c * dx + s * dz, -s * dx + c * dz), ROBOT, knee_sign(leg, ModelParams()))
    bx, bz = ROBOT.thigh_length_m * math.sin(q1), -ROBOT.thigh_length_m * math.cos(q1)
    return c * bx - s * bz, s * bx + c * bz


def h_obs(x, obstacle, near):
    h = obstacle.height_m + PARAMS.safety_margin_m
    d1 = near - PARAMS.window_m / 2
    d2 = near + obstacle.depth_m + PARAMS.window_m / 2
    sig = PARAMS.sigmoid_sharpness_per_m
    return h / (1 + np.exp(-sig * (x - d1))) / (1 + np.exp(sig * (x - d2)))


def check_independently(state: BodyState, obstacle: Obstacle, sol) -> None:
    """Every Table II constraint (and the body) on a 10× finer grid, from solve_ivp."""
    per_phase = 10 * PARAMS.samples_per_phase
    t, y, bounds = resimulate(state, sol, per_phase)
    t1, t2, t3, t4 = bounds[1:]
    # The analytic trajectory agrees with the integration.
    np.testing.assert_allclose(sol.trajectory.state(t), y, atol=1e-8)

    near = state.x_m + obstacle.distance_m
    far = near + obstacle.depth_m
    d2 = far + PARAMS.window_m / 2
    feet = feet_positions(t, y, bounds, sol)
    sampled_tol = 5e-3  # between the NLP's samples the smooth constraints may dip a little

    # (22) pitch.
    assert np.max(np.abs(y[:, 2])) <= PARAMS.max_pitch_rad + 1e-3
    # (23) front foot in the air (t1 ≤ t < t4), (24) hind foot (t3 ≤ t ≤ t4).
    fx, fz = feet["front"]
    air = (t >= t1) & (t < t4 - 1e-9)
    assert np.all(fz[air] - h_obs(fx[air], obstacle, near) >= -sampled_tol)
    hx, hz = feet["hind"]
    air_h = t >= t3
    assert np.all(hz[air_h] - h_obs(hx[air_h], obstacle, near) >= -sampled_tol)
    # The true, sharp-edged box: feet over [near, far] are above h0 (front foot: also in stance).
    for x, z, mask in ((fx, fz, t >= 0), (hx, hz, air_h)):
        over = mask & (x >= near) & (x <= far)
        assert np.all(z[over] >= obstacle.height_m), "a foot hits the box"
    assert not (near <= feet["front_ground"] <= far)
    # Torso: its lower edge, sampled every 5 mm, above the box while over it.
    half_l, half_h = ROBOT.body_length_m / 2, ROBOT.body_height_m / 2
    lam = np.linspace(-half_l, half_l, int(ROBOT.body_length_m / 0.005) + 1)
    th = y[:, 2:3]
    ex = y[:, 0:1] + half_h * np.sin(th) + lam * np.cos(th)
    ez = y[:, 1:2] - half_h * np.cos(th) + lam * np.sin(th)
    over = (ex >= near) & (ex <= far)
    assert np.all(ez[over] >= obstacle.height_m), "the torso hits the box"
    # Legs: knee from the IK (planner.kinematics.leg_ik, body frame), thigh and shank sampled
    # every ~5 mm, above the true box widened by the link radius while the leg flies.
    pad = PARAMS.leg_pad_m
    for leg, sign, (lx, lz), fly in (
        ("front", +1, feet["front"], t >= t1),
        ("hind", -1, (hx, hz), air_h),
    ):
        sx, sz = shoulder(y.T, sign)
        knee = np.array(
            [sim_knee(lx[i] - sx[i], lz[i] - sz[i], y[i, 2], leg) for i in range(len(t))]
        )
        kx, kz = sx + knee[:, 0], sz + knee[:, 1]
        u = np.linspace(0.0, 1.0, 51)[:, None]
        px = np.concatenate([sx + u * (kx - sx), kx + u * (lx - kx)])[:, fly]
        pz = np.concatenate([sz + u * (kz - sz), kz + u * (lz - kz)])[:, fly]
        over = (px >= near - pad) & (px <= far + pad)
        assert np.all(pz[over] >= obstacle.height_m), f"the {leg} leg hits the box"
        if leg == "hind":  # hip, knee and foot past the box at t4
            assert min(sx[-1], kx[-1], lx[-1]) >= far + pad - 1e-6
    # (25), (26): both feet past d2 at t4.
    assert fx[-1] >= d2 - 1e-6
    assert hx[-1] >= d2 - 1e-6
    # (27)-(29): shoulder heights at t1, t2, t3.
    lo, hi = PARAMS.shoulder_height_bounds_m
    for tk, sign, (a, b) in (
        (t1, +1, (lo, hi)),
        (t2, -1, PARAMS.hind_touchdown_shoulder_bounds_m),
        (t3, -1, (lo, hi)),
    ):
        z_sh = shoulder(y[np.argmin(np.abs(t - tk))], sign)[1]
        assert a - 1e-6 <= z_sh <= b + 1e-6
    # (30) landing pitch, (31) front foot on the ground at t4.
    lo, hi = PARAMS.landing_pitch_bounds_rad
    assert lo - 1e-6 <= y[-1, 2] <= hi + 1e-6
    assert abs(shoulder(y[-1], +1)[1] + sol.gait.swing_front.z_m[-1]) <= 1e-6
    assert abs(fz[-1]) <= 1e-6
    # (32), (33): forces on the fine grid within F_max and the friction cone.
    forces = sol.trajectory.forces(t)
    assert np.all(forces[:, [1, 3]] >= -1e-9) and np.all(forces[:, [1, 3]] <= F_MAX + 1e-6)
    mu = PARAMS.friction_coefficient
    assert np.all(np.abs(forces[:, 0]) <= mu * forces[:, 1] + 1e-6)
    assert np.all(np.abs(forces[:, 2]) <= mu * forces[:, 3] + 1e-6)
    # The reported clearance is the true one (positive).
    assert sol.clearance_m > 0.0


@pytest.fixture(scope="module")
def planner() -> JumpPlanner:
    return JumpPlanner(ROBOT, GAIT, PARAMS)


@pytest.fixture(scope="module")
def start() -> BodyState:
    return nominal_touchdown_state(SPEED)


@pytest.mark.parametrize(("height", "distance"), GRID)
def test_grid_succeeds_and_resimulates(planner, start, height, distance):
    obstacle = Obstacle(distance, height)
    sol = planner.solve(start, obstacle)
    assert sol.success, sol.reason
    assert sol.status and sol.iterations >= 0 and sol.solve_time_s > 0
    check_independently(start, obstacle, sol)


def test_fig7_character(start):
    """33 cm at 0.8 m (1 m in the paper's Fig. 7): both pairs push near F_max.

    With the legs block the hind pair no longer pushes harder nor brakes as in Fig. 7 (the
    feet-only NLP did at 1 m); both vertical scalings sit at the force limit.
    """
    planner = JumpPlanner(ROBOT, GAIT, PARAMS)
    obstacle = Obstacle(0.8, 0.33)
    sol = planner.solve(start, obstacle, warm_start=False)
    assert sol.success, sol.reason
    assert min(sol.alpha_z_front, sol.alpha_z_hind) > 0.9 * F_MAX
    assert sol.flight_time_s > 2 * GAIT.aerial_duration_s  # T_air2 is elongated (Sec. V-A)
    # Our model pitches the nose up with a forward front push (θ̈ = α z u_x): the front
    # horizontal scaling comes out positive, unlike Fig. 7 (see the report).
    forces = sol.trajectory.forces(np.linspace(0, sol.trajectory.duration_s, 2000))
    assert np.max(forces[:, [1, 3]]) <= F_MAX + 1e-6
    check_independently(start, obstacle, sol)


def _landing_deviation(sol) -> float:
    end = sol.trajectory.final_state()
    return float(
        ((end[2] - sol.state.pitch_rad) / 0.1) ** 2 + (end[5] - sol.state.pitch_rate_radps) ** 2
    )


@pytest.mark.parametrize("objective", ["min_peak_force", "max_clearance", "nominal_landing"])
def test_objectives_improve_on_the_feasibility_solution(planner, start, objective):
    """Each objective's optimum is feasible (re-simulated) and no worse than the zero objective's.

    The reference is the paper's feasibility solution of the same problem: a feasible
    point, so an optimiser that returns a worse value has failed.
    """
    from dataclasses import replace

    obstacle = Obstacle(0.80, 0.33)
    planner.reset()
    plain = planner.solve(start, obstacle, warm_start=False)
    assert plain.success, plain.reason
    # An optimum sits on its active constraints, where the smooth ones dip between samples:
    # 100 samples per phase (the paper's upper end) keep the dip within the check's 5 mm.
    # Optimality, not speed, is checked here: a budget that CI's load cannot run out.
    fine = replace(PARAMS, objective=objective, samples_per_phase=100, max_solve_time_s=5.0)
    best = JumpPlanner(ROBOT, GAIT, fine)
    sol = best.solve(start, obstacle, warm_start=False)
    assert sol.success, sol.reason
    check_independently(start, obstacle, sol)
    if objective == "min_peak_force":
        peak = max(sol.alpha_z_front, sol.alpha_z_hind)
        assert peak <= max(plain.alpha_z_front, plain.alpha_z_hind) + 1e-3
    elif objective == "max_clearance":
        assert sol.clearance_m >= plain.clearance_m - 1e-4
    else:
        assert _landing_deviation(sol) <= _landing_deviation(plain) + 1e-6
        # It lands near the start's pitch (the bound's touchdown), within 0.05 rad.
        assert abs(sol.trajectory.final_state()[2] - start.pitch_rad) < 0.05


def test_friction_cone_binds_when_the_peak_force_is_minimised(start):
    """(33) active: the lowest peak push over a 10 cm board at 0.6 m needs |α_x| = μ α_z.

    Lowering α_z leaves the horizontal impulse the jump needs to the α_x's, so the optimum
    sits on the cone (the other cases stay below |α_x|/α_z ≈ 0.5); without (33) it would
    leave it (the box bounds only hold |α_x| ≤ μ F_max). The forces are checked from the
    test's own force definition on the re-simulation's fine grid.
    """
    obstacle = Obstacle(0.6, 0.10)
    fine = replace(PARAMS, objective="min_peak_force", samples_per_phase=100, max_solve_time_s=5.0)
    sol = JumpPlanner(ROBOT, GAIT, fine).solve(start, obstacle, warm_start=False)
    assert sol.success, sol.reason
    check_independently(start, obstacle, sol)
    mu = PARAMS.friction_coefficient
    ratios = [abs(sol.alpha_x_front) / sol.alpha_z_front, abs(sol.alpha_x_hind) / sol.alpha_z_hind]
    assert max(ratios) == pytest.approx(mu, abs=1e-4)  # on the cone, not inside it
    # The variables' box bound |α_x| ≤ μ F_max is slack: the cone is what binds.
    assert max(abs(sol.alpha_x_front), abs(sol.alpha_x_hind)) < 0.9 * mu * F_MAX
    ts, ta = GAIT.stance_duration_s, GAIT.aerial_duration_s
    for ax, az, t0 in (
        (sol.alpha_x_front, sol.alpha_z_front, 0.0),
        (sol.alpha_x_hind, sol.alpha_z_hind, ts + ta),
    ):
        for t in np.linspace(t0, t0 + ts, 1001):
            fx, fz = stance_force(ax, t, t0, ts), stance_force(az, t, t0, ts)
            assert abs(fx) <= mu * fz + 1e-6


@pytest.mark.parametrize(("height", "distance"), [(1.0, 1.0), (0.3, 0.1)])
def test_impossible_obstacle_is_a_status(start, height, distance):
    planner = JumpPlanner(ROBOT, GAIT, PARAMS)
    sol = planner.solve(start, Obstacle(distance, height))
    assert not sol.success
    assert sol.reason
    # The budget is kept on the (modelled) compute clock: no start begins after it, so
    # the call ends within one start at the iteration cap past it.
    assert sol.timing == "modelled"
    cap = PARAMS.max_iterations
    worst_start = MODELLED.cost_s("jump_start") + MODELLED.cost_s("ipopt_iteration", cap)
    assert sol.compute_time_s <= PARAMS.max_solve_time_s + worst_start


def test_bad_input_raises(planner, start):
    with pytest.raises(ValueError, match="z_m"):
        BodyState(0.0, math.nan, 0.0, 2.4, 0.0, 0.0)
    with pytest.raises(ValueError, match="height_m"):
        Obstacle(1.0, math.nan)
    with pytest.raises(ValueError, match="distance_m"):
        Obstacle(math.nan, 0.3)
    with pytest.raises(ValueError, match="max_pitch_rad"):
        JumpParams(max_pitch_rad=math.nan)
    with pytest.raises(ValueError, match="solver"):
        JumpParams(solver="snopt")
    with pytest.raises(ValueError, match="shapes"):
        bad = np.array([0.0, math.nan, 1.0, 1.0])
        planner.solve(
            start,
            Obstacle(1.0, 0.3),
            shapes=ForceShapes((bad, bad), (bad, bad), (bad, bad), (bad, bad)),
        )
    with pytest.raises(ValueError, match="initial_guess"):
        planner.solve(start, Obstacle(1.0, 0.3), initial_guess=(0, 0, math.nan, 0, 0.3))
    with pytest.raises(ValueError, match="state"):
        planner.solve("not a state", Obstacle(1.0, 0.3))


def test_every_table_ii_constraint_is_a_block():
    nlp = build_jump_nlp(ROBOT, GAIT, PARAMS)
    numbers = [b.number for b in nlp.blocks]
    assert numbers[: len(numbers)] and {str(n) for n in range(22, 34)} <= set(numbers)
    assert "body" in numbers
    # Table II's own set: the feet only (no body, no legs).
    paper = build_jump_nlp(ROBOT, GAIT, JumpParams(check_body=False, check_legs=False))
    assert [b.number for b in paper.blocks] == [
        str(n) for n in (22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33)
    ]
    grid = SampleGrid.uniform(PARAMS.samples_per_phase)
    assert sum(len(s) for s in grid.per_piece) >= 4 * PARAMS.samples_per_phase


def test_shape_change_needs_no_rebuild(planner, start):
    """A softer rise shape (a studio edit) is an NLP parameter: same planner, still checked."""
    rise = np.array([0.0, 0.6, 1.0, 1.0])
    fall = np.array(GAIT.shape_fall)
    shapes = ForceShapes((rise, fall), (rise, fall), (rise, fall), (rise, fall))
    sol = planner.solve(start, Obstacle(0.8, 0.30), shapes=shapes)
    assert sol.success, sol.reason
    # The returned trajectory uses the edited shape: its force at 1/6 of the stance differs.
    default = planner.solve(start, Obstacle(0.8, 0.30))
    t = np.array([0.1 / 6])
    f_edit = sol.trajectory.forces(t)[0, 1] / sol.alpha_z_front
    f_def = default.trajectory.forces(t)[0, 1] / default.alpha_z_front
    assert f_edit < f_def


def test_predict_touchdown_state():
    pred = predict_touchdown_state(2.0, 2.4, -0.2)
    period = GAIT.stride_period_s
    assert pred.distance_m == pytest.approx(2.0 - 2.4 * period - 0.5 * -0.2 * period, abs=1e-12)
    assert pred.state.vx_mps == pytest.approx(2.2)
    assert pred.state == nominal_touchdown_state(2.2)
    with pytest.raises(ValueError, match="speed_mps"):
        predict_touchdown_state(2.0, math.nan)


# --------------------------------------------------------------------------- legs


def test_knee_matches_the_simulator_kinematics():
    """planner.kinematics.knee_offset against MuJoCo's forward kinematics of the sim's MJCF.

    Random foot targets (world-aligned offsets from the hip, within reach) and body
    pitches: the IK (planner.kinematics.leg_ik, with the sim model's knee_sign for each leg)
    sets the joints, mj_kinematics places the bodies, and the knee (the shank body's
    origin) must be where the planner's closed form puts it.
    """
    mujoco = pytest.importorskip("mujoco")
    from planner.kinematics import leg_ik
    from sim import constants as C
    from sim.model import ModelParams, knee_sign, load_model

    mp = ModelParams()
    assert PARAMS.front_knee_backward == (knee_sign(C.FRONT, mp) > 0)
    assert PARAMS.hind_knee_backward == (knee_sign(C.HIND, mp) > 0)
    model = load_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        pitch = rng.uniform(-0.6, 0.6)
        feet = []
        qpos = [0.3, 0.6, pitch]
        for leg in (C.FRONT, C.HIND):
            r, ang = rng.uniform(0.1, 0.48), rng.uniform(-math.pi, math.pi)
            dx, dz = r * math.cos(ang), r * math.sin(ang)  # world-aligned foot − hip
            c, s = math.cos(pitch), math.sin(pitch)
            body = (c * dx + s * dz, -s * dx + c * dz)  # rotate by −θ into the body frame
            qpos += list(leg_ik(body, ROBOT, knee_sign(leg, mp)))
            feet.append((dx, dz))
        data.qpos[:7] = qpos
        mujoco.mj_kinematics(model, data)
        for leg, (dx, dz), backward in (
            (C.FRONT, feet[0], PARAMS.front_knee_backward),
            (C.HIND, feet[1], PARAMS.hind_knee_backward),
        ):
            hip = data.xpos[model.body(C.thigh_body(leg)).id][[0, 2]]
            knee = data.xpos[model.body(C.shank_body(leg)).id][[0, 2]]
            foot = data.site_xpos[model.site(C.foot_site(leg)).id][[0, 2]]
            np.testing.assert_allclose(foot - hip, (dx, dz), atol=1e-9)  # target was reachable
            kx, kz = knee_offset(dx, dz, ROBOT, backward)
            worst = max(worst, float(np.hypot(*(knee - hip - (kx, kz)))))
            # The other branch is a different knee (the sign matters).
            ox, oz = knee_offset(dx, dz, ROBOT, not backward)
            assert np.hypot(*(knee - hip - (ox, oz))) > 1e-3 or abs(r - 0.5) < 1e-3
    assert worst < 1e-9


def test_segment_in_slab_is_the_lowest_part_over_the_slab():
    """The two slab ends of a segment bound it from below over the slab (brute force)."""
    rng = np.random.default_rng(4)
    lo, hi = 1.0, 1.09
    for _ in range(500):
        a, b = rng.uniform(0.7, 1.4, 2), rng.uniform(0.7, 1.4, 2)
        ends = segment_in_slab(tuple(a), tuple(b), lo, hi)
        lam = np.linspace(0, 1, 4001)
        pts = a + lam[:, None] * (b - a)
        inside = (pts[:, 0] >= lo) & (pts[:, 0] <= hi)
        if not inside.any():
            continue
        lowest = pts[inside, 1].min()
        assert min(e[1] for e in ends if lo - 1e-9 <= e[0] <= hi + 1e-9) <= lowest + 1e-3


def test_legs_block_is_composed_and_reported(planner, start):
    nlp = build_jump_nlp(ROBOT, GAIT, PARAMS)
    assert "legs" in [b.number for b in nlp.blocks]
    sol = planner.solve(start, Obstacle(0.8, 0.30))
    assert sol.success, sol.reason
    for part in ("front_knee", "hind_knee", "front_leg", "hind_leg"):
        assert part in sol.clearance_by_part_m
    assert sol.clearance_m == min(sol.clearance_by_part_m.values())


def test_a_reset_planner_solves_like_a_new_one(planner, start):
    """No solver state survives ``reset``: a used planner gives a fresh planner's answer.

    With qpOASES inside the SQP (hot-started from the last QP solved) this 28 cm jump came
    out 1e-13 N apart here and several newtons apart with the nominal-landing objective, and
    in the autonomy sweep a planner that had solved one episode failed jumps a fresh one
    solved. The check is exact.
    """
    target = (replace(start, vx_mps=2.45), Obstacle(0.80, 0.28))
    for height, distance in ((0.354, 0.80), (0.40, 0.75), (0.30, 0.90), (0.38, 0.60)):
        planner.solve(replace(start, vx_mps=2.5), Obstacle(distance, height))
    planner.reset()
    used = planner.solve(*target)
    fresh = JumpPlanner(ROBOT, GAIT, PARAMS).solve(*target)
    assert used.success and fresh.success
    assert used.iterations == fresh.iterations
    a = [*dataclasses.astuple(used.scalings), used.flight_time_s]
    b = [*dataclasses.astuple(fresh.scalings), fresh.flight_time_s]
    assert a == b


def test_refine_from_a_near_start_is_feasible_like_a_full_solve(planner, start):
    """The capped in-flight re-plan of a start 2 cm and 0.01 rad off the last plan's.

    Checked as every plan is (independent re-simulation, Table II on a fine grid), and
    against the full solve of the same problem: both feasible.
    """
    planner.reset()
    base = planner.solve(start, Obstacle(0.80, 0.33))
    assert base.success, base.reason
    moved = replace(start, x_m=start.x_m + 0.02, pitch_rad=start.pitch_rad - 0.01)
    obstacle = Obstacle(0.78, 0.33)
    quick = planner.refine(moved, obstacle, max_iterations=12)
    assert quick.success, quick.reason
    assert quick.starts == 1 and quick.iterations <= 12
    check_independently(moved, obstacle, quick)
    planner.reset()
    assert planner.solve(moved, obstacle).success


def test_refine_far_from_the_last_plan_falls_back_to_cold_guesses(planner, start):
    """9 cm and 0.1 rad off the last plan (a start after a landing): still a feasible plan.

    Measured in the loop: from there the capped warm start often stops infeasible, and a
    capped cold guess succeeds.
    """
    planner.reset()
    assert planner.solve(start, Obstacle(0.79, 0.30)).success
    moved = replace(start, pitch_rad=start.pitch_rad - 0.1, vx_mps=2.3)
    obstacle = Obstacle(0.88, 0.30)
    quick = planner.refine(moved, obstacle, time_budget_s=5.0)
    assert quick.success, quick.reason
    check_independently(moved, obstacle, quick)
    with pytest.raises(ValueError, match="max_iterations"):
        planner.refine(start, obstacle, max_iterations=0)
    with pytest.raises(ValueError, match="time_budget_s"):
        planner.refine(start, obstacle, time_budget_s=-1.0)


def test_a_solve_begins_no_start_after_its_time_budget(planner, start):
    """An infeasible box: every start is tried, unless the budget ends first (the loop's
    second plan of a stride, for a deep box's bound, gets what is left of the stride)."""
    tall = Obstacle(0.80, 0.70)  # 70 cm: no start clears it
    planner.reset()
    full = planner.solve(start, tall)
    planner.reset()
    one = planner.solve(start, tall, time_budget_s=0.0)
    assert not full.success and not one.success
    assert one.starts == 1 < full.starts
    assert one.compute_time_s < full.compute_time_s
    with pytest.raises(ValueError, match="time_budget_s"):
        planner.solve(start, tall, time_budget_s=-1.0)


def test_landing_target_sets_where_nominal_landing_lands(start):
    """The nominal-landing optimum follows its target: closer to it than the default's."""
    landing = JumpPlanner(ROBOT, GAIT, replace(PARAMS, objective="nominal_landing"))
    obstacle = Obstacle(0.80, 0.30)
    default = landing.solve(start, obstacle, warm_start=False)
    same = landing.solve(
        start, obstacle, warm_start=False, landing_target=(start.pitch_rad, start.pitch_rate_radps)
    )
    assert default.success and same.success
    # None means the start's pitch and rate: the same problem, the same answer.
    assert dataclasses.astuple(default.scalings) == dataclasses.astuple(same.scalings)
    target = (start.pitch_rad - 0.08, start.pitch_rate_radps)
    moved = landing.solve(start, obstacle, warm_start=False, landing_target=target)
    assert moved.success, moved.reason
    check_independently(start, obstacle, moved)
    pitch_default = default.trajectory.final_state()[2]
    pitch_moved = moved.trajectory.final_state()[2]
    assert abs(pitch_moved - target[0]) < abs(pitch_default - target[0]) - 0.01
    with pytest.raises(ValueError, match="landing_target"):
        landing.solve(start, obstacle, landing_target=(math.nan, 0.0))


def _lowest_body_over_box(sol, near, far, n=4000):
    """Lowest point of the torso's lower edge over [near, far] on a fine grid (our geometry)."""
    t = np.linspace(0.0, float(sol.trajectory.duration_s), n)
    x, z, th = sol.trajectory.state(t)[:, :3].T
    lam = np.linspace(-0.5, 0.5, 201)[None, :] * ROBOT.body_length_m
    down = -0.5 * ROBOT.body_height_m
    px = x[:, None] + lam * np.cos(th)[:, None] - down * np.sin(th)[:, None]
    pz = z[:, None] + lam * np.sin(th)[:, None] + down * np.cos(th)[:, None]
    over = (px >= near) & (px <= far)
    return float(np.min(np.where(over, pz, np.inf)))


def test_a_deep_box_plan_clears_both_edges_and_the_top(planner, start):
    # 25 cm along the track: the torso's lower corners over both edges and the top, the hind
    # leg over the far edge; from 0.675 m, where the 20-30 cm deep boxes are feasible.
    obstacle = Obstacle(0.675, 0.30, 0.25)
    sol = planner.solve(start, obstacle, warm_start=False)
    assert sol.success, sol.reason
    check_independently(start, obstacle, sol)
    near = start.x_m + obstacle.distance_m
    low = _lowest_body_over_box(sol, near, near + obstacle.depth_m)
    assert low >= obstacle.height_m + PARAMS.safety_margin_m - 5e-3
    clear = box_clearance(sol.trajectory, near, obstacle)
    assert min(clear.values()) > 0.0, clear
    # The tucked hind leg flies on through the landing stance: at t4 its hip and foot are past
    # the far edge (a plan for the 5 cm board leaves them over the top, where the thigh hits).
    t4 = np.array([float(sol.trajectory.duration_s)])
    hip_x, foot_x = sol.trajectory.shoulders(t4)[0, 2], sol.trajectory.feet(t4)[0, 2]
    far = near + obstacle.depth_m + PARAMS.leg_pad_m
    assert min(hip_x, foot_x) >= far - 1e-6, (hip_x, foot_x, far)
