"""The studio's view, layers, time cursor and charts (issue 22), without a browser."""

import math

import numpy as np
import pytest

from studio.plots import csv_text, span_range, with_cursor
from studio.view import (
    SIDE_FOV_RAD,
    course_region,
    follow_region,
    frame_region,
    lidar_step,
)


def project(pose, point, canvas):
    """Pixel (u, v) of a world point for a camera pose (perspective, +z up)."""
    pos, look = np.array(pose.position), np.array(pose.look_at)
    fwd = (look - pos) / np.linalg.norm(look - pos)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    rel = np.asarray(point, dtype=float) - pos
    depth = rel @ fwd
    f = (canvas[1] / 2) / math.tan(pose.fov_rad / 2)
    return canvas[0] / 2 + f * (rel @ right) / depth, canvas[1] / 2 - f * (rel @ up) / depth


@pytest.mark.parametrize("side", [True, False])
@pytest.mark.parametrize("covered", [0.0, 400.0])
def test_the_framed_region_lands_in_the_canvas_the_panel_leaves_free(side, covered):
    canvas = (1500, 950)
    region = (2.0, 7.5, 0.0, 1.0)
    pose = frame_region(region, canvas, side=side, covered_px=covered)
    free = canvas[0] - covered
    for x in (region[0], region[1]):
        for z in (0.0, 1.0):
            u, v = project(pose, (x, 0.0, z), canvas)
            assert 0.0 <= u <= free and 0.0 <= v <= canvas[1], (x, z, u, v)
    u, _ = project(pose, (4.75, 0.0, 0.5), canvas)
    assert u == pytest.approx(free / 2, abs=0.05 * free)  # centred in the free part
    if side:  # the sagittal plane, seen square on
        assert pose.fov_rad == SIDE_FOV_RAD
        assert pose.position[1] < 0 and pose.position[0] == pytest.approx(pose.look_at[0])
        assert pose.position[2] == pytest.approx(pose.look_at[2])
        assert pose.near < abs(pose.position[1]) < pose.far


def test_the_side_view_is_near_orthographic():
    """A point 0.5 m off the sagittal plane moves by < 2 % of the view's width."""
    canvas = (1100, 950)
    pose = frame_region((0.0, 6.0, 0.0, 1.0), canvas, side=True)
    u0, _ = project(pose, (6.0, 0.0, 0.5), canvas)
    u1, _ = project(pose, (6.0, 0.5, 0.5), canvas)
    assert abs(u1 - u0) < 0.02 * canvas[0]


def test_follow_keeps_the_robot_and_the_next_box():
    box = (6.0, 6.05, 0.4)
    x0, x1, _, top = follow_region(2.0, [box])
    assert x0 < 2.0 and x1 > box[1] and top > box[2]  # robot and box, 4 m ahead
    x0, x1, _, _ = follow_region(2.0, [(20.0, 20.05, 0.4)])
    assert x1 < 20.0  # a box far ahead does not shrink the robot to a dot
    x0, x1, _, _ = follow_region(7.0, [box])  # past it: the robot alone
    assert x0 < 7.0 < x1 and x1 - x0 < 4.0
    c0, c1, _, _ = course_region(0.0, [box, (9.0, 9.05, 0.3)])
    assert c0 < 0.0 and c1 > 9.05


def test_the_lidar_fan_modes():
    assert [lidar_step(m) for m in ("hits only", "every 8th beam", "every beam")] == [0, 8, 1]
    with pytest.raises(ValueError, match="lidar fan must be one of"):
        lidar_step("some")


def test_the_cursor_is_a_vertical_stroke_and_leaves_the_lines_unchanged():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([0.0, 10.0, 20.0, 10.0])
    xs, ys, cursor = with_cursor((x, y), 1.5)
    assert list(xs) == [0.0, 1.0, 1.5, 1.5, 1.5, 2.0, 3.0]
    assert list(ys[2:5]) == [15.0, 15.0, 15.0]  # on the line: the curve is not bent
    assert list(cursor) == [-1.0, -1.0, -1.0, 2.0, -1.0, -1.0, -1.0]  # up and down at t
    assert np.all(np.isfinite(np.concatenate([xs, ys, cursor])))  # uPlot cannot scale NaN
    _, _, none = with_cursor((x, y), None)
    assert np.all(none < 0)  # no cursor: nothing in the [0, 1] scale


