"""Obstacle detection in one scan: ground and face (step 5) and their refinement.

:func:`analyse_scan` runs the pipeline of :mod:`planner.perception` (the steps of
:mod:`~planner.perception.scan`, then :func:`~planner.perception.segment.iepf`), and
then finds the face: the first steep rising segment (with the short rising "bridge"
from the last ground sample before it, and further steep pieces after it), with one
long flat ground line before it. The paper reads d0 off the face segment and h0 as
its length.

The refinement goes beyond the paper, because segment endpoints are cluster averages
and so cut the corners: the ground line is refitted by weighted least squares to the
clusters before the face (outliers beyond 3 σ dropped); the face is the run of raw
returns above the ground that stay near a line fitted to them (vertical unless
enough points show a significant lean); d0 is the face's mean position (or, for a
leaning face, its nearest end); the face top is bracketed between the highest beam
that hit the face and the next beam, which passed over it, or read off the top
surface when beams hit it. The bracket halves the quantisation error of taking the
highest hit and is the resolution limit of the sensor: at distance d the beams are
about d · 0.25° apart on the face (2.6 cm at 6 m), so the height error is at most
half that when no beam hits the top surface.
"""

from __future__ import annotations

import bisect
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from planner.model import Obstacle
from planner.params import PerceptionParams, check_range
from planner.perception.scan import (
    MAX_PITCH_RAD,
    Returns,
    as_scan,
    cluster,
    contiguous_count,
    correct_pitch,
    valid_beams,
)
from planner.perception.segment import EMPTY_SEGMENTS, fit_line, iepf, segments_of

FLAG_TOP_NOT_SEEN = "top not seen"  # the face reaches the highest beam: height is a lower bound
FLAG_FACE_NOT_VERTICAL = "face not vertical"  # distance taken at the face's nearest end
FLAG_TOP_SURFACE_SEEN = "top surface seen"  # height read off beams that hit the top face

_MIN_LEAN_POINTS = 5  # face points needed to call a face leaning (3 dof for its test)
_MIN_GROUND_TOL = 1e-3  # floor of the ground inlier band, for noise-free scans
_MAX_GAP = 2  # outliers tolerated inside a face run (3σ noise at the threshold)
# Longest step between two returns taken as one top surface. From afar the beams land on a
# top metres apart, and the next box's face near the same height passes for more of this
# top: a 5 cm board seen 4 m deep. 0.6 m is the deepest box the loop plans for
# (AutonomyParams.max_plan_depth_m); a 0.3 m cap saw a 40 cm deep top 12 cm deep too late.
_MAX_TOP_STEP_M = 0.6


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
        depth_bound_m: Upper bound of the obstacle's depth along the track from its
            face (``inf`` when the scan bounds it not): see :func:`depth_bounds`.
        depth_seen_m: Lower bound of the same: the farthest return on the top surface
            from the face (0 when no beam hit the top).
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
    depth_bound_m: float = math.inf
    depth_seen_m: float = 0.0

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


# --------------------------------------------------------------------------- the pipeline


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
    pitch = check_range("pitch_rad", pitch_rad, -MAX_PITCH_RAD, MAX_PITCH_RAD)
    r, a = as_scan(ranges_m, angles_rad)
    p = params
    beam = valid_beams(r, p)
    if beam.size < 3:
        return _no_detection(t_start, f"only {beam.size} valid returns")
    ret = correct_pitch(r, a, beam, pitch)
    m, range_step = contiguous_count(ret, p)
    if m < 3:
        return _no_detection(t_start, f"only {m} points before the first range jump", ret.raw, m)
    bounds, counts, points = cluster(ret, m, range_step, p)
    brk = iepf(points[:, 0], points[:, 1], p.split_threshold_m)
    segments = segments_of(points, brk)
    g_start, face0, face1 = _find_face(points[brk], p)
    if face0 < 0:
        ground = tuple(range(g_start, len(brk) - 1))
        reason = "no obstacle face: ground up to the cut"
        return _no_detection(t_start, reason, ret.raw, m, points, segments, ground)
    ground_ids = tuple(range(g_start, face0))
    scan = _Segmented(ret, m, bounds, counts, brk, points, segments, ground_ids, (face0, face1))
    detection, reason = _refine(scan, pitch, p)
    face_ids = () if detection is None else detection.face_segments
    return ScanAnalysis(
        detection,
        reason,
        ret.raw,
        m,
        points,
        segments,
        ground_ids,
        face_ids,
        time.perf_counter() - t_start,
    )


