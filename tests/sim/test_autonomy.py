"""The autonomous running jump in MuJoCo: physical outcomes of whole episodes.

Each episode is a real simulation: the robot is told nothing, detects the
obstacle with its lidar, adjusts its approach, jumps and lands; contacts,
clearances and speeds are measured in MuJoCo.
"""

import dataclasses
import itertools
import time

import numpy as np
import pytest

from planner.model import Obstacle
from planner.pipeline import build_jump_planner
from sim.autonomy import DEEP_DEPTH_M, AutonomyParams, Mode
from sim.episode import Scenario, run_episode


@pytest.fixture(scope="module")
def planner():
    return build_jump_planner()  # built and warmed up once for the module


def _speeds_recover(outcome, target=2.4, tol=0.2, strides=3):
    return any(abs(v - target) <= tol for v in outcome.speed_after_mps[:strides])


@pytest.fixture(scope="module")
def paper_runs(planner):
    """The paper's three obstacles at 5 m, 2.4 m/s, 1 cm lidar noise (Sec. VI)."""
    out = {}
    for height in (0.275, 0.34, 0.40):
        planner.reset()
        out[height] = run_episode(
            Scenario([Obstacle(5.0, height)], speed_mps=2.4, lidar_noise_m=0.01, seed=1),
            lambda loop, h=height: PAPER_LOOPS.__setitem__(h, loop),
            jump_planner=planner,
            step_every=500,
        )
    return out


PAPER_LOOPS = {}  # height -> the Autonomy of its paper run (simulator records, jumps)


@pytest.mark.parametrize("height", [0.275, 0.34, 0.40])
def test_paper_obstacles_are_cleared(paper_runs, height):
    result = paper_runs[height]
    ob = result.obstacles[0]
    assert result.cleared, result.reason
    assert not result.collided and not result.fell
    assert ob.jumped and ob.min_clearance_m > 0.0
    # The detected height matches the box (the paper: 28.1 ± 1.6 cm for 27.5 cm).
    heights = [e.detected_height_m for e in result.strides if e.detected_height_m is not None]
    assert abs(heights[-1] - height) < 0.02
    # Planned and simulated apex agree (the model is what the plan means): within 3.5 cm
    # once the plan starts from the orbit plus the measured touchdown bias (8.5 cm
    # apart at the 95th percentile when it started from the orbit alone). 3 cm held for
    # the cold start's plans; the warm-start table's plan of the 27.5 cm box (another
    # feasible plan of the same NLP) is 3.01 cm off, and the sweeps' apex error is 1.9 cm
    # median, 4.4 cm p95 (`cheetah-jump evaluate --seed 1`).
    assert abs(ob.simulated_apex_m - ob.predicted_apex_m) < 0.035


@pytest.mark.parametrize("height", [0.275, 0.34, 0.40])
def test_speed_recovers_within_three_strides(paper_runs, height):
    assert _speeds_recover(paper_runs[height].obstacles[0])


def test_two_obstacles_four_metres_apart(planner):
    """Both boxes cleared; the second is approached from the landing and re-planned in flight.

    After the first landing the strides are off the orbit the touchdown plan predicts from:
    the jump stride came 9 cm farther than planned and the hind foot clipped the box. The
    re-plan from the ballistic prediction at the hind lift-off is what clears it; the
    approach to it starts in the landing stride (tests/sim/test_next_box.py).
    """
    result = run_episode(
        Scenario([Obstacle(4.0, 0.30), Obstacle(8.05, 0.30)], seed=2), jump_planner=planner
    )
    assert result.cleared, result.reason
    assert all(o.jumped for o in result.obstacles)
    refined = [e for e in result.strides if e.refine_status]
    assert [e.refine_status for e in refined] == ["applied"]  # the second jump only
    assert refined[0].mode == Mode.APPROACHING
    assert refined[0].refine_solve_s <= refined[0].refine_budget_s
    # Every approaching stride follows a plan (an approach or a jump) made before it.
    for before, entry in itertools.pairwise(result.strides):
        if entry.mode == Mode.APPROACHING:
            assert before.n_star is not None or before.jump_kind, before


