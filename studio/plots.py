"""Charts: force profiles (Fig. 7), the approach plan, and the N* map over (d0, v0) (Fig. 4).

:class:`Chart` is every uPlot chart of the studio: labelled axes with units on
both sides, ranges with a minimum span (2 mm of noise is not drawn as a
zig-zag), a legend without hover placeholders, a vertical marker at the shared
time cursor, an enlarged copy in a floating window and a CSV download
(docs/design.md, "Studio view").
"""

from __future__ import annotations

import io
import re
import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import viser

from studio.planning import StudioPlan
from studio.scene import display_trajectory
from studio.view import on_group_click

FORCE_SERIES = (
    ("F_x front", "#1f77b4"),
    ("F_z front", "#d62728"),
    ("F_x hind", "#2ca02c"),
    ("F_z hind", "#ff7f0e"),
)
# One colour per horizon N = 1 … 12 (Fig. 4 style), black for infeasible.
N_COLORS = np.array(
    [
        [255, 255, 255],
        [230, 85, 13],
        [253, 141, 60],
        [253, 190, 133],
        [199, 233, 192],
        [116, 196, 118],
        [49, 163, 84],
        [158, 202, 225],
        [107, 174, 214],
        [49, 130, 189],
        [8, 81, 156],
        [117, 107, 177],
        [84, 39, 143],
    ],
    dtype=np.uint8,
)
MAP_D0_M = (1.0, 8.0)
MAP_V0_MPS = (1.0, 4.0)
MAP_SHAPE = (25, 36)  # (v0 rows, d0 columns): 0.125 m/s × 0.2 m cells, ~2 s to compute
MAP_SCALE = 8  # pixels per cell


CURSOR_SCALE = "cursor"
CURSOR_SERIES = {"label": "time cursor", "scale": CURSOR_SCALE, "stroke": "#444444", "width": 1.5}
LEGEND = {"live": False}  # labels only: the hover values read "--" until the mouse is over it
ENLARGED_SIZE = (1040, 470)  # the floating window of an enlarged chart [px]


def with_cursor(data: Sequence[np.ndarray], t: float | None) -> tuple[np.ndarray, ...]:
    """The chart data with a vertical marker at ``t`` as one more series.

    uPlot draws series over one shared x; the marker is three extra samples at
    x = t (below, above and below its fixed [0, 1] scale, so only the vertical
    stroke shows), and the other series take their interpolated value there, so
    their lines are unchanged. NaN is never used (uPlot cannot scale it).

    Args:
        data: (x, y1, …), x ascending.
        t: Cursor position in x units (None: no marker; clipped to the data's x range).
    """
    x = np.asarray(data[0], dtype=float)
    ys = [np.asarray(y, dtype=float) for y in data[1:]]
    if t is None or len(x) < 2:
        return (x, *ys, np.full(len(x), -1.0))
    tc = float(np.clip(t, x[0], x[-1]))
    k = int(np.searchsorted(x, tc, side="right"))
    xs = np.insert(x, k, [tc, tc, tc])
    out = [np.insert(y, k, [float(np.interp(tc, x, y))] * 3) for y in ys]
    cursor = np.full(len(xs), -1.0)
    cursor[k : k + 3] = (-1.0, 2.0, -1.0)
    return (xs, *out, cursor)


def span_range(values: Sequence[np.ndarray], min_span: float, floor: float | None = None):
    """A [lo, hi] axis range of the values, at least ``min_span`` wide, padded by 8 %."""
    vals = np.concatenate([np.asarray(v, dtype=float).ravel() for v in values] or [np.zeros(1)])
    vals = vals[np.isfinite(vals)]
    if len(vals) == 0:
        return [0.0, min_span]
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.08 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    if hi - lo < min_span:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - min_span / 2, mid + min_span / 2
    if floor is not None and lo < floor <= float(vals.min()):
        lo, hi = floor, max(hi, floor + min_span)
    return [lo, hi]


def csv_text(labels: Sequence[str], data: Sequence[np.ndarray]) -> str:
    """CSV of a chart's data: a header of the series labels, one row per x."""
    buf = io.StringIO()
    buf.write(",".join('"' + label.replace('"', "'") + '"' for label in labels) + "\n")
    for row in np.column_stack([np.asarray(c, dtype=float) for c in data]):
        buf.write(",".join(f"{v:.6g}" for v in row) + "\n")
    return buf.getvalue()


