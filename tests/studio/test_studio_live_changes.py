"""Live runs follow the panels: force shapes, and changes made during a run.

A run must plan and execute its jump with the Shapes panel's force shapes,
and a change made while it runs (obstacles, speed, lidar noise) must act from
the next stride, in the MuJoCo world itself, and be logged.
"""

import dataclasses
import time

import mujoco
import numpy as np
import pytest
import viser
from studio_testing import free_port, relaxed_defaults

from planner.model import Obstacle
from sim import constants as C
from studio.live import LiveView
from studio.panels.shapes import shape_curve
from studio.runner import LiveRunner, load_run
from studio.settings import LidarSettings, ObstacleSet, RobotStart, ShapeParams

# A fuller stance shape than the paper's [0 .8 1 1 | 1 1 .8 0]: same peak, more impulse.
FULL = ((0.0, 0.9, 1.0, 1.0), (1.0, 1.0, 0.9, 0.0))
PAPER = ((0.0, 0.8, 1.0, 1.0), (1.0, 1.0, 0.8, 0.0))


class Holder:
    """The 'panels': settings the runner polls, changed by the test."""

    def __init__(self, settings):
        self.settings = settings

    def __call__(self):
        return self.settings


def wait_for(predicate, timeout_s=120.0):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def step_to(runner, stride):
    runner.step_stride()
    wait_for(lambda: runner.paused and runner.strides_seen == stride)


def test_run_plans_and_executes_the_panel_shapes():
    shapes = ShapeParams(FULL, FULL, FULL, FULL)
    settings = dataclasses.replace(
        relaxed_defaults(), obstacles=ObstacleSet((Obstacle(4.0, 0.20),)), shapes=shapes
    )
    runner = LiveRunner(Holder(settings))
    runner.set_rate(None)
    assert runner.start()
    assert runner.wait(180)
    rec = runner.record
    assert rec.error == "" and rec.result.outcome == "cleared", rec.result.reason
    for channel in ("front_x", "front_z", "hind_x", "hind_z"):
        np.testing.assert_array_equal(getattr(runner.loop.jump_shapes, channel), FULL)

    # The plan: its front-stance forces are α × the panel's shape (Bézier evaluated
    # independently), not the paper's shape.
    executed = next(f.jump for f in rec.frames if f.jump is not None and f.jump.executed)
    sol = executed.solution
    t_stance = sol.gait.stance_duration_s
    s = np.linspace(0.02, 0.98, 25)
    forces = sol.trajectory.forces(s * t_stance)  # (fx_f, fz_f, fx_h, fz_h)
    np.testing.assert_allclose(forces[:, 1], sol.alpha_z_front * shape_curve(*FULL, s), rtol=1e-9)
    np.testing.assert_allclose(forces[:, 0], sol.alpha_x_front * shape_curve(*FULL, s), rtol=1e-9)
    paper = sol.alpha_z_front * shape_curve(*PAPER, s)
    assert np.max(np.abs(forces[:, 1] - paper)) > 20.0  # the shapes differ visibly

    # The execution: the controller's profile force on the front feet in the jump stride.
    td = next(f for f in rec.frames if f.touchdown and f.stride == executed.stride_index)
    checked = 0
    for f in rec.frames:
        sv = (f.time_s - td.time_s) / t_stance
        if f.stride == executed.stride_index and 0.05 < sv < 0.95 and f.stance[0]:
            want = sol.alpha_z_front * shape_curve(*FULL, np.array([sv]))[0]
            assert f.force_profile[0, 1] == pytest.approx(want, rel=1e-6, abs=1e-6)
            checked += 1
    assert checked >= 5


