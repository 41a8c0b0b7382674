"""The jump NLP composed from named constraint blocks and a registered objective.

:func:`build_jump_nlp` follows CasADi's section order: variables
(:mod:`planner.jump.variables`), dynamics (the closed-form stride of
:func:`planner.model.build_stride` on the symbols), path constraints and boundary
conditions (the blocks :func:`planner.jump.constraints.constraint_names` lists for the
parameters, in that order), and the objective (:mod:`planner.jump.costs`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.jump.constraints import (
    CONSTRAINTS,
    ConstraintBlock,
    ConstraintTerms,
    ObstacleSymbols,
    SampleGrid,
    constraint_names,
)
from planner.jump.costs import ObjectiveTerms, objective_for
from planner.jump.variables import (
    PARAMETERS,
    SYMBOLS,
    VARIABLE_NAMES,
    pack_parameters,
    unpack_parameters,
)
from planner.model import StanceScalings, build_stride
from planner.params import GaitParams, JumpParams, RobotParams

__all__ = ["JumpNLP", "build_jump_nlp", "pack_parameters"]


@dataclass
class JumpNLP:
    """The jump NLP as built, ready for inspection or for ``ca.nlpsol``.

    Attributes:
        x: Decision variables (α's scaled by ``force_scale_n``, T_air2, and an
            objective variable for the non-feasibility objectives).
        p: Parameters, laid out as :data:`planner.jump.variables.PARAMETERS`.
        f: Objective.
        blocks: The constraint blocks in order.
        lbx: Lower variable bounds.
        ubx: Upper variable bounds.
        force_scale_n: α = force_scale_n · x[:4].
        variable_names: Names of the entries of x.
    """

    x: Any
    p: Any
    f: Any
    blocks: list[ConstraintBlock]
    lbx: np.ndarray
    ubx: np.ndarray
    force_scale_n: float
    variable_names: tuple[str, ...]

    @property
    def g(self) -> Any:
        """All constraints stacked."""
        return ca.vertcat(*[b.expr for b in self.blocks])

    @property
    def lbg(self) -> np.ndarray:
        """Lower constraint bounds."""
        return np.concatenate([b.lower for b in self.blocks])

    @property
    def ubg(self) -> np.ndarray:
        """Upper constraint bounds."""
        return np.concatenate([b.upper for b in self.blocks])

    def problem(self) -> dict[str, Any]:
        """The dict ``ca.nlpsol`` takes."""
        return {"x": self.x, "p": self.p, "f": self.f, "g": self.g}

    def elastic_problem(self, weight: float = 1e3) -> tuple[dict[str, Any], tuple[np.ndarray, ...]]:
        """The same NLP with one elastic slack σ ≥ 0 on every constraint, and weight·σ added.

        lower − σ ≤ g ≤ upper + σ keeps every SQP subproblem feasible (a linearisation
        of the plain problem far from a solution often is not, and qpOASES then returns
        a useless step). For a feasible obstacle the minimum has σ = 0 and is a solution
        of the plain NLP; ``JumpPlanner`` checks the plain constraints afterwards.

        Returns:
            The nlpsol dict and (lbx, ubx, lbg, ubg) of the augmented problem.
        """
        sigma = type(self.x).sym("elastic_slack")
        g, lb, ub = self.g, self.lbg, self.ubg
        lo = np.flatnonzero(np.isfinite(lb)).tolist()
        hi = np.flatnonzero(np.isfinite(ub)).tolist()
        g_aug = ca.vertcat(g[lo] + sigma, g[hi] - sigma)
        lbg = np.concatenate([lb[lo], np.full(len(hi), -np.inf)])
        ubg = np.concatenate([np.full(len(lo), np.inf), ub[hi]])
        problem = {
            "x": ca.vertcat(self.x, sigma),
            "p": self.p,
            "f": self.f + weight * sigma,
            "g": g_aug,
        }
        lbx = np.concatenate([self.lbx, [0.0]])
        ubx = np.concatenate([self.ubx, [10.0]])
        return problem, (lbx, ubx, lbg, ubg)


def build_jump_nlp(
    robot: RobotParams = RobotParams(),
    gait: GaitParams = GaitParams(),
    params: JumpParams = JumpParams(),
    symbols: str = "MX",
) -> JumpNLP:
    """Formulate the jump NLP with symbolic state, obstacle and shapes.

    Args:
        robot: Robot parameters.
        gait: Running gait (timings); the jump's swing curves come from ``params``.
        params: Jump constraints and options.
        symbols: "MX" (vector expressions, what :class:`JumpPlanner` solves) or "SX"
            (scalar expressions, the same functions; see :data:`SYMBOLS`).

    Returns:
        The formulated :class:`JumpNLP`.
    """
    if symbols not in SYMBOLS:
        raise ValueError(f"symbols must be one of {tuple(SYMBOLS)}, got {symbols!r}")
    sym = SYMBOLS[symbols]
    jump_gait = params.jump_gait(gait)
    force_max = params.force_limit_n(robot)
    objective = objective_for(params)

    # Variables (α's scaled to order one).
    w = sym.sym("w", len(VARIABLE_NAMES))
    alphas = force_max * w[:4]
    scalings = StanceScalings(alphas[0], alphas[2], alphas[1], alphas[3])
    flight = w[4]
    mu = params.friction_coefficient
    lbx = [-mu, -mu, 0.0, 0.0, params.flight_time_bounds_s[0]]
    ubx = [mu, mu, 1.0, 1.0, params.flight_time_bounds_s[1]]
    names = list(VARIABLE_NAMES)
    extra = None
    if objective.variable is not None:
        extra = sym.sym("objective_variable")
        w = ca.vertcat(w, extra)
        names.append(objective.variable.name)
        lo, hi = objective.variable.bounds(params)
        lbx.append(lo)
        ubx.append(hi)

    # Parameters.
    p = sym.sym("p", PARAMETERS.size)
    par = unpack_parameters(p)
    bonus = extra if objective.raises_clearance else 0.0
    near, far = par.near_m, par.far_m
    obs = ObstacleSymbols(
        near_m=near,
        far_m=far,
        height_m=par.height_m + params.safety_margin_m + bonus,
        body_height_m=par.height_m + params.body_margin() + bonus,
        d1_m=near - 0.5 * params.window_m,
        d2_m=far + 0.5 * params.window_m,
        leg_d1_m=near - 0.5 * params.leg_window_m,
        leg_d2_m=far + 0.5 * params.leg_window_m,
        leg_lo_m=near - params.leg_pad_m,
        leg_hi_m=far + params.leg_pad_m,
    )

    # Dynamics: the closed-form stride.
    traj = build_stride(par.state, scalings, flight, robot, jump_gait, par.shapes)
    grid = SampleGrid.uniform(params.samples_per_phase)

    # Path constraints, boundary conditions, input limits: the named blocks.
    terms = ConstraintTerms(traj, grid, obs, params, scalings, par.shapes, force_max)
    blocks = [CONSTRAINTS[name](terms) for name in constraint_names(params)]

    # Objective.
    f, extra_blocks = objective.build(
        ObjectiveTerms(traj, scalings, par.shapes, force_max, par, extra, sym(0.0))
    )
    blocks += extra_blocks
    return JumpNLP(w, p, f, blocks, np.array(lbx), np.array(ubx), force_max, tuple(names))
