"""``cheetah-jump run`` and ``cheetah-jump evaluate``: episodes from the command line.

Both check every flag before any work starts (a usage error exits with
status 2 and one line on stderr), ``evaluate`` checks that ``--out`` can be
written before the sweep and rewrites it as episodes finish, so an
interrupted sweep keeps what it finished.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Literal, NoReturn

from planner.clock import clock_label
from planner.params import check_range
from sim.autonomy import StrideLog
from sim.course_flags import run_course, sweep_course_options
from sim.episode import EpisodeResult, ObstacleOutcome, Scenario, run_episode
from sim.evaluate import (
    Sweep,
    SweepProgress,
    check_backend,
    iter_rows,
    table,
    write_results,
)
from sim.report import ReportFile

EXIT_CLEARED = 0  # run: the course was cleared; evaluate: the sweep completed
EXIT_NOT_CLEARED = 1  # run: collided, fell, stopped or incomplete; evaluate: interrupted
EXIT_USAGE = 2  # a flag out of range, or an --out that cannot be written
MAX_SEED = 2**31 - 1
MAX_WORKERS = 256
WALL_NOTE = (
    "timing: wall clock: decisions depend on this machine's speed and load, "
    "so results may differ from run to run"
)


def _fmt(value: float | None, scale: float = 1.0, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value * scale:.{digits}f}"


def _refine_note(e: StrideLog) -> str:
    if not e.refine_status:
        return ""
    return (
        f"; in-flight re-plan {e.refine_status} (start {_fmt(e.refine_shift_m, 100, 1)} cm "
        f"off, {_fmt(e.refine_solve_s, 1e3, 0)} of {_fmt(e.refine_budget_s, 1e3, 0)} ms)"
    )


NA = "–"  # a cell that does not apply (no jump, no detection)


def _cell(value: float | None, scale: float = 1.0, digits: int = 2) -> str:
    """A number for a table cell, or "–" when it does not apply."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return NA
    return f"{value * scale:.{digits}f}"


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _box(ob: ObstacleOutcome) -> str:
    o = ob.obstacle
    return f"the {o.height_m:.2f} m box at {o.distance_m:.2f} m"


def _why_stopped(reason: str) -> str:
    """The reason of an episode that stopped before a box, in a few plain words."""
    text = reason.removeprefix("infeasible: ")
    if "seen too late" in text:
        return f"seen too late to plan a jump ({text.split(':', 1)[-1].strip()})"
    if "no feasible jump" in text:
        # Keep the planner's diagnosis (the constraint that blocks it, the tallest box).
        detail = text.split("): ", 1)[1] if "): " in text else ""
        why = "no jump was feasible from the stride the approach reached"
        return f"{why}: {detail}" if detail else why
    return text


def closing_sentence(result: EpisodeResult) -> str:
    """One sentence on what happened, for the end of the run table."""
    obs = result.obstacles
    jumps = [e for e in result.strides if e.mode == "jumping"]
    if result.cleared:
        parts = []
        for ob in obs:
            margin = ob.min_clearance_m
            spare = f" with {100 * margin:.1f} cm to spare" if math.isfinite(margin) else ""
            apex = (
                f" (apex {ob.simulated_apex_m:.2f} m simulated, {ob.predicted_apex_m:.2f} m "
                "planned)"
                if ob.simulated_apex_m is not None and ob.predicted_apex_m is not None
                else ""
            )
            parts.append(f"{_box(ob)}{spare}{apex}")
        what = "; ".join(parts) or "the course"
        when = f", jumping at t = {jumps[0].time_s:.2f} s" if len(jumps) == 1 else ""
        return f"Cleared {what}{when}."
    hit = next((ob for ob in obs if ob.collided), None)
    if hit is not None:
        geoms = ", ".join(hit.contact_geoms) or "a robot geom"
        how = "in its jump" if hit.jumped else "without jumping"
        return f"Hit {_box(hit)} {how} (contact: {geoms})."
    if result.fell:
        passed = [_box(ob) for ob in obs if ob.passed]
        what = result.reason.removeprefix("fell").strip(" :") or "on the way"
        before = f"Cleared {' and '.join(passed)}, then fell" if passed else "Fell"
        return f"{before} {what}."
    if result.infeasible:
        ahead = next((ob for ob in obs if not ob.cleared), None)
        last = next(
            (e.detected_distance_m for e in reversed(result.strides)
             if e.detected_distance_m is not None),
            None,
        )  # fmt: skip
        where = f" {last:.2f} m before {_box(ahead)}" if ahead and last is not None else ""
        return f"Stopped{where}: {_why_stopped(result.reason)}."
    return f"Did not finish: {result.reason}."


