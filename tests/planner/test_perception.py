"""Lidar obstacle detection (paper Sec. III): accuracy, robustness, bad input.

References used here are independent of the code under test: a segment
ray caster written below (for the synthetic scans and for shapes that are
not boxes), the beam geometry (which beams straddle the face top), and plain
numpy statistics for the across-scan estimator.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.model import Obstacle
from planner.params import PerceptionParams
from planner.perception import (
    FLAG_FACE_NOT_VERTICAL,
    FLAG_TOP_NOT_SEEN,
    FLAG_TOP_SURFACE_SEEN,
    Detection,
    ObstacleEstimator,
    analyse_scan,
    detect_obstacle,
    iepf,
    sensor_in_world,
    synthetic_scan,
)

PARAMS = PerceptionParams()
COM_HEIGHT_M = 0.43  # nominal_touchdown_state(2.4).z_m ≈ 0.427
NOISE_M = 0.01
DROPOUT = 0.02


# --------------------------------------------------------------------------- references


def raycast_polygons(sensor_x, sensor_z, pitch, polygons, params=PARAMS):
    """Independent ray caster: ground plus closed polygons, one beam at a time."""
    edges = [((-1e3, 0.0), (1e3, 0.0))]
    for poly in polygons:
        for i in range(len(poly)):
            edges.append((poly[i], poly[(i + 1) % len(poly)]))
    angles = params.beam_angles_rad
    ranges = np.full(angles.size, np.nan)
    for k, ang in enumerate(angles):
        dx, dz = math.cos(ang + pitch), math.sin(ang + pitch)
        best = math.inf
        for (ax, az), (bx, bz) in edges:
            ex, ez = bx - ax, bz - az
            den = dx * ez - dz * ex
            if abs(den) < 1e-15:
                continue
            wx, wz = ax - sensor_x, az - sensor_z
            t = (wx * ez - wz * ex) / den  # along the ray
            u = (wx * dz - wz * dx) / den  # along the edge
            if t > 1e-12 and -1e-12 <= u <= 1.0 + 1e-12:
                best = min(best, t)
        if best <= params.max_range_m:
            ranges[k] = best
    return ranges, angles


def box_polygon(x_near, x_far, height):
    return [(x_near, 0.0), (x_near, height), (x_far, height), (x_far, 0.0)]


def sensor_pose(pitch_rad, com_height=COM_HEIGHT_M):
    return sensor_in_world(0.0, com_height, pitch_rad, PARAMS)


def top_bracket_half_width(distance, height, sensor_z, pitch):
    """Half the gap between the beams that pass just below and just above the top edge."""
    crossing = sensor_z + distance * np.tan(PARAMS.beam_angles_rad + pitch)
    k = int(np.searchsorted(crossing, height))
    return 0.5 * (crossing[k] - crossing[k - 1])


def scan_box(distance, height, pitch, *, depth=0.05, seed=0, noisy=False, com_height=COM_HEIGHT_M):
    sx, sz = sensor_pose(pitch, com_height)
    box = Obstacle(distance, height, depth)
    noise = (NOISE_M, DROPOUT) if noisy else (0.0, 0.0)
    return synthetic_scan(sx, sz, pitch, [box], PARAMS, *noise, seed=seed), sz


# --------------------------------------------------------------------------- parameters


def test_params_defaults_follow_the_paper():
    assert PARAMS.n_beams == 541  # +45° … −90° at 0.25° (Sec. III)
    angles = PARAMS.beam_angles_rad
    assert angles[0] == pytest.approx(-math.pi / 2) and angles[-1] == pytest.approx(math.pi / 4)
    assert np.diff(angles) == pytest.approx(np.full(540, math.radians(0.25)))


@pytest.mark.parametrize(
    "field, value",
    [
        ("fov_max_rad", -2.0),
        ("resolution_rad", 0.0),
        ("max_range_m", 0.05),
        ("range_jump_m", -1.0),
        ("split_threshold_m", math.nan),
        ("face_min_angle_rad", 0.1),
        ("track_window", 0),
        ("track_window", 2.5),
        ("sensor_x_in_body_m", math.inf),
    ],
)
def test_params_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        PerceptionParams(**{field: value})


# --------------------------------------------------------------------------- synthetic scans


@pytest.mark.parametrize("pitch_deg", [-15.0, 0.0, 10.0])
def test_synthetic_scan_matches_independent_raycaster(pitch_deg):
    pitch = math.radians(pitch_deg)
    sx, sz = 0.7, 0.45
    boxes = [(2.0, 2.05, 0.3), (3.5, 4.5, 0.6), (6.0, 6.2, 2.5)]
    ranges, angles = synthetic_scan(sx, sz, pitch, boxes, PARAMS)
    ref, ref_angles = raycast_polygons(sx, sz, pitch, [box_polygon(*b) for b in boxes])
    np.testing.assert_allclose(angles, ref_angles)
    np.testing.assert_array_equal(np.isnan(ranges), np.isnan(ref))
    np.testing.assert_allclose(ranges[~np.isnan(ref)], ref[~np.isnan(ref)], rtol=0, atol=1e-9)
    # An Obstacle is placed from the sensor x; a tuple is in world coordinates.
    same, _ = synthetic_scan(sx, sz, pitch, [Obstacle(1.3, 0.3), *boxes[1:]], PARAMS)
    np.testing.assert_allclose(same, ranges, equal_nan=True)


def test_synthetic_scan_noise_and_dropout_are_seeded():
    a1, _ = synthetic_scan(0.0, 0.4, 0.0, [], PARAMS, noise_m=0.01, dropout=0.2, seed=3)
    a2, _ = synthetic_scan(0.0, 0.4, 0.0, [], PARAMS, noise_m=0.01, dropout=0.2, seed=3)
    b, _ = synthetic_scan(0.0, 0.4, 0.0, [], PARAMS, noise_m=0.01, dropout=0.2, seed=4)
    clean, _ = synthetic_scan(0.0, 0.4, 0.0, [], PARAMS)
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(np.isnan(a1), np.isnan(b))
    hits = ~np.isnan(clean)
    dropped = np.isnan(a1) & hits
    assert 0.12 < dropped.sum() / hits.sum() < 0.28
    err = (a1 - clean)[hits & ~np.isnan(a1)]
    assert abs(err.std() - 0.01) < 0.002 and abs(err.mean()) < 0.002


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"sensor_z_m": 0.0}, "sensor_z_m"),
        ({"sensor_z_m": math.nan}, "sensor_z_m"),
        ({"pitch_rad": 2.0}, "pitch_rad"),
        ({"noise_m": -0.01}, "noise_m"),
        ({"dropout": 1.5}, "dropout"),
        ({"boxes": [(1.0, 0.5, 0.3)]}, "x_far_m"),
        ({"boxes": [(1.0, 1.5, -0.3)]}, "height_m"),
        ({"boxes": ["box"]}, "boxes"),
        ({"boxes": [(-0.5, 0.5, 1.0)]}, "inside"),
    ],
)
def test_synthetic_scan_rejects_bad_input(kwargs, match):
    args = {"sensor_x_m": 0.0, "sensor_z_m": 0.4, "pitch_rad": 0.0, "boxes": []}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        synthetic_scan(**args)


# --------------------------------------------------------------------------- IEPF


def test_iepf_splits_an_l_shape_at_its_corner():
    x = np.concatenate([np.linspace(0.0, 2.0, 21), np.full(10, 2.0)])
    z = np.concatenate([np.zeros(21), np.linspace(0.03, 0.3, 10)])
    assert iepf(x, z, 0.01) == [0, 20, 30]
    assert iepf(x[:1], z[:1], 0.01) == [0]
    assert iepf(x[:0], z[:0], 0.01) == []


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.lists(
        st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
        min_size=2,
        max_size=40,
    ),
    st.floats(0.001, 1.0),
)
def test_iepf_every_point_is_within_threshold_of_its_segment(pts, threshold):
    x, z = np.array(pts).T
    brk = iepf(x, z, threshold)
    assert brk[0] == 0 and brk[-1] == len(x) - 1 and brk == sorted(set(brk))
    for i, j in itertools.pairwise(brk):
        a, b = np.array([x[i], z[i]]), np.array([x[j], z[j]])
        d = b - a
        for k in range(i, j + 1):
            w = np.array([x[k], z[k]]) - a
            n = np.linalg.norm(d)
            dist = abs(d[0] * w[1] - d[1] * w[0]) / n if n > 0 else np.linalg.norm(w)
            assert dist <= threshold * (1 + 1e-9) + 1e-12


# --------------------------------------------------------------------------- noise-free accuracy

HEIGHTS = (0.10, 0.20, 0.275, 0.35, 0.45)
DISTANCES = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
PITCHES_DEG = (-15.0, -7.5, 0.0, 7.5, 15.0)


@pytest.mark.parametrize("height", HEIGHTS)
def test_noise_free_distance_and_height_within_1cm(height):
    """d0 within 1 cm everywhere; h0 within 1 cm where the beams are ≤ 2 cm apart on the face.

    A beam passing over the top edge bounds the height from above, the last
    one on the face from below; without a return from the top surface nothing
    in the scan tells where in that bracket the edge is, so the error bound is
    half the bracket (1.3 cm at 6 m). Up to 4 m the bracket is < 2 cm.
    """
    worst_d = worst_h = 0.0
    for distance in DISTANCES:
        for pitch_deg in PITCHES_DEG:
            pitch = math.radians(pitch_deg)
            (ranges, angles), sz = scan_box(distance, height, pitch)
            det = detect_obstacle(ranges, angles, pitch, PARAMS)
            case = f"h={height} d={distance} pitch={pitch_deg}"
            assert det is not None, case
            err_d = abs(det.distance_m - distance)
            err_h = abs(det.height_m - height)
            half = top_bracket_half_width(distance, height, sz, pitch)
            assert err_d <= 0.01, case
            assert err_h <= max(0.01, half + 1e-3), f"{case}: {err_h:.4f} > {half:.4f}"
            if distance <= 4.0:
                assert err_h <= 0.01, case
            assert det.top_seen and FLAG_FACE_NOT_VERTICAL not in det.flags, case
            worst_d, worst_h = max(worst_d, err_d), max(worst_h, err_h)
    print(f"h={height}: worst |d0 err| {worst_d * 100:.2f} cm, |h0 err| {worst_h * 100:.2f} cm")


@pytest.mark.parametrize("distance", [1.0, 2.0, 3.0])
def test_deep_box_height_read_off_its_top_surface(distance):
    for pitch_deg in (-10.0, 0.0, 10.0):
        pitch = math.radians(pitch_deg)
        (ranges, angles), _ = scan_box(distance, 0.3, pitch, depth=0.6)
        det = detect_obstacle(ranges, angles, pitch, PARAMS)
        assert det is not None and FLAG_TOP_SURFACE_SEEN in det.flags
        assert det.height_m == pytest.approx(0.3, abs=1e-3)
        assert det.distance_m == pytest.approx(distance, abs=1e-6)


def test_com_distance_uses_the_mounting_pose():
    pitch = math.radians(8.0)
    com_x, com_z = 1.2, 0.45
    sx, sz = sensor_in_world(com_x, com_z, pitch, PARAMS)
    # The face is 3 m ahead of the CoM: place it in world coordinates.
    ranges, angles = synthetic_scan(sx, sz, pitch, [(com_x + 3.0, com_x + 3.05, 0.3)], PARAMS)
    det = detect_obstacle(ranges, angles, pitch, PARAMS)
    assert det.com_distance_m == pytest.approx(3.0, abs=1e-9)
    assert det.distance_m == pytest.approx(com_x + 3.0 - sx, abs=1e-9)
    assert det.ground_line[1] == pytest.approx(-sz, abs=1e-9)
    obs = det.to_obstacle()
    assert (obs.distance_m, obs.height_m) == (det.com_distance_m, det.height_m)


# --------------------------------------------------------------------------- noisy scans

NOISY_CASES = [
    (h, d, p) for h in (0.10, 0.275, 0.45) for d in (1.0, 2.5, 4.0, 6.0) for p in (-15.0, 0.0, 15.0)
]


@pytest.mark.parametrize("height, distance, pitch_deg", NOISY_CASES)
def test_noisy_scans_statistics(height, distance, pitch_deg):
    """σ = 1 cm, 2 % drop-outs, 200 seeded scans, CoM height varying by ±3 cm."""
    pitch = math.radians(pitch_deg)
    com_heights = np.random.default_rng(7).uniform(0.40, 0.46, 200)
    err_h, err_d = [], []
    for seed in range(200):
        (ranges, angles), _ = scan_box(
            distance, height, pitch, seed=seed, noisy=True, com_height=com_heights[seed]
        )
        det = detect_obstacle(ranges, angles, pitch, PARAMS)
        if det is not None:
            err_h.append(det.height_m - height)
            err_d.append(det.distance_m - distance)
    rate = len(err_h) / 200
    mean_h, mean_d = np.abs(err_h).mean(), np.abs(err_d).mean()
    print(
        f"h={height} d={distance} pitch={pitch_deg}: rate {rate:.3f}, mean|h0 err| "
        f"{mean_h * 100:.2f} cm (bias {np.mean(err_h) * 100:+.2f}), "
        f"mean|d0 err| {mean_d * 100:.2f} cm"
    )
    assert mean_h <= 0.015
    assert mean_d <= 0.02
    assert rate >= (0.95 if distance <= 4.0 else 0.9)


def test_flat_ground_gives_no_detection():
    false = total = 0
    for pitch_deg in np.linspace(-15.0, 15.0, 7):
        pitch = math.radians(pitch_deg)
        sx, sz = sensor_pose(pitch)
        assert detect_obstacle(*synthetic_scan(sx, sz, pitch, [], PARAMS), pitch, PARAMS) is None
        for seed in range(200):
            scan = synthetic_scan(sx, sz, pitch, [], PARAMS, NOISE_M, DROPOUT, seed=seed)
            false += detect_obstacle(*scan, pitch, PARAMS) is not None
            total += 1
    print(f"flat ground: {false} detections in {total} noisy scans")
    assert false <= 0.01 * total


# --------------------------------------------------------------------------- scene cases


@pytest.mark.parametrize(
    "near, far",
    [
        ((2.0, 0.2), (3.5, 0.45)),  # the far one is taller: seen above the near one
        ((2.0, 0.4), (3.0, 0.2)),
        ((1.5, 0.15), (2.0, 0.3)),
        ((3.0, 0.3), (5.0, 1.0)),
    ],
)
@pytest.mark.parametrize("noisy", [False, True])
def test_two_obstacles_the_nearer_is_reported(near, far, noisy):
    pitch = math.radians(-5.0)
    sx, sz = sensor_pose(pitch)
    boxes = [Obstacle(*far), Obstacle(*near)]
    for seed in range(20 if noisy else 1):
        noise = (NOISE_M, DROPOUT) if noisy else (0.0, 0.0)
        det = detect_obstacle(*synthetic_scan(sx, sz, pitch, boxes, PARAMS, *noise, seed), pitch)
        assert det is not None
        assert det.distance_m == pytest.approx(near[0], abs=0.03)
        assert det.height_m == pytest.approx(near[1], abs=0.03)


def test_obstacle_beyond_the_far_cut_is_ignored():
    pitch = 0.0
    sx, sz = sensor_pose(pitch)
    for distance in (PARAMS.max_distance_m + 0.2, 9.0, 15.0):
        scan = synthetic_scan(sx, sz, pitch, [Obstacle(distance, 0.4)], PARAMS)
        analysis = analyse_scan(*scan, pitch, PARAMS)
        assert analysis.detection is None
        assert analysis.raw_points[: analysis.n_kept, 0].max() <= PARAMS.max_distance_m
    # A shorter cut drops an obstacle that the default reports.
    scan = synthetic_scan(sx, sz, pitch, [Obstacle(5.0, 0.4)], PARAMS)
    assert detect_obstacle(*scan, pitch, PARAMS) is not None
    assert detect_obstacle(*scan, pitch, PerceptionParams(max_distance_m=4.5)) is None


@pytest.mark.parametrize("pitch_deg", [-10.0, 0.0, 10.0])
def test_wall_taller_than_the_highest_beam_is_flagged(pitch_deg):
    pitch = math.radians(pitch_deg)
    sx, sz = sensor_pose(pitch)
    distance = 1.0
    det = detect_obstacle(*synthetic_scan(sx, sz, pitch, [Obstacle(distance, 2.0)], PARAMS), pitch)
    assert det is not None and FLAG_TOP_NOT_SEEN in det.flags and not det.top_seen
    highest = sz + distance * math.tan(PARAMS.fov_max_rad + pitch)  # the top beam's hit
    assert det.height_m == pytest.approx(highest, abs=1e-3)
    assert det.height_m < 2.0
    assert det.distance_m == pytest.approx(distance, abs=1e-6)


@pytest.mark.parametrize("lean_deg", [-20.0, 25.0])
def test_face_that_is_not_vertical(lean_deg):
    """A trapezoid whose face leans (positive: top away), scanned by the test's ray caster."""
    pitch = math.radians(-3.0)
    sx, sz = 0.0, 0.45
    base, height = 2.0, 0.3
    top = base + height * math.tan(math.radians(lean_deg))
    poly = [(base, 0.0), (top, height), (top + 0.3, height), (top + 0.3, 0.0)]
    ranges, angles = raycast_polygons(sx, sz, pitch, [poly])
    det = detect_obstacle(ranges, angles, pitch, PARAMS)
    assert det is not None and FLAG_FACE_NOT_VERTICAL in det.flags
    assert math.degrees(det.face_tilt_rad) == pytest.approx(lean_deg, abs=0.5)
    assert det.distance_m == pytest.approx(min(base, top), abs=0.01)
    assert det.height_m == pytest.approx(height, abs=0.01)


