"""The sweep report: its figures count what the rows say, and its replay commands replay."""

import json
import re

import numpy as np
import pytest

from sim import commands
from sim.evaluate import Sweep, _scenario_row
from sim.report import (
    ReportFile,
    edges,
    per_box_index,
    replay_command,
    report_html,
    success_grid,
)


def row(seed, height, distance, outcome="cleared", speed=2.4, clearance=0.05):
    ok = outcome == "cleared"
    return {
        "scenario": {
            "height_m": height, "distance_m": distance, "speed_mps": speed,
            "lidar_noise_m": 0.01, "seed": seed, "timing": "modelled", "compute_scale": 1.0,
            "depth_m": 0.05, "lidar_dropout": 0.0, "gap_m": 0.0,
        },
        "outcome": outcome,
        "reason": "cleared 1 obstacle(s)" if ok else f"{outcome} at t = 1.{seed} s",
        "cleared": ok,
        "min_clearance_m": clearance if ok else -0.01,
        "jump_solve_times_s": [0.04, 0.05],
        "approach_solve_times_s": [3e-4],
        "jump_wall_times_s": [0.06],
        "approach_wall_times_s": [4e-4],
        "refines": [{"status": "applied", "solve_s": 0.03, "wall_s": 0.04, "shift_m": 0.01}],
    }  # fmt: skip


ROWS = [
    row(0, 0.28, 3.0),
    row(1, 0.28, 3.1, "fell"),
    row(2, 0.40, 7.0),
    row(3, 0.40, 6.9, "collided"),
    row(4, 0.34, 5.0, speed=3.0),
]


def test_success_grid_counts_each_row_in_its_cell():
    h, d = edges([0.28, 0.40], 2), edges([3.0, 7.0], 2)
    cleared, total = success_grid(ROWS[:4], "distance_m", d, "height_m", h)
    # Low boxes near (2 episodes, 1 cleared), tall boxes far (2, 1); the other cells empty.
    assert total.tolist() == [[2, 0], [0, 2]]
    assert cleared.tolist() == [[1, 0], [0, 1]]
    assert np.array_equal(edges([0.3, 0.3], 1), [0.2995, 0.3005])  # a single value: 1 mm bin


def test_the_report_is_self_contained_and_lists_every_failure():
    page = report_html(ROWS, title="t", total=6)
    assert "interrupted after 5 of 6 episodes" in page
    assert not re.search(r"<script[^>]+src=", page)  # plotly.js inline: opens offline
    assert "Plotly.newPlot" in page and len(page) > 3_000_000  # the library itself
    assert page.count('class="plotly-graph-div"') == 5
    failures = re.findall(r"<tr class='failure'>(.*?)</tr>", page)
    assert len(failures) == 2
    assert "--seed 1</code>" in failures[0] and "--seed 3</code>" in failures[1]
    # The summary table the terminal prints is in it too.
    assert "all 3/5 (60.0%)" in " ".join(page.split())


@pytest.mark.parametrize(
    "sweep",
    [
        Sweep(episodes=3, seed=7, second_gap_m=4.3, lidar_dropout=0.05),
        Sweep(episodes=2, seed=8),
        # Courses of random gaps, heights, depths and speeds; of equal boxes and gaps.
        Sweep(episodes=6, seed=9, boxes_range=(2, 4), depth_range_m=(0.05, 0.4),
              speed_range_mps=(1.8, 3.2), lidar_dropout=0.05),
        Sweep(episodes=2, seed=10, boxes_range=(3, 3), gap_range_m=(5.0, 5.0),
              height_range_m=(0.3, 0.3)),
    ],
)  # fmt: skip
def test_the_replay_command_builds_the_very_same_scenario(monkeypatch, sweep):
    """Parsed by the real command line, it gives the sweep's scenario to the last bit."""
    from studio import cli

    seen = []

    class Done(Exception):
        pass

    def capture(scenario, *a, **k):
        seen.append(scenario)
        raise Done

    monkeypatch.setattr(commands, "run_episode", capture)
    for scenario in sweep.scenarios():
        argv = replay_command({"scenario": _scenario_row(scenario)}).split()[1:]
        monkeypatch.setattr("sys.argv", ["cheetah-jump", *argv])
        with pytest.raises(Done):
            cli.entrypoint()
        assert seen[-1] == scenario


def test_evaluate_writes_the_report_of_what_it_ran(monkeypatch, tmp_path):
    out = tmp_path / "r.html"
    monkeypatch.setattr(commands, "sweep_rows", lambda s, w: iter(ROWS[:4]))
    commands.evaluate(episodes=4, report=str(out))
    page = out.read_text()
    assert "2 of 4 episodes cleared" in page
    assert len(re.findall(r"<tr class='failure'>", page)) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]  # no temporary left


@pytest.mark.parametrize(
    ("path", "needle"),
    [("r.txt", "must name an .html"), ("missing/r.html", "does not exist"), (".", "html")],
)
def test_a_bad_report_path_is_refused_before_the_sweep(monkeypatch, tmp_path, capsys, path, needle):
    def no_work(*a):
        raise AssertionError("the sweep ran")

    monkeypatch.setattr(commands, "sweep_rows", no_work)
    with pytest.raises(SystemExit) as info:
        commands.evaluate(report=str(tmp_path / path))
    assert info.value.code == commands.EXIT_USAGE
    assert needle in capsys.readouterr().err
    with pytest.raises(ValueError, match="html"):
        ReportFile(str(tmp_path / "x.csv"))


def _course_row(seed, outcomes, height=0.3):
    r = row(seed, height, 4.0, "cleared" if set(outcomes) == {"cleared"} else "fell")
    r["scenario"]["boxes"] = [
        {"distance_m": 4.0 + 5.0 * i, "height_m": height + 0.01 * i, "depth_m": 0.05,
         "gap_m": None if i == 0 else 4.95}
        for i in range(len(outcomes))
    ]  # fmt: skip
    r["box_outcomes"] = outcomes
    return r


def test_the_report_of_courses_shows_each_box_index():
    rows = [
        _course_row(0, ["cleared", "cleared"]),
        _course_row(1, ["cleared", "fell", "not reached"]),
        _course_row(2, ["collided", "cleared"]),
    ]
    page = report_html(rows)
    assert page.count('class="plotly-graph-div"') == 6  # the per-box chart added
    assert "Success per box of the course" in page
    failures = re.findall(r"<tr class='failure'>(.*?)</tr>", page)
    assert "30.0 cm cleared; 31.0 cm fell; 32.0 cm not reached" in failures[0]
    # The bars: boxes 1 and 2 reached 3/3, cleared 2/3; box 3 not reached (0/1).
    bars = {t.name: (list(t.text), list(t.y)) for t in per_box_index(rows).data}
    assert bars["reached"] == (["3/3", "3/3", "0/1"], [1.0, 1.0, 0.0])
    assert bars["cleared"] == (["2/3", "2/3", "0/1"], [2 / 3, 2 / 3, 0.0])
    assert bars["cleared | reached"] == (["2/3", "2/3", "0/0"], [2 / 3, 2 / 3, None])
    assert "Per box" not in report_html(ROWS)  # single boxes: no per-box block


def test_rows_name_what_the_replay_needs():
    s = Sweep(episodes=1, second_gap_m=4.0, depth_m=0.07).scenarios()[0]
    r = _scenario_row(s)
    assert (r["depth_m"], r["gap_m"], r["lidar_dropout"]) == (0.07, 4.0, 0.0)
    json.dumps(r)
