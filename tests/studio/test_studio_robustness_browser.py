"""The Robustness tab in a real browser: start a small sweep, see the map fill, replay a failure.

Four courses (27.5-60 cm boxes 3-4 m ahead; the tall ones fail) in two
background processes. A click on the failed episode's cell in the map's grid of
buttons runs it in the Run view, which must end as the sweep's row says.
"""

import re
import threading
import time

import pytest
from studio_testing import ARTIFACTS, CHROMIUM_ARGS, free_port, relaxed_defaults

from studio.sweep import SweepRequest

pytestmark = pytest.mark.browser

REQUEST = SweepRequest(
    episodes=4, height_range_m=(0.275, 0.60), distance_range_m=(3.0, 4.0), seed=1, workers=2
)


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    from studio.app import StudioApp

    studio = StudioApp(
        port=free_port(),
        debounce_s=0.005,
        settings=relaxed_defaults(),
        data_dir=tmp_path_factory.mktemp("data"),
    )
    assert studio.wait_idle(180)
    yield studio
    studio.stop()


def click(page, role: str, name: str, nth: int = 0) -> None:
    """Click the ``nth`` tab or button named ``name`` with the mouse, where it is.

    Found and scrolled to in one script, then clicked at its centre: the docked panel
    re-renders and scrolls as the studio streams, and Playwright's own scrolling into
    view of a locator could wait on it for ever.
    """
    box = page.evaluate(
        "([sel, name, nth]) => { const t = [...document.querySelectorAll(sel)].filter("
        "e => (e.title || e.textContent).trim() === name)[nth]; if (!t) return null;"
        "t.scrollIntoView({inline: 'center', block: 'center'});"
        "const r = t.getBoundingClientRect(); return [r.x + r.width / 2, r.y + r.height / 2]; }",
        ["[role=tab]" if role == "tab" else "button", name, nth],
    )
    assert box is not None, f"no {role} {name!r} (#{nth})"
    page.mouse.click(*box)


def open_tab(page, name: str) -> None:
    """Show a tab of the docked panel (its row scrolls sideways: the last may be hidden)."""
    click(page, "tab", name)


def wait_for_text(page, selector: str, text: str, timeout_ms: int = 60_000) -> None:
    """Wait until the element's text holds ``text`` (viser re-renders HTML as it changes)."""
    page.wait_for_function(
        "([sel, text]) => (document.querySelector(sel)?.textContent || '').includes(text)",
        arg=[selector, text],
        timeout=timeout_ms,
    )


def map_labels(page) -> list[str]:
    """The "cleared/total" labels of the success map's cells, as plotly drew them."""
    plot = page.locator(".js-plotly-plot").first
    texts = plot.locator("text").evaluate_all("els => els.map(e => e.textContent)")
    return [t for t in texts if re.fullmatch(r"\d+/\d+", t or "")]


def test_a_sweep_fills_the_map_and_a_failure_replays(app, chromium):
    from playwright.sync_api import sync_playwright

    rob = app.robustness
    rob.set_request(REQUEST)
    # The sweep's thread holds after its first row is drawn until the browser has shown
    # that partial map: a fast machine would otherwise finish four episodes between two
    # looks at the page, and the test would depend on the CPU's speed.
    seen_partial = threading.Event()
    refresh = rob._refresh

    def held_refresh() -> None:
        refresh()
        result = rob.current
        if (
            threading.current_thread().name == "robustness"
            and result is not None
            and not result.finished
            and len(result.rows) == 1
        ):
            seen_partial.wait(300)

    rob._refresh = held_refresh
    app.live.panel.set_rate("as fast as possible")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1500, "height": 1000})
        page.goto(app.url)
        page.wait_for_selector("#cheetah-status", timeout=60_000)
        open_tab(page, "Robustness")
        wait_for_text(page, "#cheetah-robustness", "READY")
        click(page, "button", "Evaluate these settings")
        # The map fills as the rows come in: record the episodes counted in its cells.
        seen = set()
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            labels = map_labels(page)
            seen.add(sum(int(t.split("/")[1]) for t in labels))
            if seen & {1, 2, 3}:
                seen_partial.set()
            if "DONE" in page.locator("#cheetah-robustness").inner_text() and 4 in seen:
                break
            page.wait_for_timeout(500)
        assert "4/4 episodes" in page.locator("#cheetah-robustness").inner_text()
        seen_partial.set()  # never leave the sweep's thread held
        assert seen & {1, 2, 3}, f"the map never showed a partial sweep: {sorted(seen)}"
        result = rob.current
        rows = result.ordered()
        assert [r["index"] for r in rows] == [0, 1, 2, 3]
        assert all("error" not in r for r in rows), [r.get("error") for r in rows]
        # What the map shows is what the rows say.
        cleared, total = result.grid()
        drawn = sorted(map_labels(page))
        assert drawn == sorted(
            f"{c}/{n}" for c, n in zip(cleared.flat, total.flat, strict=True) if n
        )
        failed = [r for r in rows if not r.get("cleared")]
        assert failed and len(failed) < 4, [r["outcome"] for r in rows]  # both kinds shown
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "robustness.png"))

        # Pick the failed episode's cell and replay it: it runs in the Run view, as the
        # sweep ran it.
        target = failed[0]
        cell = result.cell_of(target)
        assert result.pick(cell) == target["index"]
        buttons = rob.cells()
        label = buttons[cell]
        assert label.endswith(f" {int(cleared[cell])}/{int(total[cell])}")
        # The grid's rows are tallest first: the same text may be on an earlier row.
        before = sum(
            1 for (i, j), text in buttons.items()
            if text == label and (i > cell[0] or (i == cell[0] and j < cell[1]))
        )  # fmt: skip
        click(page, "button", label, before)
        wait_for_text(page, "#cheetah-robustness", "replaying")
        assert app.settings == result.tasks[target["index"]]  # the panels hold the episode
        assert app.live.runner.wait(300)
        rec = app.live.runner.record
        assert rec.summary is not None, (rec.error, rec.stopped, app.live.runner.message)
        assert not rec.changes, rec.changes  # nothing changed the episode while it ran
        summary = rec.summary
        assert summary["outcome"] == target["outcome"]
        assert summary["reason"] == target["reason"]
        clear = [c for c in summary["min_clearance_m"] if c is not None]
        assert (min(clear) if clear else None) == target["min_clearance_m"]
        banner = page.locator("#cheetah-run-banner")
        banner.locator(f"text={target['outcome'].upper()}").wait_for(timeout=30_000)
        page.screenshot(path=str(ARTIFACTS / "robustness_replay.png"))
        browser.close()

    # A cleared episode replays to the same clearance, to the last bit (a failure that
    # stops before the box has none to compare).
    done = next(r for r in rows if r.get("cleared"))
    assert rob.replay(done["index"])
    assert app.live.runner.wait(300)
    rec = app.live.runner.record
    assert rec.summary is not None and not rec.changes, (rec.error, rec.changes)
    assert rec.summary["outcome"] == "cleared"
    assert min(rec.summary["min_clearance_m"]) == done["min_clearance_m"]
