"""Monte Carlo evaluation of the autonomous running jump (``cheetah-jump evaluate``).

A sweep draws scenarios (obstacle height, start distance, speed, lidar noise,
seed), runs them in parallel workers (one :class:`~planner.jump.JumpPlanner`
built per worker and reused) and summarises success rates per height bin
and speed, clearance statistics and solve-time percentiles. The workers are
processes on this machine (``backend="local"``) or Ray actors, on this
machine or on a Ray cluster (``backend="ray"``); the rows are the same either
way, because an episode depends only on its scenario (docs/design.md, "Sweeps").
"""

from __future__ import annotations

import csv
import json
import math
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from planner.clock import make_clock
from planner.params import check_range
from planner.pipeline import JUMP_PLANNERS
from sim.courses import (
    COURSE_STREAM,
    MAX_BOXES,
    MAX_NEAR_FACE_M,
    box_outcomes,
    chain,
    course,
    draw,
    draw_count,
    row_boxes,
    scenario_boxes,
)
from sim.episode import EpisodeResult, Scenario, run_episode
from sim.success import condition_lines, success_lines

BACKENDS = ("local", "ray")
DEFAULT_SPEEDS_MPS = (2.4,)


@dataclass(frozen=True)
class Sweep:
    """What to sample.

    The first box of each episode (height, start distance) comes from the main random
    stream, as it always did; what the course options add (more boxes, gaps, their
    heights and depths, a speed per episode) from a second one (:mod:`sim.courses`), and
    only when an option asks for it: the default sweep draws exactly what it drew before
    them.

    Attributes:
        episodes: Episodes per speed (with ``speed_range_mps``: in all).
        height_range_m: Obstacle heights, uniform in this range (each box its own).
        distance_range_m: Start distances (initial CoM to near face), uniform.
        speeds_mps: Running speeds; ``episodes`` episodes each.
        lidar_noise_m: Range noise σ.
        lidar_dropout: Drop-out probability.
        depth_m: Obstacle depth (when ``depth_range_m`` is None).
        seed: Seed of the sampling (episode k gets seed + k).
        second_gap_m: Courses of two: a second obstacle of the same size this far
            beyond the first's far face (0: one obstacle).
        timing: The loop's compute clock, "modelled" (reproducible: the same sweep gives
            the same table on any machine, with any number of workers) or "wall".
        compute_scale: Multiplies the modelled clock's costs (see :mod:`planner.clock`).
        boxes_range: Boxes per course, an integer uniform in this range (both included).
        gap_range_m: Courses of several boxes: each gap (a far face to the next near
            face), uniform in this range.
        depth_range_m: Each box's depth, uniform in this range (None: ``depth_m``).
        speed_range_mps: Each episode's speed, uniform in this range, instead of the list
            ``speeds_mps`` (which must then be left at its default).
    """

    episodes: int = 100
    height_range_m: tuple[float, float] = (0.275, 0.40)  # Sec. VI: 27.5–40 cm
    distance_range_m: tuple[float, float] = (3.0, 7.0)
    speeds_mps: tuple[float, ...] = DEFAULT_SPEEDS_MPS
    lidar_noise_m: float = 0.01
    lidar_dropout: float = 0.0
    depth_m: float = 0.05
    seed: int = 0
    second_gap_m: float = 0.0
    timing: str = "modelled"
    compute_scale: float = 1.0
    boxes_range: tuple[int, int] = (1, 1)
    gap_range_m: tuple[float, float] = (3.0, 8.0)
    depth_range_m: tuple[float, float] | None = None
    speed_range_mps: tuple[float, float] | None = None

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
        self._check_course_options()

    def _check_course_options(self) -> None:
        lo, hi = self.boxes_range
        for name, n in (("boxes_range[0]", lo), ("boxes_range[1]", hi)):
            if isinstance(n, bool) or not isinstance(n, int | np.integer):
                raise ValueError(f"{name} must be an integer, got {n!r}")
        check_range("boxes_range[0]", lo, 1, MAX_BOXES)
        check_range("boxes_range[1]", hi, lo, MAX_BOXES)
        lo, hi = self.gap_range_m
        check_range("gap_range_m[0]", lo, 0.5, 50.0)
        check_range("gap_range_m[1]", hi, lo, 50.0)
        check_range("depth_m", self.depth_m, 0.01, 2.0)
        if self.depth_range_m is not None:
            lo, hi = self.depth_range_m
            check_range("depth_range_m[0]", lo, 0.01, 2.0)
            check_range("depth_range_m[1]", hi, lo, 2.0)
        if self.speed_range_mps is not None:
            lo, hi = self.speed_range_mps
            check_range("speed_range_mps[0]", lo, 1.0, 4.0)
            check_range("speed_range_mps[1]", hi, lo, 4.0)
            if tuple(self.speeds_mps) != DEFAULT_SPEEDS_MPS:
                raise ValueError(
                    f"speed_range_mps {self.speed_range_mps} and speeds_mps "
                    f"{tuple(self.speeds_mps)} exclude each other: give one of them"
                )
        if self.second_gap_m > 0.0 and self.boxes_range != (1, 1):
            raise ValueError(
                f"second_gap_m {self.second_gap_m:g} (two boxes of the same size) and "
                f"boxes_range {self.boxes_range} exclude each other: use gap_range_m"
            )
        n = max(self.boxes_range[1], 2 if self.second_gap_m > 0.0 else 1)
        depth = self.depth_m if self.depth_range_m is None else self.depth_range_m[1]
        gap = self.second_gap_m or self.gap_range_m[1]
        far = self.distance_range_m[1] + (n - 1) * (depth + gap)
        if far > MAX_NEAR_FACE_M:
            raise ValueError(
                f"a course of {n} boxes may put its last box {far:g} m ahead, beyond "
                f"{MAX_NEAR_FACE_M:g} m: fewer boxes, shorter gaps or shallower boxes"
            )

    def scenarios(self) -> list[Scenario]:
        """The sampled scenarios, deterministic in ``seed``."""
        rng = np.random.default_rng(self.seed)
        extra = np.random.default_rng([self.seed, COURSE_STREAM])  # the course options' draws
        speeds = self.speeds_mps if self.speed_range_mps is None else (None,)
        out = []
        k = 0
        for speed in speeds:
            for _ in range(self.episodes):
                h = float(rng.uniform(*self.height_range_m))
                d = float(rng.uniform(*self.distance_range_m))
                v = draw(extra, *self.speed_range_mps) if speed is None else float(speed)
                out.append(
                    Scenario(
                        obstacles=self._course(extra, d, h),
                        speed_mps=v,
                        lidar_noise_m=self.lidar_noise_m,
                        lidar_dropout=self.lidar_dropout,
                        seed=self.seed + k,
                        timing=self.timing,
                        compute_scale=self.compute_scale,
                    )
                )
                k += 1
        return out

    def _course(self, rng: np.random.Generator, distance_m: float, height_m: float) -> list:
        """An episode's boxes: the first from the main stream's draws, the rest from ``rng``."""
        depths = self.depth_range_m or (self.depth_m, self.depth_m)
        depth = draw(rng, *depths)
        if self.boxes_range == (1, 1):
            return course(distance_m, height_m, depth, self.second_gap_m)
        heights, widths, gaps = [height_m], [depth], []
        for _ in range(draw_count(rng, *self.boxes_range) - 1):
            gaps.append(draw(rng, *self.gap_range_m))
            heights.append(draw(rng, *self.height_range_m))
            widths.append(draw(rng, *depths))
        return chain(distance_m, heights, widths, gaps)


