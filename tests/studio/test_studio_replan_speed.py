"""What the studio's replanning does to be fast must not change what it computes.

Each shortcut is checked against the slow computation it replaces: the
windowed box clearance against the whole time grid, the interpolated jump
start state against the periodic orbit solved at that speed, the reused scan
against a fresh one, and the in-place redraw against the plan it shows.
"""

import dataclasses
import math

import numpy as np
import pytest
import viser
from studio_testing import free_port, relaxed_defaults

from planner.jump import JumpPlanner, box_clearance, clearance_at_times
from planner.model import Obstacle, nominal_touchdown_state
from studio import planning
from studio.scene import StudioScene
from studio.settings import ObstacleSet, ShapeParams


def dense_box_clearance(traj, near, obstacle, n=4000):
    """The clearance on every sample of the grid, without the near-box window."""
    t = np.linspace(0.0, float(traj.duration_s), n)
    return clearance_at_times(traj, t, near, obstacle)


@pytest.fixture(scope="module")
def jumps():
    planner = JumpPlanner()
    out = []
    for speed, distance, height in ((2.0, 0.8, 0.2), (2.4, 0.8, 0.3), (2.8, 0.9, 0.4)):
        sol = planner.solve(nominal_touchdown_state(speed), Obstacle(distance, height))
        assert sol.trajectory is not None
        out.append((sol, distance))
    return out


def test_windowed_box_clearance_is_the_whole_grid(jumps):
    cases = 0
    for sol, distance in jumps:
        # The planned box, boxes under every phase of the stride, wide ones, none reached.
        for near in (distance, distance - 0.5, distance - 0.2, distance + 0.4, 0.05, 1.5, 4.0):
            for depth in (0.05, 0.4):
                ob = Obstacle(near, 0.3, depth)
                fast = box_clearance(sol.trajectory, near, ob)
                dense = dense_box_clearance(sol.trajectory, near, ob)
                assert fast.keys() == dense.keys()
                for part, value in dense.items():
                    assert fast[part] == pytest.approx(value, abs=1e-12, rel=0), (near, part)
                cases += sum(math.isfinite(v) for v in dense.values())
    assert cases > 50  # most cases have parts over the box
    with pytest.raises(ValueError, match="n"):
        box_clearance(jumps[0][0].trajectory, 0.8, Obstacle(0.8, 0.3), n=1)


def test_interpolated_orbit_touchdown_is_the_orbit():
    shapes = ShapeParams()
    rng = np.random.default_rng(3)
    for speed in np.r_[rng.uniform(1.0, 3.9, 6), 1.525, 3.325, 2.4, 2.45]:
        planning.warm_bounds(shapes, speed - 0.05, speed + 0.05)  # the grid neighbours
        got = planning.orbit_touchdown_state(float(speed), shapes)
        exact = nominal_touchdown_state(float(speed))
        assert got.vx_mps == speed and got.x_m == 0.0
        # Within the scatter of the orbit solve itself (see orbit_touchdown_state).
        for name, tol in (("z_m", 1e-5), ("pitch_rad", 5e-5), ("vz_mps", 1e-9)):
            assert getattr(got, name) == pytest.approx(getattr(exact, name), abs=tol)
        assert got.pitch_rate_radps == pytest.approx(exact.pitch_rate_radps, abs=2e-3)
    # New shapes: the orbit at the speed itself, while the grid is found in the background.
    rise = (0.0, 0.75, 1.0, 1.0)
    fuller = ShapeParams(*(((rise, rise[::-1]),) * 4))
    got = planning.orbit_touchdown_state(2.437, fuller)
    assert got == planning._cached_bound(2.437, fuller).state
    with pytest.raises(ValueError, match="speed"):
        planning.orbit_touchdown_state(-1.0, shapes)


def test_unchanged_scan_is_reused_and_not_redrawn():
    base = relaxed_defaults()
    a = planning.compute_plan(base)
    margin = dataclasses.replace(base.jump, safety_margin_m=base.jump.safety_margin_m + 0.01)
    b = planning.compute_plan(dataclasses.replace(base, jump=margin))
    assert b.scan is a.scan  # only a jump parameter changed: the same scan
    moved = ObstacleSet((Obstacle(4.2, 0.40),))
    c = planning.compute_plan(dataclasses.replace(base, obstacles=moved))
    assert c.scan is not a.scan
    fresh = planning._scan_cached.__wrapped__(
        base.lidar, planning.perception_params(base), a.start_state, base.obstacles.obstacles
    )
    np.testing.assert_array_equal(fresh.ranges_m, a.scan.ranges_m)

    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        scene = StudioScene(server.scene)
        scene.draw_plan(a)
        nodes = {k: v for k, v in scene._plan_nodes.items() if k.startswith("/plan/lidar/")}
        assert "/plan/lidar/hits" in nodes
        scene.draw_plan(b)  # same scan: the lidar nodes stay, untouched
        assert {k: scene._plan_nodes[k] for k in nodes} == nodes
        scene.draw_plan(c)  # new scan: the nodes show it (updated in place)
        hits = scene._plan_nodes["/plan/lidar/hits"].points
        sx, sz = c.scan.sensor_xz_m
        world = c.scan.angles_rad + c.scan.pitch_rad
        ok = np.isfinite(c.scan.ranges_m)
        r = c.scan.ranges_m[ok]
        want = np.column_stack([sx + r * np.cos(world[ok]), 0 * r, sz + r * np.sin(world[ok])])
        np.testing.assert_allclose(hits, want, rtol=1e-3, atol=1e-3)  # viser keeps float16
        label = scene._plan_nodes["/plan/lidar/detected"].text
        assert f"h0 = {c.scan.detection.height_m:.2f} m" in label
        # The jump's shoulder paths drawn in closed form agree with the trajectory's.
        traj = c.jump_trajectory
        t = np.linspace(0.0, float(traj.duration_s), 90)
        seg = scene._plan_nodes["/plan/shoulder_front"].points
        want = traj.shoulders(t)[:, 0:2] + np.array([c.jump_start_x_m, 0.0])
        np.testing.assert_allclose(seg[:, 0, [0, 2]], want[:-1], atol=1e-5)
    finally:
        server.stop()
