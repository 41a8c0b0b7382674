"""Scans in and pre-processed points out: the first three steps of the detection.

1. :func:`valid_beams` and :func:`correct_pitch`: the valid returns, rotated into
   world-aligned axes with their origin at the lidar.
2. :func:`contiguous_count`: the scan is cut at the first range jump and at the
   far-distance cut.
3. :func:`cluster`: runs of points spanning a small tolerance across the beams are
   averaged, which shrinks the input of the segmentation and its noise.

Also here: the scan's validation (:func:`as_scan`), the lidar's world position
(:func:`sensor_in_world`) and the ray-cast :func:`synthetic_scan` of flat ground
plus boxes that tests, benchmarks and the studio's planning preview use.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from planner.model import Obstacle
from planner.params import PerceptionParams, check_finite, check_range

MAX_PITCH_RAD = math.pi / 2.0
_CLUSTER_BREAK = 3.0  # a step this many cluster tolerances long starts a new cluster


def sensor_in_world(
    com_x_m: float, com_z_m: float, pitch_rad: float, params: PerceptionParams = PerceptionParams()
) -> tuple[float, float]:
    """World position of the lidar origin for a CoM position and body pitch.

    Args:
        com_x_m: CoM horizontal position.
        com_z_m: CoM height.
        pitch_rad: Body pitch, positive nose-up.
        params: Gives the sensor's mounting pose on the body.

    Returns:
        (x, z) of the lidar origin in the world.
    """
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    bx, bz = params.sensor_x_in_body_m, params.sensor_z_in_body_m
    return com_x_m + c * bx - s * bz, com_z_m + s * bx + c * bz


def as_scan(
    ranges_m: Sequence[float] | np.ndarray, angles_rad: Sequence[float] | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a scan and return it sorted by increasing beam angle."""
    try:
        r = np.asarray(ranges_m, dtype=float)
        a = np.asarray(angles_rad, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"ranges_m and angles_rad must be 1-D arrays of numbers, got {ranges_m!r} and "
            f"{angles_rad!r}"
        ) from None
    if r.ndim != 1 or a.ndim != 1:
        raise ValueError(f"ranges_m and angles_rad must be 1-D, got shapes {r.shape} and {a.shape}")
    if r.size == 0:
        raise ValueError("ranges_m must hold at least one beam, got an empty scan")
    if r.shape != a.shape:
        raise ValueError(
            f"ranges_m and angles_rad must have the same length, got {r.size} and {a.size}"
        )
    if not (-math.pi <= a.min() and a.max() <= math.pi):  # NaN fails both
        raise ValueError(f"angles_rad must be finite and in [-pi, pi], got {a!r}")
    if r.size > 1:
        step = a[1:] - a[:-1]
        if not step.min() > 0.0:
            if step.max() < 0.0:
                r, a = r[::-1], a[::-1]
            else:
                order = np.argsort(a, kind="stable")
                r, a = r[order], a[order]
    return r, a


_BEAM_CACHE: list[tuple[np.ndarray, np.ndarray]] = []


def beam_directions(a: np.ndarray) -> np.ndarray:
    """Unit beam directions cos + i·sin of the angles, cached for the usual fixed array."""
    if _BEAM_CACHE:
        angles, unit = _BEAM_CACHE[0]
        if angles.size == a.size and (angles == a).all():
            return unit
    unit = np.exp(1j * a)
    _BEAM_CACHE[:] = [(a.copy(), unit)]
    return unit


@dataclass(frozen=True, eq=False)
class Returns:
    """The valid returns of one scan, pitch-corrected (step 1).

    Attributes:
        angles: Every beam's angle in the sensor frame, ascending.
        beam: Indices into ``angles`` of the valid returns.
        ranges: Their ranges.
        hit: Their points as complex numbers x + i·z, lidar origin, world-aligned axes.
        raw: (n, 2) float view of ``hit``.
    """

    angles: np.ndarray
    beam: np.ndarray
    ranges: np.ndarray
    hit: np.ndarray
    raw: np.ndarray


