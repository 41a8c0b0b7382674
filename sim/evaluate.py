"""Monte Carlo evaluation of the autonomous running jump (``cheetah-jump evaluate``).

A sweep draws scenarios (obstacle height, start distance, speed, lidar noise,
seed), runs them in parallel processes (one :class:`~planner.jump.JumpPlanner`
built per process and reused), and summarises success rates per height bin
and speed, clearance statistics and solve-time percentiles.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from planner.clock import make_clock
from planner.model import Obstacle
from planner.params import check_range
from sim.autonomy import make_jump_planner
from sim.episode import EpisodeResult, Scenario, run_episode

_PLANNER = None  # one jump planner per worker process


@dataclass(frozen=True)
class Sweep:
    """What to sample.

    Attributes:
        episodes: Episodes per speed.
        height_range_m: Obstacle heights, uniform in this range.
        distance_range_m: Start distances (initial CoM to near face), uniform.
        speeds_mps: Running speeds; ``episodes`` episodes each.
        lidar_noise_m: Range noise σ.
        lidar_dropout: Drop-out probability.
        depth_m: Obstacle depth.
        seed: Seed of the sampling (episode k gets seed + k).
        second_gap_m: Courses of two: a second obstacle of the same size this far
            beyond the first's far face (0: one obstacle).
        timing: The loop's compute clock, "modelled" (reproducible: the same sweep gives
            the same table on any machine, with any number of workers) or "wall".
        compute_scale: Multiplies the modelled clock's costs (see :mod:`planner.clock`).
    """

    episodes: int = 100
    height_range_m: tuple[float, float] = (0.275, 0.40)  # Sec. VI: 27.5–40 cm
    distance_range_m: tuple[float, float] = (3.0, 7.0)
    speeds_mps: tuple[float, ...] = (2.4,)
    lidar_noise_m: float = 0.01
    lidar_dropout: float = 0.0
    depth_m: float = 0.05
    seed: int = 0
    second_gap_m: float = 0.0
    timing: str = "modelled"
    compute_scale: float = 1.0

    def __post_init__(self) -> None:
        check_range("episodes", self.episodes, 1, 100000)
        check_range("second_gap_m", self.second_gap_m, 0.0, 50.0)
        lo, hi = self.height_range_m
        check_range("height_range_m[0]", lo, 0.01, 1.5)
        check_range("height_range_m[1]", hi, lo, 1.5)
        lo, hi = self.distance_range_m
        check_range("distance_range_m[0]", lo, 0.5, 50.0)
        check_range("distance_range_m[1]", hi, lo, 50.0)
        if not self.speeds_mps:
            raise ValueError("speeds_mps must name at least one speed, got ()")
        for v in self.speeds_mps:
            check_range("speeds_mps", v, 1.0, 4.0)
        make_clock(self.timing, self.compute_scale)  # raises on a bad name or scale

    def scenarios(self) -> list[Scenario]:
        """The sampled scenarios, deterministic in ``seed``."""
        rng = np.random.default_rng(self.seed)
        out = []
        k = 0
        for speed in self.speeds_mps:
            for _ in range(self.episodes):
                h = float(rng.uniform(*self.height_range_m))
                d = float(rng.uniform(*self.distance_range_m))
                out.append(
                    Scenario(
                        obstacles=course(d, h, self.depth_m, self.second_gap_m),
                        speed_mps=float(speed),
                        lidar_noise_m=self.lidar_noise_m,
                        lidar_dropout=self.lidar_dropout,
                        seed=self.seed + k,
                        timing=self.timing,
                        compute_scale=self.compute_scale,
                    )
                )
                k += 1
        return out


def course(
    distance_m: float, height_m: float, depth_m: float, gap_m: float = 0.0
) -> list[Obstacle]:
    """One obstacle, or two of the same size with ``gap_m`` from the first's far face."""
    first = Obstacle(distance_m, height_m, depth_m)
    if gap_m <= 0.0:
        return [first]
    return [first, Obstacle(first.far_face_m + gap_m, height_m, depth_m)]


def _worker_episode(scenario: Scenario) -> dict:
    global _PLANNER
    if _PLANNER is None:  # built once per worker process
        _PLANNER = make_jump_planner()
    try:
        result = run_episode(scenario, jump_planner=_PLANNER)
    except Exception as err:  # a crash is a result too: it must show in the table
        return {"error": f"{type(err).__name__}: {err}", "scenario": _scenario_row(scenario)}
    return summarise(result)


def _scenario_row(s: Scenario) -> dict:
    ob = s.obstacles[0] if s.obstacles else None
    return {
        "height_m": ob.height_m if ob else None,
        "distance_m": ob.distance_m if ob else None,
        "speed_mps": s.speed_mps,
        "lidar_noise_m": s.lidar_noise_m,
        "seed": s.seed,
        "timing": s.timing,
        "compute_scale": s.compute_scale,
    }


