"""Lidar obstacle detection in the sagittal plane (Sec. III, Fig. 3).

One planar scan (ranges and beam angles in the sensor frame, 0 = body
forward, positive up, +45° … −90°) and the body pitch go in; the distance and
height of the obstacle ahead come out. The pipeline is the paper's:

1. **Pitch correction.** Each valid return is rotated into world-aligned axes
   with its origin at the lidar: world beam angle = beam angle + pitch.
2. **Contiguous subset.** Walking up from −90°, the scan is cut at the first
   range jump between successive valid returns (the beam that passes over the
   obstacle's top lands far behind it, or in the sky), and at the far-distance
   cut that ignores distant static clutter.
3. **Clustering.** Consecutive points spanning a small tolerance across the
   beams (range × angle step, which range noise cannot inflate) are averaged,
   which shrinks the input of the segmentation and its noise.
4. **IEPF** (iterative end-point fit): split the polyline at the point
   farthest from the chord until every point is within a threshold.
5. **Ground and face.** The face is the first steep rising segment (with the
   short rising "bridge" from the last ground sample before it, and further
   steep pieces after it); everything before it must be one long flat ground
   line. The paper then reads d0 off the face segment and h0 as its length.

Step 5 is refined here beyond the paper, because segment endpoints are
cluster averages and so cut the corners: the ground line is refitted by
weighted least squares to the clusters before the face (outliers beyond 3 σ
dropped); the face is the run of raw returns above the ground that stay near
a line fitted to them (vertical unless enough points show a significant
lean); d0 is the face's mean position (or, for a leaning face, its nearest
end); the face top is bracketed between the highest beam that hit the face
and the next beam, which passed over it, or read off the top surface when
beams hit it. The bracket halves the quantisation error of taking the
highest hit and is the resolution limit of the sensor: at distance d the
beams are about d · 0.25° apart on the face (2.6 cm at 6 m), so the height
error is at most half that when no beam hits the top surface.

Frames: :class:`Detection` points and segments are in world-aligned axes with
their origin at the lidar (x forward, z up); add the lidar's world position
(:func:`sensor_in_world`) to draw them in the world.

:func:`synthetic_scan` ray-casts the same kind of scan in a 2-D world of flat
ground plus axis-aligned boxes, with range noise and drop-outs, for tests,
benchmarks and the studio's planning preview. :class:`ObstacleEstimator`
combines successive detections, shifted by the robot's odometry, into one
estimate with its spread (the paper reports 28.1 ± 1.6 cm for a 27.5 cm
obstacle over successive scans, Sec. VI).
"""

from __future__ import annotations

import bisect
import math
import time
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from planner.model import Obstacle
from planner.params import PerceptionParams, check_finite, check_range

FLAG_TOP_NOT_SEEN = "top not seen"  # the face reaches the highest beam: height is a lower bound
FLAG_FACE_NOT_VERTICAL = "face not vertical"  # distance taken at the face's nearest end
FLAG_TOP_SURFACE_SEEN = "top surface seen"  # height read off beams that hit the top face