def valid_beams(r: np.ndarray, p: PerceptionParams) -> np.ndarray:
    """Indices of the beams with a return in range (NaN compares False, so it drops out)."""
    return np.flatnonzero((r >= p.min_range_m) & (r <= p.max_range_m))


def correct_pitch(r: np.ndarray, a: np.ndarray, beam: np.ndarray, pitch: float) -> Returns:
    """Step 1: rotate the valid returns by the body pitch (world angle = beam angle + pitch)."""
    rv = r[beam]
    # Points as complex numbers x + i·z: the pitch rotation is one multiplication.
    hit = rv * beam_directions(a)[beam] * complex(math.cos(pitch), math.sin(pitch))
    raw = hit.view(float).reshape(-1, 2)  # (n, 2) view of the same memory
    return Returns(a, beam, rv, hit, raw)


def contiguous_count(ret: Returns, p: PerceptionParams) -> tuple[int, np.ndarray]:
    """Step 2: how many returns precede the first range jump (per beam skipped) or the far cut.

    Returns:
        (m, range_step): the count kept, and the range steps between successive returns.
    """
    rv, beam = ret.ranges, ret.beam
    range_step = np.abs(rv[1:] - rv[:-1])
    jump = range_step > p.range_jump_m * (beam[1:] - beam[:-1])
    k = int(np.argmax(jump))
    m = k + 1 if jump[k] else beam.size
    far = ret.raw[:m, 0] > p.max_distance_m
    k = int(np.argmax(far))
    if far[k]:
        m = k
    return m, range_step


