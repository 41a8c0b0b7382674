"""Studio screenshot: open the studio in headless Chromium and save what a newcomer sees.

Starts the studio with the paper's defaults (a 40 cm board 4 m ahead at
2.4 m/s), waits for a complete (warm) plan, scrubs the planned pose to the
middle of the jump, and writes a 1400×900 screenshot (default
``docs/studio.png``, the one in the README). Needs Debian's Chromium at
/usr/bin/chromium and Playwright for Python (never ``playwright install``).

Run: ``python examples/02_studio_screenshot.py [--out docs/studio.png] [--time 0.4]``
"""

from __future__ import annotations

import argparse
import socket
from pathlib import Path

from playwright.sync_api import sync_playwright

from studio.app import StudioApp

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/studio.png")
    parser.add_argument("--time", type=float, default=0.40, help="plan time shown [s]")
    args = parser.parse_args()

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    app = StudioApp(port=port)
    try:
        app.wait_idle(120)
        app.map_worker.wait_idle(120)
        # Plan once more: the first solve also builds the jump NLP (seconds), later ones
        # are warm, and the status line shows the solve times a user sees while editing.
        app.apply_settings(app.settings)
        app.wait_idle(120)
        app.set_plan_time(args.time)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path="/usr/bin/chromium", headless=True, args=CHROMIUM_ARGS
            )
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(app.url)
            page.wait_for_selector("#cheetah-status >> text=plan #", timeout=60_000)
            page.wait_for_timeout(3000)
            for button in page.locator(".mantine-Notification-closeButton").all():
                button.click()  # the "software WebGL" notice of headless Chromium
            page.mouse.move(5, 5)
            page.wait_for_timeout(1000)
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=args.out)
            browser.close()
        print(f"wrote {args.out}: {app.last.plan.reason}")
    finally:
        app.stop()


if __name__ == "__main__":
    main()