def _worker_episode(scenario: Scenario) -> dict:
    try:
        # The process's planners (planner.pipeline.JUMP_PLANNERS): a worker builds one and
        # reuses it; the studio's preview, in another thread, never shares it.
        with JUMP_PLANNERS.lease() as planner:
            result = run_episode(scenario, jump_planner=planner)
    except Exception as err:  # a crash is a result too: it must show in the table
        return {"error": f"{type(err).__name__}: {err}", "scenario": _scenario_row(scenario)}
    return summarise(result)


def _scenario_row(s: Scenario) -> dict:
    ob = s.obstacles[0] if s.obstacles else None
    # Rounded: the replay command's --gap puts the box back at the same place.
    gap = round(s.obstacles[1].distance_m - ob.far_face_m, 9) if len(s.obstacles) > 1 else 0.0
    return {
        "height_m": ob.height_m if ob else None,
        "distance_m": ob.distance_m if ob else None,
        "speed_mps": s.speed_mps,
        "lidar_noise_m": s.lidar_noise_m,
        "seed": s.seed,
        "timing": s.timing,
        "compute_scale": s.compute_scale,
        # What else `cheetah-jump run` needs to replay the episode (sim/report.py).
        "depth_m": ob.depth_m if ob else None,
        "lidar_dropout": s.lidar_dropout,
        "gap_m": gap,
        # Every box of the course (the replay command rebuilds them all).
        "boxes": scenario_boxes(s),
    }