_MAX_PITCH_RAD = math.pi / 2.0
_CLUSTER_BREAK = 3.0  # a step this many cluster tolerances long starts a new cluster
_MIN_LEAN_POINTS = 5  # face points needed to call a face leaning (3 dof for its test)
_MIN_GROUND_TOL = 1e-3  # floor of the ground inlier band, for noise-free scans
_MAX_GAP = 2  # outliers tolerated inside a face run (3σ noise at the threshold)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class Detection:
    """An obstacle found in one scan.

    Attributes:
        distance_m: Horizontal distance from the lidar origin to the obstacle
            face (its nearest point, for a leaning face).
        height_m: Height of the face top above the fitted ground line.
        com_distance_m: Horizontal distance from the CoM to the face, using
            the sensor's mounting pose and the pitch of the scan.
        face_top_m: (x, z) of the face top, lidar origin, world-aligned axes.
        face_tilt_rad: Face angle from vertical, positive when the top leans away.
        ground_line: (slope, intercept) of the ground, z = slope · x + intercept,
            in the lidar frame (intercept ≈ −sensor height).
        flags: Any of ``FLAG_TOP_NOT_SEEN``, ``FLAG_FACE_NOT_VERTICAL``,
            ``FLAG_TOP_SURFACE_SEEN``.
        points: (k, 2) pre-processed (clustered) points given to IEPF, lidar frame.
        segments: (m, 2, 2) IEPF segments as endpoint pairs, lidar frame.
        ground_segments: Indices into ``segments`` of the ground plane.
        face_segments: Indices into ``segments`` of the obstacle face.
        face_segment_m: (2, 2) refined face from its base on the ground line to its top.
        pitch_rad: The body pitch the scan was corrected with.
    """

    distance_m: float
    height_m: float
    com_distance_m: float
    face_top_m: tuple[float, float]
    face_tilt_rad: float
    ground_line: tuple[float, float]
    flags: tuple[str, ...]
    points: np.ndarray
    segments: np.ndarray
    ground_segments: tuple[int, ...]
    face_segments: tuple[int, ...]
    face_segment_m: np.ndarray
    pitch_rad: float

    @property
    def top_seen(self) -> bool:
        """Whether a beam passed over the face, so that the height is measured."""
        return FLAG_TOP_NOT_SEEN not in self.flags

    def to_obstacle(self, depth_m: float = 0.05, *, from_com: bool = True) -> Obstacle:
        """The detection as an :class:`~planner.model.Obstacle`.

        Args:
            depth_m: Depth to assume (a planar scan sees only the near face).
            from_com: Measure the distance from the CoM (True) or the lidar.
        """
        distance = self.com_distance_m if from_com else self.distance_m
        return Obstacle(distance_m=distance, height_m=self.height_m, depth_m=depth_m)


@dataclass(frozen=True, eq=False)
class ScanAnalysis:
    """Everything :func:`analyse_scan` computed, for drawing and diagnosis.

    Attributes:
        detection: The obstacle, or None when none was found.
        reason: Why there is no detection ("" when there is one).
        raw_points: (n, 2) every valid return in beam order, lidar frame.
        n_kept: How many of ``raw_points`` survive the range-jump and far cuts.
        points: (k, 2) clustered points given to IEPF.
        segments: (m, 2, 2) IEPF segments.
        ground_segments: Indices of the ground segments (empty if none).
        face_segments: Indices of the face segments (empty if none).
        solve_time_s: Wall time of the analysis.
    """

    detection: Detection | None
    reason: str
    raw_points: np.ndarray
    n_kept: int
    points: np.ndarray
    segments: np.ndarray
    ground_segments: tuple[int, ...]
    face_segments: tuple[int, ...]
    solve_time_s: float


_EMPTY_POINTS = np.zeros((0, 2))
_EMPTY_SEGMENTS = np.zeros((0, 2, 2))


# --------------------------------------------------------------------------- geometry helpers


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


def iepf(x: np.ndarray, z: np.ndarray, threshold_m: float) -> list[int]:
    """Iterative end-point fit of a polyline [20].

    Draw the chord between the first and last points, split at the point
    farthest from it, and recurse on both halves until every point lies
    within ``threshold_m`` of its chord.

    Args:
        x: Horizontal coordinates, in scan order.
        z: Vertical coordinates, same length.
        threshold_m: Largest allowed point-to-chord distance.

    Returns:
        Breakpoint indices, ascending, starting with 0 and ending with n − 1
        (a single ``[0]`` for one point, ``[]`` for none).
    """
    n = len(x)
    if n == 0:
        return []
    breaks = [0]
    if n > 1:
        x = np.asarray(x, dtype=float)
        z = np.asarray(z, dtype=float)
        _iepf_split(x, z, x.tolist(), z.tolist(), 0, n - 1, threshold_m, breaks)
    return breaks


def _iepf_split(
    x: np.ndarray,
    z: np.ndarray,
    xl: list[float],
    zl: list[float],
    i: int,
    j: int,
    thr: float,
    out: list[int],
) -> None:
    if j - i >= 2:
        x0, z0 = xl[i], zl[i]
        dx, dz = xl[j] - x0, zl[j] - z0
        length = math.hypot(dx, dz)
        xs, zs = x[i + 1 : j], z[i + 1 : j]
        if length > 0.0:
            # |cross product| / length is the distance to the chord's line.
            dist = dx * zs
            dist -= dz * xs
            dist += dz * x0 - dx * z0
            np.abs(dist, out=dist)
            limit = thr * length
        else:
            dist = np.hypot(xs - x0, zs - z0)
            limit = thr
        k = int(dist.argmax())
        if dist[k] > limit:
            _iepf_split(x, z, xl, zl, i, i + 1 + k, thr, out)
            _iepf_split(x, z, xl, zl, i + 1 + k, j, thr, out)
            return
    out.append(j)


