"""Planning for autonomous running jumps (Park, Wensing, Kim, RSS 2015).

Pure Python/numpy/CasADi, no simulator or GUI imports: the Bézier algebra,
the closed-form bounding model, approach MPC, jump NLP, landing control and
lidar obstacle detection.
"""

from planner.approach import (
    ApproachPlan,
    ApproachQP,
    approach_map,
    build_approach_qp,
    plan_approach,
    predict_next_state,
)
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
from planner.params import (
    ApproachParams,
    GaitParams,
    PerceptionParams,
    RobotParams,
    SwingCurve,
)
from planner.perception import (
    Detection,
    ObstacleEstimate,
    ObstacleEstimator,
    ScanAnalysis,
    analyse_scan,
    detect_obstacle,
    sensor_in_world,
    synthetic_scan,
)

__all__ = [
    "ApproachParams",
    "ApproachPlan",
    "ApproachQP",
    "BodyState",
    "Detection",
    "ForceShapes",
    "GaitParams",
    "Obstacle",
    "ObstacleEstimate",
    "ObstacleEstimator",
    "PerceptionParams",
    "RobotParams",
    "ScanAnalysis",
    "StanceScalings",
    "StrideTrajectory",
    "SwingCurve",
    "analyse_scan",
    "approach_map",
    "build_approach_qp",
    "build_stride",
    "detect_obstacle",
    "nominal_touchdown_state",
    "periodic_bound",
    "plan_approach",
    "predict_next_state",
    "sensor_in_world",
    "synthetic_scan",
]
