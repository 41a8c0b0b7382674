"""Real browser on the live run: press Run, watch the robot move and jump, read the outcome."""

import dataclasses
import re
import threading

import pytest
from studio_testing import ARTIFACTS, CHROMIUM_ARGS, free_port, relaxed_defaults

from planner.model import Obstacle
from studio.settings import ObstacleSet

pytestmark = pytest.mark.browser

COURSE = ObstacleSet((Obstacle(4.0, 0.20),))  # one 20 cm board 4 m ahead


@pytest.fixture(scope="module")
def live_app():
    from studio.app import StudioApp

    settings = dataclasses.replace(relaxed_defaults(), obstacles=COURSE)
    studio = StudioApp(port=free_port(), debounce_s=0.005, settings=settings)
    assert studio.wait_idle(60)
    yield studio
    studio.stop()


@pytest.fixture(scope="module")
def page(live_app, chromium):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        # Generous: on a 2-core machine at load ~20 a click's scroll into view waited > 30 s.
        page.set_default_timeout(120_000)
        page.goto(live_app.url)
        page.wait_for_selector("#cheetah-run-banner >> text=READY", timeout=60_000)
        page.wait_for_timeout(1500)
        close_toasts(page)
        yield page
        browser.close()


def close_toasts(page) -> None:
    """Close viser's toasts (headless Chromium renders WebGL in software and says so)."""
    for button in page.locator(".mantine-Notification-closeButton").all():
        try:
            button.click(timeout=3000, force=True, no_wait_after=True)
        except Exception:  # the toast went away by itself
            pass


def banner(page) -> str:
    return page.locator("#cheetah-run-banner").inner_text()


def in_flight(frame, record) -> bool:
    """The frame is in the jump's flight: jump stride begun, both legs in the air, risen."""
    jump = frame.jump
    if jump is None or not jump.executed or any(frame.stance):
        return False
    t0 = next((e.time_s for e in record.strides if e.index == jump.stride_index), None)
    return t0 is not None and frame.time_s - t0 > 0.14


def pause_in_flight(live_app) -> threading.Event:
    """Pause the run at its first frame in the jump's flight, as the Pause button does.

    The runner calls ``on_frame`` in the sim thread before its pause check, so the run
    holds at that very frame whatever the speed of the machine (no polling race).
    """
    runner, caught = live_app.live.runner, threading.Event()

    def on_frame(frame):
        if not caught.is_set() and in_flight(frame, runner.record):
            live_app.live.panel.toggle_pause()  # what the Pause button does
            caught.set()

    runner.on_frame = on_frame
    return caught


def test_run_watch_jump_and_outcome(live_app, page):
    ARTIFACTS.mkdir(exist_ok=True)
    runner = live_app.live.runner
    caught = pause_in_flight(live_app)
    page.get_by_role("button", name="Run", exact=True).click(force=True, no_wait_after=True)
    # The robot moves: the banner (streamed to the browser) reports a growing x.
    page.wait_for_function(
        """() => {
            const text = document.querySelector('#cheetah-run-banner').innerText;
            const m = text.match(/x = ([-0-9.]+) m/);
            return m && parseFloat(m[1]) > 0.8;
        }""",
        timeout=120_000,
    )
    assert runner.running
    # The run holds in the jump's flight for the screenshot (or ends without one).
    while not caught.wait(1.0):
        assert runner.running, f"never saw the jump's flight: {banner(page)}"
    runner.on_frame = None
    assert runner.paused and in_flight(runner.latest(), runner.record)
    page.wait_for_function(
        "() => document.querySelector('#cheetah-run-banner').innerText.includes('PAUSED')",
        timeout=30_000,
    )
    close_toasts(page)
    page.mouse.move(5, 5)
    page.wait_for_timeout(1500)  # let the software renderer draw the paused pose
    page.screenshot(path=str(ARTIFACTS / "studio_live_midjump.png"))
    assert live_app.live.view.last_frame.jump is not None  # the plan is drawn with it
    page.get_by_role("button", name="Resume", exact=True).click(force=True, no_wait_after=True)
    page.wait_for_function(
        "() => /CLEARED|COLLIDED|FELL|INFEASIBLE|INCOMPLETE/.test("
        "document.querySelector('#cheetah-run-banner').innerText)",
        timeout=120_000,
    )
    text = banner(page)
    assert "CLEARED" in text, text
    assert re.search(r"cleared #1 \(20 cm at 4\.00 m\), margin [0-9.]+ cm", text), text
    page.get_by_role("tab", name="Run").click(force=True, no_wait_after=True)
    close_toasts(page)
    page.wait_for_timeout(1500)
    page.screenshot(path=str(ARTIFACTS / "studio_live_done.png"))
    page.get_by_text("Jump forces: applied vs planned").scroll_into_view_if_needed()
    page.wait_for_timeout(800)
    page.screenshot(path=str(ARTIFACTS / "studio_live_charts.png"))
    # Run again (slowly), then Reset: the run stops at once and the banner says so.
    live_app.live.panel.set_rate("0.25×")
    page.get_by_role("button", name="Run", exact=True).click(force=True, no_wait_after=True)
    page.wait_for_function(
        "() => document.querySelector('#cheetah-run-banner').innerText.includes('RUNNING')",
        timeout=60_000,
    )
    assert runner.running, banner(page)
    page.get_by_role("button", name="Reset", exact=True).click(force=True, no_wait_after=True)
    page.wait_for_function(
        "() => document.querySelector('#cheetah-run-banner').innerText.includes('STOPPED')",
        timeout=60_000,
    )
    assert runner.stop(timeout_s=30)
    live_app.live.panel.set_rate("1×")