def summarise(result: EpisodeResult) -> dict:
    """Flat, JSON-ready record of one episode for tables and CSV."""
    ob = result.obstacles[0] if result.obstacles else None
    return {
        "scenario": _scenario_row(result.scenario),
        "outcome": result.outcome,
        "reason": result.reason,
        "cleared": result.cleared,
        # The closest call of the course (one obstacle: its clearance).
        "min_clearance_m": min(
            (o.min_clearance_m for o in result.obstacles if math.isfinite(o.min_clearance_m)),
            default=None,
        ),
        "apex_error_m": result.apex_error_m[0] if result.apex_error_m else None,
        "jump_solve_times_s": result.jump_solve_times_s,
        "approach_solve_times_s": result.approach_solve_times_s,
        "jump_wall_times_s": result.jump_wall_times_s,
        "approach_wall_times_s": result.approach_wall_times_s,
        "refines": [
            {
                "status": e.refine_status,
                "solve_s": e.refine_solve_s,
                "wall_s": e.refine_wall_s,
                "shift_m": e.refine_shift_m,
                "pitch_shift_rad": e.refine_pitch_shift_rad,
            }
            for e in result.strides
            if e.refine_status
        ],
        "speed_after_mps": ob.speed_after_mps if ob else [],
        "wall_time_s": result.wall_time_s,
    }


def run_sweep(
    scenarios: Sequence[Scenario], workers: int | None = None, progress: bool = True
) -> list[dict]:
    """Run scenarios in parallel processes, in order, with a progress bar on stderr."""
    workers = workers or os.cpu_count() or 1
    rows: list[dict] = []
    t0 = time.perf_counter()
    if workers == 1:
        results: Iterable[dict] = map(_worker_episode, scenarios)
        rows = _collect(results, len(scenarios), t0, progress)
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = _collect(pool.map(_worker_episode, scenarios), len(scenarios), t0, progress)
    return rows


