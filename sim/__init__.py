"""Headless MuJoCo simulation of a Cheetah 2-like quadruped.

Model loading (:mod:`sim.model`, MJCF generated from ``RobotParams``), the
sagittal lidar (:mod:`sim.lidar`), the bounding controller of Park, Wensing &
Kim, IJRR 2017 (:mod:`sim.bounding`) and the :class:`Simulator` that runs them.
"""

from sim.bounding import (
    BoundingController,
    BoundingParams,
    StrideOverride,
    StrideRecord,
    gait_for_speed,
)
from sim.lidar import Lidar, LidarParams, LidarScan
from sim.model import ModelParams, load_model
from sim.simulator import ContactEvent, Simulator

__all__ = [
    "BoundingController",
    "BoundingParams",
    "ContactEvent",
    "Lidar",
    "LidarParams",
    "LidarScan",
    "ModelParams",
    "Simulator",
    "StrideOverride",
    "StrideRecord",
    "gait_for_speed",
    "load_model",
]