class Chart:
    """One uPlot chart: its data, the time cursor's marker, enlarge and CSV export.

    Args:
        gui: Where to add it (inside the folder or tab that should hold it).
        name: File-safe name (the CSV's file name).
        title: What the chart shows (the row of its Enlarge and CSV buttons).
        series: uPlot series, the x series first, each label with its unit.
        axes: uPlot axes, each labelled with its unit (a right-hand one for a 2nd scale).
        spans: Minimum span of each y scale ({"y": 0.1}: no axis narrower than 0.1).
        floors: Lowest axis value of a scale whose data never go below it (0 for speeds).
        aspect: Width/height in the panel.
        cursor: Draw the time cursor's marker (the x axis is a time).
        on_scrub: Called with a time when the enlarged copy's cursor slider moves.
        empty: The note shown until the first data arrive.
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        name: str,
        title: str,
        series: Sequence[dict[str, Any]],
        axes: Sequence[dict[str, Any]],
        spans: dict[str, float] | None = None,
        floors: dict[str, float] | None = None,
        aspect: float = 1.8,
        cursor: bool = True,
        on_scrub: Callable[[float], None] | None = None,
        empty: str = "No data yet.",
    ):
        if not re.fullmatch(r"[a-z0-9-]+", name):
            raise ValueError(f"chart name must be lower-case letters, digits and '-', got {name!r}")
        self.name, self.title = name, title
        self.series = tuple(series)
        self.axes = tuple(axes)
        self.spans = dict(spans or {})
        self.floors = dict(floors or {})
        self.aspect = aspect
        self.cursor_on = cursor
        self.on_scrub = on_scrub
        self.data: tuple[np.ndarray, ...] | None = None
        self.cursor_t: float | None = None
        self._lock = threading.RLock()
        self._mirrors: dict[int, tuple[Any, Any, Any]] = {}  # client → (panel, plot, slider)
        self._buttons = gui.add_button_group(
            title, ("⤢ Enlarge", "⇩ CSV"),
            hint="Enlarge: a wide copy in a window you can move; CSV: download its data.",
        )  # fmt: skip
        on_group_click(self._buttons, self._on_button)
        self._empty = gui.add_markdown(f"<small>{empty}</small>")
        n = len(self.series) + (1 if cursor else 0)
        self.handle = gui.add_uplot(
            data=(np.zeros(2),) * n,
            **self._config(),
            aspect=aspect,
            visible=False,
        )

    # ------------------------------------------------------------------ config
    def _series(self) -> tuple[dict[str, Any], ...]:
        return (*self.series, CURSOR_SERIES) if self.cursor_on else self.series

    def _scales(self) -> dict[str, Any]:
        scales: dict[str, Any] = {"x": {"time": False}}
        if self.cursor_on:
            scales[CURSOR_SCALE] = {"auto": False, "range": [0.0, 1.0]}
        if self.data is None:
            return scales
        for scale, span in self.spans.items():
            cols = [
                self.data[k]
                for k, ser in enumerate(self.series)
                if k > 0 and ser.get("scale", "y") == scale
            ]
            scales[scale] = {
                "auto": False,
                "range": span_range(cols, span, self.floors.get(scale)),
            }
        return scales

    def _config(self) -> dict[str, Any]:
        return {
            "series": self._series(),
            "axes": self.axes,
            "scales": self._scales(),
            "legend": LEGEND,
        }

    def _plot_data(self) -> tuple[np.ndarray, ...]:
        assert self.data is not None
        if not self.cursor_on:
            return self.data
        return with_cursor(self.data, self.cursor_t)

    # ------------------------------------------------------------------ updates
    def set_data(self, data: Sequence[np.ndarray]) -> None:
        """Show new data (x first), with the cursor's marker where it is."""
        cols = tuple(np.asarray(c, dtype=float) for c in data)
        if len(cols) != len(self.series) or len({len(c) for c in cols}) != 1:
            raise ValueError(
                f"{self.name}: need {len(self.series)} columns of one length, got "
                f"{[len(c) for c in cols]}"
            )
        with self._lock:
            self.data = cols
            scales = self._scales()
            plot = self._plot_data()
            for handle in self._plots():
                handle.scales = scales
                handle.data = plot
            self.handle.visible = True
            self._empty.visible = False
            for _panel, _plot, slider in self._mirrors.values():
                if slider is not None and len(cols[0]):
                    slider.max = max(float(cols[0][-1]), float(slider.min) + 0.01)

    def clear(self, note: str | None = None) -> None:
        """Hide the chart (no data), with a note in its place."""
        with self._lock:
            self.data = None
            self.handle.visible = False
            if note is not None:
                self._empty.content = f"<small>{note}</small>"
            self._empty.visible = True

    def set_cursor(self, t: float | None) -> None:
        """Move the vertical marker (every copy of the chart, and their sliders)."""
        if not self.cursor_on:
            return
        with self._lock:
            if t == self.cursor_t:
                return
            self.cursor_t = t
            if self.data is None:
                return
            plot = self._plot_data()
            for handle in self._plots():
                handle.data = plot
            for _panel, _plot, slider in self._mirrors.values():
                if slider is not None and t is not None and abs(slider.value - t) > 1e-9:
                    slider.value = float(np.clip(t, slider.min, slider.max))

    def _plots(self) -> list[Any]:
        return [self.handle, *(plot for _p, plot, _s in self._mirrors.values())]

    @property
    def labels(self) -> tuple[str, ...]:
        """The series' labels (the CSV header)."""
        return tuple(str(s.get("label", "")) for s in self.series)

    def csv(self) -> str:
        """The chart's data as CSV (without the cursor's samples)."""
        if self.data is None:
            raise ValueError(f"{self.name}: no data to export yet")
        return csv_text(self.labels, self.data)

    # ------------------------------------------------------------------ buttons
    def _on_button(self, event: Any, option: str) -> None:
        client = event.client
        if client is None:
            return
        if option.endswith("CSV"):
            self.download(client)
        else:
            self.enlarge(client)

    def download(self, client: viser.ClientHandle) -> bool:
        """Send the chart's CSV to one tab (False, with a notice, when there is no data)."""
        try:
            text = self.csv()
        except ValueError as err:
            client.add_notification("Nothing to export", str(err), auto_close_seconds=4.0)
            return False
        client.send_file_download(f"{self.name}.csv", text.encode(), save_immediately=True)
        return True

    @property
    def enlarged(self) -> tuple[int, ...]:
        """The tabs (client ids) that show an enlarged copy."""
        return tuple(self._mirrors)

    def enlarge(self, client: viser.ClientHandle) -> None:
        """Open a wide copy in a floating window of that tab (one per tab)."""
        with self._lock:
            if client.client_id in self._mirrors:
                return
            panel = client.gui.add_panel()
            width = max(600, min(ENLARGED_SIZE[0], int(client.camera.image_width or 1100) - 40))
            panel.float(x=15, y=-15, width=width, height=ENLARGED_SIZE[1])
            slider = None
            with panel.add_tab(self.title):
                plot = client.gui.add_uplot(
                    data=self._plot_data()
                    if self.data is not None
                    else (np.zeros(2),) * (len(self.series) + int(self.cursor_on)),
                    **self._config(),
                    aspect=width / (ENLARGED_SIZE[1] - 130),
                )
                if self.cursor_on and self.on_scrub is not None:
                    hi = float(self.data[0][-1]) if self.data is not None else 1.0
                    slider = client.gui.add_slider(
                        "time cursor [s]", min=0.0, max=max(hi, 0.01), step=0.01,
                        initial_value=float(np.clip(self.cursor_t or 0.0, 0.0, max(hi, 0.01))),
                        hint="The studio's one time cursor: moves the 3-D view and every plot.",
                    )  # fmt: skip
                    slider.on_update(lambda _e, s=slider: self._scrubbed(float(s.value)))
                close = client.gui.add_button_group("", ("⇩ CSV", "✕ Close"))
                on_group_click(close, lambda _e, option, c=client: self._mirror_button(c, option))
            self._mirrors[client.client_id] = (panel, plot, slider)

    def _scrubbed(self, t: float) -> None:
        if self.on_scrub is not None and t != self.cursor_t:
            self.on_scrub(t)

    def _mirror_button(self, client: viser.ClientHandle, value: str) -> None:
        if value.endswith("CSV"):
            self.download(client)
        else:
            self.close(client.client_id)

    def close(self, client_id: int) -> None:
        """Close a tab's enlarged copy."""
        with self._lock:
            mirror = self._mirrors.pop(client_id, None)
        if mirror is not None:
            try:
                mirror[0].remove()
            except Exception:  # the tab has gone: nothing to remove
                pass


