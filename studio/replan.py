"""A debounced, latest-value-wins background worker.

GUI callbacks ``submit`` the newest parameter set; one worker thread waits
until the input has been quiet for ``debounce_s`` and then computes with the
newest value only. Values submitted while a computation runs overwrite each
other in a single slot, so at most one stale computation ever finishes
(never a queue of stale solves). Results carry the submit time, so the
latency from the parameter change to the published result can be measured.

The debounce is a UI feature and reads the wall clock (``time.perf_counter``);
the clock is injectable so a test can drive the debounce with a fake one and
never depend on how fast the machine is.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")


class Clock(Protocol):
    """What the worker needs of a clock: the time, and a wait that a notify can cut short."""

    def now(self) -> float:
        """Seconds, on any fixed origin."""
        ...

    def wait(self, cond: threading.Condition, timeout_s: float) -> None:
        """Wait on ``cond`` (held by the caller) for at most ``timeout_s`` of this clock."""
        ...


class UiClock:
    """The real clock of the GUI debounce: ``time.perf_counter`` and a timed wait.

    A UI timer, not a planning decision (docs/design.md, "Reproducibility rules").
    """

    def now(self) -> float:
        """``time.perf_counter()``."""
        return time.perf_counter()

    def wait(self, cond: threading.Condition, timeout_s: float) -> None:
        """``cond.wait(timeout_s)``."""
        cond.wait(timeout_s)


@dataclass(frozen=True)
class Job(Generic[T]):
    """One submitted value: its sequence number and the time it was submitted (worker's clock)."""

    seq: int
    value: T
    submitted_s: float


class LatestValueWorker(Generic[T, R]):
    """Runs ``compute`` on the newest submitted value in a background thread.

    Args:
        compute: The (slow) function of a value.
        publish: Called in the worker thread with (job, result) after each computation.
        on_error: Called with (job, exception) if ``compute`` raises; the worker survives.
        debounce_s: Quiet time after the last submit before computing.
        name: Thread name.
        clock: Time source of the debounce and of ``Job.submitted_s`` (default the wall clock).
    """

    def __init__(
        self,
        compute: Callable[[T], R],
        publish: Callable[[Job[T], R], None],
        on_error: Callable[[Job[T], BaseException], None] | None = None,
        debounce_s: float = 0.02,
        name: str = "replan",
        clock: Clock | None = None,
    ):
        self._clock = clock or UiClock()
        self._compute = compute
        self._publish = publish
        self._on_error = on_error
        self._debounce_s = debounce_s
        self._cond = threading.Condition()
        self._pending: Job[T] | None = None
        self._seq = 0
        self._busy = False
        self._stopped = False
        self._done_seq = 0
        self.computed = 0  # number of computations run (for tests: no stale queue)
        self._current: Job[T] | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, value: T) -> int:
        """Offer a new value; returns its sequence number."""
        with self._cond:
            self._seq += 1
            self._pending = Job(self._seq, value, self._clock.now())
            self._cond.notify_all()
            return self._seq

    @property
    def current_job(self) -> Job[T] | None:
        """The job being computed (read from inside ``compute``)."""
        return self._current

    @property
    def latest_seq(self) -> int:
        """Sequence number of the newest submitted value."""
        return self._seq

    def wait_idle(self, timeout_s: float = 10.0) -> bool:
        """Block until the newest submitted value has been computed (for tests and scripts)."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._pending is not None or self._busy or self._done_seq < self._seq:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._stopped:
                    return False
                self._cond.wait(remaining)
            return True

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the thread (a running computation is allowed to finish)."""
        with self._cond:
            self._stopped = True
            self._cond.notify_all()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._stopped:
                    self._cond.wait()
                if self._stopped:
                    return
                # Debounce: wait until no newer value has arrived for debounce_s.
                while True:
                    job = self._pending
                    quiet = self._clock.now() - job.submitted_s
                    if quiet >= self._debounce_s or self._stopped:
                        break
                    self._clock.wait(self._cond, self._debounce_s - quiet)
                if self._stopped:
                    return
                job, self._pending, self._busy = self._pending, None, True
                self._current = job
            try:
                result = self._compute(job.value)
                self.computed += 1
                self._publish(job, result)
            except BaseException as err:  # the worker must survive any input
                if self._on_error is not None:
                    self._on_error(job, err)
                else:
                    traceback.print_exc()
            finally:
                with self._cond:
                    self._busy = False
                    self._done_seq = max(self._done_seq, job.seq)
                    self._cond.notify_all()


def describe(value: Any) -> str:
    """Short text of an exception for the status line."""
    if isinstance(value, BaseException):
        return f"{type(value).__name__}: {value}"
    return str(value)
