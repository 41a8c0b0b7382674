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
    _assert_run_refuses(monkeypatch, capsys, flags, needle)


def _assert_run_refuses(monkeypatch, capsys, flags, needle):
    """`run` exits with the usage status and names ``needle`` before simulating anything."""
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
        ({"boxes_min": 0}, "boxes_min must be in [1, 10], got 0"),
        ({"boxes_min": 3, "boxes_max": 2}, "boxes_max must be in [3, 10], got 2"),
        ({"boxes_max": 2.5}, "boxes_max must be an integer"),
        ({"boxes_max": 3, "gap_min": 0.2}, "gap_min must be in [0.5, 50"),
        ({"boxes_max": 3, "gap_min": 5.0, "gap_max": 4.0}, "gap_max must be in [5"),
        ({"gap_min": 4.0, "gap_max": 4.0}, "need courses of several boxes"),
        ({"gap": 4.0, "boxes_max": 3}, "--gap 4 (courses of two boxes of the same size) and"),
        ({"depth_min": 0.0}, "depth_min must be in [0.01, 2"),
        ({"depth_max": 2.5}, "depth_max must be in [0.05, 2"),
        ({"speed_min": 0.5, "speed_max": 3.0}, "speed_min must be in [1"),
        ({"speed_min": 2.0}, "speed_max must be in [2"),
        ({"speed_min": 2.0, "speed_max": 3.0, "speeds": (2.4, 3.0)}, "--speeds 2.4 3 and"),
        ({"boxes_max": 10, "gap_max": 50.0}, "beyond 100 m"),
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


def _scenarios(monkeypatch, **flags):
    """The scenarios ``evaluate`` would run with these flags."""
    seen = []
    monkeypatch.setattr(commands, "sweep_rows", lambda s, w: seen.extend(s) or iter(()))
    commands.evaluate(**flags)
    return seen


def test_the_course_flags_at_their_defaults_draw_the_default_sweep(monkeypatch):
    base = _scenarios(monkeypatch, episodes=12, seed=3)
    same = _scenarios(monkeypatch, episodes=12, seed=3, boxes_min=1, boxes_max=1,
                      depth_min=0.05, depth_max=0.05, gap_min=3.0, gap_max=8.0)  # fmt: skip
    assert same == base and all(len(s.obstacles) == 1 for s in base)
    # --gap: two boxes of the same size, the first where the single-box sweep has it.
    two = _scenarios(monkeypatch, episodes=12, seed=3, gap=4.0)
    for s, b in zip(two, base, strict=True):
        first, second = s.obstacles
        assert first == b.obstacles[0] and second.height_m == first.height_m
        assert second.distance_m == first.far_face_m + 4.0
    # Courses of 2-4 boxes and a range of speeds keep the first boxes, and draw the rest.
    courses = _scenarios(monkeypatch, episodes=12, seed=3, boxes_min=2, boxes_max=4,
                         gap_min=3.0, gap_max=8.0, speed_min=1.8, speed_max=3.2)  # fmt: skip
    assert [s.obstacles[0] for s in courses] == [s.obstacles[0] for s in base]
    assert {len(s.obstacles) for s in courses} <= {2, 3, 4}
    assert all(1.8 <= s.speed_mps <= 3.2 for s in courses)
    assert len({s.speed_mps for s in courses}) == 12  # one speed per episode


@pytest.mark.parametrize(
    ("flags", "boxes"),
    [
        ({}, [(5.0, 0.33, 0.05)]),
        ({"height": (0.3,), "gap": (4.0,)}, [(5.0, 0.3, 0.05), (9.05, 0.3, 0.05)]),
        ({"height": (0.3, 0.35, 0.4), "gap": (4.0,), "depth": (0.1,)},
         [(5.0, 0.3, 0.1), (9.1, 0.35, 0.1), (13.2, 0.4, 0.1)]),
        ({"height": (0.3,), "gap": (4.0, 6.0)},
         [(5.0, 0.3, 0.05), (9.05, 0.3, 0.05), (15.1, 0.3, 0.05)]),
        ({"height": (0.3, 0.4), "distance": (4.0, 9.5), "depth": (0.05, 0.2)},
         [(4.0, 0.3, 0.05), (9.5, 0.4, 0.2)]),
    ],
)  # fmt: skip
def test_run_takes_one_value_per_box(monkeypatch, flags, boxes):
    seen = []
    monkeypatch.setattr(
        commands, "run_episode", lambda s: seen.append(s) or _Result(outcome="cleared")
    )
    commands.run(**flags, json=True)
    got = [(o.distance_m, o.height_m, o.depth_m) for o in seen[0].obstacles]
    assert len(got) == len(boxes)
    assert [v for b in got for v in b] == pytest.approx([v for b in boxes for v in b])


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        ({"height": (0.3, 0.35)}, "a course of 2 boxes needs --gap"),
        ({"height": (0.3, 0.35), "gap": (4.0,), "depth": (0.1, 0.2, 0.3)},
         "height has 2 values for a course of 3 boxes"),
        ({"height": (0.3, 0.35, 0.4), "gap": (4.0, 5.0, 6.0)},
         "height has 3 values for a course of 4 boxes"),
        ({"height": (0.3,), "gap": (4.0, 0.2)}, "gap must be in [0.5, 50"),
        ({"height": (0.3, 1.2), "gap": (4.0,)}, "height must be in (0, 1]"),
        ({"distance": (4.0, 9.0), "gap": (4.0,)}, "exclude each other"),
        ({"distance": (4.0, 4.2), "height": (0.3,)}, "at least 0.5 m apart"),
        ({"height": ()}, "height needs at least one value"),
        ({"height": (0.3,), "gap": (1.0,) * 10}, "boxes of the course must be in [1, 10]"),
    ],
)  # fmt: skip
def test_run_refuses_a_course_that_does_not_fit(monkeypatch, capsys, flags, needle):
    _assert_run_refuses(monkeypatch, capsys, flags, needle)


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