def _no_detection(
    t_start: float,
    reason: str,
    raw: np.ndarray = _EMPTY_POINTS,
    n_kept: int = 0,
    points: np.ndarray = _EMPTY_POINTS,
    segments: np.ndarray = EMPTY_SEGMENTS,
    ground: tuple[int, ...] = (),
) -> ScanAnalysis:
    """The analysis of a scan that stopped before a detection, with what it computed."""
    return ScanAnalysis(
        None, reason, raw, n_kept, points, segments, ground, (), time.perf_counter() - t_start
    )


def _find_face(seg_pts: np.ndarray, p: PerceptionParams) -> tuple[int, int, int]:
    """Step 5: the first steep rising segment with long ground before it.

    The face also takes the rising bridge or corner segments just before it and the
    steep ones after it; the ground is every segment before the face, checked to be
    one long flat line in :func:`_refine`. A steep structure with no long ground
    before it (a leg of the robot in the lowest beams, say) is skipped: the ground
    then starts at the next near-horizontal segment after it.

    Args:
        seg_pts: (m + 1, 2) endpoints of the m IEPF segments.
        p: Detection parameters.

    Returns:
        (first ground segment, first face segment, last face segment); the face
        indices are −1 when there is no face.
    """
    n_seg = len(seg_pts) - 1
    vec = seg_pts[1:] - seg_pts[:-1]
    ex = seg_pts[:, 0].tolist()
    seg_dz = vec[:, 1].tolist()
    seg_len = np.hypot(vec[:, 0], vec[:, 1]).tolist()
    seg_angle = np.arctan2(vec[:, 1], vec[:, 0]).tolist()
    lo_angle, hi_angle = p.face_min_angle_rad, math.pi - p.face_min_angle_rad

    def steep(t: int) -> bool:
        return seg_len[t] >= p.min_segment_length_m and lo_angle <= seg_angle[t] <= hi_angle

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
    return g_start, face0, face1


# --------------------------------------------------------------------------- refinement


@dataclass(frozen=True, eq=False)
class _Segmented:
    """A segmented scan with a candidate face, what the refinement reads.

    Attributes:
        ret: The pitch-corrected valid returns (their ``raw`` points are x, z).
        m: How many returns survive the range-jump and far cuts.
        bounds: Cluster c holds returns bounds[c] : bounds[c + 1].
        counts: Returns per cluster, as floats.
        brk: IEPF breakpoints, indices into the clusters.
        points: (k, 2) cluster means.
        segments: (m, 2, 2) IEPF segments.
        ground_ids: Indices of the segments before the face.
        face_span: First and last segment of the face as classified.
    """

    ret: Returns
    m: int
    bounds: np.ndarray
    counts: np.ndarray
    brk: list[int]
    points: np.ndarray
    segments: np.ndarray
    ground_ids: tuple[int, ...]
    face_span: tuple[int, int]


@dataclass(frozen=True)
class _Face:
    """The refined face.

    Attributes:
        last: Raw index of the highest face hit (beams go up the face).
        mean_x: Mean x of the fitted face points.
        leaning: Whether the face leans significantly.
        slope: x = slope · z + icpt of a leaning face (meaningless otherwise).
        icpt: See ``slope``.
        segment_ids: Indices of the face's segments.
    """

    last: int
    mean_x: float
    leaning: bool
    slope: float
    icpt: float
    segment_ids: tuple[int, ...]


def _refine(scan: _Segmented, pitch: float, p: PerceptionParams) -> tuple[Detection | None, str]:
    """Fit ground and face to the raw points of their segments; bracket the face top."""
    ground = _fit_ground(scan, p)
    if isinstance(ground, str):
        return None, ground
    face = _fit_face(scan, ground, p)
    if isinstance(face, str):
        return None, face
    x_top, z_top, flags = _face_top(scan, face, pitch, p)
    found, why = _detection(scan, ground, face, (x_top, z_top), flags, pitch, p)
    if found is None:
        return None, why
    seen, bound = depth_bounds(scan.ret, face.last, found.face_top_m, pitch, p.split_threshold_m)
    return replace(found, depth_bound_m=bound, depth_seen_m=seen), ""


