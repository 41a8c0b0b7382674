"""Server-side studio tests: build the app, change every panel, check the plans follow."""

import dataclasses
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from studio_testing import relaxed_defaults

from planner.model import Obstacle
from planner.params import ApproachParams, GaitParams, RobotParams
from studio.settings import (
    ApproachSettings,
    LidarSettings,
    ObstacleSet,
    RobotStart,
    ShapeParams,
    StudioSettings,
)

ROOT = Path(__file__).resolve().parents[2]
DEFAULTS = relaxed_defaults()  # paper defaults, generous jump time budget


def replan(app, settings=None):
    if settings is not None:
        app.apply_settings(settings)
    assert app.wait_idle(60)
    return app.last.plan


def test_first_plan_is_published(app):
    plan = app.last.plan
    assert plan.settings == app.settings
    assert "cheetah-status" in app.status_text
    assert plan.start_state is not None


def test_obstacle_panel_edits_follow(app):
    app.apply_settings(DEFAULTS)
    app.obstacles.set_height(0, 0.31)
    plan = replan(app)
    assert plan.obstacle.height_m == pytest.approx(0.31)
    app.obstacles.drag_to(0, 5.25)
    plan = replan(app)
    assert plan.obstacle.distance_m == pytest.approx(5.25)
    assert plan.d0_m == pytest.approx(5.25 - plan.settings.robot.start_x_m, abs=0.05)
    app.obstacles.add_obstacle()
    plan = replan(app)
    assert len(plan.settings.obstacles.obstacles) == 2
    app.obstacles.remove_obstacle(0)
    plan = replan(app)
    (left,) = plan.settings.obstacles.obstacles
    assert left.distance_m > 5.25  # the added one, beyond the first
    app.obstacles.remove_obstacle(0)
    plan = replan(app)
    assert plan.obstacle is None and plan.feasible
    assert "no obstacle ahead" in plan.reason


def test_robot_state_panel_follows_the_periodic_bound(app):
    plan = replan(app, dataclasses.replace(DEFAULTS, robot=RobotStart(3.1, 0.6)))
    traj = plan.nominal
    x0 = traj.state(0.0)[0]
    assert x0[0] == pytest.approx(0.6) and x0[3] == pytest.approx(3.1)
    # The drawn stride is a periodic bound: it returns to its start state (z, θ, ẋ, ż, θ̇).
    end = traj.state(traj.duration_s)[0]
    np.testing.assert_allclose(end[1:], x0[1:], atol=1e-7)
    assert end[0] > x0[0] + 0.5  # and it runs forward
    assert plan.d0_m == pytest.approx(4.0 - 0.6, abs=0.05)


def test_shape_panel_changes_the_forces_by_impulse(app):
    rise, fall = (0.0, 0.4, 1.0, 1.0), (1.0, 1.0, 0.4, 0.0)
    shapes = ShapeParams(front_z=(rise, fall), hind_z=(rise, fall))
    plan = replan(app, dataclasses.replace(DEFAULTS, shapes=shapes))
    traj = plan.nominal
    t = np.linspace(0.0, traj.duration_s, 20001)
    f = traj.forces(t)
    # Independent check (trapezoid quadrature): the two stances carry the weight, m g T*.
    robot, gait = RobotParams(), GaitParams()
    impulse = np.trapezoid(f[:, 1] + f[:, 3], t)
    assert impulse == pytest.approx(robot.mass_kg * robot.gravity_mps2 * gait.stride_period_s, 1e-4)
    # The force follows the edited shape: at the quarter of the front stance, s = 1/2 of the rise.
    quarter = traj.forces(0.25 * gait.stance_duration_s)[0, 1]
    peak = f[:, 1].max()
    b = np.array(rise)
    bern = 0.125 * (b[0] + 3 * b[1] + 3 * b[2] + b[3])  # cubic Bézier at s = 1/2
    assert quarter / peak == pytest.approx(bern / max(b.max(), np.array(fall).max()), 1e-6)