def map_grids() -> tuple[np.ndarray, np.ndarray]:
    """The (d0, v0) grids of the N* map."""
    return (
        np.linspace(*MAP_D0_M, MAP_SHAPE[1]),
        np.linspace(*MAP_V0_MPS, MAP_SHAPE[0]),
    )


MAP_MARGIN = (46, 10, 18, 40)  # left, right, top, bottom pixels around the grid: the axes


def render_n_star(n_star: np.ndarray, d0: float | None, v0: float | None) -> np.ndarray:
    """An RGB image of an N* grid with its axes (d0 along, v0 up) and the start marked.

    Args:
        n_star: Grid of horizons, shape (len(v0 grid), len(d0 grid)) or its transpose;
            non-finite or non-positive entries are infeasible.
        d0: Current start distance to mark (None: no mark).
        v0: Current start speed to mark.

    Returns:
        uint8 image: the grid (rows · MAP_SCALE by cols · MAP_SCALE pixels) inside
        margins of :data:`MAP_MARGIN` with the tick labels and axis titles.
    """
    grid = np.asarray(n_star, dtype=float)
    if grid.shape != MAP_SHAPE and grid.T.shape == MAP_SHAPE:
        grid = grid.T
    feasible = np.isfinite(grid) & (grid > 0)
    idx = np.where(feasible, np.clip(np.nan_to_num(grid), 0, len(N_COLORS) - 1), 0).astype(int)
    img = N_COLORS[idx]
    img[~feasible] = (25, 25, 25)
    img = img[::-1]  # v0 increases upwards
    img = np.repeat(np.repeat(img, MAP_SCALE, axis=0), MAP_SCALE, axis=1)
    h, w = img.shape[:2]
    if d0 is not None and v0 is not None:
        cx = round((d0 - MAP_D0_M[0]) / (MAP_D0_M[1] - MAP_D0_M[0]) * (w - 1))
        cy = round((1.0 - (v0 - MAP_V0_MPS[0]) / (MAP_V0_MPS[1] - MAP_V0_MPS[0])) * (h - 1))
        if 0 <= cx < w and 0 <= cy < h:
            r = 7
            for dx in range(-r, r + 1):
                for x, y in ((cx + dx, cy + dx), (cx + dx, cy - dx)):
                    for k in (-1, 0, 1):
                        if 0 <= x + k < w and 0 <= y < h:
                            img[y, x + k] = (255, 0, 255)
    return _with_axes(img)


