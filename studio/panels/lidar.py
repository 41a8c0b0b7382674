"""Lidar panel: range noise, drop-outs, angular resolution, seed (and the perception settings)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import viser

from planner.params import PerceptionParams
from studio.panels._base import Panel
from studio.panels._form import DataclassForm
from studio.settings import LidarSettings


@dataclass(frozen=True)
class LidarPanelParams:
    """What the lidar panel hands out.

    Attributes:
        lidar: Synthetic scan settings.
        perception: Perception parameters (the detection's).
    """

    lidar: LidarSettings
    perception: PerceptionParams


# Human-readable labels with units for the detection's fields (their tooltips: the docstring).
PERCEPTION_LABELS = {
    "fov_min_rad": "lowest beam angle [rad]",
    "fov_max_rad": "highest beam angle [rad]",
    "min_range_m": "shortest range [m]",
    "max_range_m": "longest range [m]",
    "range_jump_m": "range jump that splits [m]",
    "max_distance_m": "farthest point used [m]",
    "cluster_tolerance_m": "cluster tolerance [m]",
    "split_threshold_m": "IEPF split threshold [m]",
    "min_segment_length_m": "shortest segment [m]",
    "min_ground_length_m": "shortest ground segment [m]",
    "ground_max_slope_rad": "steepest ground [rad]",
    "face_min_angle_rad": "least face angle [rad]",
    "vertical_tolerance_rad": "face vertical tolerance [rad]",
    "sensor_x_in_body_m": "lidar x in the body [m]",
    "sensor_z_in_body_m": "lidar z in the body [m]",
    "track_window": "tracking window [scans]",
    "track_gate_m": "tracking gate [m]",
    "track_switch_count": "scans to switch track",
}


class LidarPanel(Panel[LidarPanelParams]):
    """Scan noise and drop-outs, and the detection parameters."""

    def __init__(
        self,
        gui: viser.GuiApi,
        on_change: Callable[[], None],
        params: LidarPanelParams | None = None,
    ):
        if params is None:
            params = LidarPanelParams(LidarSettings(), PerceptionParams())
        super().__init__(params, on_change)
        lidar = params.lidar
        with gui.add_folder("Lidar"):
            self._noise = gui.add_slider(
                "noise σ [m]",
                min=0.0,
                max=0.1,
                step=0.001,
                initial_value=lidar.noise_m,
                hint="Standard deviation of the range noise (Hokuyo: ~1 cm).",
            )
            self._dropout = gui.add_slider(
                "drop-outs",
                min=0.0,
                max=0.9,
                step=0.01,
                initial_value=lidar.dropout,
                hint="Fraction of beams without a return.",
            )
            self._resolution = gui.add_number(
                "resolution [deg]",
                initial_value=lidar.resolution_deg,
                min=0.05,
                max=5.0,
                step=0.05,
                hint="Angle between beams (0.25° gives 541 beams over +45°…−90°).",
            )
            self._seed = gui.add_number(
                "noise seed", initial_value=lidar.seed, min=0, step=1,
                hint="Seed of the noise and drop-outs (the same seed: the same scan).",
            )  # fmt: skip
            with gui.add_folder("Detection", expand_by_default=False):
                # The beam resolution is the "resolution" field above.
                self._form = DataclassForm(
                    gui, params.perception, self._changed, PERCEPTION_LABELS,
                    exclude=("resolution_rad",),
                )  # fmt: skip
            self._add_message(gui)
        for widget in (self._noise, self._dropout, self._resolution, self._seed):
            widget.on_update(self._changed)

    def _read(self) -> LidarPanelParams:
        lidar = LidarSettings(
            self._noise.value, self._dropout.value, self._resolution.value, int(self._seed.value)
        )
        return LidarPanelParams(lidar, self._form.read(self._params.perception))

    def _write(self, params: LidarPanelParams) -> None:
        self._noise.value = params.lidar.noise_m
        self._dropout.value = params.lidar.dropout
        self._resolution.value = params.lidar.resolution_deg
        self._seed.value = params.lidar.seed
        self._form.write(params.perception)
