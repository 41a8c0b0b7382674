"""Courses of boxes: how a sweep draws them, what happened at each box, and their table.

A course is a row of boxes along the track: the first at a start distance (the
robot's initial CoM to its near face), each next one a *gap* beyond the previous
one's far face. :class:`~sim.evaluate.Sweep` draws the first box from its main
random stream, exactly as a sweep of single boxes does, and everything the course
options add (more boxes, their gaps, heights and depths, a speed per episode) from
a second stream (:data:`COURSE_STREAM`), so a sweep's first boxes do not depend on
the course options and the default sweep draws what it always drew.

Each box of an episode gets one outcome (:data:`BOX_OUTCOMES`, from
:func:`box_outcomes`), and :func:`box_lines` turns them into the table's block per
box index (docs/design.md, "Sweeps").
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from planner.model import Obstacle
from sim.episode import NEAR_WINDOW_M, EpisodeResult, Scenario

COURSE_STREAM = 1  # the second random stream: np.random.default_rng([seed, COURSE_STREAM])
MAX_BOXES = 10
MAX_NEAR_FACE_M = 100.0  # Scenario's limit on a box's distance
BOX_OUTCOMES = ("cleared", "collided", "fell", "stopped", "incomplete", "error", "not reached")


def course(
    distance_m: float, height_m: float, depth_m: float, gap_m: float = 0.0
) -> list[Obstacle]:
    """One obstacle, or two of the same size with ``gap_m`` from the first's far face."""
    first = Obstacle(distance_m, height_m, depth_m)
    if gap_m <= 0.0:
        return [first]
    return [first, Obstacle(first.far_face_m + gap_m, height_m, depth_m)]


def chain(
    distance_m: float,
    heights_m: Sequence[float],
    depths_m: Sequence[float],
    gaps_m: Sequence[float],
) -> list[Obstacle]:
    """Boxes in a row: the first ``distance_m`` ahead, each next ``gaps_m[i]`` beyond.

    Args:
        distance_m: The initial CoM to the first box's near face.
        heights_m: One height per box.
        depths_m: One depth per box.
        gaps_m: One gap per box after the first (far face to the next near face).

    Raises:
        ValueError: If the counts do not match.
    """
    n = len(heights_m)
    if len(depths_m) != n or len(gaps_m) != n - 1:
        raise ValueError(
            f"a course of {n} boxes needs {n} depths and {n - 1} gaps, "
            f"got {len(depths_m)} and {len(gaps_m)}"
        )
    out = [Obstacle(distance_m, heights_m[0], depths_m[0])]
    for h, w, g in zip(heights_m[1:], depths_m[1:], gaps_m, strict=True):
        out.append(Obstacle(out[-1].far_face_m + g, h, w))
    return out


def draw(rng: np.random.Generator, lo: float, hi: float) -> float:
    """Uniform in [lo, hi]; ``lo`` itself, without a draw, when the range is one value."""
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def draw_count(rng: np.random.Generator, lo: int, hi: int) -> int:
    """An integer uniform in [lo, hi] (both included); ``lo`` without a draw when equal."""
    return int(lo) if lo == hi else int(rng.integers(lo, hi + 1))


def scenario_boxes(scenario: Scenario) -> list[dict]:
    """Each box of a scenario: distance, height, depth and gap from the previous box.

    The gap is rounded to 1 nm (it is a difference of distances); the first box has none.
    """
    out = []
    prev = None
    for ob in scenario.obstacles:
        gap = None if prev is None else round(ob.distance_m - prev.far_face_m, 9)
        out.append(
            {"distance_m": ob.distance_m, "height_m": ob.height_m, "depth_m": ob.depth_m,
             "gap_m": gap}
        )  # fmt: skip
        prev = ob
    return out


