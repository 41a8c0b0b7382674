"""The bounding controller in MuJoCo: steady 2.4 m/s, speed steps, determinism, model fidelity."""

import math
from dataclasses import replace

import numpy as np
import pytest

from planner.model import (
    ForceShapes,
    Obstacle,
    StanceScalings,
    build_stride,
    shoulder_position,
)
from planner.params import GaitParams, RobotParams, SwingCurve
from planner.tuned import ROBOT_APPROACH
from sim.autonomy import AutonomyParams
from sim.bounding import BoundingParams, StrideOverride, gait_for_speed, nominal_stride
from sim.simulator import Simulator


@pytest.fixture(scope="module")
def twenty_seconds():
    """20 s from a standing start at a 2.4 m/s command, sampled every 5 ms."""
    sim = Simulator(seed=0)
    sim.reset(2.4, standing=True)
    log = []
    for k in range(20000):
        sim.step()
        if k % 5 == 4:
            q = sim.data.qpos
            log.append((sim.time_s, q[0], q[2]))
        if sim.fell:
            break
    return sim, np.array(log)


def test_steady_bound_at_2_4_mps_for_20_s_from_standing(twenty_seconds):
    sim, log = twenty_seconds
    assert not sim.fell
    assert log[-1, 0] == pytest.approx(20.0, abs=1e-6)
    assert [e for e in sim.contact_events if e.kind == "body_ground"] == []
    last = log[log[:, 0] >= 10.0]
    mean_speed = (last[-1, 1] - last[0, 1]) / (last[-1, 0] - last[0, 0])
    assert mean_speed == pytest.approx(2.4, abs=0.1)
    assert np.max(np.abs(np.degrees(log[:, 2]))) < 20.0
    # A bound, stride after stride: close to the gait's T* and with both pairs landing.
    late = [r for r in sim.strides if r.t_start_s > 10.0]
    assert len(late) > 25
    periods = np.array([r.duration_s for r in late])
    assert np.all(np.abs(periods - GaitParams().stride_period_s) < 0.03)
    assert all(r.hind_touchdown_s is not None for r in late)
    assert sim.warnings() == {}


def test_speed_steps_are_reached_within_five_strides():
    sim = Simulator()
    sim.reset(2.4)
    sim.run(3.0)
    for target in (1.8, 3.0):
        sim.set_speed(target)
        n0 = len(sim.strides)
        sim.run(2.5)
        speeds = [r.mean_speed_mps for r in sim.strides[n0:]]
        reached = [i for i, v in enumerate(speeds) if abs(v - target) < 0.1]
        assert reached and reached[0] < 5, (target, speeds)
        # and it stays there
        assert np.all(np.abs(np.array(speeds[5:]) - target) < 0.15), (target, speeds)
    assert not sim.fell


def _run_until_override_done(sim: Simulator, n0: int):
    while not [r for r in sim.strides[n0:] if r.overridden]:
        sim.step()
        assert not sim.fell
    return next(r for r in sim.strides[n0:] if r.overridden)


def test_a_low_speed_weight_makes_a_speed_step_without_losing_height():
    """+0.7 m/s in one stride: the bound's own weight (10) drops the next touchdown ~10 cm.

    With the approach's ``speed_weight`` = 1 the stance plans keep the vertical push: the
    touchdown after the step must be within 5 cm of the steady one (measured 3.0 cm, against
    10.4 cm at the default) and the speed still within 0.2 m/s of the command a stride later.
    At the low-speed vertical weight throughout: at a 3.1 m/s command the bound's own plans
    hold the vertical speed harder (``BoundingParams.vertical_weight``), which without a
    speed weight of their own takes the drop down to 3.9 cm.
    """
    drops = {}
    low_speed = BoundingParams()
    low_speed = replace(low_speed, weight_vertical_fast=low_speed.weight_vertical)
    for weight in (None, AutonomyParams().approach_speed_weight):
        sim = Simulator(controller_params=low_speed, seed=0)
        sim.set_speed(2.4)
        for _ in range(8):
            sim.run_until_touchdown()
        z0 = sim.state().z_m
        sim.controller.set_speed_weight(weight)
        sim.set_speed(3.1)
        sim.run_until_touchdown()
        sim.run_until_touchdown()
        drops[weight] = z0 - sim.state().z_m
        sim.run_until_touchdown()
        assert not sim.fell and abs(sim.state().vx_mps - 3.1) < 0.2
    low = drops[AutonomyParams().approach_speed_weight]
    assert abs(low) < 0.05 and drops[None] > 2.0 * abs(low)


