"""Lidar: beam layout, hits against independent ray–box/plane geometry, noise and seeds."""

import math

import numpy as np
import pytest

from planner.model import Obstacle
from sim import constants as C
from sim.lidar import LidarParams
from sim.simulator import Simulator


def _expected_ranges(origin, pitch, angles, box_x0, box_x1, box_h, max_range):
    """Ray casting by hand: the floor z = 0 and an axis-aligned box (slab method)."""
    out = np.full(angles.size, np.nan)
    for i, a in enumerate(angles + pitch):
        dx, dz = math.cos(a), math.sin(a)
        best = math.inf
        if dz < 0.0:
            best = -origin[1] / dz
        # Slabs in x and z (the box spans y fully).
        t0, t1 = -math.inf, math.inf
        for o, d, lo, hi in ((origin[0], dx, box_x0, box_x1), (origin[1], dz, 0.0, box_h)):
            if abs(d) < 1e-12:
                if not lo <= o <= hi:
                    t0, t1 = math.inf, -math.inf
                continue
            ta, tb = sorted(((lo - o) / d, (hi - o) / d))
            t0, t1 = max(t0, ta), min(t1, tb)
        if t0 <= t1 and t0 > 0.0:
            best = min(best, t0)
        if best <= max_range:
            out[i] = best
    return out


@pytest.fixture(scope="module")
def bounding_sim():
    sim = Simulator(seed=3)
    sim.reset(2.4)
    sim.run(1.5)  # steady bound
    return sim


def test_beam_layout():
    p = LidarParams()
    a = np.rad2deg(p.angles_rad)
    assert a.size == 541
    assert a[0] == pytest.approx(45.0) and a[-1] == pytest.approx(-90.0)
    assert np.diff(a) == pytest.approx(np.full(540, -0.25))


def test_box_at_three_metres_hits_agree_with_geometry(bounding_sim):
    sim = bounding_sim
    lidar_x = float(sim.data.site_xpos[sim.model.site(C.LIDAR_SITE).id][0])
    box = Obstacle(distance_m=3.0, height_m=0.3, depth_m=0.05)
    sim.place_obstacles([box], relative_to_x_m=lidar_x)
    scan = sim.scan()
    x0 = lidar_x + 3.0
    expected = _expected_ranges(
        scan.origin_m, scan.pitch_rad, scan.angles_rad, x0, x0 + 0.05, 0.3, 30.0
    )
    hit = ~np.isnan(expected)
    assert np.array_equal(hit, ~np.isnan(scan.true_ranges_m))
    np.testing.assert_allclose(scan.true_ranges_m[hit], expected[hit], atol=1e-6)
    # Points on the box's near face: at x0 and up to its top; the highest is within the
    # angular resolution (0.25° at ~3 m ≈ 1.3 cm) of the 0.3 m top.
    box_geom = sim.model.geom(C.obstacle_geom(0)).id
    on_box = scan.geom_ids == box_geom
    assert on_box.sum() >= 10
    pts = scan.origin_m + scan.true_ranges_m[:, None] * np.column_stack(
        (np.cos(scan.angles_rad + scan.pitch_rad), np.sin(scan.angles_rad + scan.pitch_rad))
    )
    # Each point on the box lies on its near face (x = x0) or, when the robot pitches
    # nose-down enough for the top beam to reach it, on its top (z = 0.3, within the depth).
    on_face = np.abs(pts[:, 0] - x0) <= 1e-6
    on_top = (np.abs(pts[:, 1] - 0.3) <= 1e-6) & (pts[:, 0] >= x0 - 1e-6)
    on_top &= pts[:, 0] <= x0 + 0.05 + 1e-6
    assert np.all((on_face | on_top)[on_box])
    face = pts[on_box & on_face]
    assert 0.3 - 0.02 <= face[:, 1].max() <= 0.3 + 1e-9
    # Everything else is the floor: the robot never sees itself.
    floor = sim.model.geom(C.FLOOR_GEOM).id
    assert set(np.unique(scan.geom_ids[hit])) <= {floor, box_geom}
    # Measured ranges: ground truth plus ~1 cm noise.
    err = scan.ranges_m[hit] - scan.true_ranges_m[hit]
    assert 0.005 < np.std(err) < 0.015
    assert np.all(np.abs(err) < 0.06)
    # The world points from the scan's own helper agree.
    np.testing.assert_allclose(scan.points_world()[hit], pts[hit], atol=0.06)
    sim.place_obstacles([])


def test_removed_and_resized_obstacles(bounding_sim):
    sim = bounding_sim
    lidar_x = float(sim.data.site_xpos[sim.model.site(C.LIDAR_SITE).id][0])
    box_geom = sim.model.geom(C.obstacle_geom(0)).id
    sim.place_obstacles([Obstacle(2.0, 0.5, 0.2)], relative_to_x_m=lidar_x)
    tall = sim.scan()
    assert np.any(tall.geom_ids == box_geom)
    top = np.nanmax(tall.points_world()[tall.geom_ids == box_geom][:, 1])
    assert top == pytest.approx(0.5, abs=0.05)
    sim.place_obstacles([])
    assert not np.any(sim.scan().geom_ids == box_geom)


def test_noise_dropout_and_seed():
    sim = Simulator(lidar_params=LidarParams(noise_m=0.02, dropout=0.3), seed=5)
    a = sim.scan()
    sim.reset(seed=5)
    b = sim.scan()
    np.testing.assert_array_equal(a.ranges_m, b.ranges_m)  # same seed, same scan
    sim.reset(seed=6)
    c = sim.scan()
    assert not np.array_equal(np.nan_to_num(a.ranges_m), np.nan_to_num(c.ranges_m))
    valid = ~np.isnan(a.true_ranges_m)
    dropped = np.isnan(a.ranges_m[valid]).mean()
    assert 0.2 < dropped < 0.4
    err = (a.ranges_m - a.true_ranges_m)[valid & ~np.isnan(a.ranges_m)]
    assert np.std(err) == pytest.approx(0.02, rel=0.25)


def test_misses_are_nan():
    sim = Simulator(lidar_params=LidarParams(noise_m=0.0))
    scan = sim.scan()
    up = scan.angles_rad + scan.pitch_rad > 0.0  # beams above the horizon see nothing
    assert np.all(np.isnan(scan.ranges_m[up]))
    assert np.all(np.isfinite(scan.ranges_m[~up & (scan.angles_rad < -0.2)]))


def test_lidar_params_validation():
    with pytest.raises(ValueError, match="dropout"):
        LidarParams(dropout=1.5)
    with pytest.raises(ValueError, match="n_beams"):
        LidarParams(n_beams=1)


def test_detect_obstacle_on_a_scan_from_the_bounding_robot(bounding_sim):
    """Once planner.perception lands: h0 within 2 cm, d0 within the lidar's resolution."""
    perception = pytest.importorskip("planner.perception")
    sim = bounding_sim
    lidar_x = float(sim.data.site_xpos[sim.model.site(C.LIDAR_SITE).id][0])
    sim.place_obstacles([Obstacle(3.0, 0.3)], relative_to_x_m=lidar_x)
    scan = sim.scan()
    det = perception.detect_obstacle(scan.ranges_m, scan.angles_rad, scan.pitch_rad)
    sim.place_obstacles([])
    assert det is not None
    assert det.height_m == pytest.approx(0.3, abs=0.02)
    assert det.distance_m == pytest.approx(3.0, abs=0.05)
