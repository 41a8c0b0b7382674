"""Approach adjustment: multiple-horizon MPC on the stride map (paper Sec. IV).

The state at the start of stride i is x_i = [d_i, v_i] (distance to the
obstacle, forward speed). A speed change Δv_i spread over the stride gives the
average speed v_i + Δv_i/2, so with the nominal stride period T* (eq. 2)

    x_{i+1} = A x_i + B Δv_i,   A = [[1, −T*], [0, 1]],   B = [−T*/2, 1]ᵀ.

For a horizon of N strides the MPC problem is (eq. 6)

    c(N) = min (x_N − x_N^d)ᵀ Q_F (x_N − x_N^d) + (1/N) Σ_{i<N} r_i Δv_i²
    s.t.  x̲_N ≤ x_N ≤ x̄_N,   v̲ ≤ v_i ≤ v̄ (i = 1…N),   |Δv_i| ≤ β v_i (i = 0…N−1),

with x_N^d the middle of the goal box (eq. 5) and c(N) = ∞ when infeasible.
The paper prints the input sum twice in (6); it is one term (printing it
twice would only double the weights, and (7) defines one set of r_i).

Weights (eq. 7): r_i = max(μ^{i−(N−1)}, μ_min). The exponent i − (N−1) is ≤ 0,
so r_{N−1} = 1 for the last stride before the jump and the weights fall
towards the start. The text asks for 0 < μ_min < μ < 1, but with μ < 1 the
weights would *grow* away from the obstacle, the opposite of the stated aim
("penalize gait changes which happen closer to the obstacle"). Table I's
μ = 1.1 > 1 does what the text intends, so it is the default here; the
parameter check only demands 0 < μ_min < μ.

The states are condensed out: the decision vector is z = (Δv_0 … Δv_{N−1})
and every predicted state is affine in z and in (d0, v0). The Hessian and the
constraint matrix depend only on N and the parameters, so one PIQP dense
workspace per horizon is set up once; later calls only update the gradient
and the bounds (:class:`HorizonWorkspace`).

Horizon search (Sec. IV-B): ``"exhaustive"`` evaluates every N that the
speed limits allow (eq. 8), ``"window"`` only N̂ − 1, N̂, N̂ + 1 with
N̂ = round((d0 − d_F^d)/(v0 T*)) (eq. 9), and the default ``"estimate"``
starts from that window and extends it until it brackets the optimum (the
bare window is not enough on our Fig. 4 grid; see :func:`plan_approach`).

Eq. (8) as printed divides by the goal-box speeds v̲_F, v̄_F; that is not a
bound on N when the intermediate speeds may exceed them (v̄ = 4 > v̄_F = 3.2
in Table I): starting at 4 m/s, 8 m away, N = 6 is feasible although (8)
asks N ≥ 7. We therefore write (8) with T* and bound the speed of every
stride by what the limits and β allow from v0 forwards and towards the goal
box backwards; the resulting range contains every feasible N (checked
against brute force in the tests).

Modules: :mod:`~planner.approach.qp` (the condensed QP and its per-horizon
template), :mod:`~planner.approach.workspace` (the PIQP workspaces),
:mod:`~planner.approach.reach` (the horizon range and estimate),
:mod:`~planner.approach.decision` (the multiple-horizon search and the approach map)
and :mod:`~planner.approach.plan` (the result).
"""

from planner.approach.decision import SEARCHES, approach_map, plan_approach
from planner.approach.plan import ApproachPlan, predict_next_state
from planner.approach.qp import ApproachQP, build_approach_qp, input_weights
from planner.approach.reach import (
    estimate_horizon,
    horizon_possible,
    horizon_range,
    paper_horizon_bounds,
)
from planner.approach.workspace import (
    FEASIBILITY_TOL,
    PIQP_EPS_ABS,
    PIQP_EPS_GAP,
    PIQP_EPS_REL,
    HorizonSolution,
    HorizonWorkspace,
    workspace,
)

__all__ = [
    "FEASIBILITY_TOL",
    "PIQP_EPS_ABS",
    "PIQP_EPS_GAP",
    "PIQP_EPS_REL",
    "SEARCHES",
    "ApproachPlan",
    "ApproachQP",
    "HorizonSolution",
    "HorizonWorkspace",
    "approach_map",
    "build_approach_qp",
    "estimate_horizon",
    "horizon_possible",
    "horizon_range",
    "input_weights",
    "paper_horizon_bounds",
    "plan_approach",
    "predict_next_state",
    "workspace",
]
