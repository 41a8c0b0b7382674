"""Frozen, validated parameter sets of the planner, each default citing its source.

Every dataclass here checks its fields in ``__post_init__`` and raises
:class:`ValueError` naming the field, the offending value and the allowed
range. Sources: "Sec. X" / "Table I" refer to the paper (Park, Wensing, Kim,
"Online Planning for Autonomous Running Jumps Over Obstacles in High-Speed
Quadrupeds", RSS 2015); "estimate" values are ours, explained in
``assets/cheetah2/README.md``.

Modules by concept: :mod:`~planner.params.checks` (the validation helpers),
:mod:`~planner.params.robot` (robot and gait), :mod:`~planner.params.approach`,
:mod:`~planner.params.perception` and :mod:`~planner.params.jump`; every name is
importable from :mod:`planner.params`.
"""

from planner.params.approach import ApproachParams
from planner.params.checks import check_finite, check_positive, check_range, check_vector
from planner.params.jump import (
    JUMP_OBJECTIVES,
    JUMP_QP_SOLVERS,
    JUMP_SOLVERS,
    JUMP_SWING_FRONT,
    JUMP_SWING_HIND,
    Choice,
    JumpObjective,
    JumpParams,
    JumpQPSolver,
    JumpSolver,
)
from planner.params.perception import PerceptionParams
from planner.params.robot import (
    GRAVITY_MPS2,
    SHAPE_FALL,
    SHAPE_RISE,
    GaitParams,
    RobotParams,
    SwingCurve,
)

__all__ = [
    "GRAVITY_MPS2",
    "JUMP_OBJECTIVES",
    "JUMP_QP_SOLVERS",
    "JUMP_SOLVERS",
    "JUMP_SWING_FRONT",
    "JUMP_SWING_HIND",
    "SHAPE_FALL",
    "SHAPE_RISE",
    "ApproachParams",
    "Choice",
    "GaitParams",
    "JumpObjective",
    "JumpParams",
    "JumpQPSolver",
    "JumpSolver",
    "PerceptionParams",
    "RobotParams",
    "SwingCurve",
    "check_finite",
    "check_positive",
    "check_range",
    "check_vector",
]
