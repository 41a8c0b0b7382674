"""Jump trajectory generation by constrained nonlinear programming (Sec. V-C, Table II).

The decision variables are the four force scalings α_x^f, α_x^h, α_z^f, α_z^h
of the Bézier stance forces and the jumping flight time T_air2. The stride
from front touchdown to landing comes in closed form from
:func:`planner.model.build_stride` evaluated on CasADi symbols, so every
constraint is an explicit expression of the decision variables and of the
NLP *parameters* (initial state, obstacle faces and height, the 32 force-shape
coefficients): a new obstacle, a new start state or a shape edited in the
studio needs no rebuild.

The package follows TOWR's split:

- :mod:`~planner.jump.variables`: the decision vector and the named parameter layout;
- :mod:`~planner.jump.constraints`: one function per row of Table II;
- :mod:`~planner.jump.costs`: the registry of objectives;
- :mod:`~planner.jump.formulation`: the NLP from the constraint names and the objective;
- :mod:`~planner.jump.build`: the NLP's CasADi solvers, built once per parameter set;
- :mod:`~planner.jump.solver`: :class:`JumpPlanner` (solve, refine), with
  :mod:`~planner.jump.starts` its multi-start;
- :mod:`~planner.jump.table`: the warm-start table of its first start;
- :mod:`~planner.jump.verify`: the fine-grid clearance check;
- :mod:`~planner.jump.solution` and :mod:`~planner.jump.prediction`.
"""

from planner.jump.build import BUILD_PROGRESS
from planner.jump.constraints import (
    AERIAL_1,
    AERIAL_2,
    CONSTRAINTS,
    FRONT_STANCE,
    HIND_STANCE,
    ConstraintBlock,
    ConstraintTerms,
    ObstacleSymbols,
    SampleGrid,
    clearance_profile,
    constraint_22_pitch,
    constraint_23_front_foot_clearance,
    constraint_24_hind_foot_clearance,
    constraint_25_front_foot_past,
    constraint_26_hind_foot_past,
    constraint_27_front_liftoff_shoulder,
    constraint_28_hind_touchdown_shoulder,
    constraint_29_hind_liftoff_shoulder,
    constraint_30_landing_pitch,
    constraint_31_landing_foot,
    constraint_32_vertical_force,
    constraint_33_friction,
    constraint_body_clearance,
    constraint_legs_clearance,
    constraint_names,
    logistic,
    segment_in_slab,
)
from planner.jump.costs import OBJECTIVES, Objective, register
from planner.jump.formulation import JumpNLP, build_jump_nlp
from planner.jump.prediction import TouchdownPrediction, predict_touchdown_state
from planner.jump.solution import JumpSolution
from planner.jump.solver import CASADI_LOCK, JumpPlanner, PlannerError
from planner.jump.starts import COLD_GUESSES, POLISH_VIOLATION
from planner.jump.variables import (
    N_SHAPE,
    PARAMETERS,
    STATE_SLICE,
    SYMBOLS,
    VARIABLE_NAMES,
    ParameterLayout,
    pack_parameters,
    unpack_parameters,
)
from planner.jump.verify import box_clearance, clearance_at_times
from planner.model import (  # re-exported as before the split (tests and benches use them)
    FRONT,
    HIND,
    BodyState,
    ForceShapes,
    Obstacle,
    StanceScalings,
    StrideTrajectory,
    build_stride,
    nominal_touchdown_state,
)
from planner.params import GaitParams, JumpParams, RobotParams

__all__ = [
    "AERIAL_1",
    "AERIAL_2",
    "BUILD_PROGRESS",
    "CASADI_LOCK",
    "COLD_GUESSES",
    "CONSTRAINTS",
    "FRONT",
    "FRONT_STANCE",
    "HIND",
    "HIND_STANCE",
    "N_SHAPE",
    "OBJECTIVES",
    "PARAMETERS",
    "POLISH_VIOLATION",
    "STATE_SLICE",
    "SYMBOLS",
    "VARIABLE_NAMES",
    "BodyState",
    "ConstraintBlock",
    "ConstraintTerms",
    "ForceShapes",
    "GaitParams",
    "JumpNLP",
    "JumpParams",
    "JumpPlanner",
    "JumpSolution",
    "Objective",
    "Obstacle",
    "ObstacleSymbols",
    "ParameterLayout",
    "PlannerError",
    "RobotParams",
    "SampleGrid",
    "StanceScalings",
    "StrideTrajectory",
    "TouchdownPrediction",
    "box_clearance",
    "build_jump_nlp",
    "build_stride",
    "clearance_at_times",
    "clearance_profile",
    "constraint_22_pitch",
    "constraint_23_front_foot_clearance",
    "constraint_24_hind_foot_clearance",
    "constraint_25_front_foot_past",
    "constraint_26_hind_foot_past",
    "constraint_27_front_liftoff_shoulder",
    "constraint_28_hind_touchdown_shoulder",
    "constraint_29_hind_liftoff_shoulder",
    "constraint_30_landing_pitch",
    "constraint_31_landing_foot",
    "constraint_32_vertical_force",
    "constraint_33_friction",
    "constraint_body_clearance",
    "constraint_legs_clearance",
    "constraint_names",
    "logistic",
    "nominal_touchdown_state",
    "pack_parameters",
    "predict_touchdown_state",
    "register",
    "segment_in_slab",
    "unpack_parameters",
]