def test_a_speed_change_stride_covers_what_the_robot_stride_model_predicts():
    """The stride that changes the speed runs ~v_i T* (κ = 0 of ROBOT_APPROACH), not eq. 2's ½.

    Speed steps of ±0.5 m/s from 2.0, 2.4 and 2.8 m/s: the distance from the touchdown that
    starts the changing stride to the next one, against d = T*(v_i + κ Δv_i) with the
    measured Δv_i. The κ = 0 prediction must be within 8 cm on each (measured: ≤ 5.9) and at
    most half the rms error of κ = ½ (measured: 3.1 against 8.6 cm). At the low-speed
    vertical weight throughout, as in the approach's strides (which have a speed weight of
    their own): the bound's own plans above 2.6 m/s hold the vertical speed harder, and
    their speed steps from 2.8 m/s run 9 and 19 cm beyond this model.
    """
    t_star = ROBOT_APPROACH.step_period_s
    errors = {ROBOT_APPROACH.speed_change_travel: [], 0.5: []}
    low_speed = BoundingParams()
    low_speed = replace(low_speed, weight_vertical_fast=low_speed.weight_vertical)
    for v0 in (2.0, 2.4, 2.8):
        for dv in (-0.5, 0.5):
            sim = Simulator(controller_params=low_speed, seed=0)
            sim.set_speed(v0)
            for _ in range(8):
                sim.run_until_touchdown()
            sim.set_speed(v0 + dv)  # applies from the next stride on
            sim.run_until_touchdown()
            s1 = sim.state()
            sim.run_until_touchdown()
            s2 = sim.state()
            assert not sim.fell
            change = s2.vx_mps - s1.vx_mps
            assert abs(change) > 0.3  # the step was (mostly) made in that stride
            for kappa, errs in errors.items():
                errs.append(s2.x_m - s1.x_m - t_star * (s1.vx_mps + kappa * change))
    robot = np.abs(errors[ROBOT_APPROACH.speed_change_travel])
    paper = np.abs(errors[0.5])
    print(f"\n|error| κ = 0: {np.round(robot * 100, 1)} cm; κ = ½: {np.round(paper * 100, 1)} cm")
    assert robot.max() < 0.08
    assert np.sqrt(np.mean(robot**2)) < 0.5 * np.sqrt(np.mean(paper**2))


@pytest.mark.parametrize(
    ("scalings", "flight_time_s"),
    [
        ((0.0, 763.0, 0.0, 763.0), 0.065),  # the nominal profiles, open loop
        ((40.0, 900.0, 120.0, 1000.0), 0.16),  # a jump-like stride
    ],
)
def test_overridden_stride_matches_the_planner_model(scalings, flight_time_s):
    """Apex of aerial II within 3 cm and take-off speed within 10 % of planner.model.

    The hind stance starts on the model's clock (t2) when the hind foot can reach the
    ground then: the model's hind shoulder must be at most the swing's 0.40 m touchdown
    height at t2 (the jump NLP's constraint 28). From the sim's touchdown states it is up
    to ~1.5 cm higher, so the hind foot lands up to ~10 ms late.
    """
    sim = Simulator()
    sim.reset(2.4)
    sim.run(2.0)
    sc = StanceScalings(*scalings)
    sim.override_next_stride(StrideOverride.from_scalings(sc, flight_time_s))
    rec = _run_until_override_done(sim, len(sim.strides))
    traj = build_stride(rec.state, sc, flight_time_s)
    t1, t2, t3, _ = traj.phase_times
    s2 = traj.state(t2)[0]
    assert shoulder_position(s2[0], s2[1], s2[2], "hind", RobotParams())[1] < 0.42
    _, z, _, vx, vz, _ = traj.state(t3)[0]
    apex = z + max(vz, 0.0) ** 2 / (2.0 * 9.81)
    lo = rec.hind_liftoff_state
    assert rec.apex_height_m == pytest.approx(apex, abs=0.03)
    assert math.hypot(lo.vx_mps, lo.vz_mps) == pytest.approx(math.hypot(vx, vz), rel=0.10)
    assert lo.vx_mps == pytest.approx(vx, rel=0.10)
    # The stances ran on the model's clock.
    assert rec.front_liftoff_s - rec.t_start_s == pytest.approx(t1, abs=1.5e-3)
    assert rec.hind_liftoff_s - rec.t_start_s == pytest.approx(t3, abs=0.015)
    # The robot recovers and keeps running.
    sim.run(2.0)
    assert not sim.fell


