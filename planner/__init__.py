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
from planner.jump import (
    JumpPlanner,
    JumpSolution,
    PlannerError,
    TouchdownPrediction,
    build_jump_nlp,
    predict_touchdown_state,
)
from planner.kinematics import knee_offset, leg_fk, leg_ik
from planner.landing import LandingProfile, impact_angular_momentum, plan_landing
from planner.model import (
    BodyState,
    ForceShapes,
    Obstacle,
    StanceScalings,
    StrideTrajectory,
    build_stride,
    nominal_touchdown_state,
    periodic_bound,
    stance_shape_value,
)
from planner.params import (
    ApproachParams,
    GaitParams,
    JumpParams,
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
from planner.pipeline import JUMP_PLANNERS, PlanStatus, RunningJumpPlan, plan_running_jump
from planner.tuned import Defaults, Preset, paper_defaults, robot_defaults

__all__ = [
    "JUMP_PLANNERS",
    "ApproachParams",
    "ApproachPlan",
    "ApproachQP",
    "BodyState",
    "Defaults",
    "Detection",
    "ForceShapes",
    "GaitParams",
    "JumpParams",
    "JumpPlanner",
    "JumpSolution",
    "LandingProfile",
    "Obstacle",
    "ObstacleEstimate",
    "ObstacleEstimator",
    "PerceptionParams",
    "PlanStatus",
    "PlannerError",
    "Preset",
    "RobotParams",
    "RunningJumpPlan",
    "ScanAnalysis",
    "StanceScalings",
    "StrideTrajectory",
    "SwingCurve",
    "TouchdownPrediction",
    "analyse_scan",
    "approach_map",
    "build_approach_qp",
    "build_jump_nlp",
    "build_stride",
    "detect_obstacle",
    "impact_angular_momentum",
    "knee_offset",
    "leg_fk",
    "leg_ik",
    "nominal_touchdown_state",
    "paper_defaults",
    "periodic_bound",
    "plan_approach",
    "plan_landing",
    "plan_running_jump",
    "predict_next_state",
    "predict_touchdown_state",
    "robot_defaults",
    "sensor_in_world",
    "stance_shape_value",
    "synthetic_scan",
]