def test_a_one_metre_wall_is_reported_infeasible(planner):
    result = run_episode(Scenario([Obstacle(5.0, 1.0, 0.3)], seed=3), jump_planner=planner)
    assert result.infeasible and result.outcome == "infeasible"
    assert "no feasible jump" in result.reason or "too" in result.reason
    assert not result.collided  # stopped before impact


def test_an_obstacle_seen_late_is_cleared_by_an_emergency_jump(planner):
    """A 30 cm board 1.5 m ahead leaves no room for an approach: jump at the next stride.

    Decided in the first stride (mid-stride, 47 ms in), it is an emergency jump; on the
    modelled clock seeds 1-6 all clear it, without touching it or falling.
    """
    result = run_episode(Scenario([Obstacle(1.5, 0.30)], seed=1), jump_planner=planner)
    assert result.timing == "modelled"
    assert result.cleared and not result.collided and not result.fell, result.reason
    first = result.strides[0]
    assert first.index == 0 and first.jump_kind == "emergency", first
    assert result.strides[1].mode == Mode.JUMPING


def test_a_track_confirmed_mid_stride_is_planned_in_that_stride(planner):
    """A 30 cm board 3.7 m ahead: the first scans confirm it 47 ms into the first stride.

    Deciding then (for the next stride, as at a touchdown) gives the approach the stride
    that deciding at the next touchdown loses; that stride is the difference between an
    approach into the goal box and no feasible jump.
    """
    scenario = Scenario([Obstacle(3.7, 0.30)], seed=8)
    result = run_episode(scenario, jump_planner=planner)
    assert result.cleared, result.reason
    first = next(e for e in result.strides if e.n_star is not None)
    assert first.index == 0 and 0.0 < first.decision_delay_s < 0.33
    late = run_episode(
        scenario, jump_planner=planner, autonomy=AutonomyParams(decide_mid_stride=False)
    )
    assert all(e.decision_delay_s == 0.0 for e in late.strides)
    assert next(e.index for e in late.strides if e.detected_height_m) == 1
    assert not late.cleared


def test_flat_ground_keeps_running():
    result = run_episode(Scenario([], duration_s=3.0, seed=5))
    assert result.cleared and not result.fell
    assert all(e.mode == Mode.RUNNING for e in result.strides)
    assert not any(e.detected_height_m for e in result.strides)


def test_approach_decisions_follow_the_paper(planner):
    """N* counts down one per stride; jump planned at N* = 2 (precaution) and N* = 1."""
    planner.reset()  # a cold first solve, as in a fresh run (the warm start is history)
    result = run_episode(Scenario([Obstacle(6.5, 0.32)], seed=22), jump_planner=planner)
    assert result.cleared, result.reason
    plans = [e for e in result.strides if e.n_star is not None]
    n = [e.n_star for e in plans]
    assert n == sorted(n, reverse=True) and n[-1] == 1
    assert all(a - b == 1 for a, b in itertools.pairwise(n))
    kinds = [e.jump_kind for e in result.strides if e.jump_kind]
    assert kinds[-2:] == ["precautionary", "final"]
    assert all(e.approach_solve_s < 0.05 for e in plans if e.approach_solve_s is not None)


class SlowPlanner:
    """A jump planner whose solves take longer than a stride."""

    def __init__(self, planner, delay_s):
        self.planner, self.delay_s = planner, delay_s

    def reset(self):
        self.planner.reset()

    def solve(self, *args, **kwargs):
        time.sleep(self.delay_s)
        return self.planner.solve(*args, **kwargs)


