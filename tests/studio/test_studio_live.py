"""Live simulation in the studio: the runner's frames, its controls, files, several clients."""

import dataclasses
import math
import time

import numpy as np
import pytest
import viser
from studio_testing import free_port, relaxed_defaults

from planner.model import Obstacle
from sim.episode import run_episode
from studio.live import LiveStreamer, LiveView
from studio.runner import LiveRunner, load_run, scenario_from_settings
from studio.settings import ApproachSettings, ObstacleSet

# A short course: one 20 cm board 3 m ahead (cleared by the autonomy loop at 2.4 m/s).
COURSE = ObstacleSet((Obstacle(4.0, 0.20),))


def course_settings():
    return dataclasses.replace(relaxed_defaults(), obstacles=COURSE)


class Holder:
    """The 'panels': settings the runner polls, changed by the test."""

    def __init__(self, settings):
        self.settings = settings

    def __call__(self):
        return self.settings


@pytest.fixture(scope="module")
def runner():
    holder = Holder(course_settings())
    r = LiveRunner(holder)
    r.holder = holder
    r.set_rate(None)  # as fast as possible
    yield r
    r.stop(timeout_s=10)


@pytest.fixture(scope="module")
def finished(runner):
    """One complete episode through the runner."""
    assert runner.start()
    assert runner.wait(180)
    rec = runner.record
    assert rec.error == ""
    return rec


def test_frames_match_the_simulator(runner, finished):
    rec = finished
    frames = rec.frames
    assert rec.result is not None and rec.result.outcome == "cleared", rec.result.reason
    times = np.array([f.time_s for f in frames])
    assert np.all(np.diff(times) > 0)
    # One frame every 10 ms of simulated time, plus one at every front touchdown.
    grid = np.arange(0.0, times[-1] + 1e-9, runner.frame_period_s)
    on_grid = [
        f for f in frames if not f.touchdown or abs(f.time_s / 0.01 - round(f.time_s / 0.01)) < 1e-6
    ]
    assert abs(len(on_grid) - len(grid)) <= 1
    touchdowns = [f for f in frames if f.touchdown]
    assert len(touchdowns) == len(rec.strides) == len(rec.result.strides)
    for f, entry in zip(touchdowns, rec.strides, strict=True):
        assert f.time_s == entry.time_s
        assert f.com[0] == entry.x_m and f.com[3] == entry.speed_mps
        assert f.stride == entry.index
    # An independent run of the same scenario: MuJoCo is deterministic, so the bodies'
    # poses agree exactly until the first jump stride (after it the NLP's warm start
    # may differ).
    scenario, _ = scenario_from_settings(rec.settings)
    jump_t0 = min(e.time_s for e in rec.strides if e.mode == "jumping")
    reference: dict[float, np.ndarray] = {}

    def grab(loop):
        t = loop.sim.time_s
        if t <= jump_t0:
            m = loop.sim.model
            torso = m.body("torso").id
            ids = [b for b in range(m.nbody) if int(m.body_rootid[b]) == torso]
            reference[round(t, 6)] = loop.sim.data.xpos[ids].copy()

    s = rec.settings
    run_episode(
        dataclasses.replace(scenario, duration_s=jump_t0 + 0.01),
        on_step=grab,
        approach=s.approach.params,
        jump=s.jump,
        perception=s.perception,
        jump_planner=runner.jump_planner(s.jump),
    )
    compared = 0
    for f in frames:
        if f.time_s <= jump_t0:
            np.testing.assert_array_equal(f.xpos, reference[round(f.time_s, 6)])
            compared += 1
    assert compared > 50
    # The jump plan is recorded with the frames of the jump.
    assert any(f.jump is not None and f.jump.executed for f in frames)
    assert rec.result.obstacles[0].cleared and rec.result.min_clearance_m[0] > 0


def test_streamed_poses_are_the_frames(finished):
    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        view = LiveView(server.scene)
        assert view.body_names == finished.body_names
        for frame in finished.frames[::7]:
            view.draw(frame, finished)
            for handle, p, q in zip(view._bodies, frame.xpos, frame.xquat, strict=True):
                np.testing.assert_allclose(handle.position, p, atol=1e-12)
                np.testing.assert_allclose(handle.wxyz, q, atol=1e-12)
        assert view.drawn == len(finished.frames[::7])
        # The root frame carries the track offset (sim world → the studio's track x).
        assert view._root.position[0] == pytest.approx(finished.x_offset_m)
    finally:
        server.stop()


