"""The autonomy loop's modes and their transitions, as a table (paper Fig. 2).

Each row is (mode, event, guard) → next mode. The loop reports events (a front
touchdown, a feasible plan, no feasible jump) and :func:`next_mode` looks the
next mode up; an event a mode does not expect is a bug in the loop and raises.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Mode(StrEnum):
    """States of the autonomy state machine."""

    RUNNING = "running"  # nominal bound, no obstacle in view
    APPROACHING = "approaching"  # obstacle tracked, approach MPC adjusting the speed
    JUMPING = "jumping"  # the jump stride is executing (planned in the stride before)
    LANDING = "landing"  # the landing stride is executing
    RECOVERING = "recovering"  # back to nominal speed after the landing
    STOPPED = "stopped"  # no feasible jump: the episode is stopped before impact


class Event(StrEnum):
    """What the loop reports to the state machine."""

    JUMP_STRIDE = "jump_stride"  # a front touchdown starts the stride of the armed jump
    TOUCHDOWN = "touchdown"  # any other front touchdown
    PLANNED = "planned"  # a feasible approach plan, or a jump plan, drives the strides
    NO_JUMP = "no_jump"  # no feasible jump (or the obstacle seen too late): stop


@dataclass(frozen=True)
class Transition:
    """One row of the table.

    Attributes:
        mode: The mode the event comes in.
        event: The event.
        next: The mode after it.
        guard: Name of the condition the row needs (None: always); the loop passes
            the conditions' values to :func:`next_mode`.
        why: What the row means.
    """

    mode: Mode
    event: Event
    next: Mode
    guard: str | None = None
    why: str = ""


# Modes whose strides decide; the landing stride too, for the next box (plan_from_landing).
_DECIDING = (Mode.RUNNING, Mode.APPROACHING, Mode.RECOVERING, Mode.LANDING)

TRANSITIONS: tuple[Transition, ...] = (
    Transition(Mode.APPROACHING, Event.JUMP_STRIDE, Mode.JUMPING, why="the armed jump flies"),
    Transition(Mode.JUMPING, Event.TOUCHDOWN, Mode.LANDING, why="the landing touchdown"),
    Transition(Mode.LANDING, Event.TOUCHDOWN, Mode.RECOVERING, why="back to the nominal speed"),
    Transition(
        Mode.RECOVERING,
        Event.TOUCHDOWN,
        Mode.RUNNING,
        guard="recovered",
        why="no recovery strides left",
    ),
    Transition(Mode.RECOVERING, Event.TOUCHDOWN, Mode.RECOVERING, why="recovery strides left"),
    Transition(Mode.RUNNING, Event.TOUCHDOWN, Mode.RUNNING),
    Transition(Mode.APPROACHING, Event.TOUCHDOWN, Mode.APPROACHING),
    Transition(Mode.STOPPED, Event.TOUCHDOWN, Mode.STOPPED, why="stopped for good"),
    *(
        Transition(m, Event.PLANNED, Mode.APPROACHING, why="a feasible plan drives the strides")
        for m in _DECIDING
    ),
    *(
        Transition(m, Event.NO_JUMP, Mode.STOPPED, why="stop before the obstacle")
        for m in _DECIDING
    ),
)


def next_mode(mode: Mode, event: Event, **guards: bool) -> Mode:
    """The mode after ``event`` in ``mode``: the first row that matches and whose guard holds.

    Args:
        mode: The current mode.
        event: The event.
        **guards: The values of the rows' guards (a guard not given is false).

    Raises:
        ValueError: If no row takes the event in this mode.
    """
    for row in TRANSITIONS:
        if row.mode == mode and row.event == event and (row.guard is None or guards.get(row.guard)):
            return row.next
    raise ValueError(f"the autonomy loop does not expect {str(event)!r} in mode {str(mode)!r}")