def test_axis_ranges_have_a_minimum_span():
    lo, hi = span_range([np.array([0.350, 0.351, 0.352])], 0.1)
    assert hi - lo == pytest.approx(0.1) and lo < 0.350 < 0.352 < hi  # no 2 mm axis
    lo, hi = span_range([np.array([2.3, 2.5])], 0.5, floor=0.0)
    assert lo >= 0.0 and hi - lo >= 0.5
    assert span_range([np.array([0.0, 400.0])], 100.0)[1] > 400.0


def test_csv_of_a_chart():
    text = csv_text(("t [s]", "speed [m/s]"), (np.array([0.0, 0.5]), np.array([2.4, 2.35])))
    assert text.splitlines() == ['"t [s]","speed [m/s]"', "0,2.4", "0.5,2.35"]


def test_layer_toggles_hide_the_workbench_nodes(app):
    assert app.wait_idle(60)
    scene = app.scene
    nodes = dict(scene._plan_nodes)
    lidar = [n for n in nodes if scene.layer_of(n) == "lidar"]
    plan = [n for n in nodes if scene.layer_of(n) == "plan"]
    assert lidar and plan
    app.view.set_layer("lidar", False)
    try:
        assert all(not scene._plan_nodes[n].visible for n in lidar if n in scene._plan_nodes)
        assert all(scene._plan_nodes[n].visible for n in plan)
        assert "line-through" in app.view._legend.content  # the legend greys the hidden layer
        app.apply_settings(app.settings)  # a replan keeps the toggle
        assert app.wait_idle(60)
        hidden = [n for n in scene._plan_nodes if scene.layer_of(n) == "lidar"]
        assert hidden and not any(scene._plan_nodes[n].visible for n in hidden)
    finally:
        app.view.set_layer("lidar", True)
    assert all(scene._plan_nodes[n].visible for n in scene._plan_nodes)


def test_the_lidar_fan_draws_beams_only_when_asked(app):
    assert app.wait_idle(60)
    assert "/plan/lidar/rays" not in app.scene._plan_nodes  # default: the hits only
    app.view.set_lidar_mode("every 8th beam")
    try:
        rays = app.scene._plan_nodes["/plan/lidar/rays"]
        hits = app.scene._plan_nodes["/plan/lidar/hits"]
        assert 0 < len(rays.points) <= len(hits.points) // 8 + 1
    finally:
        app.view.set_lidar_mode("hits only")
    assert "/plan/lidar/rays" not in app.scene._plan_nodes


def test_the_plan_time_drives_the_pose_and_the_force_chart_marker(app):
    assert app.wait_idle(60)
    app.set_plan_time(0.2)
    chart = app.plots.forces
    assert chart.cursor_t == pytest.approx(0.2)
    x, *_ys, cursor = chart.handle.data
    assert np.any(cursor > 1.0) and x[np.argmax(cursor)] == pytest.approx(0.2)
    assert "t = 0.200 s" in app.scene._pose_label.text


def test_the_status_never_says_ready_while_planning(app):
    from studio.panels.run_summary import banner_html

    panel = app.live.panel
    assert "READY" not in banner_html(None, panel.runner, None, planning=True)
    assert "PLANNING" in banner_html(None, panel.runner, None, planning=True)
    assert app.wait_idle(60) and not app.planning()
    panel.refresh(force=True)
    assert "READY" in panel.banner_text


def test_csv_download_of_a_chart_goes_to_the_tab_that_asked(app):
    from types import SimpleNamespace

    assert app.wait_idle(60)
    sent, notes = [], []
    tab = SimpleNamespace(
        send_file_download=lambda name, content, save_immediately: sent.append((name, content)),
        add_notification=lambda title, body, auto_close_seconds: notes.append(body),
    )
    assert app.plots.forces.download(tab)
    ((name, content),) = sent
    lines = content.decode().splitlines()
    assert name == "plan-forces.csv" and lines[0].startswith('"t [s]","F_x front [N]"')
    assert len(lines) == 1 + len(app.plots.forces.data[0])  # no cursor samples in it
    empty = app.live.panel.chart_speed  # no run yet: nothing to export, and it says so
    assert empty.data is None and not empty.download(tab) and "no data" in notes[0]