def summarise(result: EpisodeResult) -> dict:
    """Flat, JSON-ready record of one episode for tables and CSV."""
    ob = result.obstacles[0] if result.obstacles else None
    return {
        "scenario": _scenario_row(result.scenario),
        "outcome": result.outcome,
        "reason": result.reason,
        "cleared": result.cleared,
        "box_outcomes": box_outcomes(result),  # one per box, in course order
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
    scenarios: Sequence[Any],
    workers: int | None = None,
    progress: bool = True,
    *,
    backend: str = "local",
    address: str | None = None,
    episode: Callable[[Any], dict] | None = None,
) -> list[dict]:
    """Run a sweep's episodes in parallel and return their rows, in order.

    Args:
        scenarios: What to run: :class:`Scenario` objects, or whatever ``episode`` takes.
        workers: Parallel workers (None or 0: one per core of this machine; with
            ``backend="ray"`` and an ``address``: one per CPU of the cluster).
        progress: Show a progress bar on stderr (only when stderr is a terminal).
        backend: "local" (processes on this machine) or "ray" (Ray actors, on this
            machine or on the cluster at ``address``).
        address: A running Ray cluster to connect to ("auto", "host:6379",
            "ray://host:10001"); None starts Ray on this machine.
        episode: The picklable function that turns one item into a row
            (default: :func:`run_episode` of a Scenario, summarised).

    Returns:
        One row per item (:func:`summarise`), in the order of ``scenarios``.
    """
    rows = iter_rows(scenarios, workers, backend=backend, address=address, episode=episode)
    out: list[dict] = []
    with SweepProgress(len(scenarios), enabled=None if progress else False) as bar:
        for row in rows:
            out.append(row)
            bar.advance(row)
    return out