def test_a_plan_slower_than_a_stride_is_not_applied(planner):
    """Compute time counts: on a computer 100× slower every jump plan misses its stride.

    The modelled clock charges any jump solve at least a call and a start with a few
    iterations (~11.6 ms with the warm-start table's start of 2 iterations), so at least
    1.16 s at scale 100: more than a stride's budget (0.9 × 0.33 s) and the precaution's
    (two of them). At scale 50 (0.58 s) the precaution's 0.59 s now fits.
    """
    result = run_episode(
        Scenario([Obstacle(4.0, 0.30)], seed=7, compute_scale=100.0), jump_planner=planner
    )
    assert result.infeasible and not result.collided, result.reason  # stopped before the box
    late = [e for e in result.strides if "late" in e.note]
    assert late and all(e.jump_solve_s > 2 * 0.9 * 0.33 for e in late)
    assert "late" in result.reason


def test_the_wall_clock_drops_a_plan_that_took_too_long(planner):
    """On the wall clock a real delay makes the plan late (the realism mode)."""
    slow = SlowPlanner(planner, delay_s=0.7)  # > 2 × 0.9 × 0.33 s: even the precaution is late
    result = run_episode(Scenario([Obstacle(4.0, 0.30)], seed=7, timing="wall"), jump_planner=slow)
    assert result.timing == "wall"
    assert result.infeasible and not result.collided, result.reason
    assert any("late" in e.note for e in result.strides)


def test_bad_scenarios_raise():
    with pytest.raises(ValueError, match="speed_mps"):
        Scenario([], speed_mps=0.0)
    with pytest.raises(ValueError, match="apart"):
        Scenario([Obstacle(3.0, 0.3), Obstacle(3.2, 0.3)])
    with pytest.raises(ValueError, match="distance_m"):
        Scenario([Obstacle(0.1, 0.3)])
    with pytest.raises(ValueError, match="scenario"):
        run_episode("not a scenario")  # type: ignore[arg-type]


def test_landing_shares_the_vertical_impulse_between_both_stances(paper_runs):
    """The landing stride's two stances give m(ż_nom − ż(t4) + g T*), at the loop's front share.

    Independent check: the impulse of each stance is integrated from the force
    profile with scipy's quad, not from the Bézier coefficient means.
    """
    from scipy.integrate import quad

    from planner.bezier import evaluate
    from planner.model import BodyState, nominal_touchdown_state
    from planner.params import GaitParams, RobotParams
    from sim.autonomy import landing_override

    robot, gait = RobotParams(), GaitParams()
    solution = PAPER_LOOPS[0.34].jumps[0].solution  # the plan the run executed
    assert paper_runs[0.34].obstacles[0].jumped and solution.success
    share = AutonomyParams().landing_front_share  # what the loop passes: also the default
    override = landing_override(solution, robot, gait, 2.4)
    assert override == landing_override(solution, robot, gait, 2.4, front_share=share)
    assert override != landing_override(solution, robot, gait, 2.4, front_share=0.6)
    land = BodyState(*(float(v) for v in solution.trajectory.final_state()))
    bound = nominal_touchdown_state(2.4, robot, gait)
    g_stride = robot.gravity_mps2 * gait.stride_period_s
    needed = robot.mass_kg * (bound.vz_mps - land.vz_mps + g_stride)
    ts = gait.stance_duration_s

    def impulse(alpha, shape):
        halves = [np.asarray(c, dtype=float) for c in shape]
        total = sum(
            quad(lambda u, c=c: float(np.squeeze(evaluate(c, u))), 0.0, 1.0)[0] for c in halves
        )
        return alpha * 0.5 * ts * total

    shapes = override.shapes
    front = impulse(override.alpha_z_front, shapes.front_z)
    hind = impulse(override.alpha_z_hind, shapes.hind_z)
    assert override.alpha_z_front <= robot.max_leg_force_n + 1e-9
    assert front + hind == pytest.approx(needed, rel=1e-6)
    assert front / (front + hind) == pytest.approx(share, rel=1e-6)
    assert override.alpha_x_front is None and override.alpha_x_hind is None  # by feedback