def depth_bounds(
    ret: Returns, last: int, face_top: tuple[float, float], pitch: float, tol_m: float
) -> tuple[float, float]:
    """Lower and upper bounds of the box's depth: how far its top reaches from the face.

    The lower bound is the farthest of the returns on the top surface (0 without one),
    followed from the face while consecutive returns are spaced as beams landing on one
    plane are: a farther one is another surface near that height (the next box's face).

    A sagittal lidar sees the top surface only from above it, and at a grazing
    angle; it rarely sees the far edge. But the first beam above the face that
    does not hit the top surface (the returns on it are skipped) bounds it: the
    beam passed over the near edge going down, so it crossed the top's plane at
    x_cross = z_top / tan(φ); had the top reached that far, the beam would have hit
    it. So the far edge is before x_cross, and the depth at most x_cross − x_face.
    The plane is taken at the highest face hit (at or below the true top), which
    puts x_cross farther: the bound errs long. Dropped beams only loosen it (the
    next valid one is used).

    Args:
        ret: The scan's pitch-corrected valid returns.
        last: Raw index of the highest face hit.
        face_top: (x, z) of the face top, lidar frame.
        pitch: Body pitch of the scan.
        tol_m: Band around the top's plane of the returns that are on it.

    Returns:
        (lower, upper), m; the upper bound is ``inf`` when no beam bounds it (the lidar is
        not above the top, or every beam above the face hit the top, or a return came
        back from above it).
    """
    x, z = ret.raw[:, 0], ret.raw[:, 1]
    x_face, z_plane = face_top[0], float(z[last])
    j, seen = last + 1, 0.0
    prev, prev_cross = float(x[last]), _plane_crossing(ret, last, pitch, z_plane)
    while j < x.size and abs(z[j] - z_plane) <= tol_m and x[j] >= x_face - tol_m:
        cross = _plane_crossing(ret, j, pitch, z_plane)
        # On the top, consecutive beams land about their crossings of its plane apart. A
        # return much farther is another surface near that height (the next box's face,
        # seen over this top at a grazing angle), and the top ended before it.
        step = float(x[j]) - prev
        if not step <= 2.0 * (cross - prev_cross) + tol_m:
            break
        if step > _MAX_TOP_STEP_M:
            return seen, math.inf  # too sparse to tell this top from what is beyond it
        seen = max(seen, float(x[j]) - x_face)  # on the top surface
        prev, prev_cross = float(x[j]), cross
        j += 1
    if j >= x.size:
        return seen, math.inf
    x_cross = _plane_crossing(ret, j, pitch, z_plane)
    if math.isinf(x_cross):
        return seen, math.inf  # a beam going up never meets the top's plane beyond the face
    if x[j] < x_cross - tol_m:
        return seen, math.inf  # it stopped short of the plane, above it: not a plain box
    return seen, max(x_cross - x_face, seen)


def _plane_crossing(ret: Returns, k: int, pitch: float, z_plane: float) -> float:
    """Where return ``k``'s beam crosses the horizontal plane z = ``z_plane`` (lidar frame).

    ``inf`` when it never does going forward: the beam rises, or the plane is not below
    the lidar (no beam can land on a top above it).
    """
    phi = float(ret.angles[ret.beam[k]]) + pitch
    if phi >= -1e-6 or z_plane >= 0.0:
        return math.inf
    return z_plane / math.tan(phi)


