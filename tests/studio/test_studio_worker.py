"""LatestValueWorker: latest value wins, no stale queue, debounce; driven by events, not sleeps.

Every wait below is on an event the worker raises; the timeouts only stop a hung test.
"""

import threading

from studio.replan import LatestValueWorker

HANG_S = 30.0  # only a guard against a hung worker, never what a test measures


class FakeClock:
    """A clock that moves only when the test says so (the worker's debounce clock).

    ``wait`` blocks until the worker is notified (a submit, ``advance`` or stop), whatever
    the timeout, and logs (time, timeout) each time the worker goes into it: the worker
    has then read the clock and decided how much longer the input must stay quiet.
    """

    def __init__(self):
        self.t = 0.0
        self.log = []
        self._logged = threading.Condition()
        self._cond = None

    def now(self):
        return self.t

    def wait(self, cond, timeout_s):
        self._cond = cond
        with self._logged:
            self.log.append((self.t, timeout_s))
            self._logged.notify_all()
        cond.wait()

    def wait_for_wait(self, t, timeout_s):
        """Block until the worker has waited at clock time t for timeout_s more."""

        def seen():
            return any(abs(a - t) < 1e-12 and abs(b - timeout_s) < 1e-12 for a, b in self.log)

        with self._logged:
            assert self._logged.wait_for(seen, HANG_S), self.log

    def advance(self, dt):
        # Under the worker's lock, which it holds except inside cond.wait(): the notify
        # cannot fall between its reading the clock and its waiting.
        with self._cond:
            self.t += dt
            self._cond.notify_all()


def test_latest_value_wins_and_no_stale_queue():
    results, lock = [], threading.Lock()
    started, release = threading.Event(), threading.Event()

    def blocking_square(x):
        started.set()
        assert release.wait(HANG_S)
        return x * x

    def publish(job, result):
        with lock:
            results.append((job.value, result))

    worker = LatestValueWorker(blocking_square, publish, debounce_s=0.0)
    try:
        worker.submit(0)
        assert started.wait(HANG_S)  # the worker is inside compute(0)
        for k in range(1, 60):  # 59 changes while it computes: a queue would run 59 more solves
            worker.submit(k)
        release.set()
        assert worker.wait_idle(HANG_S)
    finally:
        release.set()
        worker.stop()
    # The running computation finishes; of the 59 values submitted meanwhile only the newest runs.
    assert results == [(0, 0), (59, 59 * 59)]
    assert worker.computed == 2


def test_debounce_collapses_a_burst():
    seen, clock = [], FakeClock()
    worker = LatestValueWorker(
        lambda x: x, lambda job, r: seen.append(r), debounce_s=0.1, clock=clock
    )
    try:
        for k in range(20):  # a burst at one instant
            worker.submit(k)
        clock.wait_for_wait(0.0, 0.1)
        clock.advance(0.099)
        clock.wait_for_wait(0.099, 0.1 - 0.099)  # still inside the debounce: 1 ms to go
        assert seen == [] and worker.computed == 0
        worker.submit(20)  # a change 99 ms in restarts the quiet time
        clock.wait_for_wait(0.099, 0.1)
        clock.advance(0.099)  # 198 ms after the burst, but 99 ms after the last change
        clock.wait_for_wait(0.198, 0.1 - 0.099)
        assert seen == [] and worker.computed == 0
        clock.advance(0.001)  # 100 ms of quiet
        assert worker.wait_idle(HANG_S)
    finally:
        worker.stop()
    assert seen == [20]
    assert worker.computed == 1


def test_worker_survives_an_exception():
    errors, seen = [], []

    def compute(x):
        if x < 0:
            raise ValueError("negative")
        return x

    worker = LatestValueWorker(
        compute, lambda job, r: seen.append(r), lambda job, e: errors.append(str(e)), 0.0
    )
    try:
        worker.submit(-1)
        assert worker.wait_idle(HANG_S)
        worker.submit(3)
        assert worker.wait_idle(HANG_S)
    finally:
        worker.stop()
    assert errors == ["negative"]
    assert seen == [3]