def _collect(results: Iterable[dict], total: int, t0: float, progress: bool) -> list[dict]:
    rows = []
    for k, row in enumerate(results, 1):
        rows.append(row)
        if progress:
            ok = sum(r.get("cleared", False) for r in rows)
            done = int(30 * k / total)
            elapsed = time.perf_counter() - t0
            sys.stderr.write(
                f"\r[{'#' * done}{'.' * (30 - done)}] {k}/{total} episodes, "
                f"{ok} cleared, {elapsed:.0f} s"
            )
            sys.stderr.flush()
    if progress:
        sys.stderr.write("\n")
    return rows


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def table(
    rows: list[dict], height_bins_m: Sequence[float] = (0.275, 0.30, 0.325, 0.35, 0.375, 0.40)
) -> str:
    """Success rate per height bin and speed, clearance and solve-time statistics."""
    lines = [_clock_line(rows)]
    speeds = sorted({r["scenario"]["speed_mps"] for r in rows})
    edges = list(height_bins_m)
    hdr = f"{'height [cm]':>14} " + " ".join(f"{f'{v:.1f} m/s':>14}" for v in speeds)
    lines += ["Success rate (cleared / episodes)", hdr]
    bins = [(edges[i], edges[i + 1]) for i in range(len(edges) - 1)]
    hs = [r["scenario"]["height_m"] for r in rows]
    lo_all, hi_all = min(hs), max(hs)
    if lo_all < edges[0]:
        bins.insert(0, (lo_all, edges[0]))
    if hi_all > edges[-1]:
        bins.append((edges[-1], hi_all + 1e-9))
    for lo, hi in bins:
        cells = []
        for v in speeds:
            sel = [
                r
                for r in rows
                if (r["scenario"]["speed_mps"] == v and lo <= r["scenario"]["height_m"] < hi)
                or (
                    r["scenario"]["speed_mps"] == v
                    and hi == bins[-1][1]
                    and r["scenario"]["height_m"] == hi
                )
            ]
            ok = sum(bool(r.get("cleared")) for r in sel)
            cells.append(f"{ok}/{len(sel)} ({100 * ok / len(sel):.0f}%)" if sel else "-")
        lines.append(
            f"{f'{lo * 100:.1f}-{hi * 100:.1f}':>14} " + " ".join(f"{c:>14}" for c in cells)
        )
    total_ok = sum(bool(r.get("cleared")) for r in rows)
    lines.append(f"{'all':>14} {total_ok}/{len(rows)} ({100 * total_ok / len(rows):.1f}%)")
    outcomes: dict[str, int] = {}
    for r in rows:
        key = r.get("outcome", "error")
        outcomes[key] = outcomes.get(key, 0) + 1
    lines.append("Outcomes: " + ", ".join(f"{k} {n}" for k, n in sorted(outcomes.items())))
    clear = [r["min_clearance_m"] for r in rows if r.get("min_clearance_m") is not None]
    if clear:
        lines.append(
            f"Clearance margin [cm]: min {min(clear) * 100:.1f}, p5 {_pct(clear, 5) * 100:.1f}, "
            f"median {_pct(clear, 50) * 100:.1f}"
        )
    apex = [abs(r["apex_error_m"]) for r in rows if r.get("apex_error_m") is not None]
    if apex:
        lines.append(
            f"|apex error| (simulated − predicted) [cm]: median {_pct(apex, 50) * 100:.1f}, "
            f"p95 {_pct(apex, 95) * 100:.1f}"
        )
    for key, label in (("solve", "compute clock"), ("wall", "measured wall")):
        jt = [t for r in rows for t in r.get(f"jump_{key}_times_s", [])]
        at = [t for r in rows for t in r.get(f"approach_{key}_times_s", [])]
        if jt:
            lines.append(
                f"Jump NLP solve [ms], {label}: median {_pct(jt, 50) * 1e3:.1f}, "
                f"p95 {_pct(jt, 95) * 1e3:.1f}, max {max(jt) * 1e3:.1f} ({len(jt)} solves)"
            )
        if at:
            lines.append(
                f"Approach MPC decision [µs], {label}: median {_pct(at, 50) * 1e6:.0f}, "
                f"p95 {_pct(at, 95) * 1e6:.0f} ({len(at)} decisions)"
            )
    refines = [f for r in rows for f in r.get("refines", [])]
    if refines:
        counts = {k: sum(f["status"].startswith(k) for f in refines) for k in ("applied", "late")}
        failed = len(refines) - sum(counts.values())
        rt = [f["solve_s"] for f in refines if f["solve_s"] is not None]
        shift = [abs(f["shift_m"]) for f in refines if f["shift_m"] is not None]
        lines.append(
            f"In-flight jump re-plan: applied {counts['applied']}, late {counts['late']}, "
            f"failed {failed} of {len(refines)}; solve [ms], compute clock: median "
            f"{_pct(rt, 50) * 1e3:.1f}, p95 {_pct(rt, 95) * 1e3:.1f}; |distance shift| [cm] "
            f"median {_pct(shift, 50) * 100:.1f}, p95 {_pct(shift, 95) * 100:.1f}"
        )
        rw = [f["wall_s"] for f in refines if f.get("wall_s") is not None]
        if rw:
            lines.append(
                f"In-flight jump re-plan [ms], measured wall: median {_pct(rw, 50) * 1e3:.1f}, "
                f"p95 {_pct(rw, 95) * 1e3:.1f}"
            )
    errors = [r for r in rows if "error" in r]
    for r in errors[:5]:
        lines.append(f"ERROR {r['scenario']}: {r['error']}")
    return "\n".join(lines)


def _clock_line(rows: list[dict]) -> str:
    """Which compute clock the rows' decisions used, and what that means for their times."""
    scenarios = [r["scenario"] for r in rows]
    clocks = sorted({(s.get("timing", "wall"), s.get("compute_scale", 1.0)) for s in scenarios})
    names = ", ".join(t if t == "wall" else f"{t} ×{scale:g}" for t, scale in clocks)
    if all(t == "modelled" for t, _ in clocks):
        return (
            f"Compute clock: {names} (reproducible: the 'compute clock' times are charged for "
            "the planners' work; only the 'measured wall' lines vary between runs)"
        )
    return f"Compute clock: {names} (wall-clock decisions: results may differ from run to run)"


def write_results(rows: list[dict], path: str) -> None:
    """Write the raw rows as JSON (``.json``) or CSV (anything else)."""
    if path.endswith(".json"):
        with open(path, "w") as fh:
            json.dump(rows, fh, indent=1)
        return
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(
            [
                "height_m",
                "distance_m",
                "speed_mps",
                "lidar_noise_m",
                "seed",
                "outcome",
                "min_clearance_m",
                "apex_error_m",
                "max_jump_solve_s",
                "reason",
            ]
        )
        for r in rows:
            s = r["scenario"]
            jt = r.get("jump_solve_times_s") or []
            writer.writerow(
                [
                    s["height_m"],
                    s["distance_m"],
                    s["speed_mps"],
                    s["lidar_noise_m"],
                    s["seed"],
                    r.get("outcome", "error"),
                    r.get("min_clearance_m"),
                    r.get("apex_error_m"),
                    max(jt) if jt else None,
                    r.get("reason", r.get("error", "")),
                ]
            )
