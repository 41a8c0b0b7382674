"""Live streaming of a MuJoCo run: frame rate with 0, 1 and 3 clients, and the server's CPU share.

Builds the studio on a free port, warms its runner's jump NLP, then runs the
short course (one 20 cm board 3 m ahead) at 1× real time with 0, 1 and 3
headless viewers connected (:class:`studio.live_probe.ProbeClient`: they speak
viser's websocket protocol like a browser tab, decode every message and
count the robot-pose updates they receive). Per case it prints:

- sent fps: frames the server streamed per wall second over the whole run,
  and the median over 0.5 s windows (the jump NLP solve blocks the sim thread,
  so the stream pauses while it runs: "longest gap");
- received fps: pose updates per second each client decoded (the worst client);
- CPU: process CPU time / wall time (100 % = one core busy) of the whole
  server: sim thread, streamer, viser's event loop (the probes' decoding, in
  the same process, is measured separately and subtracted);
- real-time factor: simulated / wall time.

The baseline, in the same process: the same episode through ``run_episode``
with no studio at all ("as fast as possible"), and through the studio's
runner at "as fast as possible" without streaming.

Run: ``python bench/bench_studio_live.py [--clients 0 1 3] [--rate 1]``
"""

from __future__ import annotations

import argparse
import dataclasses
import socket
import statistics
import threading
import time

import numpy as np

from planner.model import Obstacle
from sim.episode import run_episode
from studio.app import StudioApp
from studio.live_probe import ProbeClient
from studio.runner import LiveRunner, scenario_from_settings
from studio.settings import ObstacleSet, StudioSettings

COURSE = ObstacleSet((Obstacle(3.0, 0.20),))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def settings() -> StudioSettings:
    base = StudioSettings(obstacles=COURSE)
    return dataclasses.replace(base, jump=dataclasses.replace(base.jump, max_solve_time_s=30.0))


def thread_cpu(names: tuple[str, ...]) -> float:
    """CPU seconds of this process's threads whose names start with one of ``names``."""
    total = 0.0
    try:
        import os

        for tid in os.listdir("/proc/self/task"):
            with open(f"/proc/self/task/{tid}/comm") as f:
                comm = f.read().strip()
            if comm.startswith(names):
                with open(f"/proc/self/task/{tid}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except OSError:
        return 0.0
    return total


def window_rates(times: list[float], width: float = 0.5) -> list[float]:
    if len(times) < 2:
        return []
    edges = np.arange(times[0], times[-1], width)
    counts = np.histogram(times, bins=np.append(edges, edges[-1] + width))[0]
    return [c / width for c in counts[:-1]] or [counts[0] / width]


def run_case(app: StudioApp, n_clients: int, rate: float | None) -> dict:
    clients = [ProbeClient(app.url) for _ in range(n_clients)]
    deadline = time.monotonic() + 20
    while len(app.server.get_clients()) < n_clients and time.monotonic() < deadline:
        time.sleep(0.05)
    for c in clients:
        c.name = "probe"
    live = app.live
    live.runner.set_rate(rate)
    sent0 = len(live.streamer.sent)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    probe_cpu0 = thread_cpu(("probe-client",))
    assert live.panel.run(), live.runner.message
    live.runner.wait(300)
    wall = time.perf_counter() - wall0
    time.sleep(0.3)
    cpu = time.process_time() - cpu0
    probe_cpu = thread_cpu(("probe-client",)) - probe_cpu0
    rec = live.runner.record
    sent = [t for t, _ in live.streamer.sent[sent0:] if t <= wall0 + wall]
    gaps = np.diff(sent) if len(sent) > 1 else np.array([0.0])
    received = [c.rate(wall0, wall0 + wall) for c in clients]
    for c in clients:
        c.close()
    sim_t = rec.frames[-1].time_s
    return {
        "clients": n_clients,
        "outcome": rec.summary["outcome"] if rec.summary else rec.error or "stopped",
        "sent_fps": (len(sent) - 1) / max(sent[-1] - sent[0], 1e-9) if len(sent) > 1 else 0.0,
        "median_fps": statistics.median(window_rates(sent)) if len(sent) > 1 else 0.0,
        "gap_s": float(gaps.max()),
        "recv_fps": min(received) if received else float("nan"),
        "cpu": 100.0 * (cpu - probe_cpu) / wall,
        "rtf": sim_t / wall,
        "wall": wall,
        "frames": len(rec.frames),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, nargs="+", default=[0, 1, 3])
    ap.add_argument("--rate", type=float, default=1.0, help="playback rate (× real time)")
    args = ap.parse_args()
    threading.current_thread().name = "bench"

    s = settings()
    scenario, _ = scenario_from_settings(s)
    runner = LiveRunner(lambda: s)
    planner = runner.jump_planner(s.jump)
    kw = dict(approach=s.approach.params, jump=s.jump, perception=s.perception)
    run_episode(scenario, jump_planner=planner, **kw)  # warm the NLP's start point
    t = time.perf_counter()
    base = run_episode(scenario, jump_planner=planner, **kw)
    base_wall = time.perf_counter() - t
    runner.set_rate(None)
    t = time.perf_counter()
    runner.start()
    runner.wait(300)
    runner_wall = time.perf_counter() - t
    print(f"course: one 20 cm board 3 m ahead; {base.sim_time_s:.2f} s simulated ({base.outcome})")
    print(f"baseline run_episode, no studio:           {base_wall:6.2f} s wall")
    print(
        f"studio runner, as fast as possible, no view: {runner_wall:6.2f} s wall "
        f"(×{runner_wall / base_wall:.2f} the baseline; {len(runner.record.frames)} frames)"
    )

    app = StudioApp(port=free_port(), settings=s)
    app.wait_idle(60)
    app.live.runner._planners[s.jump] = planner  # reuse the built NLP
    print(f"\nstreaming at {args.rate:g}× real time (streamer cap 40 fps):")
    head = (
        f"{'clients':>7} {'outcome':>9} {'sent fps':>8} {'median':>7} {'gap s':>6} "
        f"{'recv fps':>8} {'CPU %':>6} {'RT x':>5} {'wall s':>6}"
    )
    print(head)
    print("-" * len(head))
    for n in args.clients:
        r = run_case(app, n, args.rate)
        print(
            f"{r['clients']:>7} {r['outcome']:>9} {r['sent_fps']:>8.1f} {r['median_fps']:>7.1f} "
            f"{r['gap_s']:>6.2f} {r['recv_fps']:>8.1f} {r['cpu']:>6.0f} {r['rtf']:>5.2f} "
            f"{r['wall']:>6.2f}"
        )
    app.stop()


if __name__ == "__main__":
    main()