def test_hind_reach_lands_the_hind_foot_by_t2_and_the_jump_reaches_the_model_apex():
    """A hard front push leaves the hind shoulder 0.43 m up at t2, above the swing's 0.40 m.

    Reaching for the model's shoulder height (+2 cm) lands the hind foot before t2
    (it waits for t2, limp) and the apex comes within 3 cm of planner.model; with
    the swing curve's own depth it lands ~30 ms late and the apex falls short.
    """
    sc, flight = StanceScalings(-100.0, 1000.0, 300.0, 1000.0), 0.25
    runs = {}
    for reach in (False, True):
        sim = Simulator()
        sim.reset(2.4)
        sim.run(2.0)
        depth = None
        if reach:  # from the last touchdown state, as the autonomy loop plans ahead
            traj = build_stride(sim.strides[-1].state, sc, flight)
            s2 = traj.state(traj.phase_times[1])[0]
            depth = shoulder_position(s2[0], s2[1], s2[2], "hind", RobotParams())[1] + 0.02
        sim.override_next_stride(StrideOverride.from_scalings(sc, flight, hind_reach_m=depth))
        rec = _run_until_override_done(sim, len(sim.strides))
        while rec.apex_height_m is None or rec.duration_s is None:
            sim.step()
            assert not sim.fell
        traj = build_stride(rec.state, sc, flight)
        t2 = float(traj.phase_times[1])
        apex = float(np.max(traj.state(np.linspace(0.0, float(traj.duration_s), 400))[:, 1]))
        runs[reach] = (rec.hind_touchdown_s - rec.t_start_s - t2, rec.apex_height_m - apex)
    late, short = runs[False]
    assert late > 0.015 and short < -0.04
    late, short = runs[True]
    assert late <= 0.002
    assert abs(short) < 0.03


def test_hind_reach_is_validated():
    with pytest.raises(ValueError, match="hind_reach_m"):
        StrideOverride(hind_reach_m=0.0)
    with pytest.raises(ValueError, match="hind_reach_m"):
        StrideOverride(hind_reach_m=float("nan"))


def test_same_seed_gives_bit_identical_trajectories():
    def run(seed):
        sim = Simulator(seed=seed)
        sim.reset(2.4)
        sim.place_obstacles([Obstacle(6.0, 0.2)])
        qs, scans = [], []
        for k in range(600):
            sim.step()
            qs.append(sim.data.qpos.copy())
            if k % 100 == 0:
                scans.append(sim.scan().ranges_m)
        return np.array(qs), np.array(scans)

    q1, s1 = run(7)
    q2, s2 = run(7)
    # A reset simulator replays the same run too.
    sim = Simulator(seed=1)
    sim.reset(2.4)
    sim.run(1.0)
    sim.reset(2.4, seed=7)
    sim.place_obstacles([Obstacle(6.0, 0.2)])
    replay = []
    for _ in range(600):
        sim.step()
        replay.append(sim.data.qpos.copy())
    assert np.array_equal(q1, np.array(replay))
    q3, s3 = run(8)
    assert np.array_equal(q1, q2)
    assert np.array_equal(np.isnan(s1), np.isnan(s2))
    assert np.array_equal(np.nan_to_num(s1), np.nan_to_num(s2))
    assert np.array_equal(q1, q3)  # the physics has no randomness ...
    assert not np.array_equal(np.nan_to_num(s1), np.nan_to_num(s3))  # ... the lidar noise does


def test_robot_obstacle_contact_is_reported():
    sim = Simulator()
    sim.reset(2.4)
    sim.place_obstacles([Obstacle(1.5, 0.35, 0.3)])
    sim.run(1.5, stop_on_fall=False)
    hits = sim.obstacle_contacts()
    assert hits and hits[0].kind == "obstacle"
    assert hits[0].other_geom == "obstacle_0_box"
    assert 1.5 - 0.1 <= hits[0].position_m[0] <= 1.5 + 0.35


def test_obstacle_clearance_is_the_geometric_gap():
    sim = Simulator()
    sim.reset(2.4, standing=True)  # standing still at x = 0, before the first push
    torso_front = sim.robot.body_length_m / 2
    sim.place_obstacles([Obstacle(torso_front + 0.3, 0.6, 0.1), Obstacle(5.0, 0.1)])
    near, far = sim.obstacle_clearance_m()
    # The torso's front face is the nearest robot part to a tall box just ahead.
    assert near == pytest.approx(0.3, abs=1e-6)
    assert far == pytest.approx(2.0)  # beyond max_distance_m


def test_nominal_orbit_tables_follow_the_model():
    robot_gait = GaitParams()
    n = nominal_stride(2.4, RobotParams(), robot_gait)
    assert n.alpha_z == pytest.approx(robot_gait.nominal_vertical_scaling_n(RobotParams()))
    assert abs(n.alpha_x_front) < 0.02 * n.alpha_z and abs(n.alpha_x_hind) < 0.02 * n.alpha_z
    # The controller's absolute touchdown offset is the planner's neutral point v·T_stance/2.
    assert gait_for_speed(robot_gait, 2.4).swing_front.x_m[-1] == pytest.approx(0.12)
    assert gait_for_speed(robot_gait, 1.8).swing_front.x_m[-1] == pytest.approx(0.09)


