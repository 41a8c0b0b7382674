"""A sweep's HTML report (``cheetah-jump evaluate --report FILE.html``), drawn with plotly.

One self-contained page (plotly.js is embedded, so it opens offline): the
summary table, success maps over obstacle height × start distance and over
height × speed, for courses the success per box index (first box, second box,
...), the clearance histogram, the solve-time distributions, the
outcomes by cause, and every failed episode with the ``cheetah-jump run``
command that replays it. The binning helpers (:func:`success_grid`,
:func:`edges`) are shared with the studio's Robustness tab. See
docs/design.md, "Sweeps".
"""

from __future__ import annotations

import html
import itertools
import os
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sim.courses import box_index_counts, chain, is_course_sweep, row_boxes
from sim.evaluate import table

SUFFIXES = (".html", ".htm")
MAX_SPEED_COLUMNS = 6  # more speeds than this (a range of them) are binned
OUTCOME_COLORS = {
    "cleared": "#1a7f37",
    "collided": "#cf222e",
    "fell": "#8250df",
    "infeasible": "#9a6700",
    "incomplete": "#6e7781",
    "error": "#000000",
}
# Red (none cleared) through yellow to green (all cleared); empty cells stay blank.
SUCCESS_SCALE = [[0.0, "#cf222e"], [0.5, "#e3b341"], [1.0, "#1a7f37"]]


def outcome(row: dict) -> str:
    """The row's one-word outcome ("error" for an episode that crashed)."""
    return str(row.get("outcome", "error"))


def edges(values: Sequence[float], bins: int) -> np.ndarray:
    """``bins`` equal bins spanning ``values`` (a 1 mm-wide one around a single value)."""
    lo, hi = float(min(values)), float(max(values))
    if hi - lo < 1e-3:
        lo, hi = lo - 5e-4, hi + 5e-4
    return np.linspace(lo, hi, bins + 1)


def bin_index(value: float, bin_edges: np.ndarray) -> int:
    """The bin of ``value`` (the last bin includes its upper edge; −1 when outside)."""
    if not bin_edges[0] <= value <= bin_edges[-1]:
        return -1
    return min(int(np.searchsorted(bin_edges, value, side="right")) - 1, len(bin_edges) - 2)