def print_result(result: EpisodeResult) -> None:
    """Print an episode's boxes, its stride log (the paper's Fig. 9) and what happened.

    Every column is one quantity with its unit; "–" marks a cell that does not
    apply (a box never jumped has no clearance or apex; a stride without a
    decision has no N*).
    """
    print(f"outcome: {result.outcome}")
    print(
        f"{'box':>3} {'height [m]':>10} {'depth [m]':>9} {'at [m]':>7} {'result':>11} "
        f"{'jumped':>6} "
        f"{'min clearance [m]':>17} {'apex plan [m]':>13} {'apex sim [m]':>12} "
        f"{'speed after [m/s]':>17}"
    )
    for i, ob in enumerate(result.obstacles):
        o = ob.obstacle
        verdict = (
            "cleared" if ob.cleared
            else "collided" if ob.collided
            else "passed" if ob.passed  # then the robot fell
            else "not passed"
        )  # fmt: skip
        after = (
            f"{min(ob.speed_after_mps):.2f}–{max(ob.speed_after_mps):.2f}"
            if ob.jumped and ob.speed_after_mps
            else NA
        )
        # A box never jumped has no clearance: its distance to a robot that stopped
        # short of it is not a margin.
        clearance = _cell(ob.min_clearance_m, 1.0, 3) if ob.jumped else NA
        print(
            f"{i + 1:>3} {o.height_m:>10.2f} {o.depth_m:>9.2f} {o.distance_m:>7.2f} {verdict:>11} "
            f"{_yes(ob.jumped):>6} {clearance:>17} {_cell(ob.predicted_apex_m):>13} "
            f"{_cell(ob.simulated_apex_m):>12} {after:>17}"
        )
    clock = clock_label(result.scenario.timing, result.scenario.compute_scale)
    print()
    print(
        f"{'stride':>6} {'t [s]':>6} {'mode':>11} {'v [m/s]':>7} {'d [m]':>6} {'h [m]':>6} "
        f"{'N*':>3} {'Δv* [m/s]':>9} {'v cmd [m/s]':>11} {'jump plan':>13} {'plan ok':>7} "
        f"{'for depth [m]':>13} {'solve [ms]':>10}  note"
    )
    for e in result.strides:
        ok = _yes(bool(e.jump_success)) if e.jump_kind else NA
        print(
            f"{e.index:6d} {e.time_s:6.2f} {e.mode:>11} {e.speed_mps:7.2f} "
            f"{_cell(e.detected_distance_m):>6} {_cell(e.detected_height_m, 1.0, 3):>6} "
            f"{e.n_star if e.n_star is not None else NA:>3} {_cell(e.speed_change_mps):>9} "
            f"{_cell(e.speed_command_mps):>11} {e.jump_kind or NA:>13} {ok:>7} "
            f"{_cell(e.jump_depth_m):>13} "
            f"{_cell(e.jump_solve_s, 1e3, 1):>10}  {e.note or e.approach_reason}{_refine_note(e)}"
        )
    print(
        "d, h: the box as the lidar sees it (CoM to near face, height); N*: strides to the "
        "jump (approach MPC); Δv*: the speed change it plans for this stride; v cmd: the "
        "speed commanded; for depth: the box depth the jump plan is for (the 5 cm board, or "
        "the lidar's bound on a box seen deep, or until the in-flight re-plan its lower "
        "bound plus 5 cm); solve: the jump NLP's time on the "
        f"{clock} clock"
    )
    print(
        f"simulated {result.sim_time_s:.2f} s in {result.wall_time_s:.2f} s wall; "
        f"{len(result.jump_solve_times_s)} jump solves"
    )
    print(closing_sentence(result))


