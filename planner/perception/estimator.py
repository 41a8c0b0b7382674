"""Tracking across scans: :class:`ObstacleEstimator` averages the detections of one obstacle.

Successive detections, shifted by the robot's odometry, combine into one estimate
with its spread (the paper reports 28.1 ± 1.6 cm for a 27.5 cm obstacle over
successive scans, Sec. VI).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from planner.params import PerceptionParams, check_finite
from planner.perception.detect import Detection


@dataclass(frozen=True)
class ObstacleEstimate:
    """The across-scan estimate of one obstacle.

    Attributes:
        distance_m: Horizontal distance from the CoM (at the latest update) to the face.
        height_m: Mean detected height.
        distance_spread_m: Sample standard deviation of the face position.
        height_spread_m: Sample standard deviation of the height.
        face_x_m: Face position in the odometry frame (the ``com_x_m`` of updates).
        count: Number of detections averaged.
        top_seen: False if any averaged detection had the top out of view.
        depth_bound_m: The tightest of the averaged detections' depth bounds
            (:func:`~planner.perception.detect.depth_bounds`; ``inf``: none bounds it).
            The nearest scans bound it best, and each bound errs long.
        depth_seen_m: The farthest top-surface return from the face over the averaged
            detections (a lower bound of the depth; 0: none hit the top).
    """

    distance_m: float
    height_m: float
    distance_spread_m: float
    height_spread_m: float
    face_x_m: float
    count: int
    top_seen: bool
    depth_bound_m: float = math.inf
    depth_seen_m: float = 0.0


class ObstacleEstimator:
    """Average successive detections of the same obstacle, shifted by odometry.

    Each detection's face is placed in the odometry frame (CoM x + distance
    from the CoM), so detections taken while the robot runs agree with each
    other. Detections more than ``track_gate_m`` from the median of the track
    (in position or height) are held back; ``track_switch_count`` of them in a
    row that agree among themselves replace the track (a nearer obstacle came
    into view, or the old one is behind). The estimate is the mean of the last
    ``track_window`` consistent detections, the spread their sample standard
    deviation.
    """

    def __init__(self, params: PerceptionParams = PerceptionParams()) -> None:
        self._params = params
        self._faces: deque[float] = deque(maxlen=params.track_window)
        self._heights: deque[float] = deque(maxlen=params.track_window)
        self._top_seen: deque[bool] = deque(maxlen=params.track_window)
        self._depths: deque[tuple[float, float]] = deque(maxlen=params.track_window)
        self._pending: list[tuple[float, float, bool, tuple[float, float]]] = []
        self._com_x: float | None = None

    def reset(self) -> None:
        """Forget every detection (e.g. once the obstacle is cleared)."""
        self._faces.clear()
        self._heights.clear()
        self._top_seen.clear()
        self._depths.clear()
        self._pending.clear()

    def update(self, detection: Detection | None, com_x_m: float) -> ObstacleEstimate | None:
        """Add one scan's result.

        Args:
            detection: The scan's detection, or None (kept estimate unchanged).
            com_x_m: CoM position along the track from odometry when the scan was taken.

        Returns:
            The estimate after the update, or None if there is no track.
        """
        self._com_x = check_finite("com_x_m", com_x_m)
        if detection is not None:
            sample = (
                self._com_x + detection.com_distance_m,
                detection.height_m,
                detection.top_seen,
                (detection.depth_seen_m, detection.depth_bound_m),
            )
            if not self._faces or self._agrees(sample, self._faces, self._heights):
                self._append(sample)
                self._pending.clear()
            else:
                self._pending.append(sample)
                pend = self._pending
                if len(pend) >= self._params.track_switch_count:
                    faces = [q[0] for q in pend]
                    heights = [q[1] for q in pend]
                    if all(self._agrees(q, faces, heights) for q in pend):
                        switch = pend[-self._params.track_window :]
                        self.reset()
                        for q in switch:
                            self._append(q)
                    else:
                        del pend[0]
        return self.estimate

    def _append(self, sample: tuple[float, float, bool, tuple[float, float]]) -> None:
        self._faces.append(sample[0])
        self._heights.append(sample[1])
        self._top_seen.append(sample[2])
        self._depths.append(sample[3])

    def _agrees(
        self,
        sample: tuple[float, float, bool, tuple[float, float]],
        faces: Iterable[float],
        heights: Iterable[float],
    ) -> bool:
        gate = self._params.track_gate_m
        return (
            abs(sample[0] - float(np.median(list(faces)))) <= gate
            and abs(sample[1] - float(np.median(list(heights)))) <= gate
        )

    @property
    def estimate(self) -> ObstacleEstimate | None:
        """The current estimate, distances from the CoM of the latest update."""
        if not self._faces or self._com_x is None:
            return None
        faces = np.fromiter(self._faces, dtype=float)
        heights = np.fromiter(self._heights, dtype=float)
        ddof = 1 if faces.size > 1 else 0
        face_x = float(faces.mean())
        return ObstacleEstimate(
            distance_m=face_x - self._com_x,
            height_m=float(heights.mean()),
            distance_spread_m=float(faces.std(ddof=ddof)),
            height_spread_m=float(heights.std(ddof=ddof)),
            face_x_m=face_x,
            count=int(faces.size),
            top_seen=all(self._top_seen),
            depth_bound_m=min(d[1] for d in self._depths),
            depth_seen_m=max(d[0] for d in self._depths),
        )

    @property
    def spread(self) -> tuple[float, float] | None:
        """(distance, height) sample standard deviations, or None without a track."""
        est = self.estimate
        return None if est is None else (est.distance_spread_m, est.height_spread_m)
