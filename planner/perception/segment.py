"""Line segmentation of the clustered points: IEPF (step 4) and least-squares lines.

:func:`iepf` (iterative end-point fit [20]) splits the polyline at the point
farthest from the chord until every point lies within a threshold of its chord;
:func:`segments_of` turns its breakpoints into segments, and :func:`fit_line` is
the (weighted) least-squares line the refinement fits to ground and face.
"""

from __future__ import annotations

import math

import numpy as np

EMPTY_SEGMENTS = np.zeros((0, 2, 2))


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
    """Append the breakpoints of points i..j (exclusive of i) to ``out``, recursively."""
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


def segments_of(points: np.ndarray, brk: list[int]) -> np.ndarray:
    """(m, 2, 2) segments as endpoint pairs from the IEPF breakpoints of the points."""
    seg_pts = points[brk]
    return np.stack((seg_pts[:-1], seg_pts[1:]), axis=1) if len(brk) > 1 else EMPTY_SEGMENTS


def fit_line(u: np.ndarray, v: np.ndarray, w: np.ndarray | None = None) -> tuple[float, float]:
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