def test_detection_carries_points_and_segments_for_drawing():
    pitch = 0.0
    (ranges, angles), sz = scan_box(3.0, 0.3, pitch)
    analysis = analyse_scan(ranges, angles, pitch, PARAMS)
    det = analysis.detection
    assert isinstance(det, Detection) and analysis.reason == ""
    assert det.points.ndim == 2 and det.points.shape[1] == 2
    assert det.segments.shape[1:] == (2, 2) and len(det.segments) >= 2
    # The ground segments lie on z = −sensor height, the face segment at x = 3 m.
    for i in det.ground_segments:
        assert np.abs(det.segments[i][:, 1] + sz).max() < 0.02
    face = det.segments[det.face_segments[-1]]
    assert np.abs(face[:, 0] - 3.0).max() < 0.03
    np.testing.assert_allclose(det.face_segment_m, [[3.0, -sz], [3.0, det.face_top_m[1]]])
    assert analysis.solve_time_s > 0.0


# --------------------------------------------------------------------------- bad input


def test_malformed_scans_raise():
    ranges, angles = synthetic_scan(0.0, 0.4, 0.0, [], PARAMS)
    with pytest.raises(ValueError, match="same length"):
        detect_obstacle(ranges[:-1], angles, 0.0)
    with pytest.raises(ValueError, match="empty"):
        detect_obstacle([], [], 0.0)
    with pytest.raises(ValueError, match="1-D"):
        detect_obstacle(ranges.reshape(1, -1), angles.reshape(1, -1), 0.0)
    with pytest.raises(ValueError, match="numbers"):
        detect_obstacle(["a"] * 3, [0.0, 0.1, 0.2], 0.0)
    with pytest.raises(ValueError, match="angles_rad"):
        detect_obstacle(ranges, np.where(angles > 0, np.nan, angles), 0.0)
    with pytest.raises(ValueError, match="angles_rad"):
        detect_obstacle(ranges, angles * 3.0, 0.0)
    for pitch in (math.nan, math.inf, 2.0, "up"):
        with pytest.raises(ValueError, match="pitch_rad"):
            detect_obstacle(ranges, angles, pitch)


