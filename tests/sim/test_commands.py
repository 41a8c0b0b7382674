"""``cheetah-jump run`` and ``evaluate`` fail early, say why, and keep what they finished.

The episodes themselves are replaced by fakes here (their outcomes are tested
in test_autonomy.py and test_evaluate.py): these tests check the command
line's contract — exit status, checks before any work, incremental results.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest

from sim import commands


def _no_work(*_args, **_kwargs):
    raise AssertionError("work started before the flags were checked")


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        ({"seed": -5}, "seed"),
        ({"seed": 2**40}, "seed"),
        ({"height": float("nan")}, "height"),
        ({"height": 0.0}, "height"),
        ({"speed": 9.0}, "speed"),
        ({"dropout": True}, "dropout"),  # a bool is not a number
        ({"noise": "0.3"}, "noise"),
        ({"gap": 0.2}, "gap"),
        ({"distance": -1.0}, "distance"),
        ({"compute_scale": 0.0}, "compute_scale"),
        ({"timing": "wall", "compute_scale": 2.0}, "compute_scale"),
        ({"timing": "sundial"}, "timing"),
    ],
)
def test_run_refuses_bad_flags_before_any_work(monkeypatch, capsys, flags, needle):
    monkeypatch.setattr(commands, "run_episode", _no_work)
    with pytest.raises(SystemExit) as info:
        commands.run(**flags)
    assert info.value.code == commands.EXIT_USAGE
    assert needle in capsys.readouterr().err


class _Result(SimpleNamespace):
    def to_dict(self):
        return {"outcome": self.outcome}


@pytest.mark.parametrize(
    ("outcome", "code"),
    [("cleared", None), ("collided", 1), ("fell", 1), ("incomplete", 1), ("infeasible", 1)],
)
def test_run_exit_status_says_whether_the_course_was_cleared(monkeypatch, outcome, code):
    seen = []
    monkeypatch.setattr(
        commands, "run_episode", lambda s: seen.append(s) or _Result(outcome=outcome)
    )
    if code is None:
        commands.run(json=True)
    else:
        with pytest.raises(SystemExit) as info:
            commands.run(json=True)
        assert info.value.code == code
    assert seen[0].timing == "modelled"


def test_run_wall_clock_is_passed_on_and_announced(monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(
        commands, "run_episode", lambda s: seen.append(s) or _Result(outcome="cleared")
    )
    commands.run(timing="wall", json=True)
    assert seen[0].timing == "wall"
    assert "may differ from run to run" in capsys.readouterr().err
    commands.run(compute_scale=3.0, json=True)
    assert seen[1].timing == "modelled" and seen[1].compute_scale == 3.0


def _row(k: int) -> dict:
    return {
        "scenario": {"height_m": 0.3, "distance_m": 4.0, "speed_mps": 2.4,
                     "lidar_noise_m": 0.01, "seed": k},
        "outcome": "cleared", "reason": "ok", "cleared": True, "min_clearance_m": 0.05,
    }  # fmt: skip


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        ({"out": "/nonexistent/dir/r.json"}, "does not exist"),
        ({"out": "."}, "is a folder"),
        ({"workers": -1}, "workers"),
        ({"workers": 10_000}, "workers"),
        ({"episodes": 0}, "episodes"),
        ({"episodes": 2.5}, "episodes"),
        ({"seed": -1}, "seed"),
        ({"speeds": (9.0,)}, "speeds"),
        ({"height_min": 0.5, "height_max": 0.3}, "height"),
        ({"noise": True}, "noise"),
    ],
)
def test_evaluate_refuses_bad_flags_before_the_sweep(monkeypatch, capsys, flags, needle):
    monkeypatch.setattr(commands, "sweep_rows", _no_work)
    with pytest.raises(SystemExit) as info:
        commands.evaluate(**flags)
    assert info.value.code == commands.EXIT_USAGE
    assert needle in capsys.readouterr().err


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write to a read-only folder")
def test_evaluate_checks_out_is_writable_before_the_sweep(monkeypatch, tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    monkeypatch.setattr(commands, "sweep_rows", _no_work)
    try:
        with pytest.raises(SystemExit) as info:
            commands.evaluate(out=str(locked / "r.json"))
        assert info.value.code == commands.EXIT_USAGE
    finally:
        locked.chmod(0o700)


def test_an_interrupted_sweep_keeps_what_it_finished(monkeypatch, tmp_path):
    out = tmp_path / "r.json"

    def three_then_ctrl_c(scenarios, workers):
        assert out.exists() and json.loads(out.read_text()) == []  # written before the sweep
        yield from (_row(k) for k in range(3))
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "sweep_rows", three_then_ctrl_c)
    with pytest.raises(SystemExit) as info:
        commands.evaluate(episodes=10, out=str(out))
    assert info.value.code == commands.EXIT_NOT_CLEARED
    assert [r["scenario"]["seed"] for r in json.loads(out.read_text())] == [0, 1, 2]


def test_a_completed_sweep_exits_zero_whatever_its_outcomes(monkeypatch, tmp_path):
    out = tmp_path / "r.csv"
    rows = [{**_row(k), "outcome": "collided", "cleared": False} for k in range(4)]
    monkeypatch.setattr(commands, "sweep_rows", lambda s, w: iter(rows))
    commands.evaluate(episodes=4, out=str(out), timing="wall")  # returns: exit status 0
    assert len(out.read_text().splitlines()) == 1 + 4


def test_results_are_rewritten_as_rows_come(tmp_path):
    results = commands.ResultsFile(str(tmp_path / "r.json"), every_s=0.0)
    for k in range(3):
        results.add(_row(k))
        assert len(json.loads((tmp_path / "r.json").read_text())) == k + 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_the_entry_point_exits_2_on_usage_errors_and_documents_the_codes():
    for args in (
        ["run", "--seed", "-5"],
        ["run", "--seed", "abc"],
        ["evaluate", "--workers", "-1"],
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "studio.cli", *args], capture_output=True, text=True, timeout=120
        )
        assert proc.returncode == 2, (args, proc.stderr[-300:])
    help_text = subprocess.run(
        [sys.executable, "-m", "studio.cli", "run", "--help"], capture_output=True, text=True,
        timeout=120,
    ).stdout  # fmt: skip
    assert "Exit status: 0" in help_text and "2 usage error" in help_text


@pytest.mark.parametrize(
    ("command", "flags"),
    [("studio", {"port": 80}), ("studio", {"port": 70000}), ("studio", {"host": " "}),
     ("stride", {"samples": 1}), ("stride", {"speed": float("nan")})],
)  # fmt: skip
def test_studio_and_stride_refuse_bad_flags(capsys, command, flags):
    from studio import cli

    with pytest.raises(SystemExit) as info:
        cli.COMMANDS[command](**flags)
    assert info.value.code == commands.EXIT_USAGE and "error:" in capsys.readouterr().err