@pytest.mark.parametrize("height", [0.275, 0.34, 0.40])
def test_jump_plan_starts_closer_to_the_simulated_touchdown_than_the_orbit(paper_runs, height):
    """The jump stride's planned start (orbit + touchdown bias) against MuJoCo's state there.

    The simulated bound pitches down about 0.4 rad/s slower at touchdown than the
    model's orbit (stride-to-stride scatter 0.13 rad/s); the plan's start has it.
    """
    from planner.model import nominal_touchdown_state
    from planner.params import GaitParams, RobotParams

    assert paper_runs[height].obstacles[0].jumped
    loop = PAPER_LOOPS[height]
    jump = loop.jumps[0]
    simulated = next(r for r in loop.sim.strides if r.index == jump.stride_index).state
    planned = jump.solution.state
    orbit = nominal_touchdown_state(planned.vx_mps, RobotParams(), GaitParams())
    err_plan = abs(planned.pitch_rate_radps - simulated.pitch_rate_radps)
    err_orbit = abs(orbit.pitch_rate_radps - simulated.pitch_rate_radps)
    assert err_plan < err_orbit
    assert err_plan < 0.3


def test_autonomy_params_reject_bad_bias_and_share():
    with pytest.raises(ValueError, match="touchdown_bias"):
        AutonomyParams(touchdown_bias=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="pitch rate"):
        AutonomyParams(touchdown_bias=(0.0, 0.0, 0.0, 9.0))
    with pytest.raises(ValueError, match="landing_front_share"):
        AutonomyParams(landing_front_share=1.5)
    with pytest.raises(ValueError, match="approach_speed_weight"):
        AutonomyParams(approach_speed_weight=0.0)
    with pytest.raises(ValueError, match="decide_mid_stride"):
        AutonomyParams(decide_mid_stride=1)
    with pytest.raises(ValueError, match="min_mid_stride_budget_s"):
        AutonomyParams(min_mid_stride_budget_s=-0.1)
    with pytest.raises(ValueError, match="hind_reach_margin_m"):
        AutonomyParams(hind_reach_margin_m=float("nan"))
    with pytest.raises(ValueError, match="refine_in_flight"):
        AutonomyParams(refine_in_flight="sometimes")
    with pytest.raises(ValueError, match="flight_bias"):
        AutonomyParams(flight_bias=(0.0,) * 5)
    with pytest.raises(ValueError, match="rate"):
        AutonomyParams(flight_bias=(0.0,) * 5 + (9.0,))
    with pytest.raises(ValueError, match="refine_max_iterations"):
        AutonomyParams(refine_max_iterations=0)
    with pytest.raises(ValueError, match="touchdown_shoulder_height_m"):
        AutonomyParams(touchdown_shoulder_height_m=2.0)


def test_front_touchdown_prediction_matches_an_integrated_flight():
    """Ballistic CoM, constant pitch rate, stopped when the front shoulder reaches 0.41 m.

    The reference integrates the flight with scipy's solve_ivp and a terminal event on
    the shoulder height (geometry from RobotParams, not planner.model): within the
    prediction's 0.5 ms grid.
    """
    from scipy.integrate import solve_ivp

    from planner.model import BodyState
    from planner.params import RobotParams
    from sim.autonomy import predict_front_touchdown

    robot = RobotParams()
    g, d = robot.gravity_mps2, robot.front_shoulder_in_body_m
    state = BodyState(1.0, 0.46, 0.06, 2.4, 0.35, -2.7)

    def shoulder_above(_t, y):
        return y[1] + d * np.sin(y[2]) - 0.41

    shoulder_above.terminal, shoulder_above.direction = True, -1
    ref = solve_ivp(
        lambda _t, y: [y[3], y[4], y[5], 0.0, -g, 0.0],
        (0.0, 1.0),
        state.as_array(),
        events=shoulder_above,
        rtol=1e-10,
        atol=1e-12,
    )
    t_ref, y_ref = ref.t_events[0][0], ref.y_events[0][0]
    predicted, t = predict_front_touchdown(state, swing_end_in_s=0.0, robot=robot)
    assert t == pytest.approx(t_ref, abs=5e-4)
    np.testing.assert_allclose(predicted.as_array(), y_ref, atol=2.5e-3)
    # A foot still on its swing curve lands no earlier than the curve's end (less the lead).
    _, t_late = predict_front_touchdown(state, swing_end_in_s=t_ref + 0.05, robot=robot)
    assert t_late == pytest.approx(t_ref + 0.05 - 0.01)
    with pytest.raises(ValueError, match="swing_end_in_s"):
        predict_front_touchdown(state, swing_end_in_s=float("nan"))