def test_scans_without_returns_give_none():
    angles = PARAMS.beam_angles_rad
    for ranges in (
        np.full(angles.size, np.nan),  # all drop-outs
        np.full(angles.size, np.inf),  # nothing in range
        np.full(angles.size, 0.01),  # error codes below the minimum range
        np.full(angles.size, -1.0),
        np.full(angles.size, 50.0),  # beyond the maximum range
    ):
        analysis = analyse_scan(ranges, angles, 0.0)
        assert analysis.detection is None and analysis.reason
    assert detect_obstacle([1.0], [0.0], 0.0) is None
    assert detect_obstacle([1.0, 2.0], [0.0, 0.1], 0.0) is None


def test_beam_order_does_not_matter():
    pitch = math.radians(4.0)
    (ranges, angles), _ = scan_box(2.5, 0.3, pitch, seed=2, noisy=True)
    ref = detect_obstacle(ranges, angles, pitch)
    rev = detect_obstacle(ranges[::-1], angles[::-1], pitch)
    perm = np.random.default_rng(0).permutation(angles.size)
    shuffled = detect_obstacle(ranges[perm], angles[perm], pitch)
    for det in (rev, shuffled):
        assert (det.distance_m, det.height_m) == (ref.distance_m, ref.height_m)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.floats(0.05, 10.0),
        ),
        min_size=1,
        max_size=80,
    ),
    st.floats(-1.5, 1.5),
)
def test_garbage_ranges_never_crash(values, pitch):
    ranges = np.resize(np.array(values, dtype=float), PARAMS.n_beams)
    det = detect_obstacle(ranges, PARAMS.beam_angles_rad, pitch)
    if det is not None:
        assert math.isfinite(det.distance_m) and math.isfinite(det.height_m)
        assert det.distance_m > 0.0 and det.height_m >= PARAMS.min_segment_length_m
        assert np.isfinite(det.points).all() and np.isfinite(det.segments).all()


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    st.floats(0.5, 6.5),
    st.floats(0.06, 1.5),
    st.floats(-0.3, 0.3),
    st.floats(0.2, 0.7),
    st.integers(0, 10_000),
)
def test_random_scenes_never_misreport_a_box(distance, height, pitch, com_height, seed):
    """A detection, when a noisy scan gives one, is near the box and no taller than it.

    Scans may give none here (boards under 10 cm, boxes within a metre): how often the
    box is detected is the next test's.
    """
    sx, sz = sensor_in_world(0.0, com_height, pitch, PARAMS)
    scan = synthetic_scan(sx, sz, pitch, [Obstacle(distance, height)], PARAMS, 0.01, 0.02, seed)
    det = detect_obstacle(*scan, pitch)
    if det is not None:
        assert abs(det.distance_m - distance) < 0.1
        assert det.height_m <= height + 0.05 or not det.top_seen


