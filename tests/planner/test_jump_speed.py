"""The faster jump planner gives the old one's answers (issue 17).

- The vectorised trajectory queries (``StrideTrajectory.feet``, ``shoulders``,
  ``state_and_feet``) and the Bernstein basis against the per-piece sample path they
  replace and against the textbook formula, to 1e-12.
- The verification (``box_clearance``) against the same function evaluated with the old,
  per-piece foot positions.
- The post-solve violation read from the solver's own g against a fresh evaluation.
- On a fixed grid of goal-box and past-box starts, the loop's planner
  (``build_jump_planner``: ``ROBOT_JUMP``) solves every case the old planner solved, and
  ``refine`` from the after-landing start of each solved case too; each solution is
  re-simulated and re-checked independently (:func:`check_loop_plan`).
  The old outcomes were recorded with ``bench/bench_jump.py``'s ``load_baseline()``
  (the planner at e5cd617) on the modelled clock, so they are reproducible.

No timed assertions: speed is ``bench/bench_jump.py``'s business.
"""

from __future__ import annotations

import math
from dataclasses import replace
from math import comb

import numpy as np
import pytest
from test_jump import feet_positions, h_obs, resimulate, shoulder, sim_knee

from planner import bezier
from planner.clock import MODELLED
from planner.jump import box_clearance
from planner.model import (
    BodyState,
    Obstacle,
    StanceScalings,
    build_stride,
    nominal_touchdown_state,
)
from planner.params import GaitParams, RobotParams
from planner.pipeline import build_jump_planner
from planner.tuned import ROBOT_JUMP
from sim.autonomy import AutonomyParams

GAIT = ROBOT_JUMP.jump_gait(GaitParams())


def _old_feet(traj, t):
    """Foot positions the pre-vectorisation way: sample_foot piece by piece."""
    return traj._gather(t, lambda k, s: traj._both(traj.sample_foot, k, s), 4)


def _old_shoulders(traj, t):
    """Shoulder positions the pre-vectorisation way: sample_shoulder piece by piece."""
    return traj._gather(t, lambda k, s: traj._both(traj.sample_shoulder, k, s), 4)


