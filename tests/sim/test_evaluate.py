"""The sweep's summary table, on hand-made rows whose figures are known."""

from sim.evaluate import table


def _row(height, cleared, refines=()):
    return {
        "scenario": {"height_m": height, "speed_mps": 2.4, "distance_m": 5.0, "seed": 0},
        "outcome": "cleared" if cleared else "fell",
        "cleared": cleared,
        "refines": list(refines),
    }


def test_table_counts_the_in_flight_re_plans():
    applied = {"status": "applied", "solve_s": 0.03, "shift_m": 0.09, "pitch_shift_rad": -0.1}
    late = {"status": "late", "solve_s": 0.09, "shift_m": -0.02, "pitch_shift_rad": 0.0}
    failed = {"status": "failed", "solve_s": 0.05, "shift_m": 0.05, "pitch_shift_rad": 0.0}
    rows = [_row(0.30, True, [applied]), _row(0.35, False, [late, failed]), _row(0.38, True)]
    text = table(rows)
    assert "all 2/3 (66.7%)" in " ".join(text.split())
    line = next(s for s in text.splitlines() if s.startswith("In-flight jump re-plan"))
    assert "applied 1, late 1, failed 1 of 3" in line
    assert "median 50.0" in line  # solve times 30, 50, 90 ms
    assert "|distance shift| [cm] median 5.0" in line  # 9, 2, 5 cm


def test_table_without_re_plans_has_no_re_plan_line():
    assert "re-plan" not in table([_row(0.30, True)])


def test_a_sweep_of_courses_places_the_second_box_beyond_the_first():
    import pytest

    from sim.evaluate import Sweep

    scenarios = Sweep(episodes=5, second_gap_m=4.0, seed=3).scenarios()
    for s in scenarios:
        first, second = s.obstacles
        assert second.height_m == first.height_m and second.depth_m == first.depth_m
        assert second.distance_m - first.far_face_m == pytest.approx(4.0)
    assert all(len(s.obstacles) == 1 for s in Sweep(episodes=3).scenarios())
    with pytest.raises(ValueError, match="second_gap_m"):
        Sweep(second_gap_m=-1.0)


def test_a_worker_builds_its_jump_planner_once(monkeypatch):
    """A worker's episodes lease the process's planner: built once, reset by each episode."""
    from planner import pipeline
    from sim import evaluate
    from sim.episode import Scenario

    built, used = [], []
    pool = pipeline.PlannerPool(build=lambda *a: built.append(a) or object())
    monkeypatch.setattr(evaluate, "JUMP_PLANNERS", pool)
    monkeypatch.setattr(
        evaluate, "run_episode", lambda s, jump_planner: used.append(jump_planner) or s
    )
    monkeypatch.setattr(evaluate, "summarise", lambda result: {"ok": True})
    for seed in range(3):
        assert evaluate._worker_episode(Scenario(seed=seed)) == {"ok": True}
    assert len(built) == 1 and used[0] is used[1] is used[2]


def test_the_progress_bar_counts_and_is_quiet_off_a_terminal(capsys):
    from sim.evaluate import SweepProgress

    with SweepProgress(3) as bar:  # stderr is captured: not a terminal
        for ok in (True, False, True):
            bar.advance({"cleared": ok})
    assert (bar.done, bar.cleared) == (3, 2)
    assert capsys.readouterr().err == ""


def test_a_bad_backend_is_refused_with_its_name():
    import pytest

    from sim.evaluate import check_backend, iter_rows

    with pytest.raises(ValueError, match="'dask'"):
        check_backend("dask")
    with pytest.raises(ValueError, match="needs backend 'ray'"):
        next(iter_rows([], backend="local", address="auto"))