def test_random_noisy_scenes_are_detected():
    """1000 seeded random scenes (10-150 cm boxes 0.5-6.5 m ahead, pitch ±0.3 rad, sensor
    0.2-0.7 m high, σ = 1 cm, 2 % drop-outs): at least 99 % are detected, each accurately.

    Measured: 99.74 % of 30000 such scenes; the misses are boxes within ~1 m (and 2 in
    10^4 beyond 4.9 m).
    """
    rng = np.random.default_rng(2024)
    detected = 0
    for _ in range(1000):
        distance, height = rng.uniform(0.5, 6.5), rng.uniform(0.10, 1.5)
        pitch, com_height = rng.uniform(-0.3, 0.3), rng.uniform(0.2, 0.7)
        sx, sz = sensor_in_world(0.0, com_height, pitch, PARAMS)
        box = [Obstacle(distance, height)]
        scan = synthetic_scan(sx, sz, pitch, box, PARAMS, NOISE_M, DROPOUT, int(rng.integers(1e9)))
        det = detect_obstacle(*scan, pitch)
        if det is None:
            continue
        detected += 1
        assert abs(det.distance_m - distance) < 0.1
        assert det.height_m <= height + 0.05 or not det.top_seen
    assert detected >= 990, detected


# --------------------------------------------------------------------------- across scans