def success_grid(
    rows: Sequence[dict], x_key: str, x_edges: np.ndarray, y_key: str, y_edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Cleared and total episodes per cell of a (y, x) grid of scenario values.

    Args:
        rows: Sweep rows (``row["scenario"][key]``).
        x_key: Scenario field along x (columns).
        x_edges: Bin edges along x.
        y_key: Scenario field along y (rows).
        y_edges: Bin edges along y.

    Returns:
        (cleared, total), both of shape (len(y_edges) − 1, len(x_edges) − 1).
    """
    cleared = np.zeros((len(y_edges) - 1, len(x_edges) - 1), dtype=int)
    total = np.zeros_like(cleared)
    for r in rows:
        s = r["scenario"]
        i, j = bin_index(s[y_key], y_edges), bin_index(s[x_key], x_edges)
        if i >= 0 and j >= 0:
            total[i, j] += 1
            cleared[i, j] += bool(r.get("cleared"))
    return cleared, total


def heatmap(
    cleared: np.ndarray, total: np.ndarray, x: Sequence, y: Sequence, hover: str, **kw
) -> object:
    """A plotly heatmap of the success rate per cell, each cell labelled "cleared/total"."""
    import plotly.graph_objects as go

    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(total > 0, cleared / np.maximum(total, 1), np.nan)
    text = [[f"{c}/{n}" if n else "" for c, n in zip(rc, rn, strict=True)]
            for rc, rn in zip(cleared, total, strict=True)]  # fmt: skip
    return go.Heatmap(
        z=rate,
        x=list(x),
        y=list(y),
        text=text,
        texttemplate="%{text}",
        customdata=total,
        zmin=0.0,
        zmax=1.0,
        colorscale=SUCCESS_SCALE,
        colorbar={"title": "cleared", "tickformat": ".0%"},
        hovertemplate=hover + "<br>%{text} cleared<extra></extra>",
        **kw,
    )


def _centres(e: np.ndarray, scale: float) -> list[float]:
    return [round(scale * (a + b) / 2, 2) for a, b in itertools.pairwise(e)]


def map_height_distance(rows: Sequence[dict], bins: tuple[int, int] = (6, 8)) -> object:
    """The success map over obstacle height (rows) × start distance (columns)."""
    import plotly.graph_objects as go

    h_e = edges([r["scenario"]["height_m"] for r in rows], bins[0])
    d_e = edges([r["scenario"]["distance_m"] for r in rows], bins[1])
    cleared, total = success_grid(rows, "distance_m", d_e, "height_m", h_e)
    fig = go.Figure(
        heatmap(
            cleared,
            total,
            _centres(d_e, 1.0),
            _centres(h_e, 100.0),
            "height %{y} cm · start %{x} m",
        )
    )
    fig.update_layout(
        title="Success over obstacle height × start distance",
        xaxis_title="start distance to the near face [m] (bin centre)",
        yaxis_title="obstacle height [cm] (bin centre)",
    )
    return fig


def map_height_speed(rows: Sequence[dict], bins: int = 6) -> object:
    """The success map over obstacle height (rows) × running speed (columns)."""
    import plotly.graph_objects as go

    speeds = sorted({r["scenario"]["speed_mps"] for r in rows})
    h_e = edges([r["scenario"]["height_m"] for r in rows], bins)
    if len(speeds) <= MAX_SPEED_COLUMNS:
        # One column per speed of the sweep: edges halfway between them.
        mids = [(a + b) / 2 for a, b in itertools.pairwise(speeds)]
        v_e = np.array([speeds[0] - 0.5, *mids, speeds[-1] + 0.5])
        labels = [f"{v:g} m/s" for v in speeds]
    else:  # a range of speeds (--speed-min/--speed-max): bins
        v_e = edges(speeds, bins)
        labels = [f"{a:.2f}-{b:.2f} m/s" for a, b in itertools.pairwise(v_e)]
    cleared, total = success_grid(rows, "speed_mps", v_e, "height_m", h_e)
    fig = go.Figure(
        heatmap(
            cleared,
            total,
            labels,
            _centres(h_e, 100.0),
            "height %{y} cm · %{x}",
        )
    )
    fig.update_layout(
        title="Success over obstacle height × running speed",
        xaxis_title="running speed",
        yaxis_title="obstacle height [cm] (bin centre)",
        xaxis_type="category",
    )
    return fig


def clearance_histogram(rows: Sequence[dict]) -> object:
    """The closest robot–box distance of each episode, stacked by outcome."""
    import plotly.graph_objects as go

    fig = go.Figure()
    for name, color in OUTCOME_COLORS.items():
        cm = [100 * r["min_clearance_m"] for r in rows
              if outcome(r) == name and r.get("min_clearance_m") is not None]  # fmt: skip
        if cm:
            fig.add_trace(go.Histogram(x=cm, name=name, marker_color=color, nbinsx=30))
    fig.update_layout(
        barmode="stack",
        title="Clearance margin (smallest robot–box distance in MuJoCo; < 0: contact)",
        xaxis_title="clearance [cm]",
        yaxis_title="episodes",
    )
    return fig


def solve_times(rows: Sequence[dict]) -> object:
    """The planners' solve times on the compute clock, with the measured wall times beside."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    kinds = (
        ("jump NLP [ms]", "jump_solve_times_s", "jump_wall_times_s", 1e3),
        ("in-flight re-plan [ms]", "solve_s", "wall_s", 1e3),
        ("approach MPC [µs]", "approach_solve_times_s", "approach_wall_times_s", 1e6),
    )
    fig = make_subplots(rows=1, cols=3, subplot_titles=[k[0] for k in kinds])
    for col, (_label, clock_key, wall_key, scale) in enumerate(kinds, 1):
        if clock_key == "solve_s":  # the re-plans live in the rows' "refines" records
            clock = [f[clock_key] for r in rows for f in r.get("refines", [])]
            wall = [f.get(wall_key) for r in rows for f in r.get("refines", [])]
        else:
            clock = [t for r in rows for t in r.get(clock_key, [])]
            wall = [t for r in rows for t in r.get(wall_key, [])]
        if not clock:
            axis = "" if col == 1 else str(col)
            fig.add_annotation(
                text="none in this sweep", showarrow=False, x=0.5, y=0.5,
                xref=f"x{axis} domain", yref=f"y{axis} domain",
            )  # fmt: skip
        for name, values, color in (
            ("compute clock", clock, "#0969da"),
            ("measured wall", wall, "#bf8700"),
        ):
            vals = [scale * v for v in values if v is not None]
            fig.add_trace(
                go.Box(
                    y=vals,
                    name=name,
                    marker_color=color,
                    boxpoints="outliers",
                    legendgroup=name,
                    showlegend=col == 1,
                ),
                row=1,
                col=col,
            )
    fig.update_layout(title="Solve-time distributions (compute clock: what the loop decided on)")
    return fig


