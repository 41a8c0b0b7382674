"""Debian's Chromium, headless, as the tests, benchmarks and examples start it.

The studio needs no browser itself; these are the flags a container without a
display or a GPU needs (never ``playwright install``: the system's Chromium is used).
"""

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