def approach_scans(height=0.275, start_m=6.0, stop_m=1.5, speed=2.4, seed=0):
    """Scans every 25 ms while bounding towards a box: pitch ±8° and CoM ±2 cm at 3 Hz."""
    rng = np.random.default_rng(seed)
    face_x = start_m
    t = 0.0
    while face_x - speed * t > stop_m:
        com_x = speed * t
        pitch = math.radians(8.0) * math.sin(2 * math.pi * 3.0 * t)
        com_z = COM_HEIGHT_M + 0.02 * math.sin(2 * math.pi * 3.0 * t + 1.0)
        sx, sz = sensor_in_world(com_x, com_z, pitch, PARAMS)
        box = (face_x, face_x + 0.05, height)
        seed = int(rng.integers(1e9))
        scan = synthetic_scan(sx, sz, pitch, [box], PARAMS, NOISE_M, DROPOUT, seed)
        yield com_x, pitch, scan
        t += 0.025


def test_estimator_tracks_an_obstacle_while_running():
    height, face_x = 0.275, 6.0
    est = ObstacleEstimator(PARAMS)
    heights, faces = [], []
    estimate = None
    for com_x, pitch, scan in approach_scans(height, face_x):
        det = detect_obstacle(*scan, pitch, PARAMS)
        estimate = est.update(det, com_x)
        if det is not None:
            heights.append(det.height_m)
            faces.append(com_x + det.com_distance_m)
    heights, faces = np.array(heights), np.array(faces)
    window = PARAMS.track_window
    print(
        f"per-scan h0 for a 27.5 cm box: {heights.mean() * 100:.1f} ± {heights.std() * 100:.1f} cm"
        f" over {heights.size} scans (paper: 28.1 ± 1.6 cm); estimate "
        f"{estimate.height_m * 100:.1f} ± {estimate.height_spread_m * 100:.1f} cm"
    )
    # The estimate is the mean and sample std of the last `window` (all consistent) detections.
    assert estimate.count == window
    assert estimate.height_m == pytest.approx(heights[-window:].mean(), abs=1e-12)
    assert estimate.height_spread_m == pytest.approx(heights[-window:].std(ddof=1), abs=1e-12)
    assert estimate.face_x_m == pytest.approx(faces[-window:].mean(), abs=1e-12)
    # Consistent with the motion: the face stays put in the odometry frame.
    assert estimate.face_x_m == pytest.approx(face_x + 0.0, abs=0.01)
    assert abs(estimate.height_m - height) < 0.01
    assert est.spread == (estimate.distance_spread_m, estimate.height_spread_m)
    assert estimate.distance_spread_m < 0.02
    assert estimate.top_seen


