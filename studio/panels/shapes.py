"""Bézier shapes panel: the four control values of each half-stance shape, drawn.

One stance force is two adjoined cubic Béziers (rise, fall) scaled by the
planner's α; there are four channels (front/hind × x/z). The paper uses one
common shape for all of them, so by default an edit applies to all four.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import viser
import viser.uplot

from planner import bezier
from studio.panels._base import Panel
from studio.settings import SHAPE_CHANNELS, ShapeParams

CHANNEL_LABELS = {
    "front_z": "front z",
    "front_x": "front x",
    "hind_z": "hind z",
    "hind_x": "hind x",
}
COLORS = {"front_x": "#1f77b4", "front_z": "#d62728", "hind_x": "#2ca02c", "hind_z": "#ff7f0e"}
_S = np.linspace(0.0, 1.0, 61)  # normalised stance time for the drawing


def shape_curve(rise, fall, s: np.ndarray = _S) -> np.ndarray:
    """The normalised force over a whole stance, s ∈ [0, 1] (rise on [0, ½], fall on [½, 1])."""
    first = s <= 0.5
    out = np.empty_like(s)
    out[first] = bezier.evaluate(np.asarray(rise, float), 2.0 * s[first])
    out[~first] = bezier.evaluate(np.asarray(fall, float), 2.0 * s[~first] - 1.0)
    return out


def control_polygon(rise, fall, s: np.ndarray = _S) -> np.ndarray:
    """The control polygon of both halves, interpolated on s (control point k at s = k/6)."""
    knots = np.concatenate([np.arange(4) / 6.0, 0.5 + np.arange(4) / 6.0])
    values = np.concatenate([np.asarray(rise, float), np.asarray(fall, float)])
    # The two halves meet at s = ½ (rise[3] and fall[0]); interpolate each half separately.
    return np.where(
        s <= 0.5, np.interp(s, knots[:4], values[:4]), np.interp(s, knots[4:], values[4:])
    )


class ShapesPanel(Panel[ShapeParams]):
    """Edits :class:`~studio.settings.ShapeParams` and draws the four shapes."""

    def __init__(
        self, gui: viser.GuiApi, on_change: Callable[[], None], params: ShapeParams | None = None
    ):
        params = params if params is not None else ShapeParams()
        super().__init__(params, on_change)
        with gui.add_folder("Bézier shapes"):
            self._linked = gui.add_checkbox(
                "same shape for all",
                initial_value=params.uniform,
                hint="The paper uses one shape for all four channels (Sec. V-C).",
            )
            self._channel = gui.add_dropdown(
                "channel",
                options=tuple(CHANNEL_LABELS.values()),
                initial_value="front z",
            )
            self._rise = [
                gui.add_slider(f"rise b{k}", min=-1.0, max=1.5, step=0.05, initial_value=v)
                for k, v in enumerate(params.front_z[0])
            ]
            self._fall = [
                gui.add_slider(f"fall b{k}", min=-1.0, max=1.5, step=0.05, initial_value=v)
                for k, v in enumerate(params.front_z[1])
            ]
            self._add_message(gui)
            self._plot = gui.add_uplot(
                data=self._plot_data(params),
                series=self._plot_series(),
                title="force shape over a stance (× α)",
                scales={"x": {"time": False}},
                axes=(
                    {"label": "stance phase s = t / T_stance [–]"},
                    {"label": "force / α [–]"},
                ),
                legend={"live": False},  # labels only: no "--" hover placeholders
                aspect=1.6,
            )
        for widget in (*self._rise, *self._fall):
            widget.on_update(self._changed)
        self._linked.on_update(self._changed)
        self._channel.on_update(self._channel_changed)

    @property
    def selected_channel(self) -> str:
        """The channel shown in the sliders (a field name of ShapeParams)."""
        label = self._channel.value
        return next(c for c, text in CHANNEL_LABELS.items() if text == label)

    def _channel_changed(self, _event: object = None) -> None:
        self._muted = True
        try:
            self._show_channel(self._params)
        finally:
            self._muted = False
        self._plot.data = self._plot_data(self._params)

    def _show_channel(self, params: ShapeParams) -> None:
        rise, fall = params.channel(self.selected_channel)
        for widget, v in zip(self._rise, rise, strict=True):
            widget.value = v
        for widget, v in zip(self._fall, fall, strict=True):
            widget.value = v

    def _read(self) -> ShapeParams:
        pair = (tuple(w.value for w in self._rise), tuple(w.value for w in self._fall))
        if self._linked.value:
            return ShapeParams(pair, pair, pair, pair)
        values = {c: self._params.channel(c) for c in SHAPE_CHANNELS}
        values[self.selected_channel] = pair
        return ShapeParams(**values)

    def _write(self, params: ShapeParams) -> None:
        self._linked.value = params.uniform
        self._show_channel(params)
        self._plot.data = self._plot_data(params)

    def _changed(self, _event: object = None) -> None:
        super()._changed(_event)
        if not self._muted:
            self._plot.data = self._plot_data(self._params)

    def _plot_data(self, params: ShapeParams) -> tuple[np.ndarray, ...]:
        curves = [shape_curve(*params.channel(c)) for c in SHAPE_CHANNELS]
        selected = getattr(self, "_channel", None)
        chan = self.selected_channel if selected is not None else "front_z"
        return (_S, *curves, control_polygon(*params.channel(chan)))

    @staticmethod
    def _plot_series() -> tuple[viser.uplot.Series, ...]:
        series: list[viser.uplot.Series] = [{"label": "s [–]"}]
        for c in SHAPE_CHANNELS:
            series.append({"label": CHANNEL_LABELS[c], "stroke": COLORS[c], "width": 2})
        series.append({"label": "control polygon", "stroke": "#888888", "width": 1, "dash": [4, 4]})
        return tuple(series)
