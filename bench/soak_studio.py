"""Soak: three tabs editing and running at random for a long time; does the studio hold up?

Builds the studio on a free port with a scratch data folder, connects
``--clients`` headless tabs (viser's websocket protocol, as a browser speaks
it) and lets each, every ``--period`` seconds, do one random thing a user
does: drag v0, an obstacle's height or distance, the lidar noise, press Run
or Reset, save or load a preset or a run (including bad names and paths).
Every minute, and at the end, it prints:

- RSS (resident memory) and its growth since the first minute (the first
  minute builds the NLPs and is the baseline);
- the number of live threads;
- errors: exceptions in viser's callback pool, planner errors on the status
  line, crashed runs, files written outside the data folder, and tabs that
  lost their connection.

Not run in CI. Run: ``python bench/soak_studio.py [--minutes 30] [--clients 3]``

Measured at c426b12 (2 shared cores, 3 tabs, 30 min, 20 700 actions, 775 runs
seen): RSS 280.8 -> 316.5 MB (+35.7, about 1.2 MB/min, not levelled off by
minute 30), threads 17-20 throughout, 1 error (a run ended by ``SystemError:
Objects/tupleobject.c:927`` inside the simulation thread; the studio went on).
Python objects (``--objects``): only bounded caches grew (periodic bounds,
~200 of at most 512) and viser's outgoing buffer, which keeps one remove
message per deleted widget or scene node (~1 900, ~0.2 MB). With
``MALLOC_ARENA_MAX=2`` and ``--trim`` (same commit and seed, 30 min, 0 errors)
RSS went 261.8 -> 262.7 MB and the RSS after trimming 238.5 -> 251.7 MB, rising
0.24 MB/min over the last 11 minutes: most of the default growth is memory that
glibc's per-thread arenas keep after it is freed, not live objects.
"""

from __future__ import annotations

import argparse
import gc
import random
import re
import sys
import tempfile
import threading
import time
import traceback
from collections import Counter
from pathlib import Path

import msgspec
import viser
import viser._threadpool_exceptions as pool_errors
import websockets.sync.client as ws_client

from studio.app import StudioApp

CAMERA = {
    "type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (3.6, -6.5, 2.0),
    "fov": 0.78, "near": 0.01, "far": 1000.0, "image_height": 900, "image_width": 1400,
    "look_at": (3.6, 0.0, 0.3), "up_direction": (0.0, 0.0, 1.0),
}  # fmt: skip
NAMES = ("soak", "soak-2", "../escape", "/tmp/escape", "sub/dir", "..", "x" * 90, "")