def test_estimator_rejects_outliers_and_switches_to_a_new_obstacle():
    params = PerceptionParams(track_window=5, track_switch_count=3)
    est = ObstacleEstimator(params)

    def det(distance, height):
        return Detection(
            distance_m=distance, height_m=height, com_distance_m=distance, face_top_m=(0, 0),
            face_tilt_rad=0.0, ground_line=(0.0, -0.4), flags=(), points=np.zeros((0, 2)),
            segments=np.zeros((0, 2, 2)), ground_segments=(), face_segments=(),
            face_segment_m=np.zeros((2, 2)), pitch_rad=0.0,
        )  # fmt: skip

    assert est.estimate is None and est.spread is None
    for i in range(5):
        est.update(det(4.0 - 0.1 * i, 0.30 + 0.001 * i), com_x_m=0.1 * i)  # face at x = 4 m
    first = est.estimate
    assert first.face_x_m == pytest.approx(4.0) and first.distance_m == pytest.approx(3.6)
    est.update(det(1.0, 0.30), com_x_m=0.5)  # one spurious nearer detection: held back
    assert est.estimate.face_x_m == pytest.approx(4.0)
    assert est.estimate.distance_m == pytest.approx(3.5)  # shifted by odometry
    est.update(None, com_x_m=0.6)  # a scan without detection keeps the track
    assert est.estimate.count == 5 and est.estimate.distance_m == pytest.approx(3.4)
    for i in range(3):  # a consistent new obstacle replaces the track
        est.update(det(2.0 - 0.1 * i, 0.40), com_x_m=0.7 + 0.1 * i)
    assert est.estimate.face_x_m == pytest.approx(2.7)
    assert est.estimate.height_m == pytest.approx(0.40) and est.estimate.count == 3
    est.reset()
    assert est.estimate is None
    with pytest.raises(ValueError, match="com_x_m"):
        est.update(None, math.nan)


