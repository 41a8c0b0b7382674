import threading
import time

from studio.replan import LatestValueWorker


def test_latest_value_wins_and_no_stale_queue():
    results, lock = [], threading.Lock()

    def slow_square(x):
        time.sleep(0.05)
        return x * x

    def publish(job, result):
        with lock:
            results.append((job.value, result))

    worker = LatestValueWorker(slow_square, publish, debounce_s=0.0)
    try:
        for k in range(60):  # ~0.3 s of submissions: a queue would run 60 solves (3 s)
            worker.submit(k)
            time.sleep(0.005)
        assert worker.wait_idle(5.0)
    finally:
        worker.stop()
    assert results[-1] == (59, 59 * 59)
    # Each computation takes 50 ms, so at most ~0.3/0.05 + 2 can have run.
    assert worker.computed <= 9
    values = [v for v, _ in results]
    assert values == sorted(values)  # never an older value after a newer one


def test_debounce_collapses_a_burst():
    seen = []
    worker = LatestValueWorker(lambda x: x, lambda job, r: seen.append(r), debounce_s=0.1)
    try:
        for k in range(20):
            worker.submit(k)
        assert worker.wait_idle(5.0)
    finally:
        worker.stop()
    assert seen == [19]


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
        assert worker.wait_idle(5.0)
        worker.submit(3)
        assert worker.wait_idle(5.0)
    finally:
        worker.stop()
    assert errors == ["negative"]
    assert seen == [3]
