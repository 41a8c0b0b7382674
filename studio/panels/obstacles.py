"""Obstacles panel: add, remove and edit boxes on the track; drag them with gizmos.

Each obstacle has number fields (distance, height, depth) and a transform
gizmo in the scene that only moves along the track (world x); dragging the
gizmo updates the distance field and vice versa.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from planner.model import Obstacle
from studio.panels._base import Panel
from studio.settings import ObstacleSet

BOX_WIDTH_M = 1.0  # lateral extent drawn (the model is planar)
TRACK_LIMITS_M = (0.0, 50.0)


@dataclass
class _Row:
    folder: viser.GuiFolderHandle
    distance: viser.GuiInputHandle[float]
    height: viser.GuiInputHandle[float]
    depth: viser.GuiInputHandle[float]
    remove: viser.GuiButtonHandle
    gizmo: viser.TransformControlsHandle
    box: viser.BoxHandle


class ObstaclesPanel(Panel[ObstacleSet]):
    """Hands out an :class:`~studio.settings.ObstacleSet` (distances from the track origin)."""

    def __init__(
        self,
        gui: viser.GuiApi,
        scene: viser.SceneApi,
        on_change: Callable[[], None],
        params: ObstacleSet | None = None,
    ):
        params = params if params is not None else ObstacleSet()
        super().__init__(params, on_change)
        self._gui, self._scene = gui, scene
        self._rows: list[_Row] = []
        self._generation = 0  # scene names must be fresh after a rebuild
        with gui.add_folder("Obstacles") as folder:
            self._folder = folder
            self._add = gui.add_button("Add obstacle", icon=viser.Icon.PLUS)
            self._add_message(gui)
        self._add.on_click(lambda _e: self.add_obstacle())
        self._build_rows(params)

    # ------------------------------------------------------------------ rows
    def _build_rows(self, params: ObstacleSet) -> None:
        for row in self._rows:
            row.folder.remove()
            row.gizmo.remove()
        self._rows = []
        self._generation += 1
        for k, obs in enumerate(params.obstacles):
            self._rows.append(self._make_row(k, obs))

    def _make_row(self, k: int, obs: Obstacle) -> _Row:
        gui, scene = self._gui, self._scene
        with self._folder, gui.add_folder(f"Obstacle {k + 1}") as folder:
            distance = gui.add_number(
                "distance [m]",
                initial_value=obs.distance_m,
                min=TRACK_LIMITS_M[0],
                max=TRACK_LIMITS_M[1],
                step=0.01,
                hint="Track origin → near face.",
            )
            height = gui.add_slider(
                "height [m]", min=0.05, max=0.8, step=0.01, initial_value=obs.height_m
            )
            depth = gui.add_number(
                "depth [m]",
                initial_value=obs.depth_m,
                min=0.01,
                max=5.0,
                step=0.01,
                hint="Extent along the track.",
            )
            remove = gui.add_button("Remove", color="red", icon=viser.Icon.TRASH)
        name = f"/obstacles/g{self._generation}_{k}"
        gizmo = scene.add_transform_controls(
            name,
            scale=0.45,
            active_axes=(True, False, False),  # along the track only
            disable_sliders=True,
            disable_rotations=True,
            translation_limits=(TRACK_LIMITS_M, (0.0, 0.0), (0.0, 0.0)),
            position=(obs.distance_m, 0.0, 0.0),
            depth_test=False,
        )
        box = scene.add_box(
            f"{name}/box",
            color=(200, 120, 40),
            dimensions=(obs.depth_m, BOX_WIDTH_M, obs.height_m),
            position=(0.5 * obs.depth_m, 0.0, 0.5 * obs.height_m),
        )
        row = _Row(folder, distance, height, depth, remove, gizmo, box)
        for widget in (distance, height, depth):
            widget.on_update(self._changed)
        gizmo.on_update(lambda _e, r=row: self._on_drag(r))
        remove.on_click(lambda _e, r=row: self._remove_row(r))
        return row

    def _on_drag(self, row: _Row) -> None:
        x = float(np.clip(row.gizmo.position[0], *TRACK_LIMITS_M))
        row.distance.value = round(x, 3)  # fires _changed through the field

    def add_obstacle(self) -> None:
        """Add a 30 cm board 2 m beyond the farthest obstacle (the "Add obstacle" button)."""
        current = self._params.obstacles
        far = max((o.far_face_m for o in current), default=2.0)
        if len(current) >= 8:
            self._show_error("at most 8 obstacles")
            return
        params = ObstacleSet((*current, Obstacle(far + 2.0, 0.3, 0.05)))
        self.set_params(params)
        self._on_change()

    def remove_obstacle(self, index: int) -> None:
        """Remove the obstacle shown in row ``index`` (its "Remove" button)."""
        self._remove_row(self._rows[index])

    def _remove_row(self, row: _Row) -> None:
        kept = tuple(
            Obstacle(r.distance.value, r.height.value, r.depth.value)
            for r in self._rows
            if r is not row
        )
        self.set_params(ObstacleSet(kept))
        self._on_change()

    # ------------------------------------------------------------------ Panel
    def _read(self) -> ObstacleSet:
        obstacles = tuple(
            Obstacle(r.distance.value, r.height.value, r.depth.value) for r in self._rows
        )
        return ObstacleSet(obstacles)

    def _changed(self, _event: object = None) -> None:
        super()._changed(_event)
        self._sync_scene()

    def _sync_scene(self) -> None:
        for row in self._rows:
            d, h, w = row.distance.value, row.height.value, row.depth.value
            if min(h, w) <= 0.0:
                continue
            row.gizmo.position = (float(d), 0.0, 0.0)
            row.box.dimensions = (float(w), BOX_WIDTH_M, float(h))
            row.box.position = (0.5 * w, 0.0, 0.5 * h)

    def _write(self, params: ObstacleSet) -> None:
        # The set is sorted by distance, so rows are rebuilt to keep labels in track order.
        self._build_rows(params)

    def set_height(self, index: int, height_m: float) -> None:
        """Set one obstacle's height as a user would (for scripts and tests)."""
        self._rows[index].height.value = height_m

    def drag_to(self, index: int, distance_m: float) -> None:
        """Move one obstacle's gizmo as a drag would (for scripts and tests)."""
        self._rows[index].gizmo.position = (distance_m, 0.0, 0.0)
        self._on_drag(self._rows[index])
