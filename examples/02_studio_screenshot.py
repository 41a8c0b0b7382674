"""Studio screenshots: open the studio in headless Chromium and save what a newcomer sees.

Starts the studio with the paper's defaults (a 40 cm board 4 m ahead at
2.4 m/s), waits for a complete (warm) plan, scrubs the planned pose to the
middle of the jump and writes a 1500×950 screenshot (default
``docs/studio.png``). Then it runs the course in MuJoCo, replays the jump's
flight in the side view with the Run tab's charts (their marker at the same
time) and writes ``docs/studio_live.png``. These are the README's pictures.
Needs Debian's Chromium at /usr/bin/chromium and Playwright for Python
(``pip install -e '.[examples]'``; never ``playwright install``).

Run: ``python examples/02_studio_screenshot.py [--out docs/studio.png]
[--live-out docs/studio_live.png] [--time 0.4]``
"""

from __future__ import annotations

import argparse
import socket
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from studio.app import StudioApp
from studio.chromium import CHROMIUM_ARGS


def shoot(page, out: str) -> None:
    """A screenshot without the toasts (headless Chromium's "software WebGL" notice)."""
    page.evaluate(
        "document.querySelectorAll('.mantine-Notification-root').forEach(e => e.remove())"
    )
    page.mouse.move(5, 5)
    page.wait_for_timeout(1000)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=out, timeout=120_000)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/studio.png")
    parser.add_argument("--live-out", default="docs/studio_live.png")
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
            page = browser.new_page(viewport={"width": 1500, "height": 950})
            page.set_default_timeout(120_000)
            page.goto(app.url)
            page.wait_for_selector("#cheetah-status >> text=plan #", timeout=120_000)
            page.wait_for_timeout(6000)  # the scene's nodes fade in when first drawn
            shoot(page, args.out)
            print(f"wrote {args.out}: {app.last.plan.reason}")
            # A run in MuJoCo, replayed at the jump's flight in the side view.
            panel = app.live.panel
            panel.set_rate("as fast as possible")
            panel.run()
            app.live.runner.wait(600)
            while not panel.replay_ready:  # the panel sets the replay up from its thread
                time.sleep(0.05)
            rec = app.live.runner.record
            jump = next(e for e in rec.strides if e.mode == "jumping")
            app.view.press("Side view")
            panel.replay_at(jump.time_s + 0.22)
            page.get_by_role("tab", name="Run").click()
            page.get_by_text("Stride timeline (Fig. 9)").scroll_into_view_if_needed()
            page.wait_for_timeout(2000)
            shoot(page, args.live_out)
            print(f"wrote {args.live_out}: {rec.result.reason}")
            browser.close()
    finally:
        app.stop()


if __name__ == "__main__":
    main()