def per_box_index(rows: Sequence[dict]) -> object:
    """Per box index of the courses: the share reached, cleared, and cleared of those reached."""
    import plotly.graph_objects as go

    counts = box_index_counts(rows)
    boxes = [f"box {k}" for k in range(1, len(counts) + 1)]
    fig = go.Figure()
    for name, part, whole, color in (
        ("reached", 1, 0, "#6e7781"),
        ("cleared", 2, 0, "#1a7f37"),
        ("cleared | reached", 2, 1, "#0969da"),
    ):
        k = [c[part] for c in counts]
        n = [c[whole] for c in counts]
        fig.add_trace(
            go.Bar(
                x=boxes,
                y=[a / b if b else None for a, b in zip(k, n, strict=True)],
                name=name,
                marker_color=color,
                text=[f"{a}/{b}" for a, b in zip(k, n, strict=True)],
                textposition="auto",
                hovertemplate="%{x}: %{text} " + name + "<extra></extra>",
            )
        )
    fig.update_layout(
        barmode="group",
        title="Success per box of the course (courses with that many boxes)",
        yaxis={"title": "share", "tickformat": ".0%", "range": [0, 1.05]},
    )
    return fig


def cause(row: dict) -> str:
    """The row's outcome with its reason stripped of numbers (one bar per kind of failure)."""
    name = outcome(row)
    if name == "cleared":
        return "cleared"
    text = str(row.get("reason") or row.get("error") or "")
    text = re.sub(r"\(.*?\)", "", text)  # contact geoms, solver details
    text = re.sub(r"[-+]?\d+(\.\d+)?", "#", text).strip(" :;,")
    text = text if len(text) <= 70 else text[:67] + "…"
    return f"{name}: {text}" if text and not text.startswith(name) else text or name


def outcomes_by_cause(rows: Sequence[dict]) -> object:
    """A bar per cause of failure (and one for the cleared), coloured by outcome."""
    import plotly.graph_objects as go

    counts = Counter(cause(r) for r in rows)
    colour = {cause(r): OUTCOME_COLORS.get(outcome(r), "#000") for r in rows}
    names = sorted(counts, key=lambda k: (k != "cleared", -counts[k], k))
    fig = go.Figure(
        go.Bar(
            y=names,
            x=[counts[n] for n in names],
            orientation="h",
            marker_color=[colour[n] for n in names],
            text=[counts[n] for n in names],
            textposition="auto",
        )
    )
    fig.update_layout(
        title="Outcomes by cause",
        xaxis_title="episodes",
        yaxis={"autorange": "reversed"},
        height=max(300, 60 + 40 * len(names)),
        margin={"l": 20},
    )
    return fig