def box_outcomes(result: EpisodeResult) -> list[str]:
    """What happened at each box of an episode, in course order (:data:`BOX_OUTCOMES`).

    The run ends at one box: a stop (no feasible jump) or the time limit at the first box
    not passed; a fall at the box the robot had last come within ``NEAR_WINDOW_M`` of
    (the one it was approaching, jumping or landing from), the first box when it fell
    before reaching any. Boxes before it were cleared unless touched ("collided"),
    boxes after it were "not reached". A touched box is "collided" wherever it is.
    """
    obs = result.obstacles
    n = len(obs)
    first_not_passed = next((i for i, ob in enumerate(obs) if not ob.passed), n)
    if result.fell:
        x = result.end_x_m
        came = [i for i, ob in enumerate(obs)
                if x is not None and x >= ob.obstacle.distance_m - NEAR_WINDOW_M]  # fmt: skip
        end = min(max(came, default=0), first_not_passed)
        last = "fell"
    else:
        end = first_not_passed
        last = "stopped" if result.infeasible else "incomplete"
    out = []
    for i, ob in enumerate(obs):
        if ob.collided:
            out.append("collided")
        elif i < end:
            out.append("cleared")
        elif i == end:
            out.append(last)
        else:
            out.append("not reached")
    return out


_ROW_OUTCOME = {"cleared": "cleared", "collided": "collided", "fell": "fell",
                "infeasible": "stopped"}  # fmt: skip


def row_boxes(row: dict) -> list[dict]:
    """A sweep row's boxes, each with its ``outcome`` (the row's own, or one derived).

    Rows written before courses (one box, or two of the same size with ``gap_m``) and
    error rows have no per-box outcomes: the first box takes the episode's outcome and
    the others are "not reached" (all "cleared" when the episode cleared).
    """
    s = row["scenario"]
    boxes = s.get("boxes")
    if boxes is None:
        first = {"distance_m": s.get("distance_m"), "height_m": s.get("height_m"),
                 "depth_m": s.get("depth_m"), "gap_m": None}  # fmt: skip
        boxes = [first]
        if s.get("gap_m"):
            boxes.append({**first, "gap_m": s["gap_m"]})
    outcomes = row.get("box_outcomes")
    if outcomes is None or len(outcomes) != len(boxes):
        if row.get("cleared"):
            outcomes = ["cleared"] * len(boxes)
        else:
            head = "error" if "error" in row else _ROW_OUTCOME.get(row.get("outcome"), "incomplete")
            outcomes = [head] + ["not reached"] * (len(boxes) - 1)
    return [{**b, "outcome": o} for b, o in zip(boxes, outcomes, strict=True)]


def is_course_sweep(rows: Sequence[dict]) -> bool:
    """Whether some row has more than one box."""
    return any(len(row_boxes(r)) > 1 for r in rows)


def _frac(k: int, n: int) -> str:
    return f"{k}/{n} ({100 * k / n:.0f}%)" if n else "-"


def box_index_counts(rows: Sequence[dict]) -> list[tuple[int, int, int]]:
    """Per box index (1, 2, ...): (courses with that box, reached, cleared)."""
    per = [row_boxes(r) for r in rows]
    most = max((len(b) for b in per), default=0)
    out = []
    for k in range(most):
        at = [b[k] for b in per if len(b) > k]
        reached = sum(b["outcome"] != "not reached" for b in at)
        cleared = sum(b["outcome"] == "cleared" for b in at)
        out.append((len(at), reached, cleared))
    return out


def box_lines(rows: Sequence[dict]) -> list[str]:
    """The table's block per box index, the courses cleared whole and the box outcomes."""
    lines = [
        "Per box of the course (reached: the robot got to it; cleared | reached)",
        f"{'box':>5} {'courses':>8} {'reached':>14} {'cleared':>14} {'cleared|reached':>16}",
    ]
    for k, (n, reached, cleared) in enumerate(box_index_counts(rows), 1):
        lines.append(
            f"{k:>5} {n:>8} {_frac(reached, n):>14} {_frac(cleared, n):>14} "
            f"{_frac(cleared, reached):>16}"
        )
    per = [(len(row_boxes(r)), bool(r.get("cleared"))) for r in rows]
    whole = sum(ok for _, ok in per)
    by_size = []
    for size, group in itertools.groupby(sorted(per), key=lambda p: p[0]):
        ok = [c for _, c in group]
        by_size.append(f"{size} box{'es' if size > 1 else ''} {_frac(sum(ok), len(ok))}")
    lines.append(f"Courses cleared whole: {_frac(whole, len(rows))}; " + ", ".join(by_size))
    counts: dict[str, int] = {}
    for r in rows:
        for b in row_boxes(r):
            counts[b["outcome"]] = counts.get(b["outcome"], 0) + 1
    lines.append(
        "Box outcomes: " + ", ".join(f"{k} {counts[k]}" for k in BOX_OUTCOMES if counts.get(k))
    )
    return lines