def test_infeasible_shape_is_red_and_keeps_the_last_feasible_plan(app):
    good = replan(app, DEFAULTS)
    assert good.feasible
    thin = ShapeParams(front_z=((0.0, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0)))
    plan = replan(app, dataclasses.replace(DEFAULTS, shapes=thin))
    assert not plan.feasible
    assert "F_max" in plan.reason
    assert "INFEASIBLE" in app.status_text and "last feasible plan" in app.status_text
    assert app.last_feasible is good
    plan = replan(app, DEFAULTS)
    assert plan.feasible and "INFEASIBLE" not in app.status_text


def test_approach_panel(app):
    params = ApproachParams(beta=0.15, mu=1.2, mu_min=0.5, speed_bounds_mps=(1.2, 3.5))
    settings = dataclasses.replace(DEFAULTS, approach=ApproachSettings(params, search="exhaustive"))
    plan = replan(app, settings)
    assert plan.settings.approach.params == params
    assert app.approach.params == settings.approach
    ap = plan.approach
    assert ap.feasible
    v = np.asarray(ap.speeds_mps)
    dv = np.asarray(ap.speed_changes_mps)
    assert np.all(np.abs(dv) <= 0.15 * v[: len(dv)] + 1e-6)
    assert np.all((v >= 1.2 - 1e-6) & (v <= 3.5 + 1e-6))
    lo, hi = params.goal_distance_m
    assert lo - 1e-6 <= ap.distances_m[-1] <= hi + 1e-6
    assert f"N* = {ap.n_steps}" in app.status_text


def test_jump_panel(app):
    plan = replan(app, DEFAULTS)
    jump = plan.jump
    assert jump is not None and jump.success, plan.reason
    assert plan.settings.jump == app.jump.params
    assert "jump planned" in plan.reason and "FEASIBLE" in app.status_text
    # Independent re-check on a fine grid: while over the box, both feet are above it.
    traj, obs = jump.trajectory, plan.jump_obstacle
    t = np.linspace(0.0, traj.duration_s, 4001)
    feet = traj.feet(t)
    for x, z in ((feet[:, 0], feet[:, 1]), (feet[:, 2], feet[:, 3])):
        over = (x >= obs.distance_m) & (x <= obs.far_face_m)
        assert np.all(z[over] > obs.height_m)
    # Vertical forces stay within F_max of (32).
    assert traj.forces(t)[:, [1, 3]].max() <= RobotParams().max_leg_force_n * (1 + 1e-6)
    # The jump starts where the approach ends: the last stride marker.
    assert plan.jump_start_x_m == pytest.approx(
        plan.obstacle.distance_m - plan.approach.distances_m[-1]
    )
    # A change of a jump parameter reaches the planner: a larger safety margin.
    params = dataclasses.replace(plan.settings.jump, safety_margin_m=0.06)
    plan2 = replan(app, dataclasses.replace(DEFAULTS, jump=params))
    assert plan2.settings.jump.safety_margin_m == 0.06 and app.jump.params == params
    assert plan2.jump.success, plan2.reason
    assert plan2.jump.clearance_m >= 0.06 - 1e-3
    # Too high to jump: infeasible, shown red, the last feasible plan kept.
    high = dataclasses.replace(DEFAULTS, obstacles=ObstacleSet((Obstacle(4.0, 0.8),)))
    plan3 = replan(app, high)
    assert not plan3.feasible and "jump infeasible" in plan3.reason
    assert "INFEASIBLE" in app.status_text and app.last_feasible is not plan3
    replan(app, DEFAULTS)