# ---------------------------------------------------------------- honest run tables (issue 22)
def _ob(jumped, cleared, collided=False, clearance=0.723, geoms=(), passed=None):
    from planner.model import Obstacle

    return SimpleNamespace(
        obstacle=Obstacle(4.0, 0.4), jumped=jumped, cleared=cleared, collided=collided,
        passed=cleared if passed is None else passed,
        contact_geoms=list(geoms), min_clearance_m=clearance,
        predicted_apex_m=0.60 if jumped else None, simulated_apex_m=0.59 if jumped else None,
        speed_after_mps=[2.35, 2.45] if jumped else [],
    )  # fmt: skip


def _stride(index, mode="approaching", distance=1.3, kind=None, ok=None):
    return SimpleNamespace(
        index=index, time_s=0.33 * index, mode=mode, speed_mps=2.4,
        detected_distance_m=distance, detected_height_m=0.4 if distance else None,
        n_star=None, speed_change_mps=None, speed_command_mps=None, jump_kind=kind,
        jump_success=ok, jump_solve_s=0.02 if kind else None, note="", approach_reason="",
        refine_status="", jump_depth_m=0.05 if kind else None,
    )  # fmt: skip


def _episode(outcome, obstacles, strides, reason=""):
    from sim.episode import Scenario

    return SimpleNamespace(
        outcome=outcome, cleared=outcome == "cleared", collided=outcome == "collided",
        fell=outcome == "fell", infeasible=outcome == "infeasible", reason=reason,
        obstacles=obstacles, strides=strides, sim_time_s=1.0, wall_time_s=2.0,
        jump_solve_times_s=[0.02], scenario=Scenario(),
    )  # fmt: skip


def test_a_box_never_jumped_has_no_clearance_and_the_table_says_why_it_stopped(capsys):
    result = _episode(
        "infeasible",
        [_ob(jumped=False, cleared=False, clearance=0.723)],
        [_stride(0, distance=2.0), _stride(1, distance=0.3, kind="emergency", ok=False)],
        reason="infeasible: obstacle seen too late: 0.20 m left at the next stride",
    )
    commands.print_result(result)
    out = capsys.readouterr().out
    lines = out.splitlines()
    box = lines[2].split()
    assert box[:6] == ["1", "0.40", "0.05", "4.00", "not", "passed"] and box[6] == "no"
    assert box[7:] == ["–"] * 4  # clearance, apex planned, apex simulated, speeds after
    assert "0.723" not in out and "72.3" not in out  # a robot that stopped has no margin
    assert "True" not in out and "False" not in out
    assert lines[-1] == (
        "Stopped 0.30 m before the 0.40 m box at 4.00 m: seen too late to plan a jump "
        "(0.20 m left at the next stride)."
    )
    assert "emergency" in lines[6] and " no " in lines[6]  # the failed plan: kind and "no"
    assert lines[6].split()[11] == "0.05" and lines[5].split()[11] == "–"  # planned depth


def test_the_closing_sentence_of_a_cleared_and_a_collided_run():
    cleared = _episode(
        "cleared", [_ob(jumped=True, cleared=True, clearance=0.057)],
        [_stride(0), _stride(1, mode="jumping", distance=None)],
    )  # fmt: skip
    assert commands.closing_sentence(cleared) == (
        "Cleared the 0.40 m box at 4.00 m with 5.7 cm to spare (apex 0.59 m simulated, "
        "0.60 m planned), jumping at t = 0.33 s."
    )
    hit = _episode(
        "collided", [_ob(jumped=True, cleared=False, collided=True, geoms=["hind_shin"])], []
    )
    assert commands.closing_sentence(hit) == (
        "Hit the 0.40 m box at 4.00 m in its jump (contact: hind_shin)."
    )
    # A box passed before a fall is not "cleared" (the episode failed) but it was passed.
    fell = _episode(
        "fell", [_ob(jumped=True, cleared=False, passed=True)], [],
        reason="fell at t = 5.25 s, x = 12.66 m",
    )  # fmt: skip
    assert commands.closing_sentence(fell) == (
        "Cleared the 0.40 m box at 4.00 m, then fell at t = 5.25 s, x = 12.66 m."
    )


