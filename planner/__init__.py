"""Planning for autonomous running jumps (Park, Wensing, Kim, RSS 2015).

Pure Python/numpy/CasADi, no simulator or GUI imports: the Bézier algebra,
the closed-form bounding model, approach MPC, jump NLP, landing control and
lidar obstacle detection.
"""

from planner.model import (
    BodyState,
    ForceShapes,
    Obstacle,
    StanceScalings,
    StrideTrajectory,
    build_stride,
    nominal_touchdown_state,
    periodic_bound,
)
from planner.params import ApproachParams, GaitParams, RobotParams, SwingCurve

__all__ = [
    "ApproachParams",
    "BodyState",
    "ForceShapes",
    "GaitParams",
    "Obstacle",
    "RobotParams",
    "StanceScalings",
    "StrideTrajectory",
    "SwingCurve",
    "build_stride",
    "nominal_touchdown_state",
    "periodic_bound",
]