@pytest.mark.parametrize("leg_bottom", [0.0, 0.08])
def test_a_leg_in_the_lowest_beams_does_not_hide_the_obstacle(leg_bottom):
    """A shank just ahead of the lidar (standing, or swinging above the ground)."""
    pitch = math.radians(-4.0)
    sx, sz = sensor_pose(pitch)
    leg = [(sx + 0.03, leg_bottom), (sx + 0.06, leg_bottom), (sx + 0.06, 0.3), (sx + 0.03, 0.3)]
    obstacle = box_polygon(sx + 3.0, sx + 3.05, 0.3)
    ranges, angles = raycast_polygons(sx, sz, pitch, [leg, obstacle])
    assert np.nanmin(ranges) < 0.3  # the leg is in view
    det = detect_obstacle(ranges, angles, pitch, PARAMS)
    assert det is not None
    assert det.distance_m == pytest.approx(3.0, abs=0.01)
    assert det.height_m == pytest.approx(0.3, abs=0.01)


@pytest.mark.parametrize("depth", [0.05, 0.2, 0.4])
@pytest.mark.parametrize("distance", [0.6, 1.0, 2.0])
def test_the_depth_bound_is_an_upper_bound_that_tightens_as_the_box_nears(depth, distance):
    # Noise-free ray casting of a 30 cm box from a lidar 44 cm up: the first beam over the face
    # that misses the top bounds the far edge; it is never short, and near the box it is tight.
    r, a = synthetic_scan(0.0, 0.44, 0.0, [Obstacle(distance, 0.30, depth)])
    det = detect_obstacle(r, a, 0.0)
    assert det is not None
    assert det.depth_bound_m >= depth - 1e-6
    # Beyond the face, the beam just over the corner descends (0.44 − 0.30) / d per metre and
    # passes at most d · 0.25° above it, and the plane is taken at the highest face hit, up to
    # as much below the top: it meets that plane within twice that over the slope.
    spacing = distance * math.radians(0.25)
    assert det.depth_bound_m <= depth + 2.0 * spacing * distance / 0.14 + 0.01
    # The farthest top return is a lower bound; at 1 m or nearer some beam hits a deep top.
    assert det.depth_seen_m <= depth + 1e-6
    if distance <= 1.0 and depth >= 0.2:
        assert det.depth_seen_m > 0.0