def replay_command(row: dict) -> str:
    """The ``cheetah-jump run`` command that runs the row's episode again, bit for bit.

    Floats are written in their shortest exact form (``repr``), so the command
    builds the very same scenario (docs/design.md, "Reproducibility rules"). A
    course of several boxes is written as its heights and depths (one value when
    they are all the same) and its gaps, or as every box's distance when the
    rounded gaps would not put the boxes back to the last bit.
    """
    s = row["scenario"]
    parts = ["cheetah-jump run", *_course_flags(s), f"--speed {s['speed_mps']!r}"]
    parts.append(f"--noise {s['lidar_noise_m']!r}")
    if s.get("lidar_dropout"):
        parts.append(f"--dropout {s['lidar_dropout']!r}")
    parts.append(f"--seed {s['seed']}")
    if s.get("gap_m") and not s.get("boxes"):
        parts.append(f"--gap {s['gap_m']!r}")  # a row written before courses
    if s.get("timing", "modelled") != "modelled":
        parts.append(f"--timing {s['timing']}")
    if s.get("compute_scale", 1.0) != 1.0:
        parts.append(f"--compute-scale {s['compute_scale']!r}")
    return " ".join(parts)


def _values(flag: str, values: Sequence[float], one: bool = True) -> str:
    """``--flag v1 v2 ...``, or ``--flag v`` when ``one`` and every value is the same."""
    if one and len(set(values)) == 1:
        values = values[:1]
    return f"{flag} " + " ".join(repr(v) for v in values)


def _course_flags(s: dict) -> list[str]:
    """``run``'s flags for the row's boxes (height, distance, depth, gap)."""
    boxes = s.get("boxes")
    if not boxes:  # a row written before courses: its first box (and gap_m)
        out = [f"--height {s['height_m']!r}", f"--distance {s['distance_m']!r}"]
        return out + ([f"--depth {s['depth_m']!r}"] if s.get("depth_m") is not None else [])
    hs, ws = [b["height_m"] for b in boxes], [b["depth_m"] for b in boxes]
    ds, gaps = [b["distance_m"] for b in boxes], [b["gap_m"] for b in boxes[1:]]
    out = [_values("--height", hs)]
    placed = [o.distance_m for o in chain(ds[0], hs, ws, gaps)] if gaps else ds
    if placed == ds:
        out.append(f"--distance {ds[0]!r}")
    else:  # the gaps were rounded: every box's own distance
        out.append(_values("--distance", ds, one=False))
        gaps = []
    out.append(_values("--depth", ws))
    if gaps:
        # One gap stands for all only in a course of two (else it would say how many).
        out.append(_values("--gap", gaps, one=len(boxes) == 2))
    return out


def _course_cell(row: dict) -> str:
    """Each box of the row's course: its height and what happened there."""
    return "; ".join(
        f"{100 * b['height_m']:.1f} cm {b['outcome']}" if b["height_m"] is not None
        else b["outcome"]
        for b in row_boxes(row)
    )  # fmt: skip


def _failures_table(rows: Sequence[dict]) -> str:
    failed = [r for r in rows if not r.get("cleared")]
    if not failed:
        return "<p id='failures'>No failed episode.</p>"
    courses = is_course_sweep(rows)
    head = (
        "<tr><th>seed</th><th>height [cm]</th><th>start [m]</th><th>speed [m/s]</th>"
        + ("<th>boxes</th>" if courses else "")
        + "<th>outcome</th><th>clearance [cm]</th><th>reason</th><th>replay it</th></tr>"
    )
    body = []
    for r in failed:
        s = r["scenario"]
        c = r.get("min_clearance_m")
        boxes = f"<td>{html.escape(_course_cell(r))}</td>" if courses else ""
        body.append(
            "<tr class='failure'>"
            f"<td>{s['seed']}</td><td>{100 * s['height_m']:.1f}</td>"
            f"<td>{s['distance_m']:.2f}</td><td>{s['speed_mps']:g}</td>{boxes}"
            f"<td style='color:{OUTCOME_COLORS.get(outcome(r), '#000')}'>"
            f"{html.escape(outcome(r))}</td>"
            f"<td>{'–' if c is None else f'{100 * c:.1f}'}</td>"
            f"<td>{html.escape(str(r.get('reason') or r.get('error') or ''))}</td>"
            f"<td><code>{html.escape(replay_command(r))}</code></td></tr>"
        )
    return f"<table id='failures'>{head}{''.join(body)}</table>"


PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1200px; color: #1f2328 }}
pre {{ background: #f6f8fa; padding: 0.8em; overflow-x: auto; font-size: 0.85em }}
table {{ border-collapse: collapse; font-size: 0.85em }}
td, th {{ border-bottom: 1px solid #d0d7de; padding: 0.25em 0.6em; text-align: left }}
code {{ font-size: 0.95em; white-space: nowrap }}
.grid {{ display: grid; grid-template-columns: 1fr 1fr; gap: 1em }}
</style>
<script type="text/javascript">{plotly_js}</script>
</head><body>
<h1>{title}</h1>
<p id="summary">{summary}</p>
<div class="grid">{maps}</div>
{plots}
<h2>Failed episodes ({n_failed})</h2>
<p>Each command runs the episode again in MuJoCo and prints its stride log
(<code>--json</code> for everything; the studio's Run tab shows it).</p>
{failures}
<h2>Summary table</h2>
<pre>{table}</pre>
</body></html>
"""


def report_html(rows: Sequence[dict], title: str = "Sweep report", total: int | None = None) -> str:
    """The whole report as one HTML page with plotly.js embedded.

    Args:
        rows: The sweep's rows (:func:`sim.evaluate.summarise`, or error rows).
        title: The page's title.
        total: Episodes the sweep was to run (says "interrupted" when more than the rows).

    Raises:
        ValueError: If there are no rows.
    """
    from plotly.offline import get_plotlyjs

    if not rows:
        raise ValueError("a report needs at least one episode, got 0 rows")
    rows = list(rows)
    n_ok = sum(bool(r.get("cleared")) for r in rows)
    summary = f"{n_ok} of {len(rows)} episodes cleared ({100 * n_ok / len(rows):.1f} %)"
    if total is not None and total > len(rows):
        summary += f"; interrupted after {len(rows)} of {total} episodes"

    def div(fig: object) -> str:
        return fig.to_html(full_html=False, include_plotlyjs=False)  # type: ignore[attr-defined]

    maps = div(map_height_distance(rows)) + div(map_height_speed(rows))
    figures = [clearance_histogram(rows), solve_times(rows), outcomes_by_cause(rows)]
    if is_course_sweep(rows):
        figures.insert(0, per_box_index(rows))
    plots = "".join(div(f) for f in figures)
    return PAGE.format(
        title=html.escape(title),
        plotly_js=get_plotlyjs(),
        summary=html.escape(summary),
        maps=maps,
        plots=plots,
        n_failed=len(rows) - n_ok,
        failures=_failures_table(rows),
        table=html.escape(table(rows)),
    )


class ReportFile:
    """Where a sweep's report goes: checked before the sweep, written at its end.

    Args:
        path: An ``.html`` (or ``.htm``) file in an existing, writable folder.

    Raises:
        ValueError: If the suffix is not .html/.htm, the folder is missing or not
            writable, or the path is a folder or a special file.
    """

    def __init__(self, path: str):
        target = Path(path)
        if target.suffix.lower() not in SUFFIXES:
            raise ValueError(f"--report must name an .html file, got {path!r}")
        if not target.parent.is_dir():
            raise ValueError(f"--report: the folder {str(target.parent)!r} does not exist")
        if target.is_dir() or (target.exists() and not target.is_file()):
            raise ValueError(f"--report: {path!r} is not a regular file")
        if not os.access(target.parent, os.W_OK) or (
            target.exists() and not os.access(target, os.W_OK)
        ):
            raise ValueError(f"--report: {path!r} is not writable")
        self.path = str(target)

    def write(self, rows: Sequence[dict], title: str = "Sweep report", total: int | None = None):
        """Write the report of ``rows`` (atomically: a temporary file renamed over it)."""
        if not rows:
            return
        target = Path(self.path)
        part = target.with_name(f".{target.stem}.part{target.suffix}")
        part.write_text(report_html(rows, title, total), encoding="utf-8")
        os.replace(part, target)