def test_in_flight_prediction_matches_the_simulated_touchdown(planner):
    """From each hind lift-off, the predicted next touchdown against MuJoCo's (approach strides).

    Measured on 82 approach strides: x within 0.6 cm (std), θ 0.009 rad, ż 0.02 m/s once
    the mean bias is added; checked here at 2 cm, 0.03 rad and 0.1 m/s on every stride of
    an episode (the touchdown-time prediction's travel alone is 3.3 cm rms).
    """
    from sim.autonomy import predict_front_touchdown

    params = AutonomyParams()
    pending, errors = [], []

    def watch(loop):
        rec = loop.sim.controller.current
        if rec is None or rec.overridden or loop.mode != Mode.APPROACHING:
            pending.clear()
            return
        if rec.hind_liftoff_s and not pending:
            swing_end = loop.sim.controller.swing_end_s("front")
            if swing_end is not None:
                state, _ = predict_front_touchdown(
                    loop.sim.state(),
                    swing_end - loop.sim.time_s,
                    loop.robot,
                    params.touchdown_shoulder_height_m,
                    params.swing_end_lead_s,
                    params.flight_bias,
                )
                pending.append((rec, state))
        elif pending and pending[0][0] is not rec:
            errors.append(loop.sim.state().as_array() - pending[0][1].as_array())
            pending.clear()

    run_episode(Scenario([Obstacle(6.5, 0.32)], seed=22), watch, jump_planner=planner)
    errors = np.array(errors)
    assert len(errors) >= 4
    assert np.all(np.abs(errors[:, 0]) < 0.02)
    assert np.all(np.abs(errors[:, 2]) < 0.03)
    assert np.all(np.abs(errors[:, 4]) < 0.1)


def test_the_modes_follow_the_transition_table(paper_runs):
    """Every mode change of a run is a row of the table; an unexpected event raises."""
    from sim.autonomy import TRANSITIONS, Event, next_mode

    rows = {(t.mode, t.next) for t in TRANSITIONS}
    for height in (0.275, 0.34, 0.40):
        modes = [Mode(e.mode) for e in paper_runs[height].strides]
        assert {Mode.APPROACHING, Mode.JUMPING, Mode.LANDING, Mode.RECOVERING} <= set(modes)
        for a, b in itertools.pairwise(modes):
            assert a == b or (a, b) in rows, (a, b)
    assert next_mode(Mode.RECOVERING, Event.TOUCHDOWN, recovered=True) == Mode.RUNNING
    assert next_mode(Mode.RECOVERING, Event.TOUCHDOWN) == Mode.RECOVERING
    assert next_mode(Mode.RUNNING, Event.PLANNED) == Mode.APPROACHING
    with pytest.raises(ValueError, match="does not expect 'jump_stride' in mode 'running'"):
        next_mode(Mode.RUNNING, Event.JUMP_STRIDE)
    with pytest.raises(ValueError, match="'planned' in mode 'jumping'"):
        next_mode(Mode.JUMPING, Event.PLANNED)


def test_a_46_cm_board_is_cleared(planner):
    # 92 % of the 0.5 m leg: the lidar (at the CoM's height) sees no top, the board is assumed.
    result = run_episode(Scenario([Obstacle(5.37, 0.46)], seed=201), jump_planner=planner)
    assert result.cleared, result.reason
    assert result.obstacles[0].min_clearance_m > 0.0