def check_backend(backend: str, address: str | None = None) -> None:
    """Refuse an unknown backend, or an address without Ray, with a message naming them.

    Raises:
        ValueError: If ``backend`` is not one of :data:`BACKENDS`, ``address`` is given
            for the local backend, or Ray is not installed for the Ray backend.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if address and backend != "ray":
        raise ValueError(f"address {address!r} needs backend 'ray', got {backend!r}")
    if backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError(
                "backend 'ray' needs Ray: pip install 'cheetah-jump-studio[cluster]'"
            ) from None


def iter_rows(
    scenarios: Sequence[Any],
    workers: int | None = None,
    *,
    backend: str = "local",
    address: str | None = None,
    episode: Callable[[Any], dict] | None = None,
    start_method: str | None = None,
) -> Iterator[dict]:
    """Each item's row, in order, as soon as it (and those before it) finished.

    Closing the generator early (Ctrl-C, a studio's stop) stops the workers.

    Args:
        scenarios: The items to run.
        workers: See :func:`run_sweep`.
        backend: "local" or "ray".
        address: A running Ray cluster (Ray backend only).
        episode: The function run on each item (default: a Scenario's summarised episode).
        start_method: The local pool's multiprocessing start method (None: the
            platform's; "spawn" from a process that runs threads, such as the studio).
    """
    check_backend(backend, address)
    fn = episode or _worker_episode
    if backend == "ray":
        yield from _ray_rows(scenarios, workers, address, fn)
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        yield from map(fn, scenarios)
        return
    context = multiprocessing.get_context(start_method) if start_method else None
    pool = ProcessPoolExecutor(max_workers=min(workers, max(1, len(scenarios))), mp_context=context)
    try:
        yield from pool.map(fn, scenarios)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


class _EpisodeActor:
    """A Ray actor: one worker process that keeps its jump planners between episodes."""

    def run(self, fn: Callable[[Any], dict], item: Any) -> dict:
        """One episode's row."""
        return fn(item)


def _ray_rows(
    items: Sequence[Any], workers: int | None, address: str | None, fn: Callable[[Any], dict]
) -> Iterator[dict]:
    """Rows from Ray actors, one per worker, in the order of ``items``.

    Each actor is a long-lived process, so it builds its jump planner once
    (:data:`planner.pipeline.JUMP_PLANNERS`). Without an address Ray starts here with
    ``workers`` CPUs and is shut down at the end; a cluster that was running is left
    running.
    """
    import ray
    from ray.util import ActorPool

    started = False
    if not ray.is_initialized():
        quiet = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        if address:
            ray.init(address=address, **quiet)
        else:
            # "local": a new instance here, never a cluster that happens to run on this host.
            ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, **quiet)
            started = True
    actors = []
    try:
        n = workers or int(ray.cluster_resources().get("CPU", 1))
        actor = ray.remote(num_cpus=1)(_EpisodeActor)
        actors = [actor.remote() for _ in range(max(1, min(n, len(items))))]
        pool = ActorPool(actors)
        yield from pool.map(lambda a, item: a.run.remote(fn, item), items)
    finally:
        for a in actors:
            ray.kill(a)
        if started:
            ray.shutdown()


class SweepProgress:
    """A progress bar of a sweep on stderr (rich): episodes done, cleared so far, time left.

    Quiet when stderr is not a terminal (a log file, CI, a pipe).

    Args:
        total: Episodes in the sweep.
        enabled: Force it on or off; None: on when stderr is a terminal.
    """

    def __init__(self, total: int, enabled: bool | None = None):
        self.total, self.done, self.cleared = total, 0, 0
        self._console = Console(stderr=True)
        on = self._console.is_terminal if enabled is None else enabled
        self._bar = Progress(
            TextColumn("sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("episodes · [green]{task.fields[cleared]} cleared"),
            TextColumn("·"),
            TimeElapsedColumn(),
            TextColumn("elapsed ·"),
            TimeRemainingColumn(),
            TextColumn("left"),
            console=self._console,
            disable=not on,
            transient=False,
        )
        self._task = self._bar.add_task("sweep", total=total, cleared=0)

    def __enter__(self) -> SweepProgress:
        self._bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._bar.stop()

    def advance(self, row: dict) -> None:
        """Count one finished episode's row."""
        self.done += 1
        self.cleared += bool(row.get("cleared"))
        self._bar.update(self._task, advance=1, cleared=self.cleared)


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def table(
    rows: list[dict], height_bins_m: Sequence[float] = (0.275, 0.30, 0.325, 0.35, 0.375, 0.40)
) -> str:
    """Success rate per height bin and speed, clearance and solve-time statistics."""
    lines = [_clock_line(rows)]
    lines += success_lines(rows, height_bins_m)
    lines += condition_lines(rows, height_bins_m)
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
    lines += _timing_lines(rows)
    errors = [r for r in rows if "error" in r]
    for r in errors[:5]:
        lines.append(f"ERROR {r['scenario']}: {r['error']}")
    return "\n".join(lines)


def _timing_lines(rows: list[dict]) -> list[str]:
    """Solve-time statistics (on the compute clock and measured) and the in-flight re-plans."""
    lines: list[str] = []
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
    return lines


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
                # The course, one value per box (";" between them), in course order.
                "boxes",
                "box_distances_m",
                "box_heights_m",
                "box_depths_m",
                "box_gaps_m",
                "box_outcomes",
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
                    *_csv_boxes(r),
                ]
            )


def _csv_boxes(row: dict) -> list:
    """The row's boxes for the CSV: their count, then each field's values joined by ";"."""
    boxes = row_boxes(row)
    joined = [
        ";".join("" if b[key] is None else str(b[key]) for b in boxes)
        for key in ("distance_m", "height_m", "depth_m", "gap_m", "outcome")
    ]
    return [len(boxes), *joined]
