"""The flags that describe courses: ``evaluate``'s ranges and ``run``'s boxes.

``cheetah-jump evaluate --boxes-min/--boxes-max --gap-min/--gap-max
--depth-min/--depth-max --speed-min/--speed-max`` become the fields of a
:class:`~sim.evaluate.Sweep` (:func:`sweep_course_options`); ``cheetah-jump run
--height/--distance/--depth/--gap``, each taking one value or one per box, become
the boxes of one course (:func:`run_course`). Every value is checked, and the
message names the flag, its value and its range.
"""

from __future__ import annotations

from collections.abc import Sequence

from planner.model import Obstacle
from planner.params import check_range
from sim.courses import MAX_BOXES, MAX_NEAR_FACE_M, chain
from sim.evaluate import DEFAULT_SPEEDS_MPS

DEFAULT_GAP_RANGE_M = (3.0, 8.0)  # evaluate's --gap-min/--gap-max (the courses)


def sweep_course_options(
    boxes_min: int,
    boxes_max: int,
    gap_min: float,
    gap_max: float,
    depth_min: float,
    depth_max: float,
    speed_min: float,
    speed_max: float,
    speeds: Sequence[float],
    gap: float,
) -> dict:
    """The :class:`~sim.evaluate.Sweep` fields of ``evaluate``'s course flags, checked.

    Raises:
        ValueError: Naming the flag, its value and its range, or the two flags that
            exclude each other.
    """
    for name, n in (("boxes_min", boxes_min), ("boxes_max", boxes_max)):
        if isinstance(n, bool) or int(n) != n:
            raise ValueError(f"{name} must be an integer, got {n!r}")
    check_range("boxes_min", boxes_min, 1, MAX_BOXES)
    check_range("boxes_max", boxes_max, boxes_min, MAX_BOXES)
    check_range("gap_min", gap_min, 0.5, 50.0)
    check_range("gap_max", gap_max, gap_min, 50.0)
    check_range("depth_min", depth_min, 0.01, 2.0)
    check_range("depth_max", depth_max, depth_min, 2.0)
    if gap != 0.0 and (boxes_min, boxes_max) != (1, 1):
        raise ValueError(
            f"--gap {gap:g} (courses of two boxes of the same size) and --boxes-min/"
            f"--boxes-max ({boxes_min}-{boxes_max}) exclude each other: use --gap-min/--gap-max"
        )
    if boxes_max == 1 and (gap_min, gap_max) != DEFAULT_GAP_RANGE_M:
        raise ValueError(
            f"--gap-min/--gap-max ({gap_min:g}-{gap_max:g}) need courses of several boxes "
            "(--boxes-max 2 or more)"
        )
    out: dict = {
        "boxes_range": (int(boxes_min), int(boxes_max)),
        "gap_range_m": (gap_min, gap_max),
        "depth_m": depth_min,
        "depth_range_m": (depth_min, depth_max),
    }
    if (speed_min, speed_max) != (0.0, 0.0):
        check_range("speed_min", speed_min, 1.0, 4.0)
        check_range("speed_max", speed_max, speed_min, 4.0)
        if tuple(speeds) != DEFAULT_SPEEDS_MPS:
            raise ValueError(
                f"--speeds {' '.join(f'{v:g}' for v in speeds)} and --speed-min/--speed-max "
                f"({speed_min:g}-{speed_max:g}) exclude each other: give a list or a range"
            )
        out["speed_range_mps"] = (speed_min, speed_max)
    return out


def _values(name: str, value: float | Sequence[float]) -> tuple[float, ...]:
    """A flag's values: one number, or a sequence of them (tyro gives a tuple)."""
    values = tuple(value) if isinstance(value, list | tuple) else (value,)
    if not values:
        raise ValueError(f"{name} needs at least one value, got none")
    return values


def _per_box(name: str, values: tuple[float, ...], n: int, of: str = "boxes") -> list[float]:
    """One value for every box (or gap), or one per box, as ``n`` values."""
    if len(values) == n:
        return list(values)
    if len(values) == 1:
        return list(values) * n
    raise ValueError(
        f"{name} has {len(values)} values for a course of {n} {of}: give one (for all) or {n}"
    )


def run_course(
    height: float | Sequence[float],
    distance: float | Sequence[float],
    depth: float | Sequence[float],
    gap: float | Sequence[float],
) -> list[Obstacle]:
    """The boxes of ``run``'s flags, each given once (for every box) or once per box.

    The course has as many boxes as the longest of ``height`` and ``depth``, one more
    than there are gaps, or one per ``distance``. The boxes are placed by the first
    distance and the gaps (far face to the next near face), or by one distance per box.
    One height, one distance and one gap make today's course of two boxes of the same
    size.

    Raises:
        ValueError: For a value out of its range, or counts that do not fit together.
    """
    heights = _values("height", height)
    distances = _values("distance", distance)
    depths = _values("depth", depth)
    gaps = _values("gap", gap)
    for h in heights:
        check_range("height", h, 0.0, 1.0, low_open=True)
    for d in distances:
        check_range("distance", d, 0.5, 50.0 if len(distances) == 1 else MAX_NEAR_FACE_M)
    for w in depths:
        check_range("depth", w, 0.0, 2.0, low_open=True)
    if gaps == (0.0,):
        gaps = ()
    for g in gaps:
        check_range("gap", g, 0.5, 50.0)
    n = max(len(heights), len(depths), len(distances), len(gaps) + 1)
    check_range("boxes of the course", n, 1, MAX_BOXES)
    if len(distances) > 1 and gaps:
        raise ValueError(
            "--distance with one value per box and --gap exclude each other: give the "
            "first distance and the gaps, or every box's distance"
        )
    if n > 1 and not gaps and len(distances) == 1:
        raise ValueError(
            f"a course of {n} boxes needs --gap (one for all, or one per gap) or --distance "
            "(one per box)"
        )
    hs, ws = _per_box("height", heights, n), _per_box("depth", depths, n)
    if len(distances) > 1:
        ds = _per_box("distance", distances, n)
        return [Obstacle(d, h, w) for d, h, w in zip(ds, hs, ws, strict=True)]
    return chain(distances[0], hs, ws, _per_box("gap", gaps, n - 1, "gaps") if n > 1 else [])
