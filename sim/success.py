"""The success blocks of a sweep's table (:func:`sim.evaluate.table`).

Success per condition: cleared / counted per bin of a length (an obstacle's height
or depth) and per speed; an episode counts at its first box, and for courses or
depths that vary, each box the robot reached counts at its own height and depth.
The block per box index of a course is :func:`sim.courses.box_lines`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np

from sim.courses import box_lines, is_course_sweep, row_boxes


def success_lines(rows: list[dict], height_bins_m: Sequence[float]) -> list[str]:
    """The success-rate table: cleared / episodes per height bin and speed, and overall.

    An episode counts at its first box's height; the blocks that follow it
    (:func:`_condition_lines`) count each box of a course.
    """
    items = [(r["scenario"]["height_m"], r["scenario"]["speed_mps"], bool(r.get("cleared")))
             for r in rows]  # fmt: skip
    return ["Success rate (cleared / episodes)", *grid_lines("height [cm]", items, height_bins_m)]


def speed_columns(speeds: Sequence[float]) -> tuple[list[str], Callable[[float], int]]:
    """The table's speed columns: one per speed of a list, or bins of a range of speeds.

    A few speeds that differ at 0.1 m/s get a column each (as the list ``--speeds``
    gives); more get up to 8 equal bins about 0.2 m/s wide (``--speed-min/--speed-max``).
    """
    distinct = sorted(set(speeds))
    labels = [f"{v:.1f} m/s" for v in distinct]
    if len(distinct) <= 6 and len(set(labels)) == len(labels):
        return labels, distinct.index
    lo, hi = distinct[0], distinct[-1]
    n = min(8, max(2, math.ceil((hi - lo) / 0.2 - 1e-9)))
    e = np.linspace(lo, hi, n + 1)
    labels = [f"{a:.2f}-{b:.2f} m/s" for a, b in itertools.pairwise(e)]
    return labels, lambda v: min(int(np.searchsorted(e, v, side="right")) - 1, n - 1)


def grid_lines(
    label: str, items: Sequence[tuple[float, float, bool]], bin_edges_m: Sequence[float]
) -> list[str]:
    """Cleared / total per bin of a length in cm (rows) and speed (columns), and overall.

    Args:
        label: The first column's title.
        items: (value in m, speed, cleared) of each episode or box counted.
        bin_edges_m: The bins' edges; a bin is added below and above for values outside.
    """
    labels, column = speed_columns([v for _, v, _ in items])
    edges = list(bin_edges_m)
    hdr = f"{label:>14} " + " ".join(f"{c:>14}" for c in labels)
    lines = [hdr]
    bins = [(edges[i], edges[i + 1]) for i in range(len(edges) - 1)]
    hs = [h for h, _, _ in items]
    lo_all, hi_all = min(hs), max(hs)
    if lo_all < edges[0]:
        bins.insert(0, (lo_all, edges[0]))
    if hi_all > edges[-1]:
        bins.append((edges[-1], hi_all + 1e-9))
    cols = [column(v) for _, v, _ in items]
    for lo, hi in bins:
        cells = []
        for j in range(len(labels)):
            sel = [
                ok
                for (h, _, ok), c in zip(items, cols, strict=True)
                if c == j and (lo <= h < hi or (hi == bins[-1][1] and h == hi))
            ]
            n_ok = sum(sel)
            cells.append(f"{n_ok}/{len(sel)} ({100 * n_ok / len(sel):.0f}%)" if sel else "-")
        lines.append(
            f"{f'{lo * 100:.1f}-{hi * 100:.1f}':>14} " + " ".join(f"{c:>14}" for c in cells)
        )
    total_ok = sum(ok for _, _, ok in items)
    lines.append(f"{'all':>14} {total_ok}/{len(items)} ({100 * total_ok / len(items):.1f}%)")
    return lines


def condition_lines(rows: list[dict], height_bins_m: Sequence[float]) -> list[str]:
    """The blocks a course or a range of depths adds: success per box reached.

    Courses: each box the robot reached, at its own height (and the episode's speed).
    Depths that vary: each box reached, per depth bin. Nothing for single boxes of
    one depth (the table of a default sweep is as it always was).
    """
    reached = [
        (b, r["scenario"]["speed_mps"])
        for r in rows
        for b in row_boxes(r)
        if b["outcome"] != "not reached"
    ]
    lines: list[str] = []
    if is_course_sweep(rows):
        items = [(b["height_m"], v, b["outcome"] == "cleared") for b, v in reached]
        lines += ["Success per box reached (cleared / boxes reached)"]
        lines += grid_lines("height [cm]", items, height_bins_m)
    depths = [b["depth_m"] for b, _ in reached if b["depth_m"] is not None]
    if len(set(depths)) > 1:
        items = [(b["depth_m"], v, b["outcome"] == "cleared") for b, v in reached]
        lines += ["Success per box reached, by depth (cleared / boxes reached)"]
        lines += grid_lines("depth [cm]", items, np.linspace(min(depths), max(depths), 6))
    if is_course_sweep(rows):
        lines += box_lines(rows)
    return lines
