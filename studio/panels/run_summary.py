"""What the Run tab shows of a run: the outcome banner, the stride timeline, the jump forces.

Pure functions of a :class:`~studio.runner.RunRecord` (and the runner's state for
the banner): the Run panel calls them from its refresh, the tests directly.
"""

from __future__ import annotations

import html
from typing import Any

import numpy as np

from planner.clock import clock_label
from studio.runner import Frame, LiveRunner, RunRecord, phase_label, stride_value


def _fmt(v: Any, scale: float = 1.0, digits: int = 2) -> str:
    return "–" if v is None else f"{float(v) * scale:.{digits}f}"


def banner_html(
    record: RunRecord | None,
    runner: LiveRunner,
    frame: Frame | None,
    planning: bool = False,
    stale: str | None = None,
) -> str:
    """The outcome banner: live status, then one line per obstacle and the summary.

    Args:
        record: The run shown (None: none yet).
        runner: The simulation runner.
        frame: The frame shown.
        planning: The workbench is still planning the course (never READY then).
        stale: The scene was edited after the shown run ended: what that run's outcome
            was (the banner then says it no longer applies, instead of showing it).
    """
    if record is None or stale is not None:
        return _waiting_banner(planning, stale)
    summary = record.summary
    if summary is not None:
        lines = _outcome_lines(record, summary)
    else:
        lines = [_status_line(record, runner, frame)]
    if record.changes:
        t_last = record.changes[-1][0]
        # Everything applied at the last change's touchdown (world and decisions).
        texts = [text for t, text in record.changes if t == t_last]
        lines.append(f"<small>t = {t_last:.2f} s: {html.escape('; '.join(texts))}</small>")
    if runner.message:
        lines.append(f"<small style='color:#9a6700'>{html.escape(runner.message)}</small>")
    return (
        "<div id='cheetah-run-banner' style='font-size:0.85em;line-height:1.4'>"
        + "<br>".join(lines)
        + "</div>"
    )


def _waiting_banner(planning: bool, stale: str | None) -> str:
    """The banner before a run, or after the scene was edited under the shown one."""
    if planning:
        body = (
            "<b style='color:#9a6700'>○ PLANNING</b> the course in the workbench… "
            "(<b>Run</b> can start meanwhile: the run plans for itself)"
        )
    else:
        body = "<b>● READY</b> — press <b>Run</b> to simulate the course in MuJoCo"
    if stale is not None:
        body += (
            "<br><small style='color:#777'>the scene was edited after the last run "
            f"({html.escape(stale)}): its outcome and layers are cleared (Replay "
            "shows it again)</small>"
        )
    return f"<div id='cheetah-run-banner' style='font-size:0.85em'>{body}</div>"


def _outcome_lines(record: RunRecord, summary: dict[str, Any]) -> list[str]:
    """A finished run: its outcome, one line per obstacle, and the run's figures."""
    lines = []
    start = record.settings.robot.start_x_m
    outcome = summary.get("outcome", "")
    color = {"cleared": "#1a7f37", "incomplete": "#9a6700"}.get(outcome, "#cf222e")
    lines.append(
        f"<b style='color:{color}'>● {html.escape(outcome.upper())}</b> — "
        f"{html.escape(summary.get('reason', ''))}"
    )
    for k, ob in enumerate(summary.get("obstacles", [])):
        o = ob["obstacle"]
        where = f"#{k + 1} ({100 * o['height_m']:.0f} cm at {o['distance_m'] + start:.2f} m)"
        margin = ob.get("min_clearance_m")
        if ob.get("collided"):
            parts = ", ".join(ob.get("contact_geoms", [])) or "contact"
            text = f"<span style='color:#cf222e'>✗ collided</span> {where}: {parts}"
        elif ob.get("cleared"):
            gap = f", margin {100 * margin:.1f} cm" if margin is not None else ""
            text = f"<span style='color:#1a7f37'>✓ cleared</span> {where}{gap}"
        elif summary.get("fell"):
            text = f"<span style='color:#cf222e'>✗ fell</span> before {where}"
        else:
            text = f"<span style='color:#9a6700'>– not passed</span> {where}"
        lines.append(text)
    if summary.get("fell") and "fell" not in lines[0]:
        lines.append("<span style='color:#cf222e'>✗ the robot fell</span>")
    solves = summary.get("jump_solve_times_s") or []
    compute = record.settings.compute
    sim_t, wall = summary.get("sim_time_s"), summary.get("wall_time_s")
    lines.append(
        f"<small>{len(record.strides)} strides · {_fmt(sim_t)} s simulated in {_fmt(wall)} s"
        f" · {len(solves)} jump solves"
        + (f", longest {1e3 * max(solves):.0f} ms" if solves else "")
        + f" on the {html.escape(clock_label(compute.timing, compute.scale))} clock"
        + "</small>"
    )
    return lines