def test_a_box_passed_before_a_fall_says_passed_and_a_stop_keeps_the_planners_reason(capsys):
    fell = _episode(
        "fell", [_ob(jumped=True, cleared=False, passed=True)], [_stride(0)],
        reason="fell at t = 5.25 s, x = 12.66 m",
    )  # fmt: skip
    commands.print_result(fell)
    box = capsys.readouterr().out.splitlines()[2].split()
    assert box[4] == "passed" and box[5] == "yes"
    why = "the closest plan has the front foot 9.7 cm into the ground at landing at t = 0.59 s (31)"
    stopped = _episode(
        "infeasible", [_ob(jumped=False, cleared=False)], [_stride(0, distance=0.75)],
        reason=f"infeasible: no feasible jump over the 29 cm box 0.75 m ahead (7 start(s)): {why}",
    )  # fmt: skip
    assert commands.closing_sentence(stopped) == (
        "Stopped 0.75 m before the 0.40 m box at 4.00 m: no jump was feasible from the "
        f"stride the approach reached: {why}."
    )


def _cli(*args, env=None):
    return subprocess.run(
        [sys.executable, "-m", "studio.cli", *args], capture_output=True, text=True,
        timeout=300, env=env,
    )  # fmt: skip


def test_help_imports_neither_the_planner_nor_the_simulator_and_has_no_markup():
    probe = (
        "import sys; from studio import cli\n"
        "try:\n    cli.entrypoint(['evaluate', '--help'])\nexcept SystemExit:\n    pass\n"
        "print('HEAVY', sorted(m for m in ('casadi', 'mujoco', 'planner', 'sim') "
        "if m in sys.modules))"
    )
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert "HEAVY []" in proc.stdout, proc.stdout[-500:] + proc.stderr[-500:]
    assert "--episodes" in proc.stdout and "--gap" in proc.stdout
    for args in (["--help"], ["run", "--help"], ["evaluate", "--help"], ["stride", "--help"]):
        text = _cli(*args).stdout
        assert "``" not in text and ":func:" not in text, args


def test_version_and_the_same_json_flag_everywhere():
    from studio import cli

    proc = _cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"cheetah-jump {cli.version()}"
    for flag in ("--json", "--json-output"):  # the old name stays as an alias
        proc = _cli("stride", "--samples", "3", flag)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["speed_mps"] == 2.4
        assert ("deprecated" in proc.stderr) == (flag == "--json-output")
    assert "--json" in _cli("run", "--help").stdout


@pytest.mark.parametrize(
    ("path", "needle"),
    [("run.txt", ".npz"), ("/nonexistent/dir/run.npz", "does not exist"), (".", ".npz")],
)
def test_run_save_refuses_a_bad_target_before_any_work(monkeypatch, capsys, path, needle):
    from studio import cli

    monkeypatch.setattr(cli, "record_run", _no_work)
    monkeypatch.setattr(commands, "run_episode", _no_work)
    with pytest.raises(SystemExit) as info:
        cli.run(save=path)
    assert info.value.code == commands.EXIT_USAGE
    assert needle in capsys.readouterr().err


def test_run_save_writes_a_run_the_studio_loads(tmp_path):
    from studio.runner import load_run

    target = tmp_path / "short.npz"
    # A box 1 m ahead is seen too late: a short episode (a few frames), still a real run.
    proc = _cli("run", "--distance", "1.0", "--height", "0.3", "--save", str(target))
    assert proc.returncode == 1, proc.stderr[-800:]
    assert "Stopped" in proc.stdout and str(target) in proc.stdout
    rec = load_run(target)
    assert rec.frames and rec.summary["outcome"] == "infeasible"


def test_a_small_sweep_of_two_box_courses_runs_and_its_replay_runs_the_same_course(tmp_path):
    out, page = tmp_path / "r.json", tmp_path / "r.html"
    flags = "--boxes-min 2 --boxes-max 2 --episodes 2 --workers 2 --seed 3".split()
    proc = _cli("evaluate", *flags, "--out", str(out), "--report", str(page))
    assert proc.returncode == 0, proc.stderr[-800:]
    rows = json.loads(out.read_text())
    assert len(rows) == 2
    for r in rows:
        boxes, outcomes = r["scenario"]["boxes"], r["box_outcomes"]
        assert len(boxes) == len(outcomes) == 2 and 3.0 <= boxes[1]["gap_m"] <= 8.0
        assert r["cleared"] == (outcomes == ["cleared", "cleared"])
    assert "Per box of the course" in proc.stdout and "Courses cleared whole: " in proc.stdout
    assert "Success per box of the course" in page.read_text()
    from sim.report import replay_command

    argv = replay_command(rows[0]).split()[1:]
    replay = _cli(*argv, "--json")
    assert replay.returncode == (0 if rows[0]["cleared"] else 1), replay.stderr[-800:]
    again = json.loads(replay.stdout)
    placed = [{k: o["obstacle"][k] for k in ("distance_m", "height_m", "depth_m")}
              for o in again["obstacles"]]  # fmt: skip
    assert placed == [{k: b[k] for k in placed[0]} for b in rows[0]["scenario"]["boxes"]]
    assert again["outcome"] == rows[0]["outcome"] and again["reason"] == rows[0]["reason"]
