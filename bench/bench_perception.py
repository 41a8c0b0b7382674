"""Lidar obstacle detection: time per 541-beam scan and accuracy (paper Sec. III).

Run from the repository root: ``python bench/bench_perception.py [--repeats N]``.

Timing: ``detect_obstacle`` on seeded noisy scans (σ = 1 cm, 2 % drop-outs) of
several scenes, median and 95th percentile, next to two baselines measured in
the same process: IEPF run directly on the raw points (the paper's algorithm
without the pre-processing cut and clustering) and one ``np.sin`` over 541
values (a unit of this machine's numpy speed, for comparing machines).

Accuracy: the per-scan height of a 27.5 cm box over an approach at 2.4 m/s
with the body pitching ±8° (the paper reports 28.1 ± 1.6 cm over successive
scans), the across-scan estimate, and mean errors over 200 seeded scans.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

# Run against this checkout's packages, not whichever one is installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.model import Obstacle
from planner.params import PerceptionParams
from planner.perception import (
    ObstacleEstimator,
    analyse_scan,
    detect_obstacle,
    iepf,
    sensor_in_world,
    synthetic_scan,
)

PARAMS = PerceptionParams()
COM_HEIGHT_M = 0.43
PITCH_RAD = math.radians(-5.0)
SCENES = {
    "flat ground": [],
    "27.5 cm box at 3 m": [Obstacle(3.0, 0.275)],
    "40 cm box at 1 m": [Obstacle(1.0, 0.40)],
    "10 cm box at 6 m": [Obstacle(6.0, 0.10)],
    "two boxes (2 m, 3.5 m)": [Obstacle(2.0, 0.2), Obstacle(3.5, 0.45)],
    "2 m wall at 1.5 m": [Obstacle(1.5, 2.0, 0.3)],
}


def timed(fn, args_list, repeats):
    """Per-call wall times (s) of fn over repeats calls cycling through args_list."""
    out = np.empty(repeats)
    for i in range(repeats):
        args = args_list[i % len(args_list)]
        t0 = time.perf_counter()
        fn(*args)
        out[i] = time.perf_counter() - t0
    return out


def scans(boxes, n, pitch=PITCH_RAD):
    sx, sz = sensor_in_world(0.0, COM_HEIGHT_M, pitch, PARAMS)
    return [synthetic_scan(sx, sz, pitch, boxes, PARAMS, 0.01, 0.02, seed) for seed in range(n)]


def timing_table(repeats):
    unit_x = np.linspace(0.0, 1.0, PARAMS.n_beams)
    unit = np.median(timed(np.sin, [(unit_x,)], repeats))
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; {repeats} calls each")
    print(f"numpy unit: np.sin over {PARAMS.n_beams} values = {unit * 1e6:.1f} µs\n")
    header = (
        f"{'scene':26s} {'min µs':>7s} {'median µs':>10s} {'p95 µs':>8s} {'IEPF raw µs':>12s} "
        f"{'ratio':>6s} {'units':>6s} {'IEPF pts':>9s} {'segs':>5s}"
    )
    print(header)
    print("-" * len(header))
    for name, boxes in SCENES.items():
        args = [(r, a, PITCH_RAD, PARAMS) for r, a in scans(boxes, 50)]
        detect_obstacle(*args[0])  # warm the beam-direction cache
        t = timed(detect_obstacle, args, repeats)
        # Baseline: IEPF on every valid raw point, without cut or clustering.
        raw = []
        for r, a, pitch, _ in args:
            ok = np.isfinite(r)
            raw.append((r[ok] * np.cos(a[ok] + pitch), r[ok] * np.sin(a[ok] + pitch), 0.03))
        t_raw = timed(iepf, raw, max(repeats // 4, 50))
        an = analyse_scan(*args[0])
        med = np.median(t)
        print(
            f"{name:26s} {t.min() * 1e6:7.1f} {med * 1e6:10.1f} {np.percentile(t, 95) * 1e6:8.1f} "
            f"{np.median(t_raw) * 1e6:12.1f} {np.median(t_raw) / med:6.2f} {med / unit:6.1f} "
            f"{len(an.points):9d} {len(an.segments):5d}"
        )
    sx, sz = sensor_in_world(0.0, COM_HEIGHT_M, PITCH_RAD, PARAMS)
    t_scan = timed(
        synthetic_scan,
        [(sx, sz, PITCH_RAD, SCENES["two boxes (2 m, 3.5 m)"], PARAMS, 0.01, 0.02, 0)],
        max(repeats // 4, 50),
    )
    print(f"\nsynthetic_scan (2 boxes, noise, drop-outs): median {np.median(t_scan) * 1e6:.1f} µs")
    print(
        "ratio = IEPF on raw points / detect_obstacle (medians); units = detect / np.sin(541);\n"
        "min ≈ the cost on an unloaded core, median and p95 include the machine's load"
    )


def approach_accuracy(height=0.275, seed=0):
    """Scans every 25 ms from 6 m to 1.5 m at 2.4 m/s, pitch ±8° and CoM ±2 cm at 3 Hz."""
    rng = np.random.default_rng(seed)
    est = ObstacleEstimator(PARAMS)
    heights, distances = [], []
    t, face_x, speed = 0.0, 6.0, 2.4
    while face_x - speed * t > 1.5:
        com_x = speed * t
        pitch = math.radians(8.0) * math.sin(2 * math.pi * 3.0 * t)
        com_z = COM_HEIGHT_M + 0.02 * math.sin(2 * math.pi * 3.0 * t + 1.0)
        sx, sz = sensor_in_world(com_x, com_z, pitch, PARAMS)
        box = (face_x, face_x + 0.05, height)
        scan = synthetic_scan(sx, sz, pitch, [box], PARAMS, 0.01, 0.02, int(rng.integers(1e9)))
        det = detect_obstacle(*scan, pitch, PARAMS)
        est.update(det, com_x)
        if det is not None:
            heights.append(det.height_m)
            distances.append(com_x + det.com_distance_m - face_x)
        t += 0.025
    h, d = np.array(heights), np.array(distances)
    e = est.estimate
    n_scans = round(t / 0.025)
    print(f"\nApproach to a {height * 100:.1f} cm box, 2.4 m/s, 6 m → 1.5 m, {n_scans} scans:")
    print(f"  detected in {h.size}/{n_scans} scans")
    print(f"  per-scan height {h.mean() * 100:.1f} ± {h.std() * 100:.1f} cm (paper: 28.1 ± 1.6 cm)")
    print(f"  per-scan face position error {d.mean() * 100:+.2f} ± {d.std() * 100:.2f} cm")
    print(
        f"  estimator (last {e.count}): height {e.height_m * 100:.1f} ± "
        f"{e.height_spread_m * 100:.1f} cm, face {e.face_x_m:.3f} m (true {face_x:.3f} m)"
    )


def noisy_table(n=200):
    print(f"\nσ = 1 cm, 2 % drop-outs, {n} seeded scans per case, CoM 0.43 m, pitch −5°:")
    header = f"{'height':>7s} {'dist':>5s} {'rate':>6s} {'mean|Δh0| cm':>13s} {'mean|Δd0| cm':>13s}"
    print(header)
    for height in (0.275, 0.40):
        for distance in (1.0, 2.0, 4.0, 6.0):
            eh, ed = [], []
            for r, a in scans([Obstacle(distance, height)], n):
                det = detect_obstacle(r, a, PITCH_RAD, PARAMS)
                if det is not None:
                    eh.append(det.height_m - height)
                    ed.append(det.distance_m - distance)
            print(
                f"{height:7.3f} {distance:5.1f} {len(eh) / n:6.3f} "
                f"{np.abs(eh).mean() * 100:13.2f} {np.abs(ed).mean() * 100:13.2f}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1000, help="timed calls per scene")
    args = parser.parse_args()
    timing_table(args.repeats)
    approach_accuracy()
    noisy_table()


if __name__ == "__main__":
    main()