def _with_axes(img: np.ndarray) -> np.ndarray:
    """The grid image inside white margins with d0 and v0 ticks and titles."""
    from PIL import Image, ImageDraw  # a dependency of viser's imageio

    left, right, top, bottom = MAP_MARGIN
    h, w = img.shape[:2]
    canvas = Image.new("RGB", (w + left + right, h + top + bottom), (255, 255, 255))
    canvas.paste(Image.fromarray(img), (left, top))
    draw = ImageDraw.Draw(canvas)
    ink = (60, 60, 60)
    for d in range(int(MAP_D0_M[0]), int(MAP_D0_M[1]) + 1):
        x = left + (d - MAP_D0_M[0]) / (MAP_D0_M[1] - MAP_D0_M[0]) * (w - 1)
        draw.line([(x, top + h), (x, top + h + 4)], fill=ink)
        draw.text((x - 3, top + h + 6), f"{d}", fill=ink)
    draw.text((left + w / 2 - 40, top + h + 22), "d0: distance [m]", fill=ink)
    for v in np.arange(MAP_V0_MPS[0], MAP_V0_MPS[1] + 1e-9, 0.5):
        y = top + (1.0 - (v - MAP_V0_MPS[0]) / (MAP_V0_MPS[1] - MAP_V0_MPS[0])) * (h - 1)
        draw.line([(left - 4, y), (left, y)], fill=ink)
        draw.text((left - 26, y - 5), f"{v:.1f}", fill=ink)
    draw.text((2, 2), "v0: speed [m/s]", fill=ink)
    return np.asarray(canvas, dtype=np.uint8)


