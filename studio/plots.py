"""Charts: force profiles (Fig. 7), the approach plan, and the N* map over (d0, v0) (Fig. 4)."""

from __future__ import annotations

import numpy as np
import viser

from studio.planning import NOT_AVAILABLE, StudioPlan
from studio.scene import display_trajectory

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


def map_grids() -> tuple[np.ndarray, np.ndarray]:
    """The (d0, v0) grids of the N* map."""
    return (
        np.linspace(*MAP_D0_M, MAP_SHAPE[1]),
        np.linspace(*MAP_V0_MPS, MAP_SHAPE[0]),
    )


def render_n_star(n_star: np.ndarray, d0: float | None, v0: float | None) -> np.ndarray:
    """An RGB image of an N* grid (rows: v0 rising upwards; columns: d0) with the start marked.

    Args:
        n_star: Grid of horizons, shape (len(v0 grid), len(d0 grid)) or its transpose;
            non-finite or non-positive entries are infeasible.
        d0: Current start distance to mark (None: no mark).
        v0: Current start speed to mark.

    Returns:
        uint8 image, shape (rows · MAP_SCALE, cols · MAP_SCALE, 3).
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
    if d0 is not None and v0 is not None:
        h, w = img.shape[:2]
        cx = round((d0 - MAP_D0_M[0]) / (MAP_D0_M[1] - MAP_D0_M[0]) * (w - 1))
        cy = round((1.0 - (v0 - MAP_V0_MPS[0]) / (MAP_V0_MPS[1] - MAP_V0_MPS[0])) * (h - 1))
        if 0 <= cx < w and 0 <= cy < h:
            r = 7
            for dx in range(-r, r + 1):
                for x, y in ((cx + dx, cy + dx), (cx + dx, cy - dx)):
                    for k in (-1, 0, 1):
                        if 0 <= x + k < w and 0 <= y < h:
                            img[y, x + k] = (255, 0, 255)
    return img


class PlotsPanel:
    """The charts of the current plan (they never plan themselves)."""

    def __init__(self) -> None:
        self._n_star: np.ndarray | None = None
        self._map_version = 0  # counts the grids shown (an id() could be reused)
        self._map_shown: tuple = ()  # (grid version, start mark) of the image in the browser
        self._approach_shown: object = None  # the approach plan the chart shows

    def build_forces(self, force_gui: viser.GuiApi) -> None:
        """Add the force-profile chart (call inside the tab that should hold it)."""
        with force_gui.add_folder("Force profiles (Fig. 7)"):
            self._force_title = force_gui.add_markdown("")
            self._forces = force_gui.add_uplot(
                data=(np.zeros(2),) * 6,
                series=(
                    {"label": "t [s]"},
                    *({"label": name, "stroke": color, "width": 2} for name, color in FORCE_SERIES),
                    {"label": "F_max", "stroke": "#888888", "width": 1, "dash": [6, 4]},
                ),
                scales={"x": {"time": False}},
                axes=({"label": "time [s]"}, {"label": "force [N]"}),
                aspect=1.5,
            )

    def build_approach(self, approach_gui: viser.GuiApi) -> None:
        """Add the approach chart and the N* map (call inside the tab that should hold them)."""
        with approach_gui.add_folder("Approach plan"):
            self._approach_note = approach_gui.add_markdown("")
            self._approach = approach_gui.add_uplot(
                data=(np.zeros(2),) * 4,
                series=(
                    {"label": "stride i"},
                    {"label": "d_i [m]", "stroke": "#1f77b4", "width": 2},
                    {"label": "v_i [m/s]", "stroke": "#d62728", "width": 2},
                    {"label": "Δv_i [m/s]", "stroke": "#2ca02c", "width": 2},
                ),
                scales={"x": {"time": False}},
                axes=({"label": "stride i"}, {}),
                aspect=1.5,
            )
        with approach_gui.add_folder("N* map (Fig. 4)"):
            self._map_note = approach_gui.add_markdown(f"N* map: **{NOT_AVAILABLE}**")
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
                f"<small>→ d0 {MAP_D0_M[0]:g}–{MAP_D0_M[1]:g} m, ↑ v0 {MAP_V0_MPS[0]:g}–"
                f"{MAP_V0_MPS[1]:g} m/s; black: infeasible; magenta ×: current start.<br>"
                f"N*: {legend}</small>"
            )

    def show_plan(self, plan: StudioPlan, forces: bool = True) -> None:
        """Update the force and approach charts and the start mark of the map."""
        traj, _ = display_trajectory(plan)
        if traj is not None and forces:
            t = np.linspace(0.0, float(traj.duration_s), 120)
            f = traj.forces(t)
            f_max = np.full_like(t, traj.robot.max_leg_force_n)
            self._forces.data = (t, f[:, 0], f[:, 1], f[:, 2], f[:, 3], f_max)
            if plan.jump_trajectory is not None:
                what = "planned jump"
            elif NOT_AVAILABLE in plan.notes.get("jump", ""):
                what = f"nominal stride at v0 (jump NLP {NOT_AVAILABLE})"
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
            self._approach.data = (np.arange(len(d), dtype=float), d, v, dv)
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
