"""Real-browser test: headless Debian Chromium through Playwright drives the studio."""

import dataclasses
import time

import pytest
from studio_testing import ARTIFACTS, CHROMIUM_ARGS, relaxed_defaults

from studio.settings import ShapeParams

pytestmark = pytest.mark.browser


def status_text(page) -> str:
    return page.locator("#cheetah-status").inner_text()


@pytest.fixture(scope="module")
def page(app, chromium):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        # Generous timeouts: CI machines are shared, and the first plan builds the jump NLP.
        browser = pw.chromium.launch(
            executable_path=chromium, headless=True, args=CHROMIUM_ARGS, timeout=120_000
        )
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.set_default_timeout(120_000)
        page.goto(app.url, timeout=120_000)
        page.wait_for_selector("#cheetah-status >> text=plan #", timeout=120_000)
        # Headless Chromium renders WebGL in software; viser says so in a toast. Close it.
        page.wait_for_timeout(1500)
        for button in page.locator(".mantine-Notification-closeButton").all():
            button.click()
        yield page
        browser.close()


def test_height_slider_replans(app, page):
    ARTIFACTS.mkdir(exist_ok=True)
    app.apply_settings(relaxed_defaults())
    assert app.wait_idle(30)
    page.wait_for_function(
        "s => document.querySelector('#cheetah-status').innerText.includes(s)",
        arg=f"plan #{app.last.seq}",
        timeout=30_000,
    )
    page.wait_for_timeout(800)
    page.screenshot(path=str(ARTIFACTS / "studio_default.png"))
    before = status_text(page)
    seq_before = app.last.seq

    slider = page.get_by_role("slider").first  # Obstacle 1 → height [m]
    assert slider.get_attribute("aria-valuenow") == "0.4"
    # Drag the thumb to the right with the mouse, as a user would.
    box = slider.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 8, y, steps=4)  # a few cm higher: still jumpable
    page.mouse.up()
    page.wait_for_function(
        "e => e.getAttribute('aria-valuenow') !== '0.4'", arg=slider.element_handle()
    )
    shown = float(slider.get_attribute("aria-valuenow"))
    assert shown > 0.4
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        heights = [o.height_m for o in app.obstacles.params.obstacles]
        if heights and abs(heights[0] - shown) < 1e-9:
            break
        time.sleep(0.05)
    assert heights[0] == pytest.approx(shown)
    assert app.wait_idle(30)
    assert app.last.seq > seq_before
    assert app.last.plan.obstacle.height_m == pytest.approx(shown)
    page.wait_for_function(
        "prev => document.querySelector('#cheetah-status').innerText !== prev",
        arg=before,
        timeout=30_000,
    )
    # Nothing is pending once the app is idle: the browser must show that newest plan's final
    # status (the fast stages' "PLANNING THE JUMP" line carries the same plan number).
    assert app.wait_idle(30)
    newest = app.last.seq
    page.wait_for_function(
        """n => {
            const m = document.querySelector('#cheetah-status').innerText.match(/plan #(\\d+)/);
            return m && Number(m[1]) >= n;
        }""",
        arg=newest,
        timeout=30_000,
    )
    assert app.wait_idle(30) and app.last.seq == newest, "a change nobody made was planned"
    text = status_text(page)
    assert f"plan #{newest}" in text and "PLANNING THE JUMP" not in text, text
    assert "FEASIBLE" in text and "INFEASIBLE" not in text and app.last.plan.feasible, text
    page.mouse.move(5, 5)  # no tooltip in the screenshot
    page.wait_for_timeout(500)
    page.screenshot(path=str(ARTIFACTS / "studio_after_slider.png"))


def test_infeasible_setting_shows_red(app, page):
    thin = ShapeParams(front_z=((0.0, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0)))
    app.apply_settings(dataclasses.replace(relaxed_defaults(), shapes=thin))
    assert app.wait_idle(30)
    page.wait_for_function(
        "() => document.querySelector('#cheetah-status').innerText.includes('INFEASIBLE')",
        timeout=30_000,
    )
    text = status_text(page)
    assert "F_max" in text and "last feasible plan" in text
    color = page.locator("#cheetah-status b").first.evaluate("e => getComputedStyle(e).color")
    assert color == "rgb(207, 34, 46)"  # red
    page.wait_for_timeout(800)
    page.screenshot(path=str(ARTIFACTS / "studio_infeasible.png"))
    app.apply_settings(relaxed_defaults())
    assert app.wait_idle(30)
