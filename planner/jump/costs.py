"""Objectives of the jump NLP, as a registry (``JumpParams.objective`` names one).

Each :class:`Objective` says whether it needs an objective variable (its name, bounds
and cold-start value), whether that variable raises the obstacle's clearance height
(the "max_clearance" bonus), and builds its expression (and any epigraph rows) from the
formulated stride. :func:`register` adds one; :data:`OBJECTIVES` holds them by name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.jump.constraints import ConstraintBlock, _block, constraint_32_vertical_force
from planner.jump.variables import ParameterSymbols
from planner.model import ForceShapes, StanceScalings, StrideTrajectory
from planner.params import JumpParams


@dataclass(frozen=True)
class ObjectiveVariable:
    """The extra decision variable of an objective.

    Attributes:
        name: Its name in ``JumpNLP.variable_names``.
        bounds: (lower, upper) from the jump parameters.
        cold_start: Its value in the cold guesses.
    """

    name: str
    bounds: Callable[[JumpParams], tuple[float, float]]
    cold_start: float


@dataclass(frozen=True)
class ObjectiveTerms:
    """What an objective's builder is given."""

    traj: StrideTrajectory
    scalings: StanceScalings
    shapes: ForceShapes
    force_max_n: float
    parameters: ParameterSymbols
    variable: Any  # the objective variable, or None
    zero: Any  # a symbolic zero of the NLP's symbol type


@dataclass(frozen=True)
class Objective:
    """One objective of the jump NLP.

    Attributes:
        name: The ``JumpParams.objective`` value.
        description: One line for the studio and the docs.
        build: Terms → (objective expression, extra constraint blocks).
        variable: Its objective variable, or None.
        raises_clearance: The variable is added to the clearance heights (max_clearance).
    """

    name: str
    description: str
    build: Callable[[ObjectiveTerms], tuple[Any, list[ConstraintBlock]]]
    variable: ObjectiveVariable | None = None
    raises_clearance: bool = False


OBJECTIVES: dict[str, Objective] = {}


def register(objective: Objective) -> Objective:
    """Add ``objective`` to :data:`OBJECTIVES` (by its name) and return it."""
    OBJECTIVES[objective.name] = objective
    return objective


def objective_for(params: JumpParams) -> Objective:
    """The registered objective ``params.objective`` names."""
    try:
        return OBJECTIVES[params.objective]
    except KeyError:
        raise ValueError(
            f"objective must be one of {tuple(OBJECTIVES)}, got {params.objective!r}"
        ) from None


def _feasibility(terms: ObjectiveTerms) -> tuple[Any, list[ConstraintBlock]]:
    return terms.zero, []


def _min_peak_force(terms: ObjectiveTerms) -> tuple[Any, list[ConstraintBlock]]:
    """Min s subject to s ≥ α_z^j max β^j / F_max (the epigraph of the largest peak)."""
    peaks = (
        constraint_32_vertical_force(terms.scalings, terms.shapes, terms.force_max_n).expr
        / terms.force_max_n
    )
    block = _block("objective", "peak force epigraph", [terms.variable - peaks], 0.0, np.inf)
    return terms.variable, [block]


def _nominal_landing(terms: ObjectiveTerms) -> tuple[Any, list[ConstraintBlock]]:
    """((θ(t4) − θ*) / 0.1)² + (θ̇(t4) − θ̇*)².

    The start is a front touchdown of the bound and so is the landing: land in the target
    pitch and pitch rate (the start's by default; the bound's when the jump starts off
    it), scaled by the landing pitch bound and 1 rad/s.
    """
    end = terms.traj.final_state()
    par = terms.parameters
    f = ((end[2] - par.landing_pitch_rad) / 0.1) ** 2 + (end[5] - par.landing_pitch_rate_radps) ** 2
    return f, []


def _max_clearance(terms: ObjectiveTerms) -> tuple[Any, list[ConstraintBlock]]:
    """Max b: the clearance bonus b added to the obstacle (in centimetres)."""
    return -terms.variable / 0.01, []


register(Objective("none", "the paper's feasibility problem (Sec. V-C)", _feasibility))
register(
    Objective(
        "min_peak_force",
        "least largest vertical force scaling",
        _min_peak_force,
        ObjectiveVariable("peak_force_scaled", lambda p: (0.0, 1.0), 1.0),
    )
)
register(
    Objective(
        "max_clearance",
        "largest extra clearance over the obstacle",
        _max_clearance,
        ObjectiveVariable("clearance_bonus_m", lambda p: (0.0, p.max_clearance_bonus_m), 0.0),
        raises_clearance=True,
    )
)
register(
    Objective(
        "nominal_landing",
        "land in the pitch and pitch rate of the bound's touchdown",
        _nominal_landing,
    )
)