@contextlib.contextmanager
def stdout_to_stderr():
    """Send C-level stdout to stderr (qpOASES prints a licence banner on first use).

    Keeps ``--json`` output parseable; Python-level prints are unaffected
    because they are made after the block.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def usage_error(text: str) -> NoReturn:
    """Say what is wrong with the command line on stderr and exit with status 2."""
    print(f"error: {text}", file=sys.stderr, flush=True)
    raise SystemExit(EXIT_USAGE)


def check_seed(seed: int, count: int = 1) -> int:
    """A seed for ``count`` episodes (seed … seed + count − 1), as NumPy and MuJoCo take it."""
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    if not 0 <= seed <= MAX_SEED - count + 1:
        raise ValueError(f"seed must be in [0, {MAX_SEED - count + 1}], got {seed}")
    return seed


def _timing(scenario: Scenario, timing: str, compute_scale: float) -> Scenario:
    return dataclasses.replace(scenario, timing=timing, compute_scale=compute_scale)


def _check_clock(timing: str, compute_scale: float) -> None:
    if timing not in ("modelled", "wall"):
        raise ValueError(f"timing must be 'modelled' or 'wall', got {timing!r}")
    check_range("compute_scale", compute_scale, 0.01, 100.0)
    if timing == "wall" and compute_scale != 1.0:
        raise ValueError("compute_scale applies to the modelled clock only (timing wall)")


def run(
    height: float | Sequence[float] = 0.33,
    distance: float | Sequence[float] = 5.0,
    speed: float = 2.4,
    depth: float | Sequence[float] = 0.05,
    noise: float = 0.01,
    dropout: float = 0.0,
    seed: int = 0,
    gap: float | Sequence[float] = 0.0,
    timing: Literal["modelled", "wall"] = "modelled",
    compute_scale: float = 1.0,
    json: bool = False,
) -> None:
    """Run one autonomous running-jump episode in MuJoCo and print what happened.

    The robot bounds at ``speed``, is told nothing about the obstacle, detects
    it with its lidar, adjusts its approach, jumps and lands.

    Exit status: 0 the course was cleared; 1 the robot collided, fell, stopped
    or did not finish; 2 usage error (a flag out of range).

    Args:
        height: Obstacle height in m, (0, 1]; one value per box for a course (one: all
            the same).
        distance: Distance from the robot's initial CoM to the first obstacle's near
            face, m [0.5, 50]; or one per box (each box's near face, [0.5, 100]) instead
            of --gap.
        speed: Running speed in m/s [1, 4].
        depth: Obstacle depth along the track, m (0, 2]; one for all boxes or one per box.
        noise: Lidar range noise σ, m [0, 0.2].
        dropout: Lidar drop-out probability per beam [0, 0.9].
        seed: Random seed [0, 2³¹ − 1].
        gap: Gap from an obstacle's far face to the next one's near face, m [0.5, 50]
            (0: one obstacle): one value (one more box of the same size, or all the gaps
            of a course of several --height values) or one per gap (a course of one
            more box than gaps).
        timing: The compute clock of the loop's decisions: modelled (the same episode on
            any machine) or wall (this machine's wall time; results may differ from run
            to run).
        compute_scale: Scale of the modelled clock's costs (3: a computer 3× slower),
            [0.01, 100].
        json: Print the full result as JSON instead of a table.
    """
    scenario = run_scenario(
        height, distance, speed, depth, noise, dropout, seed, gap, timing, compute_scale
    )
    with stdout_to_stderr():
        result = run_episode(scenario)
    report_run(result, json)


def run_scenario(
    height: float | Sequence[float] = 0.33,
    distance: float | Sequence[float] = 5.0,
    speed: float = 2.4,
    depth: float | Sequence[float] = 0.05,
    noise: float = 0.01,
    dropout: float = 0.0,
    seed: int = 0,
    gap: float | Sequence[float] = 0.0,
    timing: str = "modelled",
    compute_scale: float = 1.0,
) -> Scenario:
    """The scenario of ``run``'s flags, each checked (a usage error exits with status 2).

    ``height``, ``distance``, ``depth`` and ``gap`` take one value or one per box
    (:func:`sim.course_flags.run_course`).
    """
    try:
        boxes = run_course(height, distance, depth, gap)
        check_range("speed", speed, 1.0, 4.0)
        check_range("noise", noise, 0.0, 0.2)
        check_range("dropout", dropout, 0.0, 0.9)
        check_seed(seed)
        _check_clock(timing, compute_scale)
        scenario = Scenario(
            boxes,
            speed_mps=speed,
            lidar_noise_m=noise,
            lidar_dropout=dropout,
            seed=seed,
            timing=timing,
            compute_scale=compute_scale,
        )
    except ValueError as err:
        usage_error(str(err))
    if timing == "wall":
        print(WALL_NOTE, file=sys.stderr, flush=True)
    return scenario


def report_run(result: EpisodeResult, as_json: bool = False, saved: str = "") -> None:
    """Print an episode's result (table or JSON); exit with status 1 unless it cleared."""
    if as_json:
        out = result.to_dict()
        if saved:
            out["saved_run"] = saved
        print(_json.dumps(out, indent=1))
    else:
        print_result(result)
        if saved:
            print(
                f"run saved to {saved}; to replay it, have it in the studio's data folder "
                "(--data-dir, default ./cheetah-jump-data) and load it by name in the Run tab"
            )
    sys.stdout.flush()
    if result.outcome != "cleared":
        raise SystemExit(EXIT_NOT_CLEARED)