def test_feet_land_by_the_model_rule_before_an_overridden_stride():
    # At 2.0 m/s the controller lands at the neutral point v·T_stance/2 = 0.10 m ahead of
    # the shoulder; a stride the planner drives lands by the model's rule too.
    gait = GaitParams()
    sim = Simulator()
    sim.reset(2.0)
    sim.run(2.0)
    normal = sim.run_until_touchdown()
    assert normal.front_foot_offset_m == pytest.approx(0.10, abs=0.015)
    sim.override_next_stride(StrideOverride.from_scalings(StanceScalings(0, 763, 0, 763), 0.065))
    rec = _run_until_override_done(sim, len(sim.strides))
    # The model's rule: the neutral point for the touchdown speed (~2.0 m/s here).
    rule_f = gait.swing_front.touchdown_offset_m(rec.state.vx_mps, gait.stance_duration_s)[0]
    assert rec.front_foot_offset_m == pytest.approx(rule_f, abs=0.015)
    rule_h = gait.swing_hind.touchdown_offset_m(rec.state.vx_mps, gait.stance_duration_s)[0]
    assert rec.hind_foot_offset_m == pytest.approx(rule_h, abs=0.02)


def test_partial_override_keeps_the_nominal_controller_for_other_channels():
    # A landing-style override: only the front stance is prescribed.
    sim = Simulator()
    sim.reset(2.4)
    sim.run(1.0)
    # ... with a longer (quartic) front swing curve.
    curve = SwingCurve(x_m=(-0.2, -0.05, 0.05, 0.12), z_m=(-0.1, -0.08, -0.1, -0.4))
    sim.override_next_stride(
        StrideOverride(alpha_x_front=-60.0, alpha_z_front=850.0, swing_front=curve)
    )
    rec = _run_until_override_done(sim, len(sim.strides))
    assert rec.scalings["alpha_x_front"] == -60.0
    assert rec.scalings["alpha_z_front"] == 850.0
    assert rec.scalings["alpha_z_hind"] != 850.0  # planned by the controller
    sim.run(2.0)
    assert not sim.fell
    assert sim.strides[-1].mean_speed_mps == pytest.approx(2.4, abs=0.15)


def test_run_until_touchdown_returns_each_stride_once():
    sim = Simulator()
    sim.reset(2.4)
    records = [sim.run_until_touchdown() for _ in range(4)]
    assert [r.index for r in records] == [0, 1, 2, 3]
    assert sim.controller.current.index == 4
    assert sim.controller.current.t_start_s == pytest.approx(records[-1].t_end_s)
    assert sim.time_s == pytest.approx(records[-1].t_end_s + sim.control_period_s)


def test_input_validation():
    with pytest.raises(ValueError, match="control_period_s"):
        BoundingParams(control_period_s=0.01)
    with pytest.raises(ValueError, match="alpha_z_front"):
        StrideOverride(alpha_z_front=-5.0)
    with pytest.raises(ValueError, match="flight_time_s"):
        StrideOverride(flight_time_s=float("nan"))
    with pytest.raises(ValueError, match="swing_front"):
        StrideOverride(swing_front=(0.1, 0.2))
    with pytest.raises(ValueError, match="shapes"):
        StrideOverride(shapes="flat")
    sim = Simulator()
    with pytest.raises(ValueError, match="speed_mps"):
        sim.set_speed(9.0)
    with pytest.raises(ValueError, match="override"):
        sim.override_next_stride("jump")
    with pytest.raises(ValueError, match="obstacles"):
        sim.place_obstacles([Obstacle(1.0, 0.1)] * 20)
    # Accepts shape and swing overrides.
    StrideOverride(shapes=ForceShapes.from_gait(GaitParams()), swing_front=SwingCurve())


def test_swing_end_is_when_the_front_foot_holds_its_touchdown_point():
    """In flight the front foot's swing curve ends at or before the next touchdown (measured:
    the touchdown comes when the shoulder reaches the foot's reach, after the curve)."""
    sim = Simulator()
    sim.reset(2.4)
    sim.run_until_touchdown()
    assert sim.controller.swing_end_s("front") is None  # in stance at the touchdown
    rec = sim.controller.current
    while not rec.hind_liftoff_s:
        sim.step()
    swing_end = sim.controller.swing_end_s("front")
    assert swing_end is not None and swing_end > sim.time_s
    nxt = sim.run_until_touchdown()
    assert nxt is rec
    assert swing_end - 0.01 <= rec.t_end_s
    with pytest.raises(ValueError, match="leg"):
        sim.controller.swing_end_s("middle")
