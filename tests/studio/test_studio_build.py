"""A mid-run jump-NLP build that fails is reported, retried once, then given up on."""

from __future__ import annotations

import threading

import pytest

from studio.runner import BUILD_TRIES, LiveRunner
from studio.runner import thread as runner_module
from studio.settings import StudioSettings


def test_a_failed_build_is_reported_and_not_left_building(monkeypatch):
    events: list[str] = []
    calls = threading.Semaphore(0)

    def broken(*_args, **_kwargs):
        calls.release()
        raise RuntimeError("CasADi ran out of memory")

    monkeypatch.setattr(runner_module, "build_jump_planner", broken)
    runner = LiveRunner(StudioSettings, on_event=events.append)
    params = StudioSettings().jump
    for attempt in range(1, BUILD_TRIES + 1):
        assert runner.jump_planner(params, block=False) is None  # starts a background build
        assert calls.acquire(timeout=30)
        for t in [t for t in threading.enumerate() if t.name == "jump-nlp"]:
            t.join(30)
        assert runner.build_failure(params) == (attempt, "RuntimeError: CasADi ran out of memory")
        assert params not in runner._building  # the old bug: "applies when built" forever
    assert any("jump NLP build failed (2 of 2)" in e for e in events)
    # Given up: no third thread is started for the same parameters.
    assert runner.jump_planner(params, block=False) is None
    for t in [t for t in threading.enumerate() if t.name == "jump-nlp"]:
        t.join(30)
    assert not calls.acquire(blocking=False)


def test_a_blocking_build_raises_to_its_caller(monkeypatch):
    monkeypatch.setattr(
        runner_module, "build_jump_planner", lambda *a, **k: (_ for _ in ()).throw(ValueError("x"))
    )
    with pytest.raises(ValueError, match="x"):
        LiveRunner(StudioSettings).jump_planner(StudioSettings().jump)
