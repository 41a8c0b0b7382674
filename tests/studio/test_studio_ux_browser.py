"""Real browser on the studio's view (issue 22): side view, layers, one time cursor, enlarge,
and a run's banner cleared by an edit. Screenshots at 1500×950 go to ``artifacts/``."""

import math
import time

import pytest
from studio_testing import ARTIFACTS, CHROMIUM_ARGS

from studio.view import PERSPECTIVE_FOV_RAD, SIDE_FOV_RAD

pytestmark = pytest.mark.browser


def wait_until(cond, timeout_s=120.0, what="condition"):
    """Poll server-side state until ``cond()`` holds (the browser's updates are async)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def slider(page, label):
    return page.locator(
        f"xpath=//label[normalize-space()='{label}']"
        "/ancestor::div[contains(@class,'mantine-Flex-root')][1]//*[@role='slider']"
    ).first


def click_track(page, label, fraction):
    """Click a slider's track at a fraction of its width, as a user would."""
    thumb = slider(page, label)
    thumb.scroll_into_view_if_needed()
    track = thumb.locator("xpath=..")
    box = track.bounding_box()
    page.mouse.click(box["x"] + fraction * box["width"], box["y"] + box["height"] / 2)


def banner(page) -> str:
    return page.locator("#cheetah-run-banner").inner_text()


@pytest.fixture(scope="module")
def page(app, chromium):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=chromium, headless=True, args=CHROMIUM_ARGS, timeout=120_000
        )
        page = browser.new_page(viewport={"width": 1500, "height": 950})
        page.set_default_timeout(120_000)
        page.goto(app.url, timeout=120_000)
        page.wait_for_selector("#cheetah-status >> text=plan #", timeout=120_000)
        page.wait_for_selector("#cheetah-run-banner >> text=READY", timeout=120_000)
        for button in page.locator(".mantine-Notification-closeButton").all():
            try:  # the "software WebGL" toast of headless Chromium
                button.click(timeout=3000, force=True, no_wait_after=True)
            except Exception:  # it went away by itself
                pass
        wait_until(lambda: len(app.server.get_clients()) == 1, what="the tab to connect")
        (client,) = app.server.get_clients().values()
        wait_until(lambda: client.client_id in app.camera.applied, what="its first framing")
        ARTIFACTS.mkdir(exist_ok=True)
        yield page
        browser.close()


def only_client(app):
    (client,) = app.server.get_clients().values()
    return client


def test_side_view_fit_and_reset(app, page):
    client = only_client(app)
    page.get_by_role("button", name="Side view", exact=True).click()
    # The browser reports its camera back: the telephoto sagittal view is what it shows.
    wait_until(lambda: math.isclose(client.camera.fov, SIDE_FOV_RAD, rel_tol=1e-3), what="fov")
    assert app.camera.side
    # The rig records the pose after it has set every camera field (fov first): wait for
    # the record, not only for the fov.
    wait_until(lambda: app.camera.applied[client.client_id].fov_rad == SIDE_FOV_RAD, what="pose")
    pose = app.camera.applied[client.client_id]
    assert pose.position[1] < -20.0 and pose.position[0] == pytest.approx(pose.look_at[0])
    page.mouse.move(5, 5)
    page.wait_for_timeout(300)  # a paint after the camera's message (not a timing check)
    page.screenshot(path=str(ARTIFACTS / "studio_side_view.png"))

    page.get_by_role("button", name="Fit course", exact=True).click()
    box = app.settings.obstacles.obstacles[-1]
    wait_until(lambda: app.camera.region[1] > box.far_face_m, what="the course framed")
    assert app.camera.region[0] < app.settings.robot.start_x_m and app.camera.side

    page.get_by_role("button", name="Reset camera", exact=True).click()
    wait_until(
        lambda: math.isclose(client.camera.fov, PERSPECTIVE_FOV_RAD, rel_tol=1e-3),
        what="the perspective view back",
    )
    assert not app.camera.side