def test_lidar_panel(app):
    lidar = LidarSettings(noise_m=0.03, dropout=0.2, resolution_deg=0.5, seed=3)
    plan = replan(app, dataclasses.replace(DEFAULTS, lidar=lidar))
    assert plan.settings.lidar == lidar and app.lidar.params.lidar == lidar
    scan = plan.scan
    assert len(scan.angles_rad) == round(135 / 0.5) + 1  # the resolution field
    # Drop-outs: about 20 % of the beams that hit something in a clean scan.
    clean = replan(app, dataclasses.replace(DEFAULTS, lidar=LidarSettings(0.0, 0.0, 0.5)))
    hit = np.isfinite(clean.scan.ranges_m)
    lost = ~np.isfinite(scan.ranges_m[hit])
    assert 0.12 < lost.mean() < 0.28
    # Noise: the noisy ranges scatter around the clean ones with σ ≈ 3 cm.
    both = hit & np.isfinite(scan.ranges_m)
    assert np.std(scan.ranges_m[both] - clean.scan.ranges_m[both]) == pytest.approx(0.03, rel=0.2)
    # The clean scan's detection matches the geometry: CoM to face 4.0 m, 40 cm high.
    assert clean.d0_source == "lidar"
    assert clean.d0_m == pytest.approx(4.0, abs=0.02)
    assert clean.scan.detection.height_m == pytest.approx(0.40, abs=0.02)


def test_presets_panel_save_load_reset(app):
    edited = dataclasses.replace(
        DEFAULTS,
        robot=RobotStart(2.0, 0.2),
        obstacles=ObstacleSet((Obstacle(5.0, 0.25, 0.1),)),
    )
    replan(app, edited)
    # Presets are names in the app's data folder (studio/presets.py), not paths.
    written = app.presets.save("p")
    assert written is not None and written.parent == app.presets.folder.root
    replan(app, DEFAULTS)
    assert app.settings == DEFAULTS
    app.presets.load("p")
    plan = replan(app)
    assert app.settings == edited and plan.settings == edited
    assert plan.obstacle.height_m == pytest.approx(0.25)
    # A malformed file changes nothing and says why.
    (app.presets.folder.root / "bad.toml").write_text("[robot]\nspeed_mps = 'fast'\n")
    assert app.presets.load("bad") is None
    assert "preset not loaded" in app.presets.message and "speed_mps" in app.presets.message
    assert app.settings == edited
    app.presets.reset()
    plan = replan(app)
    assert app.settings == StudioSettings() and plan.settings == StudioSettings()


def test_invalid_widget_value_is_reported_not_applied(app):
    replan(app, DEFAULTS)
    before = app.approach.params
    app.approach._mu_min.value = 5.0  # μ_min must stay below μ = 1.1: as typed in the browser
    assert "mu_min" in app.approach.error
    assert app.approach.params == before
    app.approach._mu_min.value = 0.4
    assert app.approach.error == ""


def test_busy_port_moves_to_the_next_one():
    from studio.app import StudioApp

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        studio = StudioApp(port=busy)
        try:
            assert studio.port != busy
            assert studio.url == f"http://127.0.0.1:{studio.port}"
        finally:
            studio.stop()


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_python_m_studio_prints_url_and_stops_on_ctrl_c():
    from studio_testing import free_port

    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "studio", "--port", str(port)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        # Ctrl-C as a terminal delivers it: a runner started in the background by a
        # shell without job control ignores SIGINT, and the studio would inherit that.
        preexec_fn=_default_sigint,
    )
    lines = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "Cheetah Jump Studio: http://" in line:
                break
        assert f"http://127.0.0.1:{port}" in lines[-1], lines
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)  # a hang guard; it stops in 0.5-4 s
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "stopped." in out


def test_mjcf_robot_follows_the_planned_feet():
    import viser
    from studio_testing import free_port

    from planner.model import build_stride, periodic_bound
    from studio.robot_model import MjcfRobot
    from studio.robot_pose import pose_at

    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        robot = MjcfRobot(server.scene)
        bound = periodic_bound(2.4)
        traj = build_stride(bound.state, bound.scalings, bound.flight_time_s)
        for t in np.linspace(0.0, traj.duration_s, 7):
            pose = pose_at(traj, t)
            robot.set_pose(pose)
            # MuJoCo's forward kinematics puts the feet where the plan has them
            # (they are within reach along this stride) and the knees where the
            # independent two-link solution of robot_pose has them.
            np.testing.assert_allclose(robot.foot_positions(), pose.feet, atol=1e-6)
            np.testing.assert_allclose(robot.knee_positions(), pose.knees, atol=1e-6)
    finally:
        server.stop()