_json = json  # the ``json`` flag shadows the module inside run()


class ResultsFile:
    """The raw results of a sweep, rewritten (atomically) as episodes finish.

    Opening it checks the folder and writes an empty result set at once, so a
    path that cannot be written fails before the first episode.

    Args:
        path: A ``.json`` file (else CSV).
        every_s: Rewrite at most this often while rows come in (and at :meth:`close`).

    Raises:
        ValueError: If the folder is missing or not writable, or the path is a folder.
    """

    def __init__(self, path: str, every_s: float = 1.0):
        target = Path(path)
        folder = target.parent
        if not folder.is_dir():
            raise ValueError(f"--out: the folder {str(folder)!r} does not exist")
        if target.is_dir():
            raise ValueError(f"--out: {path!r} is a folder")
        if target.exists() and not target.is_file():
            raise ValueError(f"--out: {path!r} is not a regular file")
        if not os.access(folder, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
            raise ValueError(f"--out: {path!r} is not writable")
        self.path, self.every_s = str(target), every_s
        self.rows: list[dict] = []
        self._written_s = -math.inf
        try:
            self.flush()
        except OSError as err:
            raise ValueError(f"--out: cannot write {path!r}: {err.strerror or err}") from None

    def add(self, row: dict) -> None:
        """Keep a finished episode's row (written within ``every_s``)."""
        self.rows.append(row)
        if time.monotonic() - self._written_s >= self.every_s:
            self.flush()

    def flush(self) -> None:
        """Write every row so far (to a temporary file, then renamed over the target)."""
        target = Path(self.path)
        part = str(target.with_name(f".{target.stem}.part{target.suffix}"))  # same format
        write_results(self.rows, part)
        os.replace(part, self.path)
        self._written_s = time.monotonic()


def sweep_rows(
    scenarios: Sequence[Scenario], workers: int, backend: str = "local", address: str = ""
) -> Iterator[dict]:
    """Each scenario's result row, in order, as soon as it (and those before it) finished."""
    yield from iter_rows(scenarios, workers, backend=backend, address=address or None)


def collect(
    rows: Iterable[dict], total: int, out: ResultsFile | None, progress: bool = True
) -> tuple[list[dict], bool]:
    """The rows of a sweep, each handed to ``out`` as it comes.

    Returns:
        (rows, completed): completed is False when the sweep was interrupted (Ctrl-C);
        the rows finished until then are kept (and written).
    """
    done: list[dict] = []
    completed = False
    bar = SweepProgress(total, enabled=None if progress else False)
    try:
        with bar:
            for row in rows:
                done.append(row)
                if out is not None:
                    out.add(row)
                bar.advance(row)
        completed = True
    except KeyboardInterrupt:
        pass
    finally:
        if out is not None:
            out.flush()
    return done, completed


def _check_sweep_flags(
    episodes: int,
    noise: float,
    dropout: float,
    seed: int,
    n_speeds: int,
    gap: float,
    workers: int,
) -> None:
    """Raise ValueError for a sweep flag out of its range (the usage error's message)."""
    check_range("episodes", episodes, 1, 100000)
    if isinstance(episodes, bool) or int(episodes) != episodes:
        raise ValueError(f"episodes must be an integer, got {episodes!r}")
    check_range("noise", noise, 0.0, 0.2)
    check_range("dropout", dropout, 0.0, 0.9)
    check_seed(seed, episodes * max(1, n_speeds))
    if gap != 0.0:
        check_range("gap", gap, 0.5, 50.0)
    if isinstance(workers, bool) or not 0 <= workers <= MAX_WORKERS:
        raise ValueError(f"workers must be in [0, {MAX_WORKERS}] (0: one per core), got {workers}")


def evaluate(
    episodes: int = 100,
    height_min: float = 0.275,
    height_max: float = 0.40,
    distance_min: float = 3.0,
    distance_max: float = 7.0,
    speeds: tuple[float, ...] = (2.4,),
    noise: float = 0.01,
    dropout: float = 0.0,
    seed: int = 0,
    gap: float = 0.0,
    workers: int = 0,
    timing: Literal["modelled", "wall"] = "modelled",
    compute_scale: float = 1.0,
    out: str = "",
    backend: Literal["local", "ray"] = "local",
    address: str = "",
    report: str = "",
    boxes_min: int = 1,
    boxes_max: int = 1,
    gap_min: float = 3.0,
    gap_max: float = 8.0,
    depth_min: float = 0.05,
    depth_max: float = 0.05,
    speed_min: float = 0.0,
    speed_max: float = 0.0,
) -> None:
    """Monte Carlo sweep of episodes; prints success rates, clearance and solve times.

    Each episode is a course of boxes: one by default (its height and start distance
    uniform in their ranges); --boxes-min/--boxes-max draw courses of several boxes,
    each its own height (in the height range) and depth (in the depth range), a gap in
    the gap range from the previous box's far face. The table adds, for courses, the
    success per box reached and per box index (first box, second box, ...), and the
    courses cleared whole.

    Exit status: 0 the sweep completed (whatever its outcomes); 1 it was
    interrupted (the episodes finished are kept in --out); 2 usage error (a
    flag out of range, or an --out that cannot be written).

    Args:
        episodes: Episodes per speed of --speeds (with --speed-min/--speed-max: in all)
            [1, 100000].
        height_min: Lowest obstacle height, m (uniform sampling) [0.01, 1.5].
        height_max: Highest obstacle height, m [height_min, 1.5].
        distance_min: Nearest start distance, m [0.5, 50].
        distance_max: Farthest start distance, m [distance_min, 50].
        speeds: Running speeds, m/s, each [1, 4] (or a range: --speed-min/--speed-max).
        noise: Lidar range noise σ, m [0, 0.2].
        dropout: Lidar drop-out probability [0, 0.9].
        seed: Seed of the sweep (episode k gets seed + k) [0, 2³¹ − 1 − episodes].
        gap: Courses of two: a second obstacle of the same size this far beyond the
            first's far face, m (0: one obstacle; else [0.5, 50]); not with
            --boxes-min/--boxes-max (their gaps: --gap-min/--gap-max).
        workers: Parallel processes (0: one per core) [0, 256].
        timing: The compute clock of the loop's decisions: modelled (the same sweep on
            any machine) or wall (results may differ from run to run).
        compute_scale: Scale of the modelled clock's costs (3: a computer 3× slower),
            [0.01, 100].
        out: Write raw results to this .json or .csv file (checked before the sweep,
            rewritten as episodes finish).
        backend: Where the episodes run: local (processes on this machine) or ray (Ray
            actors; needs the [cluster] extra). Same seed, same episodes on both.
        address: With --backend ray, a running Ray cluster to connect to ("auto",
            "host:6379", "ray://host:10001"; there --workers 0 means one worker per CPU of
            the cluster); empty: Ray starts on this machine with --workers CPUs.
        report: Write a self-contained HTML report of the sweep to this file (plots,
            every failed episode with the command that replays it); checked before the
            sweep, written when it ends (also when interrupted).
        boxes_min: Fewest boxes per course [1, 10].
        boxes_max: Most boxes per course (uniform from boxes_min) [boxes_min, 10].
        gap_min: Courses of several boxes: shortest gap from a box's far face to the
            next one's near face, m [0.5, 50].
        gap_max: Longest gap, m [gap_min, 50].
        depth_min: Shallowest box (along the track), m [0.01, 2].
        depth_max: Deepest box, m [depth_min, 2] (each box uniform in between).
        speed_min: Slowest running speed, m/s [1, 4]: with speed_max, each episode's speed
            is uniform in [speed_min, speed_max] (--episodes in all) instead of the list
            --speeds (0 and 0: the list).
        speed_max: Fastest running speed, m/s [speed_min, 4].
    """
    try:
        _check_sweep_flags(episodes, noise, dropout, seed, len(speeds), gap, workers)
        course_options = sweep_course_options(
            boxes_min, boxes_max, gap_min, gap_max, depth_min, depth_max, speed_min,
            speed_max, speeds, gap,
        )  # fmt: skip
        _check_clock(timing, compute_scale)
        check_backend(backend, address or None)
        sweep = Sweep(
            episodes=episodes,
            height_range_m=(height_min, height_max),
            distance_range_m=(distance_min, distance_max),
            speeds_mps=tuple(speeds),
            lidar_noise_m=noise,
            lidar_dropout=dropout,
            seed=seed,
            second_gap_m=gap,
            **course_options,
        )
        scenarios = [_timing(s, timing, compute_scale) for s in sweep.scenarios()]
        results = ResultsFile(out) if out else None
        html_report = ReportFile(report) if report else None
    except ValueError as err:
        usage_error(str(err))
    if timing == "wall":
        print(WALL_NOTE, file=sys.stderr, flush=True)
    # The local backend's default is one worker per core here; Ray's (with an address)
    # one per CPU of the cluster, which only Ray knows.
    n = workers or (0 if backend == "ray" and address else os.cpu_count() or 1)
    cluster = {"backend": backend, "address": address} if backend != "local" else {}
    with stdout_to_stderr():
        rows, completed = collect(sweep_rows(scenarios, n, **cluster), len(scenarios), results)
    if rows:
        print(table(rows))
    if results is not None:
        print(f"raw results ({len(rows)} episodes) written to {out}")
    if html_report is not None:
        html_report.write(rows, total=len(scenarios), title=f"cheetah-jump evaluate (seed {seed})")
        print(f"report ({len(rows)} episodes) written to {report}")
    if not completed:
        print(f"interrupted after {len(rows)} of {len(scenarios)} episodes", file=sys.stderr)
        raise SystemExit(EXIT_NOT_CLEARED)