def rss_mb() -> float:
    """Resident memory of this process, MB (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def trim_rss_mb() -> float:
    """RSS after asking glibc to hand freed heap memory back to the system."""
    import ctypes

    ctypes.CDLL("libc.so.6").malloc_trim(0)
    return rss_mb()


def object_counts() -> Counter[str]:
    """Live objects tracked by the garbage collector, by type (after a collection)."""
    gc.collect()
    return Counter(f"{type(o).__module__!s}.{type(o).__qualname__!s}" for o in gc.get_objects())


class Tab:
    """One headless tab: sends GUI edits and button presses, drains what the server sends."""

    def __init__(self, port: int):
        self.ws = ws_client.connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
            compression=None,
        )
        self.ws.send(msgspec.msgpack.encode(CAMERA))
        self.lost = ""
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        try:
            for _ in self.ws:
                pass
        except Exception as err:  # counted as an error unless we closed it
            self.lost = f"{type(err).__name__}: {err}"

    def set(self, handle, value) -> None:
        """Edit a widget (or press a button) as this tab."""
        message = {
            "type": "GuiUpdateMessage",
            "uuid": handle._impl.uuid,
            "updates": {"value": value},
        }
        self.ws.send(msgspec.msgpack.encode(message))


def actions(app: StudioApp):
    """The random things a user does, as (name, tab → None).

    The widgets are looked up here, so a studio whose panels changed fails at the
    start, not as one error per action.
    """
    from studio.panels.run import RATE_LABELS

    robot, obstacles = app.robot, app.obstacles
    row = obstacles._rows[0]
    run_panel, presets = app.live.panel, app.presets
    speed, height, distance = robot._speed, row.height, row.distance
    buttons, rate, run_name, preset_name = (
        run_panel._buttons, run_panel._rate, run_panel._path, presets._name
    )  # fmt: skip

    def pick(options):
        return random.choice(options)

    return [
        ("v0", lambda t: t.set(speed, round(random.uniform(1.2, 3.6), 2))),
        ("height", lambda t: t.set(height, round(random.uniform(0.1, 0.45), 3))),
        ("distance", lambda t: t.set(distance, round(random.uniform(2.5, 7.0), 2))),
        ("run", lambda t: t.set(buttons, "Run")),
        ("pause", lambda t: t.set(buttons, "Pause")),
        ("step", lambda t: t.set(buttons, "Step")),
        ("reset", lambda t: t.set(buttons, "Reset")),
        ("rate", lambda t: t.set(rate, pick(RATE_LABELS))),
        ("preset name", lambda t: t.set(preset_name, pick(NAMES))),
        ("run name", lambda t: t.set(run_name, pick(NAMES))),
        ("save preset", lambda _t: presets.save()),
        ("load preset", lambda _t: presets.load()),
        ("save run", lambda _t: run_panel.save(run_name.value)),
        ("load run", lambda _t: run_panel.load(run_name.value)),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--clients", type=int, default=3)
    parser.add_argument("--period", type=float, default=0.2, help="s between one tab's actions")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--trace", action="store_true", help="tracemalloc: print where memory grew (slower)"
    )
    parser.add_argument(
        "--objects", action="store_true", help="print the types whose live count grew (gc)"
    )
    parser.add_argument(
        "--trim",
        action="store_true",
        help="also print RSS after glibc's malloc_trim(0): memory freed but kept by the allocator",
    )
    parser.add_argument(
        "--only", default="", help="comma-separated action names to draw from (default: all)"
    )
    args = parser.parse_args()
    if args.trace:
        import tracemalloc

        tracemalloc.start(8)
    first_snapshot = None
    random.seed(args.seed)

    errors: list[str] = []
    original = pool_errors.print_threadpool_errors

    def count_pool_errors(future) -> None:
        if not future.cancelled() and future.exception() is not None:
            errors.append(f"callback: {future.exception()!r}"[:200])
        original(future)

    pool_errors.print_threadpool_errors = count_pool_errors
    import viser._gui_api as gui_api

    gui_api.print_threadpool_errors = count_pool_errors

    # The live stream catches and prints a drawing error so the stream goes on: count it.
    from studio.live import LiveStreamer

    tick = LiveStreamer.tick

    def counted_tick(self) -> bool:
        try:
            return tick(self)
        except Exception as err:
            where = traceback.extract_tb(err.__traceback__)[-3:]
            at = " < ".join(f"{Path(f.filename).name}:{f.lineno}" for f in reversed(where))
            errors.append(f"live stream: {type(err).__name__}: {err} at {at}"[:300])
            raise

    LiveStreamer.tick = counted_tick

    scratch = Path(tempfile.mkdtemp(prefix="soak-"))
    data = scratch / "data"
    outside_before = {p.name for p in scratch.iterdir()}
    escapes = [Path(f"/tmp/escape{suffix}") for suffix in (".toml", ".npz")]
    for p in escapes:
        p.unlink(missing_ok=True)
    app = StudioApp(port=0, data_dir=data)
    app.wait_idle(300)
    tabs = [Tab(app.port) for _ in range(args.clients)]
    todo = actions(app)
    if args.only:
        wanted = {w.strip() for w in args.only.split(",")}
        unknown = wanted - {name for name, _ in todo}
        if unknown:
            parser.error(f"--only: unknown actions {sorted(unknown)}")
        todo = [(name, act) for name, act in todo if name in wanted]
    first_counts: Counter[str] | None = None
    counts = {name: 0 for name, _ in todo}
    t0 = time.monotonic()
    end = t0 + 60.0 * args.minutes
    next_report, baseline = t0 + 60.0, None
    print(f"soak: {args.clients} tabs, {args.minutes:g} min, one action per tab every "
          f"{args.period:g} s; data folder {data}")  # fmt: skip
    print(f"{'min':>5} {'RSS [MB]':>9} {'growth':>7} {'threads':>7} {'errors':>6} {'runs':>5}")
    runs_seen: set[int] = set()
    while time.monotonic() < end:
        for tab in tabs:
            name, act = random.choice(todo)
            try:
                act(tab)
                counts[name] += 1
            except Exception as err:  # an action that raises is a bug: count it
                errors.append(f"{name}: {type(err).__name__}: {err}"[:200])
        time.sleep(args.period)  # pacing of the load generator, not a synchronisation
        rec = app.live.runner.record
        if rec is not None:
            runs_seen.add(id(rec))
            if rec.error:
                errors.append(f"run crashed: {rec.error}"[:200])
                rec.error = ""
        if "PLANNER ERROR" in app.status_text:
            errors.append("planner error on the status line")
        now = time.monotonic()
        if now >= next_report or now >= end:
            rss = rss_mb()
            baseline = rss if baseline is None else baseline
            if args.trace and first_snapshot is None:
                first_snapshot = tracemalloc.take_snapshot()
            if args.objects:
                counts_now = object_counts()
                if first_counts is None:
                    first_counts = counts_now
                else:
                    grown = (counts_now - first_counts).most_common(6)
                    print("      grown: " + ", ".join(f"{k} +{v}" for k, v in grown))
            trimmed = f"  after trim {trim_rss_mb():.1f} MB" if args.trim else ""
            print(
                f"{(now - t0) / 60:5.1f} {rss:9.1f} {rss - baseline:+7.1f} "
                f"{threading.active_count():7d} {len(errors):6d} {len(runs_seen):5d}{trimmed}",
                flush=True,
            )
            next_report = now + 60.0
    if args.trace and first_snapshot is not None:
        print("memory grown since the first minute, by where it was allocated:")
        for stat in tracemalloc.take_snapshot().compare_to(first_snapshot, "traceback")[:8]:
            print(f"  {stat.size_diff / 1e6:+.1f} MB in {stat.count_diff:+d} blocks")
            for line in stat.traceback.format()[-6:]:
                print(f"      {line}")
    names = Counter(re.sub(r"[-_ ]?\d+", "", t.name) for t in threading.enumerate())
    print("threads at the end: " + ", ".join(f"{k} {v}" for k, v in names.most_common()))
    lost = [t.lost for t in tabs if t.lost]
    errors += [f"tab lost: {text}" for text in lost]
    outside = {p.name for p in scratch.iterdir()} - outside_before - {"data"}
    outside |= {str(p) for p in escapes if p.exists()}
    errors += [f"written outside the data folder: {name}" for name in sorted(outside)]
    for tab in tabs:
        tab.ws.close()
    app.stop()
    print("actions: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    print(f"errors: {len(errors)}")
    for text in errors[:20]:
        print(f"  {text}")
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