def test_jump_form_rejects_garbage_and_accepts_auto(app):
    replan(app, DEFAULTS)
    form = app.jump._form
    before = app.jump.params
    widget = form._widgets["max_force_n"]  # an optional number: "auto" or a value
    widget.value = "lots"
    assert "max_force_n" in app.jump.error and app.jump.params == before
    widget.value = "900"
    assert app.jump.error == "" and app.jump.params.max_force_n == 900.0
    widget.value = "auto"
    assert app.jump.params.max_force_n is None and app.jump.params == before


def test_compute_plan_survives_random_valid_settings():
    """Every parameter set the panels can produce gives a plan (maybe infeasible), never raises."""
    from studio import planning

    rng = np.random.default_rng(7)
    verdicts = []
    for _ in range(40):
        lo_v = rng.uniform(0.3, 2.0)
        try:
            params = ApproachParams(
                beta=rng.uniform(0.02, 0.95),
                mu=rng.uniform(0.5, 3.0),
                mu_min=rng.uniform(0.01, 0.5),
                goal_distance_m=tuple(sorted(rng.uniform(0.0, 3.0, 2))),
                goal_speed_mps=tuple(sorted(rng.uniform(0.0, 5.0, 2))),
                speed_bounds_mps=(lo_v, lo_v + rng.uniform(0.0, 4.0)),
                step_period_s=rng.uniform(0.1, 1.0),
                speed_change_travel=rng.uniform(0.0, 1.0),
            )
        except ValueError:
            continue  # the panel would show this and keep the last valid set
        rise = tuple(rng.uniform(-1.0, 1.5, 4))
        fall = tuple(rng.uniform(-1.0, 1.5, 4))
        try:
            shapes = ShapeParams(front_z=(rise, fall), hind_x=(fall, rise))
        except ValueError:
            shapes = ShapeParams()
        obstacles = tuple(
            Obstacle(rng.uniform(0.0, 12.0), rng.uniform(0.05, 0.8), rng.uniform(0.01, 2.0))
            for _ in range(rng.integers(0, 4))
        )
        settings = dataclasses.replace(
            DEFAULTS,
            obstacles=ObstacleSet(obstacles),
            robot=RobotStart(rng.uniform(1.0, 4.0), rng.uniform(-1.0, 6.0)),
            approach=ApproachSettings(params, search=str(rng.choice(["estimate", "window"]))),
            shapes=shapes,
            lidar=LidarSettings(rng.uniform(0, 0.1), rng.uniform(0, 0.9), rng.uniform(0.1, 2.0)),
        )
        plan = planning.compute_plan(settings)
        verdicts.append(plan.feasible)
        ap = plan.approach
        if not plan.feasible:  # said why: the approach, or else the jump that followed it
            assert plan.reason
            assert ap is None or not ap.feasible or "jump" in plan.reason, plan.reason
        elif ap is None:
            assert plan.reason == "no obstacle ahead of the robot", plan.reason
        else:  # a feasible plan is one the approach's constraints allow, checked here
            v, dv = np.asarray(ap.speeds_mps), np.asarray(ap.speed_changes_mps)
            assert ap.feasible
            assert np.all(np.abs(dv) <= params.beta * v[: len(dv)] + 1e-6)
            lo_v, hi_v = params.speed_bounds_mps
            assert np.all((v >= lo_v - 1e-6) & (v <= hi_v + 1e-6))
            lo, hi = params.goal_distance_m
            assert lo - 1e-6 <= ap.distances_m[-1] <= hi + 1e-6
    assert True in verdicts and False in verdicts  # both verdicts were reached


def test_fast_stages_are_shown_before_the_jump(app):
    replan(app, DEFAULTS)
    n = len(app.first_response_s)
    app.obstacles.set_height(0, 0.33)
    plan = replan(app)
    assert len(app.first_response_s) == n + 1
    assert app.first_response_s[-1] < app.last.latency_s
    assert plan.jump is not None and not plan.jump_pending
    assert "PLANNING THE JUMP" not in app.status_text
