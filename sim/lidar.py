"""Planar (sagittal) lidar cast with ``mujoco.mj_multiRay`` (docs/design.md, "The robot").

A Hokuyo-like scanner at the front of the torso: 541 beams from +45° to
−90° in 0.25° steps, in the body frame (0 = body forward, positive up), so
the world angle of a beam is ``angle + pitch``. Only geom group 0 (floor and
obstacles) is visible to the rays, so the robot never sees itself. Range
noise is Gaussian, drop-outs are independent per beam; both come from a
seeded generator.

Output: :class:`LidarScan` with ``ranges_m`` and ``angles_rad`` in exactly
the form ``planner.perception.detect_obstacle(ranges_m, angles_rad, pitch_rad)``
takes. Misses (nothing within range) and drop-outs are NaN.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from planner.params import check_range
from sim import constants as C


@dataclass(frozen=True)
class LidarParams:
    """Scanner geometry and noise.

    Attributes:
        angle_max_deg: First beam, above the body axis.
        angle_min_deg: Last beam, below the body axis.
        n_beams: Number of beams (541 = 0.25° over 135°).
        max_range_m: Beyond this a beam is a miss.
        noise_m: Standard deviation of the Gaussian range noise.
        dropout: Probability that a beam returns nothing.
    """

    angle_max_deg: float = 45.0  # docs/design.md
    angle_min_deg: float = -90.0  # docs/design.md
    n_beams: int = 541  # docs/design.md: 0.25° resolution
    max_range_m: float = 30.0  # Hokuyo UTM-30LX-like
    noise_m: float = 0.01  # Hokuyo-like, ~1 cm
    dropout: float = 0.0

    def __post_init__(self) -> None:
        check_range("angle_max_deg", self.angle_max_deg, -180.0, 180.0)
        check_range("angle_min_deg", self.angle_min_deg, -180.0, self.angle_max_deg)
        check_range("n_beams", self.n_beams, 2, 10000)
        if int(self.n_beams) != self.n_beams:
            raise ValueError(f"n_beams must be an integer, got {self.n_beams!r}")
        check_range("max_range_m", self.max_range_m, 0.0, 1000.0, low_open=True)
        check_range("noise_m", self.noise_m, 0.0, 1.0)
        check_range("dropout", self.dropout, 0.0, 1.0)

    @property
    def angles_rad(self) -> np.ndarray:
        """Beam angles in the sensor frame, from +45° down to −90°."""
        return np.deg2rad(np.linspace(self.angle_max_deg, self.angle_min_deg, int(self.n_beams)))


@dataclass(frozen=True)
class LidarScan:
    """One scan.

    Attributes:
        ranges_m: Measured range per beam (NaN: miss or drop-out).
        angles_rad: Beam angles in the sensor frame (0 = body forward, positive up).
        pitch_rad: Body pitch at the scan (world beam angle = angle + pitch).
        origin_m: Sensor position in the world (x, z).
        time_s: Simulation time of the scan.
        true_ranges_m: Noise-free ranges (NaN for misses), for tests and drawing.
        geom_ids: Geom hit by each beam (−1 for misses).
    """

    ranges_m: np.ndarray
    angles_rad: np.ndarray
    pitch_rad: float
    origin_m: tuple[float, float]
    time_s: float
    true_ranges_m: np.ndarray
    geom_ids: np.ndarray

    def points_world(self) -> np.ndarray:
        """Measured hit points in the world (x, z), shape (n, 2), NaN rows for misses."""
        a = self.angles_rad + self.pitch_rad
        return np.column_stack(
            (
                self.origin_m[0] + self.ranges_m * np.cos(a),
                self.origin_m[1] + self.ranges_m * np.sin(a),
            )
        )


class Lidar:
    """Sagittal scanner attached to the torso's ``lidar`` site.

    Args:
        model: Compiled scene with a ``lidar`` site.
        params: Scanner geometry and noise.
    """

    def __init__(self, model: mujoco.MjModel, params: LidarParams = LidarParams()):
        self.model = model
        self.site_id = model.site(C.LIDAR_SITE).id
        self._groups = np.zeros(6, dtype=np.uint8)
        self._groups[C.WORLD_GROUP] = 1
        self._rng = np.random.default_rng(0)
        self.params = params
        self._set_beams()

    def _set_beams(self) -> None:
        self.angles = self.params.angles_rad
        n = self.angles.size
        # Sensor-frame directions in the x-z plane (site frame = body frame).
        self._dirs_sensor = np.column_stack((np.cos(self.angles), np.zeros(n), np.sin(self.angles)))
        self._geomid = np.zeros(n, dtype=np.int32)
        self._dist = np.zeros(n)

    def configure(self, params: LidarParams) -> None:
        """New scanner settings (beams, noise, drop-outs) from the next scan on.

        The random stream is not restarted.

        Raises:
            ValueError: If ``params`` is not a :class:`LidarParams`.
        """
        if not isinstance(params, LidarParams):
            raise ValueError(f"params must be a LidarParams, got {params!r}")
        beams = (params.angle_max_deg, params.angle_min_deg, params.n_beams)
        old = (self.params.angle_max_deg, self.params.angle_min_deg, self.params.n_beams)
        self.params = params
        if beams != old:
            self._set_beams()

    def seed(self, seed: int) -> None:
        """Restart the noise generator."""
        self._rng = np.random.default_rng(int(seed))

    def set_noise(self, noise_m: float, dropout: float) -> None:
        """Range noise (σ, m) and drop-out probability from the next scan on.

        The random stream is not restarted: both draws are made at every scan
        whatever the settings, so a change mid-run keeps the run reproducible.

        Raises:
            ValueError: If a value is outside :class:`LidarParams`' ranges.
        """
        self.configure(dataclasses.replace(self.params, noise_m=noise_m, dropout=dropout))

    def scan(self, data: mujoco.MjData) -> LidarScan:
        """Cast all beams from the current state and add noise and drop-outs."""
        p, n = self.params, self.angles.size
        origin = data.site_xpos[self.site_id].copy()
        rot = data.site_xmat[self.site_id].reshape(3, 3)
        dirs = np.ascontiguousarray(self._dirs_sensor @ rot.T)
        mujoco.mj_multiRay(
            self.model,
            data,
            origin,
            dirs.reshape(-1),
            self._groups,
            1,
            -1,
            self._geomid,
            self._dist,
            None,
            n,
            p.max_range_m,
        )
        true = np.where((self._dist >= 0.0) & (self._dist <= p.max_range_m), self._dist, np.nan)
        ranges = true.copy()
        # Always draw both so the random stream does not depend on the settings.
        noise = self._rng.standard_normal(n)
        drop = self._rng.random(n) < p.dropout
        ranges = ranges + p.noise_m * noise
        ranges[drop] = np.nan
        ranges[ranges < 0.0] = np.nan
        pitch = math.atan2(rot[2, 0], rot[0, 0])  # body x axis in the world: (cos θ, ·, sin θ)
        return LidarScan(
            ranges,
            self.angles.copy(),
            float(pitch),
            (float(origin[0]), float(origin[2])),
            float(data.time),
            true,
            self._geomid.copy(),
        )