def test_streamer_sends_the_newest_frame(runner, finished):
    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        view = LiveView(server.scene)
        streamer = LiveStreamer(server, runner, view, fps=50.0)
        deadline = time.monotonic() + 10
        while not streamer.sent and time.monotonic() < deadline:
            time.sleep(0.02)
        streamer.stop()
        # The run is over: the newest frame is its last, sent once (no resend while idle).
        assert [i for _, i in streamer.sent] == [finished.frames[-1].index]
    finally:
        server.stop()


def test_save_and_load(runner, finished, tmp_path):
    path = runner.save(tmp_path / "run")
    assert path.suffix == ".npz"
    loaded = load_run(path)
    assert len(loaded.frames) == len(finished.frames)
    for a, b in zip(loaded.frames[::9], finished.frames[::9], strict=False):
        assert a.time_s == b.time_s and a.mode == b.mode and a.stride == b.stride
        assert a.course == b.course and b.course is not None
        np.testing.assert_array_equal(a.xpos, b.xpos)
        np.testing.assert_array_equal(a.force_applied, b.force_applied)
        if b.scan is not None:
            np.testing.assert_array_equal(a.scan.ranges_m, b.scan.ranges_m)
    assert loaded.summary["outcome"] == "cleared"
    assert loaded.settings == finished.settings
    assert [e["index"] for e in loaded.strides] == [e.index for e in finished.strides]
    executed = next(f.jump for f in finished.frames if f.jump is not None and f.jump.executed)
    back = next(f.jump for f in loaded.frames if f.jump is not None and f.jump.executed)
    # The file keeps the plan sampled; read back it is interpolated between samples, off by
    # up to ~2.5e-3 in θ̇ where the stance forces switch.
    t = np.linspace(0, executed.solution.trajectory.duration_s, 7)
    np.testing.assert_allclose(
        back.solution.trajectory.state(t), executed.solution.trajectory.state(t), atol=5e-3
    )
    with pytest.raises(ValueError, match="not a saved studio run"):
        (tmp_path / "junk.npz").write_bytes(b"junk")
        load_run(tmp_path / "junk.npz")


def test_pause_step_change_and_reset(runner, finished):
    holder = runner.holder
    runner.set_rate(4.0)
    runner.step_stride()  # starts a paused run and runs it to the first touchdown
    assert runner.running
    deadline = time.monotonic() + 60
    while not (runner.paused and runner.strides_seen == 1) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert runner.paused and runner.strides_seen == 1
    n = len(runner.record.frames)
    time.sleep(0.3)
    assert len(runner.record.frames) == n  # paused: nothing moves
    assert not runner.start()  # a second Run while one is going is refused…
    assert "already" in runner.message  # …with a message
    # A change of the approach weights applies from the next stride, and is logged.
    new = dataclasses.replace(holder.settings.approach.params, mu=1.2)
    holder.settings = dataclasses.replace(holder.settings, approach=ApproachSettings(new))
    runner.step_stride()
    while runner.strides_seen < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    while not runner.paused and time.monotonic() < deadline:
        time.sleep(0.02)
    assert runner.strides_seen == 2
    assert any("approach MPC applied from stride" in t for _, t in runner.record.changes)
    runner.resume()
    time.sleep(0.2)
    assert runner.stop(timeout_s=30)  # reset: the thread ends promptly
    assert runner.record.stopped and runner.record.result is None
    holder.settings = course_settings()
    runner.set_rate(None)


def test_two_clients_one_disconnects():
    from studio.app import StudioApp
    from studio.live_probe import ProbeClient

    app = StudioApp(port=free_port(), debounce_s=0.005, settings=course_settings())
    try:
        a, b = ProbeClient(app.url), ProbeClient(app.url)
        deadline = time.monotonic() + 20
        while len(app.server.get_clients()) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(app.server.get_clients()) == 2
        app.live.panel.set_rate("2×")
        assert app.live.panel.run()
        assert not app.live.panel.run()  # refused while running
        # Another thread may be drawing the banner right now: it draws again when done.
        deadline = time.monotonic() + 30
        while "already" not in app.live.panel.banner_text and time.monotonic() < deadline:
            time.sleep(0.02)
        assert "already" in app.live.panel.banner_text
        deadline = time.monotonic() + 120
        while len(a.updates) < 10 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(a.updates) >= 10, a.error
        a.close()  # one tab goes away mid-run
        t_closed = time.perf_counter()
        n_b = len(b.updates)
        assert app.live.runner.wait(180)
        time.sleep(0.5)
        assert app.live.runner.record.result is not None
        assert app.live.runner.record.result.outcome == "cleared"
        assert len(b.updates) > n_b + 10  # the other keeps getting frames
        assert any(t > t_closed for t, _ in b.updates)
        while len(app.server.get_clients()) > 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(app.server.get_clients()) == 1
        # What B received are the frames' torso poses (under /live, which holds the offset).
        rec = app.live.runner.record
        torso = rec.body_names.index("torso")
        known = {(round(f.xpos[torso][0], 9), round(f.xpos[torso][2], 9)) for f in rec.frames}
        got = [(round(p[0], 9), round(p[2], 9)) for _, p in b.updates]
        assert sum(g in known for g in got) >= len(got) - 1  # the first: the reset pose
        assert "CLEARED" in app.live.panel.banner_text
        b.close()
    finally:
        app.stop()


