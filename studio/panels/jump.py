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
    "window_m": "w0 window [m]",
    "sigmoid_sharpness_per_m": "h_obs sharpness [1/m]",
    "safety_margin_m": "margin [m]",
    "body_safety_margin_m": "body margin [m]",
    "shoulder_height_bounds_m": "shoulder z at lift-off [m]",
    "hind_touchdown_shoulder_bounds_m": "hind shoulder z at touchdown [m]",
    "landing_pitch_bounds_rad": "landing pitch [rad]",
    "landing_foot_offset_m": "z̃_f landing foot [m]",
    "max_force_n": "F_max [N]",
    "friction_coefficient": "friction μ",
    "flight_time_bounds_s": "T_air2 bounds [s]",
    "samples_per_phase": "samples / phase",
    "swing_front": "front swing curve",
    "swing_hind": "hind swing curve",
    "objective": "objective",
    "solver": "solver",
    "qp_solver": "SQP's QP solver",
}


def _choices() -> dict[str, tuple[str, ...]]:
    import planner.params as pp

    out = {"hessian_approximation": ("exact", "limited-memory")}
    if hasattr(pp, "JUMP_SOLVERS"):
        out["solver"] = tuple(pp.JUMP_SOLVERS)
    if hasattr(pp, "JUMP_QP_SOLVERS"):
        out["qp_solver"] = tuple(pp.JUMP_QP_SOLVERS)
    if hasattr(pp, "JUMP_OBJECTIVES"):
        out["objective"] = tuple(pp.JUMP_OBJECTIVES)
    return out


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
                self._form = DataclassForm(gui, params, self._changed, LABELS, _choices())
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
