"""Saving and loading studio runs: time against run length (it must be linear).

Builds synthetic runs of the simulator's shape (1 000 and 10 000 frames at
100 Hz: 10 s and 100 s of running, one lidar scan per 5 frames, a planned
jump), then times :func:`studio.runner.run_bytes` and
:func:`studio.runner.parse_run` (each array decompressed once, every shape
checked). For comparison it times the loader this replaced, which indexed
``np.load(...)["qpos"][i]`` per frame and so decompressed every array once
per frame (quadratic): measured on the 1 000-frame run only.

Run: ``python bench/bench_run_files.py [--frames 1000 10000]``
"""

from __future__ import annotations

import argparse
import io
import time

import numpy as np

from studio.runner import (
    Frame,
    LiveScan,
    PlannedJump,
    RunRecord,
    SampledTrajectory,
    _LoadedSolution,
    parse_run,
    robot_shape,
    run_bytes,
)
from studio.settings import StudioSettings


def synthetic_run(n_frames: int, shape) -> RunRecord:
    """A run with the recorded arrays of a real one (random values, same sizes)."""
    rng = np.random.default_rng(0)
    nb = len(shape.body_names)
    t = np.linspace(0.0, 0.3, 200)
    traj = SampledTrajectory(t, rng.random((200, 6)), rng.random((200, 4)), rng.random((200, 4)))
    jump = PlannedJump(5, 1.0, _LoadedSolution(traj), True)
    angles = np.linspace(np.radians(45), np.radians(-90), 541)
    rec = RunRecord(StudioSettings(), 0.0, list(shape.body_names))
    scan = None
    for i in range(n_frames):
        if i % 5 == 0:
            scan = LiveScan(0.01 * i, rng.random(541) * 5, angles, 0.0, (0.01 * i, 0.45))
        rec.frames.append(
            Frame(
                index=i, time_s=0.01 * i, qpos=rng.random(shape.nq), xpos=rng.random((nb, 3)),
                xquat=rng.random((nb, 4)), com=rng.random(4), feet=rng.random((2, 2)),
                stance=(True, False), force_applied=rng.random((2, 2)),
                force_profile=rng.random((2, 2)), mode="running", stride=i // 33,
                touchdown=i % 33 == 0, scan=scan, jump=jump if i > n_frames // 2 else None,
                course=((4.0, 0.05, 0.3),),
            )
        )  # fmt: skip
    rec.strides = [{"index": k, "time_s": 0.33 * k} for k in range(n_frames // 33)]
    return rec


def old_load_frames(raw: bytes) -> int:
    """The replaced loader's frame loop: one lazy npz access per array per frame."""
    z = np.load(io.BytesIO(raw), allow_pickle=False)
    n = len(z["time_s"])
    for i in range(n):
        for key in ("qpos", "xpos", "xquat", "com", "feet", "stance", "force_applied"):
            _ = z[key][i]
    return n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, nargs="+", default=[1000, 10000])
    args = parser.parse_args()
    shape = robot_shape()
    print(f"{'frames':>7} {'file [MB]':>9} {'save [s]':>9} {'load [s]':>9} {'load/frame [µs]':>15}")
    for n in args.frames:
        rec = synthetic_run(n, shape)
        t0 = time.perf_counter()
        raw = run_bytes(rec)
        t1 = time.perf_counter()
        loaded = parse_run(raw, shape)
        t2 = time.perf_counter()
        assert len(loaded.frames) == n
        print(
            f"{n:7d} {len(raw) / 1e6:9.2f} {t1 - t0:9.2f} {t2 - t1:9.3f} "
            f"{1e6 * (t2 - t1) / n:15.1f}"
        )
        if n <= 1000:
            t3 = time.perf_counter()
            old_load_frames(raw)
            print(
                f"{'':7} replaced loader (per-frame npz access): {time.perf_counter() - t3:.2f} s"
            )


if __name__ == "__main__":
    main()