def _fit_ground(scan: _Segmented, p: PerceptionParams) -> tuple[float, float] | str:
    """The ground line z = slope · x + icpt before the face, or why there is none.

    Least squares over the clusters before the face's first (it holds the face's
    foot), weighted by their sizes (as if over the raw points, at a tenth of the
    cost), then refitted without the clusters beyond 3 σ of the residuals (noise
    near the robot, the lowest face hits that a corner cluster may hold).
    """
    thr = p.split_threshold_m
    brk, points, f0 = scan.brk, scan.points, scan.face_span[0]
    lo, hi = brk[scan.ground_ids[0]], brk[f0]
    if hi - lo < 2:
        return "too few ground points"
    gx, gz, weight = points[lo:hi, 0], points[lo:hi, 1], scan.counts[lo:hi]
    g_slope, g_icpt = fit_line(gx, gz, weight)
    res = np.abs(gz - (g_slope * gx + g_icpt))
    sigma = 1.25 * float(res @ weight) / float(weight.sum())  # mean |residual| → σ
    inlier = res <= min(max(3.0 * sigma, _MIN_GROUND_TOL), thr)
    weight = weight * inlier
    if float(weight.sum()) < 2.0:
        return "too few ground points"
    g_slope, g_icpt = fit_line(gx, gz, weight)
    kx = gx[inlier]
    if kx.size < 2 or float(kx.max() - kx.min()) < p.min_ground_length_m:
        return "no long ground plane before the face"
    if abs(g_slope) > math.tan(p.ground_max_slope_rad):
        return f"ground slope {math.degrees(math.atan(g_slope)):.1f} deg is too steep"
    ends = points[brk[scan.ground_ids[0] : f0 + 1]]
    bump = float(np.abs(ends[:, 1] - (g_slope * ends[:, 0] + g_icpt)).max())
    if bump > p.min_segment_length_m:
        return f"ground before the face is not flat ({bump:.3f} m off its line)"
    return g_slope, g_icpt


def _face_run(
    scan: _Segmented, ground: tuple[float, float], p: PerceptionParams
) -> tuple[int, np.ndarray, np.ndarray] | str:
    """The raw returns of the face: (first raw index lo, fit and run, relative to lo).

    The returns from the face segment's start to the cut that stand above the
    ground and near a line x = f_slope · z + f_icpt, fitted first to the segments
    classified as the face, then to its own selection: a run in beam order (gaps of
    ``_MAX_GAP`` outliers allowed) that ends where the beams leave the face. The fit
    leaves out the top corner, where top-surface points may still be within
    tolerance.
    """
    thr = p.split_threshold_m
    g_slope, g_icpt = ground
    brk, bounds, (f0, f_init) = scan.brk, scan.bounds, scan.face_span
    lo = int(bounds[brk[f0]])
    fx, fz = scan.ret.raw[lo : scan.m, 0], scan.ret.raw[lo : scan.m, 1]
    up = fz - g_slope * fx > g_icpt + 0.5 * thr
    fit = np.flatnonzero(up[: int(bounds[brk[f_init + 1] + 1]) - lo])
    tol = 2.0 * thr
    for _ in range(2):
        if fit.size < 2:
            return "too few face points"
        px, pz = fx[fit], fz[fit]
        if px.size >= _MIN_LEAN_POINTS:
            f_slope, f_icpt = fit_line(pz, px)
            off = fx - f_slope * fz
        else:  # too few points to fit a lean: take the face as vertical
            f_slope, f_icpt = 0.0, float(px.sum()) / px.size
            off = fx
        run = np.flatnonzero(up & (np.abs(off - f_icpt) <= tol))
        if run.size < 2:
            return "too few face points"
        if int(run[-1]) - int(run[0]) + 1 - run.size > _MAX_GAP:  # holes: maybe a gap
            gap = np.flatnonzero(run[1:] - run[:-1] > _MAX_GAP + 1)
            if gap.size:
                run = run[: gap[0] + 1]
        # Beams climb the face, so the run's last point is (about) its highest.
        lower = run[fz[run] <= float(fz[run[-1]]) - thr]
        fit = lower if lower.size >= 2 else run
        tol = thr
    return lo, fit, run


