"""Compute-clock panel: how a run decides whether a plan came in time (docs/design.md)."""

from __future__ import annotations

from collections.abc import Callable

import viser

from planner.clock import TIMINGS
from studio.panels._base import Panel
from studio.settings import ComputeSettings


class ComputePanel(Panel[ComputeSettings]):
    """The clock of the runs' lateness checks; hands out :class:`ComputeSettings`."""

    def __init__(
        self,
        gui: viser.GuiApi,
        on_change: Callable[[], None],
        params: ComputeSettings | None = None,
    ):
        params = params if params is not None else ComputeSettings()
        super().__init__(params, on_change)
        with gui.add_folder("Compute clock", expand_by_default=False):
            self._timing = gui.add_dropdown(
                "clock",
                TIMINGS,
                initial_value=params.timing,
                hint=(
                    "modelled: each plan is charged for its work, so a run is the same on any "
                    "machine; wall: this machine's own timing (runs differ). From the next run."
                ),
            )
            self._scale = gui.add_number(
                "compute scale",
                initial_value=params.scale,
                min=0.01,
                max=100.0,
                step=0.1,
                hint="Modelled clock only: 3 asks what an onboard computer 3× slower would do.",
            )
            self._add_message(gui)
        for widget in (self._timing, self._scale):
            widget.on_update(self._changed)

    def _read(self) -> ComputeSettings:
        timing = str(self._timing.value)
        scale = 1.0 if timing == "wall" else float(self._scale.value)
        return ComputeSettings(timing, scale)

    def _write(self, params: ComputeSettings) -> None:
        self._timing.value = params.timing
        self._scale.value = params.scale