# --------------------------------------------------------------------------- detection


def _fit_line(u: np.ndarray, v: np.ndarray, w: np.ndarray | None = None) -> tuple[float, float]:
    """Least-squares line v = slope · u + intercept, optionally weighted by w.

    The slope is 0 if u does not vary.
    """
    if w is None:
        n, su, sv = float(u.size), float(u.sum()), float(v.sum())
        suu, suv = float(u @ u), float(u @ v)
    else:
        wu = w * u
        n, su, sv = float(w.sum()), float(wu.sum()), float(w @ v)
        suu, suv = float(wu @ u), float(wu @ v)
    suu -= su * su / n
    slope = (suv - su * sv / n) / suu if suu > 1e-12 * n else 0.0
    return slope, (sv - slope * su) / n


def _as_scan(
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


def _beam_directions(a: np.ndarray) -> np.ndarray:
    """Unit beam directions cos + i·sin of the angles, cached for the usual fixed array."""
    if _BEAM_CACHE:
        angles, unit = _BEAM_CACHE[0]
        if angles.size == a.size and (angles == a).all():
            return unit
    unit = np.exp(1j * a)
    _BEAM_CACHE[:] = [(a.copy(), unit)]
    return unit


def detect_obstacle(
    ranges_m: Sequence[float] | np.ndarray,
    angles_rad: Sequence[float] | np.ndarray,
    pitch_rad: float,
    params: PerceptionParams = PerceptionParams(),
) -> Detection | None:
    """Find the nearest obstacle in one planar scan (Sec. III).

    Args:
        ranges_m: Range of each beam. NaN, ±inf, values below
            ``params.min_range_m`` (error codes) or above ``params.max_range_m``
            count as drop-outs (no return).
        angles_rad: Beam angles in the sensor frame, 0 = body forward, positive
            up, in any order (typically +45° … −90°). World angle = angle + pitch.
        pitch_rad: Body pitch, positive nose-up, in [−π/2, π/2].
        params: Detection parameters and the sensor's mounting pose.

    Returns:
        The nearest obstacle, or None when the scan shows none: flat ground to
        the cut, an obstacle beyond ``params.max_distance_m``, too few valid
        returns (an all-drop-out scan), or no ground plane in view.

    Raises:
        ValueError: For a malformed scan: not 1-D, empty, ranges and angles of
            different lengths, non-finite angles, or a pitch out of range.
    """
    return analyse_scan(ranges_m, angles_rad, pitch_rad, params).detection


def analyse_scan(
    ranges_m: Sequence[float] | np.ndarray,
    angles_rad: Sequence[float] | np.ndarray,
    pitch_rad: float,
    params: PerceptionParams = PerceptionParams(),
) -> ScanAnalysis:
    """Run the detection pipeline and keep every intermediate result.

    Same arguments and errors as :func:`detect_obstacle`, which returns this
    result's ``detection``.
    """
    t_start = time.perf_counter()
    pitch = check_range("pitch_rad", pitch_rad, -_MAX_PITCH_RAD, _MAX_PITCH_RAD)
    r, a = _as_scan(ranges_m, angles_rad)
    p = params

    def empty(reason: str, raw: np.ndarray = _EMPTY_POINTS, n_kept: int = 0) -> ScanAnalysis:
        return ScanAnalysis(
            None, reason, raw, n_kept, _EMPTY_POINTS, _EMPTY_SEGMENTS, (), (),
            time.perf_counter() - t_start,
        )  # fmt: skip

    # 1. Pitch correction of the valid returns (NaN compares False, so it drops out).
    valid = (r >= p.min_range_m) & (r <= p.max_range_m)
    beam = np.flatnonzero(valid)
    n = beam.size
    if n < 3:
        return empty(f"only {n} valid returns")
    rv = r[beam]
    # Points as complex numbers x + i·z: the pitch rotation is one multiplication.
    hit = rv * _beam_directions(a)[beam] * complex(math.cos(pitch), math.sin(pitch))
    raw = hit.view(float).reshape(-1, 2)  # (n, 2) view of the same memory
    x, z = raw[:, 0], raw[:, 1]

    # 2. Contiguous subset: first range jump (per beam skipped) or the far cut.
    range_step = np.abs(rv[1:] - rv[:-1])
    jump = range_step > p.range_jump_m * (beam[1:] - beam[:-1])
    k = int(np.argmax(jump))
    m = k + 1 if jump[k] else n
    far = x[:m] > p.max_distance_m
    k = int(np.argmax(far))
    if far[k]:
        m = k
    if m < 3:
        return empty(f"only {m} points before the first range jump", raw, m)

    # 3. Clustering: average runs of points spanning cluster_tolerance_m across the
    # beams (r · Δangle, which range noise cannot inflate, unlike the path length
    # between noisy points), and break runs at range steps of a few tolerances
    # (sparse ground far away, gaps); a shorter break would isolate noise outliers.
    beam_angle = a[beam[:m]]
    across = np.empty(m)
    across[0] = 0.0
    np.cumsum(rv[1:m] * (beam_angle[1:] - beam_angle[:-1]), out=across[1:])
    cell = (across * (1.0 / p.cluster_tolerance_m)).astype(np.int64)
    first = np.empty(m, dtype=bool)
    first[0] = True
    np.not_equal(cell[1:], cell[:-1], out=first[1:])
    first[1:] |= range_step[: m - 1] > _CLUSTER_BREAK * p.cluster_tolerance_m
    starts = np.flatnonzero(first)
    bounds = np.append(starts, m)  # cluster c holds raw points bounds[c] : bounds[c + 1]
    counts = (bounds[1:] - bounds[:-1]).astype(float)
    points = (np.add.reduceat(hit[:m], starts) / counts).view(float).reshape(-1, 2)
    xc, zc = points[:, 0], points[:, 1]

    # 4. IEPF.
    brk = iepf(xc, zc, p.split_threshold_m)
    seg_pts = points[brk]
    segments = np.stack((seg_pts[:-1], seg_pts[1:]), axis=1) if len(brk) > 1 else _EMPTY_SEGMENTS

    def partial(reason: str, ground: tuple[int, ...] = ()) -> ScanAnalysis:
        return ScanAnalysis(
            None, reason, raw, m, points, segments, ground, (), time.perf_counter() - t_start
        )

    # 5. Face: the first steep rising segment (with the rising bridge or corner
    # segments just before it, and the steep ones after it). Ground: every segment
    # before the face, checked to be one long flat line in _refine.
    n_seg = len(brk) - 1
    vec = seg_pts[1:] - seg_pts[:-1]
    ex = seg_pts[:, 0].tolist()
    seg_dz = vec[:, 1].tolist()
    seg_len = np.hypot(vec[:, 0], vec[:, 1]).tolist()
    seg_angle = np.arctan2(vec[:, 1], vec[:, 0]).tolist()
    lo_angle, hi_angle = p.face_min_angle_rad, math.pi - p.face_min_angle_rad

    def steep(t: int) -> bool:
        return seg_len[t] >= p.min_segment_length_m and lo_angle <= seg_angle[t] <= hi_angle

    # A steep structure with no long ground before it (a leg of the robot in the
    # lowest beams, say) is skipped: the ground then starts at the next
    # near-horizontal segment after it.
    g_start, face0, face1 = 0, -1, -1
    t = 0
    while t < n_seg:
        if not steep(t):
            t += 1
            continue
        face0 = t
        while face0 > max(g_start, t - 2) and seg_dz[face0 - 1] > 0.0:
            if seg_angle[face0 - 1] <= p.ground_max_slope_rad:
                break
            face0 -= 1
        face1 = t
        while face1 + 1 < n_seg and steep(face1 + 1):
            face1 += 1
        if face0 > g_start and ex[face0] - ex[g_start] >= p.min_ground_length_m:
            break
        g_start = face1 + 1
        while g_start < n_seg and abs(seg_angle[g_start]) > p.ground_max_slope_rad:
            g_start += 1
        face0 = -1
        t = g_start
    if face0 < 0:
        return partial("no obstacle face: ground up to the cut", tuple(range(g_start, n_seg)))
    ground_ids = tuple(range(g_start, face0))
    detection, reason = _refine(
        x, z, m, a, beam, bounds, counts, brk, ground_ids, (face0, face1), pitch, p, points,
        segments,
    )  # fmt: skip
    face_ids = () if detection is None else detection.face_segments
    return ScanAnalysis(
        detection,
        reason,
        raw,
        m,
        points,
        segments,
        ground_ids,
        face_ids,
        time.perf_counter() - t_start,
    )


def _refine(
    x: np.ndarray,
    z: np.ndarray,
    m: int,
    angles: np.ndarray,
    beam: np.ndarray,
    bounds: np.ndarray,
    counts: np.ndarray,
    brk: list[int],
    ground_ids: tuple[int, ...],
    face_span: tuple[int, int],
    pitch: float,
    p: PerceptionParams,
    points: np.ndarray,
    segments: np.ndarray,
) -> tuple[Detection | None, str]:
    """Fit ground and face to the raw points of their segments; bracket the face top."""
    thr = p.split_threshold_m
    f0, f_init = face_span
    # Ground: least squares z = a x + c over the clusters before the face's first
    # (it holds the face's foot), weighted by their sizes (as if over the raw
    # points, at a tenth of the cost), then refitted without the clusters beyond
    # 3 σ of the residuals (noise near the robot, the lowest face hits that a
    # corner cluster may hold).
    lo, hi = brk[ground_ids[0]], brk[f0]
    if hi - lo < 2:
        return None, "too few ground points"
    gx, gz, weight = points[lo:hi, 0], points[lo:hi, 1], counts[lo:hi]
    g_slope, g_icpt = _fit_line(gx, gz, weight)
    res = np.abs(gz - (g_slope * gx + g_icpt))
    sigma = 1.25 * float(res @ weight) / float(weight.sum())  # mean |residual| → σ
    inlier = res <= min(max(3.0 * sigma, _MIN_GROUND_TOL), thr)
    weight = weight * inlier
    if float(weight.sum()) < 2.0:
        return None, "too few ground points"
    g_slope, g_icpt = _fit_line(gx, gz, weight)
    kx = gx[inlier]
    if kx.size < 2 or float(kx.max() - kx.min()) < p.min_ground_length_m:
        return None, "no long ground plane before the face"
    if abs(g_slope) > math.tan(p.ground_max_slope_rad):
        return None, f"ground slope {math.degrees(math.atan(g_slope)):.1f} deg is too steep"
    ends = points[brk[ground_ids[0] : f0 + 1]]
    bump = float(np.abs(ends[:, 1] - (g_slope * ends[:, 0] + g_icpt)).max())
    if bump > p.min_segment_length_m:
        return None, f"ground before the face is not flat ({bump:.3f} m off its line)"

    # Face: the raw points from the face segment's start to the cut that stand above
    # the ground and near a line x = f_slope · z + f_icpt, fitted first to the
    # segments classified as the face, then to its own selection: a run in beam
    # order (gaps of _MAX_GAP outliers allowed) that ends where the beams leave the
    # face. The fit leaves out the top corner, where top-surface points may still be
    # within tolerance.
    lo = int(bounds[brk[f0]])
    fx, fz = x[lo:m], z[lo:m]
    up = fz - g_slope * fx > g_icpt + 0.5 * thr
    fit = np.flatnonzero(up[: int(bounds[brk[f_init + 1] + 1]) - lo])
    tol = 2.0 * thr
    for _ in range(2):
        if fit.size < 2:
            return None, "too few face points"
        px, pz = fx[fit], fz[fit]
        if px.size >= _MIN_LEAN_POINTS:
            f_slope, f_icpt = _fit_line(pz, px)
            off = fx - f_slope * fz
        else:  # too few points to fit a lean: take the face as vertical
            f_slope, f_icpt = 0.0, float(px.sum()) / px.size
            off = fx
        run = np.flatnonzero(up & (np.abs(off - f_icpt) <= tol))
        if run.size < 2:
            return None, "too few face points"
        if int(run[-1]) - int(run[0]) + 1 - run.size > _MAX_GAP:  # holes: maybe a gap
            gap = np.flatnonzero(run[1:] - run[:-1] > _MAX_GAP + 1)
            if gap.size:
                run = run[: gap[0] + 1]
        # Beams climb the face, so the run's last point is (about) its highest.
        lower = run[fz[run] <= float(fz[run[-1]]) - thr]
        fit = lower if lower.size >= 2 else run
        tol = thr
    px, pz = fx[fit], fz[fit]
    fxm = float(px.sum()) / px.size
    last = lo + int(run[-1])  # raw index of the highest face hit (beams go up the face)
    seg_starts = bounds[brk[:-1]].tolist()
    f1 = max(f0, bisect.bisect_right(seg_starts, last) - 1)
    face_ids = tuple(range(f0, min(f1, len(brk) - 2) + 1))
    n_fit = px.size
    # A lean is reported only when the fit has the points to tell it from noise.
    leaning = n_fit >= _MIN_LEAN_POINTS
    if leaning:
        f_slope, f_icpt = _fit_line(pz, px)
        leaning = abs(f_slope) > math.tan(p.vertical_tolerance_rad)
    if leaning:
        resid = px - (f_slope * pz + f_icpt)
        dz = pz - float(pz.sum()) / n_fit
        std_err = math.sqrt(float(resid @ resid) / (n_fit - 2) / float(dz @ dz))
        leaning = abs(f_slope) > 3.0 * std_err
    flags: list[str] = []

    # Face top, bracketed between the highest face hit and the next beam, which
    # passed over the top (or ends the scan: then the top is not seen).
    z_last = float(z[last])
    x_top = f_slope * z_last + f_icpt if leaning else fxm
    z_top = z_last
    nxt = int(beam[last]) + 1
    if nxt < angles.size:
        phi = float(angles[nxt]) + pitch
        c, s = math.cos(phi), math.sin(phi)
        denom = c - (f_slope * s if leaning else 0.0)
        z_up = (f_icpt if leaning else fxm) * s / denom if denom > 1e-9 else math.inf
        if math.isfinite(z_up) and z_up > z_last:
            z_top = 0.5 * (z_last + z_up)
            # Beams right after the face that hit the top surface (inside the bracket).
            tz, tx = z[last + 1 : m], x[last + 1 : m]
            on_top = (tz >= z_last - 0.5 * thr) & (tz <= z_up + 0.5 * thr) & (tx >= x_top - thr)
            run = int(np.argmin(on_top)) if not on_top.all() else on_top.size
            if run > 0:
                z_top = min(max(float(tz[:run].sum()) / run, z_last), z_up)
                flags.append(FLAG_TOP_SURFACE_SEEN)
    else:
        flags.append(FLAG_TOP_NOT_SEEN)
    if leaning:
        x_top = f_slope * z_top + f_icpt
        x_base = (f_slope * g_icpt + f_icpt) / (1.0 - f_slope * g_slope)
        distance = min(x_base, x_top)
        flags.append(FLAG_FACE_NOT_VERTICAL)
    else:
        x_base = x_top = distance = fxm
    height = z_top - (g_slope * x_top + g_icpt)
    if height < p.min_segment_length_m:
        return None, f"face height {height:.3f} m below min_segment_length_m"
    if distance <= 0.0:
        return None, f"face at {distance:.3f} m is not ahead of the lidar"

    cp, sp = math.cos(pitch), math.sin(pitch)
    com_distance = distance + cp * p.sensor_x_in_body_m - sp * p.sensor_z_in_body_m
    z_base = g_slope * x_base + g_icpt
    detection = Detection(
        distance_m=float(distance),
        height_m=float(height),
        com_distance_m=float(com_distance),
        face_top_m=(float(x_top), float(z_top)),
        face_tilt_rad=math.atan(f_slope) if leaning else 0.0,
        ground_line=(g_slope, g_icpt),
        flags=tuple(flags),
        points=points,
        segments=segments,
        ground_segments=ground_ids,
        face_segments=face_ids,
        face_segment_m=np.array([[x_base, z_base], [x_top, z_top]]),
        pitch_rad=pitch,
    )
    return detection, ""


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
    pitch = check_range("pitch_rad", pitch_rad, -_MAX_PITCH_RAD, _MAX_PITCH_RAD)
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


# --------------------------------------------------------------------------- across scans


@dataclass(frozen=True)
class ObstacleEstimate:
    """The across-scan estimate of one obstacle.

    Attributes:
        distance_m: Horizontal distance from the CoM (at the latest update) to the face.
        height_m: Mean detected height.
        distance_spread_m: Sample standard deviation of the face position.
        height_spread_m: Sample standard deviation of the height.
        face_x_m: Face position in the odometry frame (the ``com_x_m`` of updates).
        count: Number of detections averaged.
        top_seen: False if any averaged detection had the top out of view.
    """

    distance_m: float
    height_m: float
    distance_spread_m: float
    height_spread_m: float
    face_x_m: float
    count: int
    top_seen: bool


class ObstacleEstimator:
    """Average successive detections of the same obstacle, shifted by odometry.

    Each detection's face is placed in the odometry frame (CoM x + distance
    from the CoM), so detections taken while the robot runs agree with each
    other. Detections more than ``track_gate_m`` from the median of the track
    (in position or height) are held back; ``track_switch_count`` of them in a
    row that agree among themselves replace the track (a nearer obstacle came
    into view, or the old one is behind). The estimate is the mean of the last
    ``track_window`` consistent detections, the spread their sample standard
    deviation.
    """

    def __init__(self, params: PerceptionParams = PerceptionParams()) -> None:
        self._params = params
        self._faces: deque[float] = deque(maxlen=params.track_window)
        self._heights: deque[float] = deque(maxlen=params.track_window)
        self._top_seen: deque[bool] = deque(maxlen=params.track_window)
        self._pending: list[tuple[float, float, bool]] = []
        self._com_x: float | None = None

    def reset(self) -> None:
        """Forget every detection (e.g. once the obstacle is cleared)."""
        self._faces.clear()
        self._heights.clear()
        self._top_seen.clear()
        self._pending.clear()

    def update(self, detection: Detection | None, com_x_m: float) -> ObstacleEstimate | None:
        """Add one scan's result.

        Args:
            detection: The scan's detection, or None (kept estimate unchanged).
            com_x_m: CoM position along the track from odometry when the scan was taken.

        Returns:
            The estimate after the update, or None if there is no track.
        """
        self._com_x = check_finite("com_x_m", com_x_m)
        if detection is not None:
            sample = (
                self._com_x + detection.com_distance_m,
                detection.height_m,
                detection.top_seen,
            )
            if not self._faces or self._agrees(sample, self._faces, self._heights):
                self._append(sample)
                self._pending.clear()
            else:
                self._pending.append(sample)
                pend = self._pending
                if len(pend) >= self._params.track_switch_count:
                    faces = [q[0] for q in pend]
                    heights = [q[1] for q in pend]
                    if all(self._agrees(q, faces, heights) for q in pend):
                        switch = pend[-self._params.track_window :]
                        self.reset()
                        for q in switch:
                            self._append(q)
                    else:
                        del pend[0]
        return self.estimate

    def _append(self, sample: tuple[float, float, bool]) -> None:
        self._faces.append(sample[0])
        self._heights.append(sample[1])
        self._top_seen.append(sample[2])

    def _agrees(
        self, sample: tuple[float, float, bool], faces: Iterable[float], heights: Iterable[float]
    ) -> bool:
        gate = self._params.track_gate_m
        return (
            abs(sample[0] - float(np.median(list(faces)))) <= gate
            and abs(sample[1] - float(np.median(list(heights)))) <= gate
        )

    @property
    def estimate(self) -> ObstacleEstimate | None:
        """The current estimate, distances from the CoM of the latest update."""
        if not self._faces or self._com_x is None:
            return None
        faces = np.fromiter(self._faces, dtype=float)
        heights = np.fromiter(self._heights, dtype=float)
        ddof = 1 if faces.size > 1 else 0
        face_x = float(faces.mean())
        return ObstacleEstimate(
            distance_m=face_x - self._com_x,
            height_m=float(heights.mean()),
            distance_spread_m=float(faces.std(ddof=ddof)),
            height_spread_m=float(heights.std(ddof=ddof)),
            face_x_m=face_x,
            count=int(faces.size),
            top_seen=all(self._top_seen),
        )

    @property
    def spread(self) -> tuple[float, float] | None:
        """(distance, height) sample standard deviations, or None without a track."""
        est = self.estimate
        return None if est is None else (est.distance_spread_m, est.height_spread_m)
