"""Jump NLP panel: Θ, w0, margin, shoulder and landing bounds, F_max, friction, objective, solver.

The widgets follow the fields of ``planner.params.JumpParams`` (one widget
per field, hints from its docstring); while the jump planner has not landed
the panel says so and hands out ``None``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from studio.panels._base import Panel
from studio.panels._form import DataclassForm
from studio.settings import JumpParams

# Display labels for the fields DESIGN.md names (others show their field name).
LABELS = {
    "max_pitch_rad": "Θ max |pitch| [rad]",
    "obstacle_width_m": "w0 [m]",
    "safety_margin_m": "margin [m]",
    "max_force_n": "F_max [N]",
    "friction_coefficient": "friction μ",
    "objective": "objective",
    "solver": "solver",
}
CHOICES = {
    "objective": ("feasibility", "min_peak_force", "max_clearance"),
}


class JumpPanel(Panel[Any]):
    """Widgets for ``JumpParams``; ``.params`` is a ``JumpParams`` or None if unavailable."""

    def __init__(self, gui: viser.GuiApi, on_change: Callable[[], None], params: Any = None):
        available = JumpParams is not None
        if params is None and available:
            params = JumpParams()
        super().__init__(params, on_change)
        self._form: DataclassForm | None = None
        with gui.add_folder("Jump NLP"):
            if not available:
                gui.add_markdown(
                    "Jump NLP: **not available yet** (`planner.jump` has not landed on this "
                    "branch). The plan shows the nominal stride instead."
                )
            else:
                self._form = DataclassForm(gui, params, self._changed, LABELS, CHOICES)
            self._add_message(gui)

    @property
    def available(self) -> bool:
        """Whether the jump planner's parameters exist in this install."""
        return self._form is not None

    def _read(self) -> Any:
        if self._form is None:
            return None
        return self._form.read(self._params)

    def _write(self, params: Any) -> None:
        if self._form is not None and params is not None:
            self._form.write(params)
