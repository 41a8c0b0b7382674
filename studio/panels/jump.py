"""Jump NLP panel: Θ, w0, margin, shoulder and landing bounds, F_max, friction, objective, solver.

The widgets follow the fields of ``planner.params.JumpParams`` (one widget
per field, hints from its docstring).
"""

from __future__ import annotations

from collections.abc import Callable

import viser

from planner.params import JUMP_OBJECTIVES, JUMP_QP_SOLVERS, JUMP_SOLVERS, JumpParams
from studio.panels._base import Panel
from studio.panels._form import DataclassForm

# Human-readable labels with units for every field (a nested SwingCurve keeps its own).
LABELS = {
    "max_pitch_rad": "max body pitch [rad]",
    "window_m": "clearance window [m]",
    "sigmoid_sharpness_per_m": "clearance curve sharpness [1/m]",
    "safety_margin_m": "foot clearance margin [m]",
    "body_safety_margin_m": "body clearance margin [m]",
    "check_body": "check the body's clearance",
    "check_legs": "check the legs' clearance",
    "shoulder_height_bounds_m": "shoulder height at lift-off [m]",
    "hind_touchdown_shoulder_bounds_m": "hind shoulder height at touchdown [m]",
    "landing_pitch_bounds_rad": "landing pitch range [rad]",
    "landing_foot_offset_m": "landing foot height [m]",
    "max_force_n": "max leg force [N]",
    "friction_coefficient": "friction coefficient",
    "flight_time_bounds_s": "flight time range [s]",
    "samples_per_phase": "constraint samples per phase",
    "swing_front": "front swing curve",
    "swing_hind": "hind swing curve",
    "solver": "NLP solver",
    "qp_solver": "SQP's QP solver",
    "objective": "objective",
    "hessian_approximation": "IPOPT Hessian",
    "tolerance": "solver tolerance",
    "max_iterations": "max solver iterations",
    "max_solve_time_s": "compute budget per solve [s]",
    "max_clearance_bonus_m": "clearance reward cap [m]",
    "leg_window_m": "leg clearance window [m]",
    "leg_pad_m": "leg clearance pad [m]",
    "front_knee_backward": "front knee bends backward",
    "hind_knee_backward": "hind knee bends backward",
    "hind_leg_past_at_landing": "hind leg past the box at landing",
}
# The paper's symbol (RSS 2015) or the planner's name, prefixed to each widget's tooltip.
SYMBOLS = {
    "max_pitch_rad": "Θ, eq. (22)",
    "window_m": "w0, eq. (34)",
    "sigmoid_sharpness_per_m": "σ sharpness of h_obs, eq. (34)",
    "safety_margin_m": "margin on h0 in h_obs, eqs. (23)-(24)",
    "body_safety_margin_m": "body margin (ours)",
    "shoulder_height_bounds_m": "z_s at lift-off, eqs. (27), (29)",
    "hind_touchdown_shoulder_bounds_m": "z_s^h at touchdown, eq. (28)",
    "landing_pitch_bounds_rad": "θ at landing, eq. (30)",
    "landing_foot_offset_m": "z̃_f, eq. (31)",
    "max_force_n": "F_max, eq. (32)",
    "friction_coefficient": "μ, eq. (33)",
    "flight_time_bounds_s": "T_air2",
    "samples_per_phase": "constraint samples (Sec. V-D)",
    "solver": "CasADi nlpsol plugin",
    "qp_solver": "QP solver of CasADi's sqpmethod",
    "hessian_approximation": "IPOPT hessian_approximation",
    "max_iterations": "max_iter",
    "max_solve_time_s": "budget on the compute clock",
    "max_clearance_bonus_m": "max_clearance_bonus_m (objective 'clearance')",
    "leg_window_m": "leg_window_m",
    "leg_pad_m": "leg_pad_m",
}


def add_symbols(form: DataclassForm, symbols: dict[str, str]) -> None:
    """Put each field's symbol at the head of its widget's tooltip."""
    for name, widget in getattr(form, "_widgets", {}).items():
        symbol = symbols.get(name)
        if symbol is None or not hasattr(widget, "hint"):
            continue
        hint = widget.hint or ""
        if not hint.startswith(symbol):
            widget.hint = f"{symbol} — {hint}" if hint else symbol


# Dropdowns for the fields that take one of a few names.
CHOICES = {
    "hessian_approximation": ("exact", "limited-memory"),
    "solver": JUMP_SOLVERS,
    "qp_solver": JUMP_QP_SOLVERS,
    "objective": JUMP_OBJECTIVES,
}


class JumpPanel(Panel[JumpParams]):
    """Widgets for ``JumpParams``; ``.params`` is the panel's ``JumpParams``."""

    def __init__(
        self, gui: viser.GuiApi, on_change: Callable[[], None], params: JumpParams | None = None
    ):
        params = JumpParams() if params is None else params
        super().__init__(params, on_change)
        with gui.add_folder("Jump NLP"):
            self._form = DataclassForm(gui, params, self._changed, LABELS, CHOICES)
            add_symbols(self._form, SYMBOLS)
            self._add_message(gui)

    def _read(self) -> JumpParams:
        return self._form.read(self._params)

    def _write(self, params: JumpParams) -> None:
        self._form.write(params)