@pytest.mark.parametrize("height", [0.30, 0.34])
@pytest.mark.parametrize("distance", [1.4, 3.0, 5.0, 6.8])
def test_the_next_box_is_not_read_as_more_of_this_top(height, distance):
    # A board with a box of the same height 4 m beyond it: from 5-7 m the beams over the
    # board's top land metres apart, and the one that hit the next box's face near its top
    # was taken for more of the board's top (a 5 cm board seen 4 m deep: the loop planned a
    # deep box). Both bounds must still hold, at every pitch the bound sweeps through.
    boxes = [Obstacle(distance, height, 0.05), Obstacle(distance + 4.05, height, 0.05)]
    for pitch in (-0.1, -0.05, 0.0, 0.05, 0.1):
        for sensor_z in (0.40, 0.44):
            r, a = synthetic_scan(0.0, sensor_z, pitch, boxes, noise_m=0.01, seed=1)
            det = detect_obstacle(r, a, pitch)
            if det is None:
                continue
            assert det.distance_m == pytest.approx(distance, abs=0.05)
            assert det.depth_seen_m <= 0.05 + 0.02, (pitch, sensor_z)  # 2 noise σ past the edge
            assert det.depth_bound_m >= 0.05 - 0.02, (pitch, sensor_z)


@pytest.mark.parametrize(("height", "distance"), [(0.30, 2.0), (0.38, 1.0)])
def test_a_deep_top_is_still_seen_deep_from_the_decision(height, distance):
    # The loop's deep trigger needs beams 12 cm along a 40 cm top from ~1-2 m.
    r, a = synthetic_scan(0.0, 0.44, -0.05, [Obstacle(distance, height, 0.40)], noise_m=0.01)
    det = detect_obstacle(r, a, -0.05)
    assert det is not None and 0.12 <= det.depth_seen_m <= 0.40 + 0.02


def test_a_top_above_the_lidar_is_not_bounded():
    r, a = synthetic_scan(0.0, 0.44, 0.0, [Obstacle(1.0, 0.46, 0.05)])
    det = detect_obstacle(r, a, 0.0)
    assert det is not None and det.depth_bound_m == math.inf and det.depth_seen_m == 0.0