def _fit_face(scan: _Segmented, ground: tuple[float, float], p: PerceptionParams) -> _Face | str:
    """The face's points, position and lean, or why there is none."""
    found = _face_run(scan, ground, p)
    if isinstance(found, str):
        return found
    lo, fit, run = found
    px, pz = scan.ret.raw[lo : scan.m, 0][fit], scan.ret.raw[lo : scan.m, 1][fit]
    fxm = float(px.sum()) / px.size
    last = lo + int(run[-1])
    seg_starts = scan.bounds[scan.brk[:-1]].tolist()
    f0 = scan.face_span[0]
    f1 = max(f0, bisect.bisect_right(seg_starts, last) - 1)
    face_ids = tuple(range(f0, min(f1, len(scan.brk) - 2) + 1))
    n_fit = px.size
    # A lean is reported only when the fit has the points to tell it from noise.
    f_slope, f_icpt = 0.0, 0.0
    leaning = n_fit >= _MIN_LEAN_POINTS
    if leaning:
        f_slope, f_icpt = fit_line(pz, px)
        leaning = abs(f_slope) > math.tan(p.vertical_tolerance_rad)
    if leaning:
        resid = px - (f_slope * pz + f_icpt)
        dz = pz - float(pz.sum()) / n_fit
        std_err = math.sqrt(float(resid @ resid) / (n_fit - 2) / float(dz @ dz))
        leaning = abs(f_slope) > 3.0 * std_err
    return _Face(last, fxm, leaning, f_slope, f_icpt, face_ids)


def _face_top(
    scan: _Segmented, face: _Face, pitch: float, p: PerceptionParams
) -> tuple[float, float, list[str]]:
    """The face top (x, z), bracketed between the highest face hit and the next beam.

    The next beam passed over the top (or there is none: then the top is not seen);
    beams right after the face that hit the top surface inside the bracket give its
    height directly.

    Returns:
        (x_top, z_top, flags) with ``FLAG_TOP_SURFACE_SEEN`` or ``FLAG_TOP_NOT_SEEN``.
    """
    thr = p.split_threshold_m
    x, z = scan.ret.raw[:, 0], scan.ret.raw[:, 1]
    last, m, leaning = face.last, scan.m, face.leaning
    f_slope, f_icpt = face.slope, face.icpt
    flags: list[str] = []
    z_last = float(z[last])
    x_top = f_slope * z_last + f_icpt if leaning else face.mean_x
    z_top = z_last
    nxt = int(scan.ret.beam[last]) + 1
    if nxt < scan.ret.angles.size:
        phi = float(scan.ret.angles[nxt]) + pitch
        c, s = math.cos(phi), math.sin(phi)
        denom = c - (f_slope * s if leaning else 0.0)
        z_up = (f_icpt if leaning else face.mean_x) * s / denom if denom > 1e-9 else math.inf
        if math.isfinite(z_up) and z_up > z_last:
            z_top = 0.5 * (z_last + z_up)
            tz, tx = z[last + 1 : m], x[last + 1 : m]
            on_top = (tz >= z_last - 0.5 * thr) & (tz <= z_up + 0.5 * thr) & (tx >= x_top - thr)
            run = int(np.argmin(on_top)) if not on_top.all() else on_top.size
            if run > 0:
                z_top = min(max(float(tz[:run].sum()) / run, z_last), z_up)
                flags.append(FLAG_TOP_SURFACE_SEEN)
    else:
        flags.append(FLAG_TOP_NOT_SEEN)
    return x_top, z_top, flags


def _detection(
    scan: _Segmented,
    ground: tuple[float, float],
    face: _Face,
    top: tuple[float, float],
    flags: list[str],
    pitch: float,
    p: PerceptionParams,
) -> tuple[Detection | None, str]:
    """The detection from the refined ground, face and top, or why it is rejected."""
    g_slope, g_icpt = ground
    x_top, z_top = top
    if face.leaning:
        f_slope, f_icpt = face.slope, face.icpt
        x_top = f_slope * z_top + f_icpt
        x_base = (f_slope * g_icpt + f_icpt) / (1.0 - f_slope * g_slope)
        distance = min(x_base, x_top)
        flags.append(FLAG_FACE_NOT_VERTICAL)
    else:
        x_base = x_top = distance = face.mean_x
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
        face_tilt_rad=math.atan(face.slope) if face.leaning else 0.0,
        ground_line=(g_slope, g_icpt),
        flags=tuple(flags),
        points=scan.points,
        segments=scan.segments,
        ground_segments=scan.ground_ids,
        face_segments=face.segment_ids,
        face_segment_m=np.array([[x_base, z_base], [x_top, z_top]]),
        pitch_rad=pitch,
    )
    return detection, ""