def test_layer_toggles_and_the_legend(app, page):
    hits = app.scene._plan_nodes["/plan/lidar/hits"]
    assert hits.visible
    page.get_by_label("lidar beams and hits").click()
    wait_until(lambda: not app.view.layers["lidar"], what="the lidar toggle")
    assert not app.scene._plan_nodes["/plan/lidar/hits"].visible
    assert app.scene._plan_nodes["/plan/com"].visible  # the other layers stay
    # Query the legend afresh each time: the update re-renders it, so a handle taken
    # before the update arrives would point at the replaced element for ever.
    page.wait_for_function(
        "() => [...document.querySelectorAll('#cheetah-legend div')].some(e =>"
        " e.textContent.includes('lidar hits')"
        " && (e.getAttribute('style') || '').includes('line-through'))"
    )
    page.get_by_label("lidar beams and hits").click()
    wait_until(lambda: app.view.layers["lidar"], what="the lidar toggle back")
    assert app.scene._plan_nodes["/plan/lidar/hits"].visible


def test_one_time_cursor_enlarge_and_a_cleared_banner_after_an_edit(app, page):
    panel = app.live.panel
    panel.set_rate("as fast as possible")
    page.get_by_role("button", name="Run", exact=True).click()
    wait_until(lambda: app.live.runner.record is not None, what="the run to start")
    assert app.live.runner.wait(600)
    page.wait_for_function(
        "() => document.querySelector('#cheetah-run-banner').innerText.includes('CLEARED')"
    )
    assert "✓ cleared" in banner(page)
    page.get_by_role("tab", name="Run").click()

    # Scrub the replay slider: the 3-D robot and every chart's marker move together.
    end = panel.replay_time
    click_track(page, "replay time [s]", 0.45)
    wait_until(lambda: abs(panel.replay_time - end) > 0.2, what="the replay slider")

    def together():
        frame = app.live.view.last_frame
        return abs(frame.time_s - panel.replay_time) <= 0.02 and all(
            chart.cursor_t == frame.time_s for chart in panel.charts[:4]
        )

    wait_until(together, what="the 3-D view and the charts at the replay time")
    frame = app.live.view.last_frame
    assert f"t = {frame.time_s:5.2f} s" in app.live.view._label.text  # the robot's label
    x, *_ys, cursor = panel.chart_speed.handle.data  # what the browser's chart draws
    assert x[cursor.argmax()] == pytest.approx(frame.time_s)

    # Enlarge the speed chart; its cursor slider drives the replay (and so the 3-D view).
    speed = panel.chart_speed
    row = page.locator(
        "xpath=//p[normalize-space()='speed']/ancestor::div[contains(@class,'mantine-Flex-root')][1]"
    )
    row.get_by_role("button", name="⤢ Enlarge").click()
    wait_until(lambda: speed.enlarged, what="the enlarged chart")
    page.wait_for_selector("text=time cursor [s]")
    before = panel.replay_time
    click_track(page, "time cursor [s]", 0.85)
    wait_until(lambda: abs(panel.replay_time - before) > 0.2, what="the replay to follow")
    wait_until(together, what="the 3-D view and the charts at the enlarged chart's time")
    page.mouse.move(5, 5)
    page.wait_for_timeout(300)  # a paint of the last update (not a timing check)
    page.screenshot(path=str(ARTIFACTS / "studio_enlarged_chart.png"))
    page.get_by_role("button", name="✕ Close").click()
    wait_until(lambda: not speed.enlarged, what="the enlarged chart to close")

    # Edit the scene: the run no longer matches it, its banner and layers go.
    page.get_by_role("tab", name="Scene").click()
    depth = page.get_by_label("depth [m]")
    depth.fill("0.06")
    depth.press("Enter")
    page.wait_for_function(
        "() => document.querySelector('#cheetah-run-banner').innerText.includes('edited')"
    )
    text = banner(page)
    assert "✓ cleared" not in text and "CLEARED" not in text, text
    assert panel.stale and not app.live.view._root.visible
    page.mouse.move(5, 5)
    page.wait_for_timeout(300)
    page.screenshot(path=str(ARTIFACTS / "studio_edited_after_run.png"))