def _status_line(record: RunRecord, runner: LiveRunner, frame: Frame | None) -> str:
    """A run without an outcome: crashed, stopped, or going (at ``frame``)."""
    if record.error:
        return f"<b style='color:#cf222e'>● ERROR</b> {html.escape(record.error)}"
    if record.stopped:
        return "<b style='color:#9a6700'>● STOPPED</b> by Reset"
    state = "PAUSED" if runner.paused else "RUNNING"
    if frame is None:
        return f"<b style='color:#0969da'>● {state}</b> — building the jump NLP…"
    phase = html.escape(phase_label(frame))
    return (
        f"<b style='color:#0969da'>● {state}</b> t = {frame.time_s:.2f} s · "
        f"x = {frame.com[0] + record.x_offset_m:.2f} m · {phase} · "
        f"stride {frame.stride}"
    )


def timeline(record: RunRecord) -> dict[str, np.ndarray]:
    """The Fig. 9 series of a run's stride log, gap-free (uPlot cannot scale NaN).

    Strides without a value read as: no detection → left out of the perception
    series (``t_det``); no new command → the previous command holds; no plan → N* = 0,
    Δv = 0 and a solve time of 0 ms.
    """

    def col(name: str, scale: float = 1.0) -> list[float | None]:
        vals = [stride_value(e, name) for e in record.strides]
        return [None if v is None else float(v) * scale for v in vals]

    t = col("time_s")
    cmd, last = [], float(record.settings.robot.speed_mps)
    for v in col("speed_command_mps"):
        last = last if v is None else v
        cmd.append(last)

    def zero(vals: list[float | None]) -> np.ndarray:
        return np.array([0.0 if v is None else v for v in vals])

    d, h = col("detected_distance_m"), col("detected_height_m")
    seen = [k for k, v in enumerate(d) if v is not None]
    return {
        "t": np.array(t),
        "t_det": np.array([t[k] for k in seen]),
        "d": np.array([d[k] for k in seen]),
        "h": np.array([h[k] for k in seen]),
        "v": zero(col("speed_mps")),
        "cmd": np.array(cmd),
        "dv": zero(col("speed_change_mps")),
        "n": zero(col("n_star")),
        "jump_ms": zero(col("jump_solve_s", 1e3)),
        "approach_ms": zero(col("approach_solve_s", 1e3)),
    }


def jump_start_time(record: RunRecord) -> float | None:
    """Run time at which the last executed jump stride began (None: no jump executed)."""
    jump = next(
        (f.jump for f in reversed(record.frames) if f.jump is not None and f.jump.executed), None
    )
    if jump is None:
        return None
    return next(
        (float(stride_value(e, "time_s")) for e in record.strides
         if stride_value(e, "index") == jump.stride_index),
        None,
    )  # fmt: skip


def jump_forces(record: RunRecord) -> tuple[np.ndarray, ...] | None:
    """Applied (measured in MuJoCo) and planned forces over the last executed jump stride.

    Returns:
        (t, applied Fx f, Fz f, Fx h, Fz h, planned Fx f, Fz f, Fx h, Fz h) or None.
    """
    frames = record.frames
    jump = next((f.jump for f in reversed(frames) if f.jump is not None and f.jump.executed), None)
    if jump is None:
        return None
    t0 = next(
        (float(stride_value(e, "time_s")) for e in record.strides
         if stride_value(e, "index") == jump.stride_index),
        None,
    )  # fmt: skip
    if t0 is None:
        return None
    traj = jump.solution.trajectory
    dur = float(traj.duration_s)
    sel = [f for f in frames if t0 <= f.time_s <= t0 + dur]
    if len(sel) < 2:
        return None
    t = np.array([f.time_s - t0 for f in sel])
    applied = np.array([f.force_applied.reshape(-1) for f in sel])  # fx_f, fz_f, fx_h, fz_h
    planned = np.asarray(traj.forces(t))
    return (t, *applied.T, *planned.T)
