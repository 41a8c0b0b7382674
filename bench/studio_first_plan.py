"""The studio's first plan: how long a user waits from launch, and from opening the page.

Starts ``cheetah-jump studio`` as a user does (a new process, so every build is
paid), waits for it to print its address, then opens the page in headless
Chromium and waits until the status line shows the first plan (``plan #``).
Prints, per repeat, the wall time from launch to serving (imports, the jump
NLP's build and warm-up before serving), from a websocket client's connection
(viser's wire protocol, no browser) to the first plan's status line arriving,
and from the page's connection to the first plan shown, with the median over
the repeats. The baseline in the same run is
the page's load alone (its ``load`` event), so the ratio says how much of the
wait is the plan rather than the browser.

Run: ``python bench/studio_first_plan.py [--repeats 3]`` (needs Debian's
``/usr/bin/chromium`` and Playwright, the ``test`` extra).
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import tempfile
import time

from studio.chromium import CHROMIUM, CHROMIUM_ARGS


def free_port() -> int:
    """A port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def websocket_first_plan(url: str, timeout_s: float) -> float:
    """Connect as a tab does (viser's wire protocol), wait for the plan's status line, in s.

    This is the server's share of the wait: the time until the messages that draw
    the first plan have arrived, without a browser rendering them.
    """
    import asyncio

    import msgspec
    import viser
    import websockets
    import zstandard

    from studio.live_probe import BROWSER_CAMERA

    async def run() -> float:
        dctx = zstandard.ZstdDecompressor()
        t0 = time.perf_counter()
        async with websockets.connect(
            url.replace("http://", "ws://"),
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
            compression=None,
        ) as ws:
            await ws.send(msgspec.msgpack.encode(BROWSER_CAMERA))
            while True:
                raw = await asyncio.wait_for(ws.recv(), timeout=timeout_s)
                if not isinstance(raw, bytes):
                    continue
                size = int.from_bytes(raw[0:8], "little")
                csize = int.from_bytes(raw[8:16], "little")
                inner = dctx.decompress(raw[16 : 16 + csize], max_output_size=size)
                if b"cheetah-status" in inner and b"plan #" in inner:
                    return time.perf_counter() - t0

    return asyncio.run(run())


def bare_viser(timeout_s: float) -> float:
    """Page connect → a ready status line on a bare viser server, in s (the baseline)."""
    import viser
    from playwright.sync_api import sync_playwright

    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    server.gui.add_html("<div id='cheetah-status'>plan #1</div>")
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS
            )
            page = browser.new_page(viewport={"width": 1500, "height": 950})
            t1 = time.perf_counter()
            page.goto(f"http://127.0.0.1:{port}", timeout=timeout_s * 1e3)
            page.wait_for_selector("#cheetah-status >> text=plan #", timeout=timeout_s * 1e3)
            elapsed = time.perf_counter() - t1
            browser.close()
    finally:
        server.stop()
    return elapsed


def one_run(timeout_s: float) -> tuple[float, float, float, float]:
    """Launch, connect, wait for the first plan.

    Returns:
        (launch → serving, websocket connect → plan received, page connect → load
        event, page connect → first plan shown), in s.
    """
    from playwright.sync_api import sync_playwright

    port = free_port()
    with tempfile.TemporaryDirectory() as data:
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-m", "studio", "--port", str(port), "--data-dir", data],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        try:
            url = None
            for line in proc.stdout:
                if "Cheetah Jump Studio:" in line:
                    url = line.split("Cheetah Jump Studio:")[1].split()[0]
                    break
            if url is None:
                raise RuntimeError("the studio exited before serving")
            serving = time.perf_counter() - t0
            received = websocket_first_plan(url, timeout_s)
            with sync_playwright() as pw:
                browser = pw.chromium.launch(
                    executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS
                )
                page = browser.new_page(viewport={"width": 1500, "height": 950})
                t1 = time.perf_counter()
                page.goto(url, wait_until="load", timeout=timeout_s * 1e3)
                loaded = time.perf_counter() - t1
                page.wait_for_selector("#cheetah-status >> text=plan #", timeout=timeout_s * 1e3)
                first_plan = time.perf_counter() - t1
                browser.close()
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    return serving, received, loaded, first_plan


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="studio launches (≥ 1)")
    parser.add_argument("--timeout", type=float, default=300.0, help="per wait, s")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be ≥ 1, got {args.repeats}")
    # Interleaved, so both see the same machine load.
    rows = [(*one_run(args.timeout), bare_viser(args.timeout)) for _ in range(args.repeats)]
    head = ("launch→serving", "ws→plan received", "page→load", "page→plan shown", "bare viser page")
    print(f"{'run':>4} " + " ".join(f"{h:>17}" for h in head))
    for k, row in enumerate(rows, 1):
        print(f"{k:>4} " + " ".join(f"{v:17.2f}" for v in row))
    med = [statistics.median(col) for col in zip(*rows, strict=True)]
    print(f"{'med':>4} " + " ".join(f"{v:17.2f}" for v in med))
    print("(seconds; the studio's first plan reaches a tab after the server has it:")
    print(" 'ws→plan received' is the server's share, the rest is the browser's)")
    print(f"studio's page → plan shown / bare viser page: {med[3] / med[4]:.2f}×")


if __name__ == "__main__":
    main()