def cluster(
    ret: Returns, m: int, range_step: np.ndarray, p: PerceptionParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 3: average runs of the first m returns spanning ``cluster_tolerance_m``.

    The span is measured across the beams (r · Δangle, which range noise cannot
    inflate, unlike the path length between noisy points), and runs break at range
    steps of a few tolerances (sparse ground far away, gaps); a shorter break would
    isolate noise outliers.

    Returns:
        (bounds, counts, points): cluster c holds returns bounds[c] : bounds[c + 1]
        (counts[c] of them, as floats), and (k, 2) the cluster means.
    """
    rv = ret.ranges
    beam_angle = ret.angles[ret.beam[:m]]
    across = np.empty(m)
    across[0] = 0.0
    np.cumsum(rv[1:m] * (beam_angle[1:] - beam_angle[:-1]), out=across[1:])
    cell = (across * (1.0 / p.cluster_tolerance_m)).astype(np.int64)
    first = np.empty(m, dtype=bool)
    first[0] = True
    np.not_equal(cell[1:], cell[:-1], out=first[1:])
    first[1:] |= range_step[: m - 1] > _CLUSTER_BREAK * p.cluster_tolerance_m
    starts = np.flatnonzero(first)
    bounds = np.append(starts, m)
    counts = (bounds[1:] - bounds[:-1]).astype(float)
    points = (np.add.reduceat(ret.hit[:m], starts) / counts).view(float).reshape(-1, 2)
    return bounds, counts, points


# --------------------------------------------------------------------------- synthetic scans

Box = Obstacle | tuple[float, float, float]


def _boxes_in_world(boxes: Iterable[Box], sensor_x: float) -> np.ndarray:
    """Convert boxes to rows (x_near, x_far, height) in world coordinates."""
    rows = []
    for i, box in enumerate(boxes):
        if isinstance(box, Obstacle):
            near = sensor_x + box.distance_m
            rows.append((near, near + box.depth_m, box.height_m))
            continue
        try:
            near, far_, height = (float(v) for v in box)
        except (TypeError, ValueError):
            raise ValueError(
                f"boxes[{i}] must be an Obstacle or (x_near_m, x_far_m, height_m), got {box!r}"
            ) from None
        check_finite(f"boxes[{i}].x_near_m", near)
        check_range(f"boxes[{i}].x_far_m", far_, near, math.inf, low_open=True)
        check_range(f"boxes[{i}].height_m", height, 0.0, math.inf, low_open=True)
        rows.append((near, far_, height))
    return np.array(rows, dtype=float).reshape(-1, 3)


def synthetic_scan(
    sensor_x_m: float,
    sensor_z_m: float,
    pitch_rad: float,
    boxes: Iterable[Box] = (),
    params: PerceptionParams = PerceptionParams(),
    noise_m: float = 0.0,
    dropout: float = 0.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast a planar scan of flat ground (z = 0) plus axis-aligned boxes.

    Args:
        sensor_x_m: World x of the lidar origin.
        sensor_z_m: Height of the lidar origin above the ground, > 0.
        pitch_rad: Body pitch (the scan plane's tilt), positive nose-up.
        boxes: Boxes standing on the ground, each either an
            :class:`~planner.model.Obstacle`, whose ``distance_m`` is measured
            horizontally **from the sensor** to the near face, or a tuple
            ``(x_near_m, x_far_m, height_m)`` in **world** coordinates.
        params: Beam geometry (field of view, resolution, range limits).
        noise_m: Standard deviation of the Gaussian range noise.
        dropout: Probability that a beam returns nothing (NaN).
        seed: Seed of the noise and drop-out generator.

    Returns:
        ``(ranges_m, angles_rad)``: one range per beam, NaN where there is no
        return (nothing within ``max_range_m``, or a drop-out), and the beam
        angles in the sensor frame from the lowest (−90°) up.

    Raises:
        ValueError: For a non-finite pose, a sensor at or below the ground or
            inside a box, a malformed box, negative noise or a drop-out
            probability outside [0, 1].
    """
    sx = check_finite("sensor_x_m", sensor_x_m)
    sz = check_range("sensor_z_m", sensor_z_m, 0.0, math.inf, low_open=True)
    pitch = check_range("pitch_rad", pitch_rad, -MAX_PITCH_RAD, MAX_PITCH_RAD)
    sigma = check_range("noise_m", noise_m, 0.0, math.inf)
    p_drop = check_range("dropout", dropout, 0.0, 1.0)
    world = _boxes_in_world(boxes, sx)
    inside = (world[:, 0] < sx) & (sx < world[:, 1]) & (sz < world[:, 2])
    if inside.any():
        raise ValueError(f"the sensor at ({sx:g}, {sz:g}) m is inside box {world[inside][0]}")

    angles = params.beam_angles_rad
    phi = angles + pitch
    c, s = np.cos(phi), np.sin(phi)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where(s < 0.0, -sz / s, np.inf)  # ground plane
        if world.shape[0]:
            # Slab method, beams × boxes. A direction component of exactly 0 gives
            # ±inf slab bounds; 0 · inf = NaN would mean "on the slab plane": treat as outside.
            inv_c, inv_s = (1.0 / c)[:, None], (1.0 / s)[:, None]
            tx0, tx1 = (world[:, 0] - sx) * inv_c, (world[:, 1] - sx) * inv_c
            tz0, tz1 = (0.0 - sz) * inv_s, (world[:, 2] - sz) * inv_s
            t_in = np.maximum(np.minimum(tx0, tx1), np.minimum(tz0, tz1))
            t_out = np.minimum(np.maximum(tx0, tx1), np.maximum(tz0, tz1))
            hit = (t_in <= t_out) & (t_in > 0.0)
            t = np.minimum(t, np.where(hit, t_in, np.inf).min(axis=1))
    ranges = np.where(t <= params.max_range_m, t, np.nan)
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 1.0, angles.size) * sigma  # drawn always: same seed, same scan
    drop = rng.random(angles.size) < p_drop
    ranges = ranges + noise
    ranges[drop | (ranges < params.min_range_m)] = np.nan
    return ranges, angles