def test_a_40_cm_deep_box_is_cleared(planner):
    # The lidar bounds the depth (the first beam over the face that misses the top); the loop
    # plans for it, and jumps from the deep goal box once beams hit the top 12 cm from the face
    # (AutonomyParams.deep_goal_distance_m). Planned as the board, the hind leg hits and the
    # robot falls.
    scenario = Scenario([Obstacle(5.51, 0.283, 0.40)], seed=304)
    result = run_episode(scenario, jump_planner=planner)  # the trigger is on by default
    assert AutonomyParams().deep_depth_m == DEEP_DEPTH_M
    assert result.cleared, result.reason
    assert result.obstacles[0].jumped and result.obstacles[0].min_clearance_m > 0.0
    board = AutonomyParams.for_speed(scenario.speed_mps, deep_depth_m=None)
    result = run_episode(scenario, jump_planner=planner, autonomy=board)
    assert not result.cleared  # planned as the paper's 5 cm board, the hind leg hits


# Of the single-box target sweep (seed 5088): 2.72 m/s, a 41 cm × 27 cm box 5.4 m away. At the
# final decision the lidar's upper bound on the depth is 54 cm (the face is ~1.6 m away) and
# no jump clears a box that deep; at the in-flight re-plan it is 31 cm.
LOOSE_BOUND = Scenario(
    [Obstacle(5.396571040042831, 0.41438778453374325, 0.27416035050724036)],
    speed_mps=2.7163720273846916,
    seed=5088,
)


def _run_keeping_loop(scenario, planner, **kwargs):
    loops = []
    result = run_episode(
        scenario, lambda loop: loops or loops.append(loop), jump_planner=planner, **kwargs
    )
    return result, loops[0]


def test_a_deep_box_bounded_loosely_at_the_decision_is_planned_provisionally(planner):
    # The touchdown plans for the lower bound plus 5 cm, and an in-flight re-plan runs for the
    # bound then: the plan that flies is for at least the box's real depth.
    result, loop = _run_keeping_loop(LOOSE_BOUND, planner)
    assert result.cleared, result.reason
    assert result.obstacles[0].min_clearance_m > 0.0
    decided = [e for e in result.strides if "until the re-plan" in e.note]
    assert len(decided) == 1 and decided[0].refine_status in ("applied", "failed")
    (flown,) = loop.jumps
    assert flown.solution.obstacle.depth_m >= LOOSE_BOUND.obstacles[0].depth_m
    firm_only = AutonomyParams.for_speed(LOOSE_BOUND.speed_mps, provisional_depth_margin_m=None)
    result = run_episode(LOOSE_BOUND, jump_planner=planner, autonomy=firm_only)
    assert result.infeasible and "no feasible jump over the" in result.reason


def test_a_provisional_deep_plan_never_flies_unconfirmed(planner, monkeypatch):
    # Planted: every in-flight re-plan fails. The touchdown plan was made for a shallower box
    # than the lidar bounds by then: the loop stops before the box instead of flying it.
    refine = planner.refine

    def failing(*args, **kwargs):
        sol = refine(*args, **kwargs)
        return dataclasses.replace(sol, success=False, reason="planted failure")

    monkeypatch.setattr(planner, "refine", failing)
    # Seed 5060 of the target sweep: 1.89 m/s, 36 cm × 38 cm; planned 39 cm deep at the
    # touchdown, bounded at 40 cm (with the margin) at the re-plan.
    box = Obstacle(6.411167546114719, 0.3562192679193489, 0.38441971762531246)
    slow_deep = Scenario([box], speed_mps=1.8938630708608033, seed=5060)
    result, loop = _run_keeping_loop(slow_deep, planner)
    assert result.infeasible and not result.collided and not result.fell
    assert "the touchdown plan is for a" in result.reason, result.reason
    assert loop.jumps == []
