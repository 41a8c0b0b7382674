"""The sweep report in headless Chromium: it opens offline and draws every plot."""

import os
import re
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studio"))
from studio_testing import ARTIFACTS, CHROMIUM, CHROMIUM_ARGS
from test_report import ROWS

from sim.report import ReportFile

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def chromium():
    if not (os.path.exists(CHROMIUM) and shutil.which(CHROMIUM)):
        reason = f"{CHROMIUM} is missing (apt-get install -y chromium)"
        if os.environ.get("CHEETAH_REQUIRE_BROWSER") == "1":
            pytest.fail(f"CHEETAH_REQUIRE_BROWSER=1 but {reason}")
        pytest.skip(reason)
    pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    return CHROMIUM


def test_the_report_opens_offline_and_shows_its_plots(tmp_path, chromium):
    from playwright.sync_api import sync_playwright

    path = tmp_path / "report.html"
    ReportFile(str(path)).write(ROWS, title="browser test")
    requests = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1300, "height": 900})
        page.on("request", lambda r: requests.append(r.url))
        page.goto(path.as_uri())
        page.wait_for_function(
            "document.querySelectorAll('.js-plotly-plot .main-svg').length >= 10", timeout=60_000
        )
        plots = page.locator(".js-plotly-plot")
        assert plots.count() == 5
        for k in range(5):  # plotly drew each one: an SVG with axes
            assert plots.nth(k).locator("svg.main-svg .xtick").count() > 0
        # The two success maps are heatmaps labelled "cleared/total" per cell.
        first = page.locator(".js-plotly-plot").first
        texts = first.locator("text").evaluate_all("els => els.map(e => e.textContent)")
        labels = sorted(t for t in texts if re.fullmatch(r"\d+/\d+", t or ""))
        # Low boxes near and tall boxes far: 1 of 2 each; the 34 cm box at 5 m: 1 of 1.
        assert labels == ["1/1", "1/2", "1/2"]
        assert first.locator(".hm image, .heatmaplayer image").count() >= 1  # the drawn cells
        assert page.locator("tr.failure").count() == 2
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "sweep_report.png"), full_page=True)
        browser.close()
    assert all(u.startswith("file://") for u in requests), requests  # nothing from the net
