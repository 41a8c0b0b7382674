"""Courses in sweeps: drawn within their ranges, the default sweep unchanged, each box judged.

The per-box table is checked against counts made here, independently, on
hand-made rows; the outcomes of boxes on hand-made episode results.
"""

from __future__ import annotations

import itertools
import re
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.model import Obstacle
from sim.courses import BOX_OUTCOMES, box_outcomes, row_boxes
from sim.episode import NEAR_WINDOW_M, ObstacleOutcome
from sim.evaluate import Sweep, table


def _today(seed, episodes, heights=(0.275, 0.40), distances=(3.0, 7.0), depth=0.05, gap=0.0):
    """The boxes a sweep drew before courses: a height and a distance per episode, in turn."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(episodes):
        h = float(rng.uniform(*heights))
        d = float(rng.uniform(*distances))
        first = Obstacle(d, h, depth)
        out.append((first,) if gap == 0.0 else (first, Obstacle(d + depth + gap, h, depth)))
    return out


def test_the_default_and_the_gap_sweeps_draw_what_they_always_drew():
    default = Sweep(episodes=30, seed=11).scenarios()
    assert [s.obstacles for s in default] == _today(11, 30)
    assert [s.speed_mps for s in default] == [2.4] * 30
    assert [s.seed for s in default] == list(range(11, 41))
    assert Sweep(episodes=30, seed=11, boxes_range=(1, 1)).scenarios() == default
    two = Sweep(episodes=20, seed=2, second_gap_m=4.0, depth_m=0.07).scenarios()
    assert [s.obstacles for s in two] == _today(2, 20, depth=0.07, gap=4.0)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    boxes=st.tuples(st.integers(1, 4), st.integers(0, 2)).map(lambda t: (t[0], t[0] + t[1])),
    gaps=st.tuples(st.floats(0.5, 8.0), st.floats(0.0, 4.0)).map(lambda t: (t[0], t[0] + t[1])),
    depths=st.tuples(st.floats(0.01, 0.4), st.floats(0.0, 0.5)).map(lambda t: (t[0], t[0] + t[1])),
    speeds=st.one_of(st.none(), st.tuples(st.floats(1.0, 3.0), st.floats(0.0, 1.0))
                     .map(lambda t: (t[0], t[0] + t[1]))),
)  # fmt: skip
def test_sampled_courses_obey_their_ranges(seed, boxes, gaps, depths, speeds):
    sweep = Sweep(episodes=6, seed=seed, boxes_range=boxes, gap_range_m=gaps,
                  depth_range_m=depths, speed_range_mps=speeds)  # fmt: skip
    scenarios = sweep.scenarios()
    assert len(scenarios) == 6 and [s.seed for s in scenarios] == list(range(seed, seed + 6))
    eps = 1e-9
    for s, (first,) in zip(scenarios, _today(seed, 6), strict=True):
        obs = s.obstacles
        assert boxes[0] <= len(obs) <= boxes[1]
        # The first box comes from the main stream: the single-box sweep's box, but its depth.
        assert (obs[0].distance_m, obs[0].height_m) == (first.distance_m, first.height_m)
        for ob in obs:
            assert 0.275 <= ob.height_m <= 0.40
            assert depths[0] - eps <= ob.depth_m <= depths[1] + eps
        for a, b in itertools.pairwise(obs):
            assert gaps[0] - eps <= b.distance_m - a.far_face_m <= gaps[1] + eps
        lo, hi = speeds or (2.4, 2.4)
        assert lo <= s.speed_mps <= hi
    if boxes[1] > boxes[0]:  # the count varies (checked over more courses than 6)
        counts = {len(s.obstacles) for s in Sweep(episodes=60, seed=seed, boxes_range=boxes)
                  .scenarios()}  # fmt: skip
        assert counts == set(range(boxes[0], boxes[1] + 1))


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ({"boxes_range": (0, 2)}, "boxes_range[0]"),
        ({"boxes_range": (3, 2)}, "boxes_range[1]"),
        ({"boxes_range": (1, 2.5)}, "integer"),
        ({"gap_range_m": (0.2, 4.0)}, "gap_range_m[0]"),
        ({"depth_range_m": (0.05, 3.0)}, "depth_range_m[1]"),
        ({"speed_range_mps": (0.5, 2.0)}, "speed_range_mps[0]"),
        ({"speed_range_mps": (2.0, 3.0), "speeds_mps": (2.0, 3.0)}, "exclude each other"),
        ({"second_gap_m": 4.0, "boxes_range": (2, 3)}, "exclude each other"),
        ({"boxes_range": (10, 10), "gap_range_m": (20.0, 20.0)}, "beyond 100 m"),
    ],
)
def test_a_bad_course_option_is_refused_with_its_name(fields, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        Sweep(**fields)


def _result(boxes, fell=False, infeasible=False, end_x_m=None):
    """A judged episode: ``boxes`` are (distance, passed, collided) of each box."""
    obstacles = [ObstacleOutcome(Obstacle(d, 0.3, 0.05), passed=p, collided=c)
                 for d, p, c in boxes]  # fmt: skip
    return SimpleNamespace(obstacles=obstacles, fell=fell, infeasible=infeasible, end_x_m=end_x_m)


@pytest.mark.parametrize(
    ("boxes", "kw", "expected"),
    [
        # Cleared whole.
        ([(5, True, False), (10, True, False)], {}, ["cleared", "cleared"]),
        # Stopped before the second box: it is the one it stopped at; the third not reached.
        ([(5, True, False), (10, False, False), (15, False, False)], {"infeasible": True},
         ["cleared", "stopped", "not reached"]),
        # Hit the first box and fell there.
        ([(5, False, True), (10, False, False)], {"fell": True, "end_x_m": 5.2},
         ["collided", "not reached"]),
        # Fell landing from the first box, short of the second's window: the first's fall.
        ([(5, True, False), (10, False, False)], {"fell": True, "end_x_m": 10 - NEAR_WINDOW_M - 1},
         ["fell", "not reached"]),
        # Fell in the second box's window (approaching or jumping it): the second's.
        ([(5, True, False), (10, False, False)], {"fell": True, "end_x_m": 9.5},
         ["cleared", "fell"]),
        # Fell before reaching any box.
        ([(5, False, False), (10, False, False)], {"fell": True, "end_x_m": 1.0},
         ["fell", "not reached"]),
        # Touched the first box, went on and cleared the second: each judged on its own.
        ([(5, True, True), (10, True, False)], {}, ["collided", "cleared"]),
        # The time ran out before the second box.
        ([(5, True, False), (10, False, False)], {}, ["cleared", "incomplete"]),
    ],
)  # fmt: skip
def test_each_box_gets_what_happened_there(boxes, kw, expected):
    out = box_outcomes(_result(boxes, **kw))
    assert out == expected and set(out) <= set(BOX_OUTCOMES)


def _row(outcomes, speed=2.4, heights=None):
    heights = heights or [0.30 + 0.02 * i for i in range(len(outcomes))]
    boxes = [{"distance_m": 4.0 + 5 * i, "height_m": h, "depth_m": 0.05, "gap_m": None if i == 0
              else 4.95} for i, h in enumerate(heights)]  # fmt: skip
    ok = all(o == "cleared" for o in outcomes)
    return {
        "scenario": {"height_m": heights[0], "distance_m": 4.0, "speed_mps": speed, "seed": 0,
                     "lidar_noise_m": 0.01,
                     "depth_m": 0.05, "gap_m": 4.95 if len(outcomes) > 1 else 0.0,
                     "boxes": boxes},
        "outcome": "cleared" if ok else "fell", "cleared": ok, "box_outcomes": outcomes,
    }  # fmt: skip


ROWS = [
    _row(["cleared", "cleared"]),
    _row(["cleared", "fell"]),
    _row(["stopped", "not reached", "not reached"]),
    _row(["cleared", "cleared", "collided", "not reached"]),
    _row(["cleared", "cleared", "cleared"]),
    _row(["collided", "cleared"]),
]


def _count(rows):
    """Per box index: (courses with it, reached, cleared), counted the plain way."""
    out = {}
    for r in rows:
        for k, o in enumerate(r["box_outcomes"], 1):
            n, reached, cleared = out.get(k, (0, 0, 0))
            out[k] = (n + 1, reached + (o != "not reached"), cleared + (o == "cleared"))
    return out


def _frac(a, b):
    return f"{a}/{b} ({100 * a / b:.0f}%)" if b else "-"


def test_the_table_counts_each_box_index_and_the_courses_cleared_whole():
    text = table(ROWS)
    lines = text.splitlines()
    start = lines.index(next(s for s in lines if s.startswith("Per box of the course")))
    for k, (n, reached, cleared) in _count(ROWS).items():
        cells = lines[start + 1 + k].split(maxsplit=2)
        assert cells[:2] == [str(k), str(n)]
        assert " ".join(cells[2].split()) == " ".join(
            [_frac(reached, n), _frac(cleared, n), _frac(cleared, reached)]
        )
    whole = sum(r["cleared"] for r in ROWS)
    assert f"Courses cleared whole: {_frac(whole, len(ROWS))}; 2 boxes 1/3 (33%), " in text
    assert "3 boxes 1/2 (50%), 4 boxes 0/1 (0%)" in text
    every = [o for r in ROWS for o in r["box_outcomes"]]
    assert f"cleared {every.count('cleared')}, collided {every.count('collided')}" in text
    # Per box reached at its own height: the reached boxes, counted once each.
    reached = [o for o in every if o != "not reached"]
    ok = reached.count("cleared")
    block = text.split("Success per box reached")[1]
    assert f"all {ok}/{len(reached)} ({100 * ok / len(reached):.1f}%)" in " ".join(block.split())


def test_a_single_box_sweep_has_no_course_blocks_and_rows_before_courses_still_count():
    single = [_row(["cleared"]), _row(["fell"])]
    text = table(single)
    assert "Per box" not in text and "per box reached" not in text
    # A row written before courses (no boxes, no box outcomes): its first box gets the
    # episode's outcome, the second of a --gap course is "not reached".
    old = {"scenario": {"height_m": 0.3, "distance_m": 4.0, "depth_m": 0.05, "gap_m": 4.0,
                        "speed_mps": 2.4}, "outcome": "infeasible", "cleared": False}  # fmt: skip
    assert [b["outcome"] for b in row_boxes(old)] == ["stopped", "not reached"]


def test_depths_that_vary_and_a_range_of_speeds_add_their_bins():
    rows = []
    for i in range(12):
        r = _row(["cleared" if i % 3 else "fell"], speed=1.8 + 0.12 * i)
        r["scenario"]["boxes"][0]["depth_m"] = 0.05 + 0.03 * i
        rows.append(r)
    text = table(rows)
    assert "by depth (cleared / boxes reached)" in text
    header = next(s for s in text.splitlines() if s.strip().startswith("height [cm]"))
    # 1.8-3.12 m/s: 7 bins of about 0.2 m/s, not a column per speed.
    assert header.count("m/s") == 7 and "1.80-1.99 m/s" in header
    depth = text.split("by depth")[1].splitlines()[2:7]  # the bins, without the header
    assert sum(int(c.split("/")[0]) for line in depth for c in line.split()[1:] if "/" in c) == 8


def test_the_csv_names_each_box_and_its_outcome(tmp_path):
    import csv

    from sim.evaluate import write_results

    write_results(ROWS, str(tmp_path / "r.csv"))
    with open(tmp_path / "r.csv", newline="") as fh:
        got = list(csv.DictReader(fh))
    for r, g in zip(ROWS, got, strict=True):
        boxes = r["scenario"]["boxes"]
        assert int(g["boxes"]) == len(boxes)
        assert g["box_outcomes"].split(";") == r["box_outcomes"]
        assert [float(h) for h in g["box_heights_m"].split(";")] == [b["height_m"] for b in boxes]
        assert g["box_gaps_m"].split(";")[0] == "" and g["speed_mps"] == "2.4"
