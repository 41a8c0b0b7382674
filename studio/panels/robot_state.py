"""Robot state panel: the running speed v0 and where the robot starts."""

from __future__ import annotations

from collections.abc import Callable

import viser

from studio.panels._base import Panel
from studio.settings import RobotStart


class RobotStatePanel(Panel[RobotStart]):
    """Speed v0 and start position; hands out :class:`~studio.settings.RobotStart`."""

    def __init__(
        self, gui: viser.GuiApi, on_change: Callable[[], None], params: RobotStart | None = None
    ):
        params = params if params is not None else RobotStart()
        super().__init__(params, on_change)
        with gui.add_folder("Robot state"):
            self._speed = gui.add_slider(
                "v0 [m/s]",
                min=1.0,
                max=4.0,
                step=0.05,
                initial_value=params.speed_mps,
                hint="Running speed at the start (front touchdown of stride 0).",
            )
            self._start = gui.add_number(
                "start x [m]",
                initial_value=params.start_x_m,
                min=-5.0,
                max=45.0,
                step=0.05,
                hint="World position of the CoM at the start; d0 = obstacle distance − start x.",
            )
            self._add_message(gui)
        for widget in (self._speed, self._start):
            widget.on_update(self._changed)

    def _read(self) -> RobotStart:
        return RobotStart(self._speed.value, self._start.value)

    def _write(self, params: RobotStart) -> None:
        self._speed.value = params.speed_mps
        self._start.value = params.start_x_m
