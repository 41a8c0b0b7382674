"""Lidar obstacle detection in the sagittal plane (Sec. III, Fig. 3).

One planar scan (ranges and beam angles in the sensor frame, 0 = body
forward, positive up, +45° … −90°) and the body pitch go in; the distance and
height of the obstacle ahead come out. The pipeline is the paper's:

1. **Pitch correction.** Each valid return is rotated into world-aligned axes
   with its origin at the lidar: world beam angle = beam angle + pitch.
2. **Contiguous subset.** Walking up from −90°, the scan is cut at the first
   range jump between successive valid returns (the beam that passes over the
   obstacle's top lands far behind it, or in the sky), and at the far-distance
   cut that ignores distant static clutter.
3. **Clustering.** Consecutive points spanning a small tolerance across the
   beams (range × angle step, which range noise cannot inflate) are averaged,
   which shrinks the input of the segmentation and its noise.
4. **IEPF** (iterative end-point fit): split the polyline at the point
   farthest from the chord until every point is within a threshold.
5. **Ground and face.** The face is the first steep rising segment (with the
   short rising "bridge" from the last ground sample before it, and further
   steep pieces after it); everything before it must be one long flat ground
   line. The paper then reads d0 off the face segment and h0 as its length.

Step 5 is refined beyond the paper (:mod:`~planner.perception.detect`): ground and
face are refitted to the raw returns and the face top is bracketed between the
highest beam that hit the face and the next beam, which passed over it.

Frames: :class:`Detection` points and segments are in world-aligned axes with
their origin at the lidar (x forward, z up); add the lidar's world position
(:func:`sensor_in_world`) to draw them in the world.

:func:`synthetic_scan` ray-casts the same kind of scan in a 2-D world of flat
ground plus axis-aligned boxes, with range noise and drop-outs, for tests,
benchmarks and the studio's planning preview. :class:`ObstacleEstimator`
combines successive detections, shifted by the robot's odometry, into one
estimate with its spread (the paper reports 28.1 ± 1.6 cm for a 27.5 cm
obstacle over successive scans, Sec. VI).

Modules: :mod:`~planner.perception.scan` (steps 1-3, the scan's validation and the
synthetic scans), :mod:`~planner.perception.segment` (step 4 and the line fits),
:mod:`~planner.perception.detect` (step 5 and the refinement) and
:mod:`~planner.perception.estimator` (tracking across scans).
"""

from planner.perception.detect import (
    FLAG_FACE_NOT_VERTICAL,
    FLAG_TOP_NOT_SEEN,
    FLAG_TOP_SURFACE_SEEN,
    Detection,
    ScanAnalysis,
    analyse_scan,
    detect_obstacle,
)
from planner.perception.estimator import ObstacleEstimate, ObstacleEstimator
from planner.perception.scan import Box, sensor_in_world, synthetic_scan
from planner.perception.segment import iepf

__all__ = [
    "FLAG_FACE_NOT_VERTICAL",
    "FLAG_TOP_NOT_SEEN",
    "FLAG_TOP_SURFACE_SEEN",
    "Box",
    "Detection",
    "ObstacleEstimate",
    "ObstacleEstimator",
    "ScanAnalysis",
    "analyse_scan",
    "detect_obstacle",
    "iepf",
    "sensor_in_world",
    "synthetic_scan",
]