class PlotsPanel:
    """The charts of the current plan (they never plan themselves)."""

    def __init__(self) -> None:
        self._n_star: np.ndarray | None = None
        self._map_version = 0  # counts the grids shown (an id() could be reused)
        self._map_shown: tuple = ()  # (grid version, start mark) of the image in the browser
        self._approach_shown: object = None  # the approach plan the chart shows

    def build_forces(self, force_gui: viser.GuiApi, on_scrub=None) -> None:
        """Add the force-profile chart (call inside the tab that should hold it).

        Args:
            force_gui: The GUI (inside the Jump tab).
            on_scrub: Called with a plan time when the enlarged chart's cursor moves.
        """
        with force_gui.add_folder("Force profiles (Fig. 7)"):
            self._force_title = force_gui.add_markdown("")
            self.forces = Chart(
                force_gui,
                "plan-forces",
                "ground forces",
                series=(
                    {"label": "t [s]"},
                    *(
                        {"label": f"{name} [N]", "stroke": color, "width": 2}
                        for name, color in FORCE_SERIES
                    ),
                    {"label": "F_max [N]", "stroke": "#888888", "width": 1, "dash": [6, 4]},
                ),
                axes=({"label": "time in the stride [s]"}, {"label": "force [N]"}),
                spans={"y": 100.0},
                aspect=1.5,
                on_scrub=on_scrub,
                empty="No plan yet.",
            )

    def set_plan_time(self, t_s: float) -> None:
        """Move the force chart's time cursor (the plan-time slider's value)."""
        self.forces.set_cursor(t_s)

    def build_approach(self, approach_gui: viser.GuiApi) -> None:
        """Add the approach chart and the N* map (call inside the tab that should hold them)."""
        with approach_gui.add_folder("Approach plan"):
            self._approach_note = approach_gui.add_markdown("")
            self.approach = Chart(
                approach_gui,
                "approach-plan",
                "approach plan",
                series=(
                    {"label": "stride i"},
                    {"label": "d_i [m]", "stroke": "#1f77b4", "width": 2},
                    {"label": "v_i [m/s]", "stroke": "#d62728", "width": 2, "scale": "v"},
                    {"label": "Δv_i [m/s]", "stroke": "#2ca02c", "width": 2, "scale": "v"},
                ),
                axes=(
                    {"label": "stride i"},
                    {"label": "distance d_i [m]"},
                    {
                        "label": "v_i, Δv_i [m/s]",
                        "scale": "v",
                        "side": 1,
                        "grid": {"show": False},
                    },
                ),
                spans={"y": 1.0, "v": 0.5},
                floors={"y": 0.0},
                aspect=1.5,
                cursor=False,
                empty="No approach planned yet.",
            )
        with approach_gui.add_folder("N* map (Fig. 4)"):
            self._map_note = approach_gui.add_markdown("N* map: computing…")
            self._map = approach_gui.add_image(
                render_n_star(np.zeros(MAP_SHAPE), None, None),
                label="N* over (d0, v0)",
                format="png",
            )
            legend = " ".join(
                f"<span style='background:rgb{tuple(int(v) for v in N_COLORS[n])};"
                f"padding:0 4px'>{n}</span>"
                for n in range(1, 10)
            )
            approach_gui.add_html(
                "<small>N*: strides until the jump; black: infeasible; magenta ×: the "
                f"current start.<br>N*: {legend}</small>"
            )

    def show_plan(self, plan: StudioPlan, forces: bool = True) -> None:
        """Update the force and approach charts and the start mark of the map."""
        traj, _ = display_trajectory(plan)
        if traj is not None and forces:
            t = np.linspace(0.0, float(traj.duration_s), 120)
            f = traj.forces(t)
            f_max = np.full_like(t, traj.robot.max_leg_force_n)
            self.forces.set_data((t, f[:, 0], f[:, 1], f[:, 2], f[:, 3], f_max))
            if plan.jump_trajectory is not None:
                what = "planned jump"
            else:
                what = "nominal stride at v0 (no jump planned)"
            flag = "" if plan.feasible else " — **INFEASIBLE**, shown for diagnosis"
            self._force_title.content = f"Ground forces per leg pair of the **{what}**{flag}."
        ap = plan.approach
        if ap is not None and ap is self._approach_shown:
            pass  # shown already (the stage before the jump solve drew it)
        elif ap is not None and getattr(ap, "feasible", False):
            d = np.asarray(ap.distances_m, dtype=float)
            v = np.asarray(ap.speeds_mps, dtype=float)
            dv = np.append(np.asarray(ap.speed_changes_mps, dtype=float), 0.0)[: len(d)]
            self.approach.set_data((np.arange(len(d), dtype=float), d, v, dv))
            self._approach_note.content = (
                f"N* = {ap.n_steps} strides; Δv_i applied at stride i (last entry: none)."
            )
        elif ap is not None:
            self._approach_note.content = f"**infeasible:** {ap.reason}"
        else:
            self._approach_note.content = plan.notes.get("approach", "")
        self._approach_shown = ap
        if self._n_star is not None:
            self._show_map_image(plan.d0_m, plan.settings.robot.speed_mps)

    def _show_map_image(self, d0: float | None, v0: float | None) -> None:
        """Send the map image unless the browser shows this grid with this mark already."""
        key = (self._map_version, d0, v0)
        if key != self._map_shown:  # re-encoding the PNG costs ~2 ms per edit
            self._map.image = render_n_star(self._n_star, d0, v0)
            self._map_shown = key

    def show_map(self, n_star: np.ndarray | None, note: str, plan: StudioPlan | None) -> None:
        """Show a new N* grid (None: unavailable) with the current start marked."""
        self._n_star = n_star
        self._map_version += 1
        self._map_note.content = note
        if n_star is not None:
            d0 = plan.d0_m if plan is not None else None
            v0 = plan.settings.robot.speed_mps if plan is not None else None
            self._show_map_image(d0, v0)
