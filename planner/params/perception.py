"""The lidar's and the detection's parameters (:class:`PerceptionParams`, Sec. III)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.params.checks import check_positive, check_range


@dataclass(frozen=True)
class PerceptionParams:
    """Planar lidar and obstacle-detection parameters (Sec. III, Fig. 3).

    Beam angles are in the sensor frame, which is aligned with the body: 0 is
    body-forward, positive up, so a beam's world angle is its angle plus the
    body pitch. The sensor sits at the front of the torso; its origin is the
    reference point of :class:`~planner.perception.Detection` distances.

    Attributes:
        fov_min_rad: Lowest beam angle; the pre-processing walks up from here.
        fov_max_rad: Highest beam angle.
        resolution_rad: Angular step between beams.
        min_range_m: Shortest valid return; shorter ones are drop-outs.
        max_range_m: Longest valid return; longer (or no) returns are drop-outs.
        range_jump_m: Range step between successive valid beams that ends the
            contiguous ground-and-face subset (scaled by the number of beams
            skipped over drop-outs).
        max_distance_m: Horizontal distance beyond which returns are ignored
            (the paper's "small amount of logic" for distant static clutter);
            an obstacle beyond it is not reported.
        cluster_tolerance_m: Arc length along the scan within which (x, z)
            points are averaged into one IEPF input point.
        split_threshold_m: IEPF split threshold: every input point lies within
            this distance of its segment.
        min_segment_length_m: Shortest face (rise above the ground) reported
            as an obstacle; shorter segments are treated as noise.
        min_ground_length_m: Shortest segment accepted as the ground plane.
        ground_max_slope_rad: Largest slope of a segment taken as ground.
        face_min_angle_rad: Smallest angle above the horizontal of a segment
            taken as an obstacle face.
        vertical_tolerance_rad: Face tilt from vertical beyond which (if also
            statistically significant) the face is flagged as not vertical and
            the distance is taken at its nearest end.
        sensor_x_in_body_m: Lidar origin ahead of the CoM along the body axis.
        sensor_z_in_body_m: Lidar origin above the CoM, normal to the body axis.
        track_window: Number of recent consistent detections the across-scan
            estimator averages.
        track_gate_m: Largest change of the obstacle's world position or height
            for a detection to count as the same obstacle.
        track_switch_count: Consecutive inconsistent detections after which the
            estimator drops its track and follows the new obstacle.
    """

    fov_min_rad: float = -math.pi / 2.0  # Sec. III: 90° below the horizontal
    fov_max_rad: float = math.pi / 4.0  # Sec. III: 45° above the horizontal
    resolution_rad: float = math.radians(0.25)  # Sec. III: Hokuyo UTM-30LX-EW, 0.25°
    min_range_m: float = 0.1  # Hokuyo UTM-30LX-EW datasheet: 0.1 m
    max_range_m: float = 30.0  # Hokuyo UTM-30LX-EW datasheet: 30 m
    range_jump_m: float = 1.0  # estimate: ground at 8 m from 0.3 m still stays below it
    max_distance_m: float = 7.0  # estimate: ~9 strides at 2.4 m/s, enough to plan the approach
    cluster_tolerance_m: float = 0.03  # estimate, Sec. III "small tolerance"
    split_threshold_m: float = 0.03  # estimate: 3σ of averaged 1 cm range noise
    min_segment_length_m: float = 0.05  # estimate: half the smallest obstacle (10 cm)
    min_ground_length_m: float = 0.3  # estimate: the ground is "the long first segment"
    ground_max_slope_rad: float = math.radians(10.0)  # estimate
    face_min_angle_rad: float = math.radians(45.0)  # estimate
    vertical_tolerance_rad: float = math.radians(10.0)  # estimate
    sensor_x_in_body_m: float = 0.35  # estimate: front face of the 0.70 m torso (Fig. 1)
    sensor_z_in_body_m: float = 0.0  # estimate: on the torso's mid-plane
    track_window: int = 10  # estimate: 10 scans = 0.25 s at 40 Hz, under one stride
    track_gate_m: float = 0.15  # estimate: 15 σ of the per-scan height error
    track_switch_count: int = 3  # estimate

    def __post_init__(self) -> None:
        check_range("fov_min_rad", self.fov_min_rad, -math.pi, math.pi)
        check_range("fov_max_rad", self.fov_max_rad, self.fov_min_rad, math.pi, low_open=True)
        check_range("resolution_rad", self.resolution_rad, 0.0, 0.1, low_open=True)
        check_range("min_range_m", self.min_range_m, 0.0, math.inf)
        check_range("max_range_m", self.max_range_m, self.min_range_m, math.inf, low_open=True)
        for name in (
            "range_jump_m",
            "max_distance_m",
            "cluster_tolerance_m",
            "split_threshold_m",
            "min_segment_length_m",
            "min_ground_length_m",
        ):
            check_positive(name, getattr(self, name))
        check_range("ground_max_slope_rad", self.ground_max_slope_rad, 0.0, math.pi / 4)
        check_range(
            "face_min_angle_rad",
            self.face_min_angle_rad,
            self.ground_max_slope_rad,
            math.pi / 2,
            low_open=True,
        )
        check_range("vertical_tolerance_rad", self.vertical_tolerance_rad, 0.0, math.pi / 4)
        check_range("sensor_x_in_body_m", self.sensor_x_in_body_m, -2.0, 2.0)
        check_range("sensor_z_in_body_m", self.sensor_z_in_body_m, -2.0, 2.0)
        for name in ("track_window", "track_switch_count"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer in [1, inf), got {value!r}")
        check_positive("track_gate_m", self.track_gate_m)

    @property
    def n_beams(self) -> int:
        """Number of beams in one scan (541 for +45° … −90° at 0.25°)."""
        return round((self.fov_max_rad - self.fov_min_rad) / self.resolution_rad) + 1

    @property
    def beam_angles_rad(self) -> np.ndarray:
        """Beam angles in the sensor frame, from the lowest (−90°) up."""
        return np.linspace(self.fov_min_rad, self.fov_max_rad, self.n_beams)
