"""Helpers shared by the studio tests (ports, Chromium flags, artifact folder)."""

import socket
from pathlib import Path

from studio.chromium import CHROMIUM, CHROMIUM_ARGS  # noqa: F401 (the tests take them from here)

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def relaxed_defaults():
    """The paper's defaults with a generous compute budget for the jump NLP.

    The jump planner begins no new start after ``JumpParams.max_solve_time_s`` of
    its (modelled, so machine-independent) compute clock; the tests check the plans
    a cold start finds, not the solver's speed (that is measured in bench/).
    """
    import dataclasses

    from studio.settings import StudioSettings

    settings = StudioSettings()
    if settings.jump is not None:
        jump = dataclasses.replace(settings.jump, max_solve_time_s=30.0)
        settings = dataclasses.replace(settings, jump=jump)
    return settings