def _random_strides(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        state = nominal_touchdown_state(float(rng.choice([2.4, 2.6])))
        scalings = StanceScalings(*rng.uniform([-300, 500, -300, 500], [300, 1000, 300, 1000]))
        yield build_stride(state, scalings, float(rng.uniform(0.1, 0.45)), RobotParams(), GAIT)


def test_bernstein_basis_is_the_textbook_formula():
    s = np.r_[np.linspace(-0.3, 1.3, 101), 0.0, 1.0]
    for n in range(12):
        want = np.array(
            [[comb(n, i) * si**i * (1.0 - si) ** (n - i) for i in range(n + 1)] for si in s]
        )
        np.testing.assert_allclose(bezier.bernstein_basis(n, s), want, rtol=0, atol=1e-12)


def test_vectorised_feet_and_shoulders_match_the_per_piece_path():
    for traj in _random_strides(20, 0):
        t4 = float(traj.duration_s)
        # The whole stride, the piece boundaries and times outside it (clipped).
        t = np.r_[np.linspace(0.0, t4, 997), traj.breakpoints, -0.1, t4 + 0.2]
        np.testing.assert_allclose(traj.feet(t), _old_feet(traj, t), rtol=0, atol=1e-12)
        np.testing.assert_allclose(traj.shoulders(t), _old_shoulders(traj, t), rtol=0, atol=1e-12)
        state, feet = traj.state_and_feet(t)
        np.testing.assert_array_equal(state, traj.state(t))
        np.testing.assert_array_equal(feet, traj.feet(t))


def test_box_clearance_is_the_old_per_piece_verification():
    rng = np.random.default_rng(1)
    compared = 0
    for traj in _random_strides(25, 2):
        for _ in range(3):
            obstacle = Obstacle(
                rng.uniform(0.3, 1.4), rng.uniform(0.05, 0.6), rng.uniform(0.02, 0.4)
            )
            near = float(rng.uniform(-0.05, 0.05)) + obstacle.distance_m
            new = box_clearance(traj, near, obstacle)
            # The same function with the per-piece feet the verification used before.
            traj.state_and_feet = lambda t, tr=traj: (tr.state(t), _old_feet(tr, t))
            old = box_clearance(traj, near, obstacle)
            del traj.state_and_feet
            assert new.keys() == old.keys()
            for part, value in new.items():
                if math.isinf(old[part]):
                    assert value == old[part], part
                else:
                    assert abs(value - old[part]) <= 1e-12, part
                    compared += 1
    assert compared > 100  # most strides pass over most boxes


def check_loop_plan(state: BodyState, obstacle: Obstacle, sol) -> None:
    """``test_jump.check_independently`` at the loop planner's acceptance tolerance.

    The same independent re-simulation (solve_ivp, forces and swing curves from their
    definitions) and the same checks on a 10× finer grid; the boundary equalities and
    bounds are held to the planner's acceptance, 10 × ``tolerance`` = 1e-5 (the
    nominal-landing objective's capped or early-stopped SQP points sit up to there;
    the feasibility objective of test_jump.py converges to ~1e-9, which its 1e-6 assumes).
    """
    tol = 10 * ROBOT_JUMP.tolerance + 1e-7
    per_phase = 10 * ROBOT_JUMP.samples_per_phase
    t, y, bounds = resimulate(state, sol, per_phase)
    t1, t2, t3, t4 = bounds[1:]
    np.testing.assert_allclose(sol.trajectory.state(t), y, atol=1e-8)
    near = state.x_m + obstacle.distance_m
    far = near + obstacle.depth_m
    feet = feet_positions(t, y, bounds, sol)
    # Between the NLP's samples the smooth profile (34) may be cut a little: by up to 6.9 mm
    # where the hind foot comes down in its tail past the far face (40.5 cm at 0.86 m, the
    # old planner's solution too; the hind foot is 5.4 cm above the true box). The true box
    # is checked below without a tolerance.
    sampled_tol = 1e-2
    assert np.max(np.abs(y[:, 2])) <= ROBOT_JUMP.max_pitch_rad + 1e-3
    fx, fz = feet["front"]
    hx, hz = feet["hind"]
    air, air_h = (t >= t1) & (t < t4 - 1e-9), t >= t3
    assert np.all(fz[air] - h_obs(fx[air], obstacle, near) >= -sampled_tol)
    assert np.all(hz[air_h] - h_obs(hx[air_h], obstacle, near) >= -sampled_tol)
    # The true, sharp-edged box: feet, torso edge (every 5 mm) and legs (every ~5 mm).
    for x, z, mask in ((fx, fz, t >= 0), (hx, hz, air_h)):
        over = mask & (x >= near) & (x <= far)
        assert np.all(z[over] >= obstacle.height_m), "a foot hits the box"
    robot = RobotParams()
    half_l, half_h = robot.body_length_m / 2, robot.body_height_m / 2
    lam = np.linspace(-half_l, half_l, int(robot.body_length_m / 0.005) + 1)
    th = y[:, 2:3]
    ex = y[:, 0:1] + half_h * np.sin(th) + lam * np.cos(th)
    ez = y[:, 1:2] - half_h * np.cos(th) + lam * np.sin(th)
    assert np.all(ez[(ex >= near) & (ex <= far)] >= obstacle.height_m), "the torso hits the box"
    pad = ROBOT_JUMP.leg_pad_m
    for leg, sign, (lx, lz), fly in (
        ("front", +1, (fx, fz), t >= t1),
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
    d2 = far + ROBOT_JUMP.window_m / 2
    assert fx[-1] >= d2 - tol and hx[-1] >= d2 - tol
    lo, hi = ROBOT_JUMP.shoulder_height_bounds_m
    for tk, sign, (a, b) in (
        (t1, +1, (lo, hi)),
        (t2, -1, ROBOT_JUMP.hind_touchdown_shoulder_bounds_m),
        (t3, -1, (lo, hi)),
    ):
        z_sh = shoulder(y[np.argmin(np.abs(t - tk))], sign)[1]
        assert a - tol <= z_sh <= b + tol
    lo, hi = ROBOT_JUMP.landing_pitch_bounds_rad
    assert lo - tol <= y[-1, 2] <= hi + tol
    assert abs(shoulder(y[-1], +1)[1] + sol.gait.swing_front.z_m[-1]) <= tol
    forces = sol.trajectory.forces(t)
    f_max = robot.max_leg_force_n
    assert np.all(forces[:, [1, 3]] >= -1e-9) and np.all(forces[:, [1, 3]] <= f_max + 1e-6)
    mu = ROBOT_JUMP.friction_coefficient
    assert np.all(np.abs(forces[:, 0]) <= mu * forces[:, 1] + 1e-6)
    assert np.all(np.abs(forces[:, 2]) <= mu * forces[:, 3] + 1e-6)
    assert sol.clearance_m > 0.0


@pytest.fixture(scope="module")
def loop_planner():
    return build_jump_planner()


def _biased_start(speed: float) -> BodyState:
    s = nominal_touchdown_state(speed)
    dz, dth, dvz, dw = AutonomyParams().touchdown_bias
    return replace(
        s,
        z_m=s.z_m + dz,
        pitch_rad=s.pitch_rad + dth,
        vz_mps=s.vz_mps + dvz,
        pitch_rate_radps=s.pitch_rate_radps + dw,
    )


# (speed m/s, distance m, height m) → (old solve succeeded, old after-landing refine
# succeeded or None when not tried), recorded with the planner at e5cd617.
OLD_OUTCOMES = {
    (2.40, 0.76, 0.27): (True, True),
    (2.40, 0.76, 0.34): (True, True),
    (2.40, 0.76, 0.405): (True, True),
    (2.40, 0.86, 0.27): (True, True),
    (2.40, 0.86, 0.34): (True, False),
    (2.40, 0.86, 0.405): (True, False),
    (2.40, 1.00, 0.27): (True, False),
    (2.40, 1.00, 0.34): (False, None),
    (2.40, 1.00, 0.405): (False, None),
    (2.60, 0.76, 0.27): (True, True),
    (2.60, 0.76, 0.34): (True, True),
    (2.60, 0.76, 0.405): (True, True),
    (2.60, 0.84, 0.43): (True, True),  # lost by the MX planner without the polishing start
    (2.60, 0.86, 0.27): (True, True),
    (2.60, 0.86, 0.34): (True, True),
    (2.60, 0.86, 0.405): (True, True),
    (2.60, 1.00, 0.27): (True, True),
    (2.60, 1.00, 0.34): (True, False),
    (2.60, 1.00, 0.405): (True, False),  # lost without the polishing start, as the one above
}


@pytest.mark.parametrize("speed", [2.40, 2.60])
def test_the_loop_planner_solves_what_the_old_one_did(loop_planner, speed):
    planner = loop_planner
    start = _biased_start(speed)
    for (v, d, h), (old_solve, old_refine) in OLD_OUTCOMES.items():
        if v != speed:
            continue
        obstacle = Obstacle(d, h)
        planner.reset()
        sol = planner.solve(start, obstacle)
        if old_solve:
            assert sol.success, (d, h, sol.reason)
        if not sol.success:
            continue
        check_loop_plan(start, obstacle, sol)
        assert sol.max_violation <= 10 * ROBOT_JUMP.tolerance
        # The after-landing re-plan, as bench/bench_jump.py makes it.
        moved = replace(start, pitch_rad=start.pitch_rad - 0.10, vx_mps=start.vx_mps - 0.10)
        farther = replace(obstacle, distance_m=d + 0.09)
        ref = planner.refine(
            moved,
            farther,
            landing_target=(start.pitch_rad, start.pitch_rate_radps),
            max_iterations=12,
            time_budget_s=5.0,
        )
        if old_refine:
            assert ref.success, (d, h, ref.reason)
        if ref.success:
            check_loop_plan(moved, farther, ref)


def test_violation_from_the_solver_result_is_a_fresh_evaluation(loop_planner):
    """The post-solve check reads the plain g back from the elastic rows the solver returned."""
    planner = loop_planner
    from planner.jump import pack_parameters
    from planner.model import ForceShapes

    start = _biased_start(2.5)
    lbx, ubx, lbg, ubg = planner._bounds
    for d, h, guess in ((0.8, 0.3, 0), (0.95, 0.38, 3), (0.7, 0.45, 6)):
        p = pack_parameters(start, Obstacle(d, h), ForceShapes.from_gait(planner.gait))
        x0 = np.array(planner.COLD_GUESSES[guess])
        x0 = np.r_[x0, min(planner._violation(x0, p), 9.0) + 1e-3]
        res = planner._quick[12](p=p, x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        fresh = planner._violation(np.asarray(res["x"]).ravel(), p)
        assert planner._violation_of_result(res) == pytest.approx(fresh, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize(("speed", "distance", "height"), [(2.40, 0.76, 0.27), (2.60, 0.86, 0.34)])
def test_refine_after_a_landing_is_feasible_at_its_first_start(
    loop_planner, speed, distance, height
):
    """After a landing the first start (the warm-start table's projection) is feasible.

    The warm start went first before and failed on these cases (2 starts, 19 and 23
    iterations); then the first cold guess went first (38 of 40 single starts feasible
    against 18); now the projection of the warm-start table's guess goes first
    (bench_jump.py's after-landing refines: median 3 iterations).
    """
    planner = loop_planner
    start, obstacle = _biased_start(speed), Obstacle(distance, height)
    planner.reset()
    assert planner.solve(start, obstacle).success
    moved = replace(start, pitch_rad=start.pitch_rad - 0.10, vx_mps=start.vx_mps - 0.10)
    farther = replace(obstacle, distance_m=distance + 0.09)
    ref = planner.refine(
        moved,
        farther,
        landing_target=(start.pitch_rad, start.pitch_rate_radps),
        max_iterations=12,
        time_budget_s=5.0,
    )
    assert ref.success, ref.reason
    assert ref.starts == 1 and ref.iterations <= 12
    check_loop_plan(moved, farther, ref)


def test_a_start_the_model_overflows_on_fails_without_a_warning(loop_planner, capfd):
    # From 1.0 m a 40 cm board is out of reach at 2.4 m/s; a start's flight overflows the
    # model (Inf in a gradient). It must end as a plan with a reason, and CasADi's warnings
    # ("nlp_grad failed: Inf detected", "Failed to calculate multipliers") must not print.
    loop_planner.reset()
    sol = loop_planner.solve(_biased_start(2.4), Obstacle(1.0, 0.40), clock=MODELLED)
    assert not sol.success and "closest plan" in sol.reason
    err = capfd.readouterr().err
    assert "WARNING" not in err, err[:300]


def test_mx_and_sx_formulations_are_the_same_functions():
    """The MX NLP (what the planner solves) and the SX one agree, values and Jacobians."""
    import casadi as ca

    from planner.jump import build_jump_nlp, pack_parameters
    from planner.model import ForceShapes

    funcs = {}
    for symbols in ("MX", "SX"):
        nlp = build_jump_nlp(params=ROBOT_JUMP, symbols=symbols)
        g, x = nlp.g, nlp.x
        funcs[symbols] = ca.Function("f", [x, nlp.p], [nlp.f, g, ca.jacobian(g, x)])
        assert nlp.lbg.size == int(g.shape[0])
    rng = np.random.default_rng(5)
    for _ in range(5):
        w = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(0.6, 1.0, 2), rng.uniform(0.2, 0.4)]
        start = _biased_start(float(rng.uniform(2.3, 2.7)))
        obstacle = Obstacle(float(rng.uniform(0.6, 1.1)), float(rng.uniform(0.2, 0.45)))
        p = pack_parameters(start, obstacle, ForceShapes.from_gait(GaitParams()))
        mx, sx = funcs["MX"](w, p), funcs["SX"](w, p)
        for a, b in zip(mx, sx, strict=True):
            a, b = np.asarray(a), np.asarray(b)
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * max(1.0, np.max(np.abs(b))))
    with pytest.raises(ValueError, match="symbols"):
        build_jump_nlp(params=ROBOT_JUMP, symbols="XX")