def test_changes_during_a_run_apply_from_the_next_stride(tmp_path):
    # A board far ahead, so the robot is still running freely when the changes come.
    settings = dataclasses.replace(
        relaxed_defaults(), obstacles=ObstacleSet((Obstacle(10.0, 0.20),))
    )
    holder = Holder(settings)
    runner = LiveRunner(holder)
    runner.set_rate(None)
    step_to(runner, 1)
    sim = runner.loop.sim
    assert str(runner.loop.mode) == "running"
    # During stride 0: the board comes to 9 m and grows to 25 cm; faster; noisier lidar.
    holder.settings = dataclasses.replace(
        settings,
        obstacles=ObstacleSet((Obstacle(9.0, 0.25),)),
        robot=RobotStart(2.5),
        lidar=LidarSettings(noise_m=0.02, dropout=0.05, resolution_deg=0.5),
    )
    step_to(runner, 2)
    # At the touchdown that starts stride 1 the MuJoCo box is moved and resized…
    g = sim.model.geom(C.obstacle_geom(0)).id
    np.testing.assert_allclose(sim.model.geom_size[g], [0.025, 0.5, 0.125])
    # Broad- and mid-phase bounds of the collision pipeline follow the new size.
    half = np.array([0.025, 0.5, 0.125])
    assert sim.model.geom_rbound[g] == pytest.approx(np.linalg.norm(half))
    np.testing.assert_allclose(sim.model.geom_aabb[g], [0, 0, 0, *half])
    face_x = sim.obstacle_x0 + 9.0
    np.testing.assert_allclose(sim.data.geom_xpos[g], [face_x + 0.025, 0.0, 0.125], atol=1e-12)
    # …and collides where it is drawn: a ray along the ground at 20 cm hits the new face.
    geomid = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(
        sim.model,
        sim.data,
        np.array([face_x - 1.0, 0.0, 0.2]),
        np.array([1.0, 0, 0]),
        None,
        1,
        -1,
        geomid,
    )
    assert geomid[0] == g and dist == pytest.approx(1.0, abs=1e-9)
    assert (sim.lidar.params.noise_m, sim.lidar.params.dropout) == (0.02, 0.05)
    assert sim.lidar.params.n_beams == 271  # 0.5° over 135°
    (t_world, world), (t_next, text) = runner.record.changes[-2:]
    touchdown = runner.record.strides[-1]  # stride 1: the first touchdown after the change
    assert touchdown.index == 1 and t_world == t_next == touchdown.time_s
    for part in ("obstacles 25 cm at 9.00 m", "lidar noise 2.0 cm, drop-out 5%, 271 beams"):
        assert part in world
    assert world.endswith("in the world from stride 1") and world in touchdown.note
    # (the beam step is also a perception parameter)
    assert text == "perception, speed 2.50 m/s applied from stride 2" and text in touchdown.note
    # The speed command is taken up at the next touchdown.
    assert sim.controller.current.index == 1
    assert sim.controller.current.speed_command_mps == pytest.approx(2.4)
    step_to(runner, 3)
    assert sim.controller.current.index == 2
    assert sim.controller.current.speed_command_mps == pytest.approx(2.5)

    # A box added during the run is in MuJoCo from the next touchdown (a free pool slot)…
    holder.settings = dataclasses.replace(
        holder.settings, obstacles=ObstacleSet((Obstacle(9.0, 0.25), Obstacle(14.0, 0.1)))
    )
    step_to(runner, 4)
    assert sim.obstacles == [Obstacle(9.0, 0.25), Obstacle(14.0, 0.1)]
    g1 = sim.model.geom(C.obstacle_geom(1)).id
    np.testing.assert_allclose(
        sim.data.geom_xpos[g1], [sim.obstacle_x0 + 14.025, 0.0, 0.05], atol=1e-12
    )
    assert sim.model.geom_rgba[g1, 3] == 1.0
    assert "10 cm at 14.00 m in the world from stride 3" in runner.record.changes[-1][1]
    # …and one removed is parked out of the way (invisible, off the track).
    holder.settings = dataclasses.replace(
        holder.settings, obstacles=ObstacleSet((Obstacle(9.0, 0.25),))
    )
    step_to(runner, 5)
    assert sim.obstacles == [Obstacle(9.0, 0.25)]
    assert sim.model.geom_rgba[g1, 3] == 0.0 and sim.data.geom_xpos[g1][0] < -100.0
    # A box never appears or moves onto the robot.
    robot_x = sim.state().x_m + runner.record.x_offset_m
    holder.settings = dataclasses.replace(
        holder.settings, obstacles=ObstacleSet((Obstacle(robot_x + 0.3, 0.25),))
    )
    step_to(runner, 6)
    assert "next to the robot: not changed" in runner.record.changes[-1][1]
    assert sim.obstacles == [Obstacle(9.0, 0.25)]

    runner.resume()
    assert runner.wait(180)
    rec = runner.record
    assert rec.error == "", rec.error
    # The robot saw the moved board, planned for it and cleared it (judged where it now is).
    out = rec.result.obstacles[0]
    assert out.obstacle == Obstacle(9.0, 0.25)
    assert rec.result.outcome == "cleared", rec.result.reason
    assert out.jumped and out.min_clearance_m > 0
    # Scans after the change have the new beam step; a saved run keeps both kinds.
    scans = [f.scan for f in rec.frames if f.scan is not None]
    assert {s.ranges_m.size for s in scans} == {541, 271}
    assert all(s.ranges_m.size == 271 for s in scans if s.time_s > t_world)
    loaded = load_run(runner.save(tmp_path / "changed"))
    for a, b in zip(loaded.frames[::5], rec.frames[::5], strict=True):
        if b.scan is not None:
            np.testing.assert_array_equal(a.scan.ranges_m, b.scan.ranges_m)
            np.testing.assert_array_equal(a.scan.angles_rad, b.scan.angles_rad)
    # The frames carry the MuJoCo course: the old one up to the change, then the moved box.
    x0 = sim.obstacle_x0
    change = next(f for f in rec.frames if f.touchdown and f.stride == 1)
    assert all(f.course == ((x0 + 10.0, 0.05, 0.2),) for f in rec.frames if f.index < change.index)
    after = [f.course for f in rec.frames if f.index >= change.index]
    assert all(c[0] == (face_x, 0.05, 0.25) for c in after)
    added = ((face_x, 0.05, 0.25), (x0 + 14.0, 0.05, 0.1))
    assert added in after and after[-1] == ((face_x, 0.05, 0.25),)  # added, then removed
    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        view = LiveView(server.scene)
        view.draw(rec.frames[-1], rec)
        (box,) = view._course_nodes
        np.testing.assert_allclose(box.position, (face_x + 0.025, 0.0, 0.125), atol=1e-6)
        np.testing.assert_allclose(box.dimensions, (0.05, 1.02, 0.25), atol=1e-6)
    finally:
        server.stop()
    armed = next(e for e in rec.strides if "jump armed" in e.note)
    assert armed.detected_height_m == pytest.approx(0.25, abs=0.03)
    assert armed.x_m + armed.detected_distance_m == pytest.approx(face_x, abs=0.05)