def test_bad_rates_and_threads():
    r = LiveRunner(lambda: course_settings())
    with pytest.raises(ValueError, match="rate"):
        r.set_rate(10.0)
    with pytest.raises(ValueError, match="rate"):
        r.set_rate(math.nan)
    assert not r.running and r.latest() is None
    with pytest.raises(ValueError, match="no run"):
        r.save("/tmp/nothing.npz")
    assert r.stop(timeout_s=1)  # stopping with no run is a no-op
    r.step_stride()  # with no run: starts one, paused at its first touchdown
    assert r.running
    assert r.stop(timeout_s=60) and r.record.stopped


def test_wait_right_after_start_sees_a_started_thread(monkeypatch):
    """``wait`` called as soon as a run's record exists (what the UI tests do).

    ``start`` sets the record, then makes and starts the thread; ``wait`` once read
    the thread between the two and ``join`` raised "cannot join thread before it is
    started" (a CI failure beside two CPU hogs). A slowed ``Thread.start`` holds that
    window open for 0.3 s: the lock ``start`` holds must keep ``wait`` out of it.
    """
    import threading

    real_start = threading.Thread.start

    def slow_start(self):
        if self.name == "studio-sim":
            time.sleep(0.3)
        real_start(self)

    monkeypatch.setattr(threading.Thread, "start", slow_start)
    r = LiveRunner(lambda: course_settings())
    r.set_rate(None)
    starter = threading.Thread(target=r.start, name="starter")
    starter.start()
    deadline = time.monotonic() + 60
    while r.record is None and time.monotonic() < deadline:
        time.sleep(0.001)
    assert r.record is not None
    r.wait(0.01)  # raised RuntimeError while the thread was made but not started
    starter.join(60)
    assert r.stop(timeout_s=60)


def test_a_refresh_asked_for_during_another_is_not_lost(monkeypatch):
    """The banner shows a message set while another thread was drawing the banner.

    The frame thread's refresh is held inside its drawing; meanwhile the GUI thread sets a
    message and asks for a forced refresh. Skipping that one (the lock is busy) would
    leave the banner without the message until some later frame, which a finished or
    refused run never sends.
    """
    import threading

    import studio.panels.run as run_panel
    from studio.app import StudioApp

    app = StudioApp(port=free_port(), debounce_s=0.005, settings=course_settings())
    try:
        panel = app.live.panel
        panel.runner.set_rate(None)
        assert panel.run() and panel.runner.wait(180)  # a run shown: its banner has a record
        panel.refresh(force=True)
        real, entered, go = run_panel.banner_html, threading.Event(), threading.Event()
        main = threading.current_thread()

        def held(*args):
            content = real(*args)  # drawn before the message is set
            if threading.current_thread() is not main and not entered.is_set():
                entered.set()  # the first drawing off the GUI thread is held here
                assert go.wait(60)
            return content

        def frames():  # refreshes until one of them (or the studio's own) is held
            while not entered.is_set():
                panel.refresh(force=True)
                time.sleep(0.01)

        monkeypatch.setattr(run_panel, "banner_html", held)
        # Only this test's threads draw: the streamer's idle refreshes would redraw the
        # banner later anyway and hide a lost refresh.
        monkeypatch.setattr(panel.streamer, "on_idle", lambda: None)
        monkeypatch.setattr(panel.streamer, "on_frame", lambda _frame: None)
        frame = threading.Thread(target=frames, daemon=True)
        frame.start()
        assert entered.wait(60)
        panel.runner.message = "a run is already going: press Reset to stop it first"
        panel.refresh(force=True)  # the lock is held by the thread drawing
        go.set()
        deadline = time.monotonic() + 10
        while "already going" not in panel.banner_text and time.monotonic() < deadline:
            time.sleep(0.02)
        assert "already going" in panel.banner_text
    finally:
        app.stop()
