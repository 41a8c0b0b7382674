"""Jump trajectory generation by constrained nonlinear programming (Sec. V-C, Table II).

The decision variables are the four force scalings α_x^f, α_x^h, α_z^f, α_z^h
of the Bézier stance forces and the jumping flight time T_air2. The stride
from front touchdown to landing comes in closed form from
:func:`planner.model.build_stride` evaluated on CasADi symbols, so every
constraint is an explicit expression of the decision variables and of the
NLP *parameters* (initial state, obstacle faces and height, the 32 force-shape
coefficients): a new obstacle, a new start state or a shape edited in the
studio needs no rebuild.

The formulation follows TOWR's habit: each row of Table II (our
reconstruction, see ``DESIGN.md``) is one function returning a
:class:`ConstraintBlock`, and :func:`build_jump_nlp` composes them, in
CasADi's section order (variables, dynamics, path constraints, boundary
conditions, objective). :class:`JumpPlanner` builds the NLP once and solves
it many times, warm-started from its last solution.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from planner.clock import MODELLED, ComputeClock
from planner.model import (
    FRONT,
    HIND,
    BodyState,
    ForceShapes,
    Obstacle,
    StanceScalings,
    StrideTrajectory,
    body_point,
    build_stride,
    nominal_touchdown_state,
    shoulder_position,
    touchdown_offset_x,
)
from planner.params import (
    GaitParams,
    JumpParams,
    RobotParams,
    check_range,
    check_vector,
)

# Pieces of the stride (see planner.model.PIECES) and the phase each belongs to.
FRONT_STANCE, AERIAL_1, HIND_STANCE, AERIAL_2 = (0, 1), (2,), (3, 4), (5,)
VARIABLE_NAMES = ("alpha_x_front", "alpha_x_hind", "alpha_z_front", "alpha_z_hind", "flight_time_s")
STATE_SLICE = slice(0, 6)
N_SHAPE = 32  # 4 channels × (rise, fall) × 4 cubic coefficients
# The NLP's symbols. With MX each piece's constraint samples are one vector expression (the
# stride's Bézier algebra and the sample bases are matrix products), so CasADi's virtual
# machine steps once per vector operation instead of once per scalar (SX: 315 000
# instructions for the Jacobian of the 1863 rows). Measured on the loop's planner (10
# goal-box cases, same iterations): Jacobian 2.13 -> 0.89 ms a call, full solve 120 -> 61 ms
# median, in-flight refine 53 -> 30 ms, build and warm-up 9.9 -> 1.9 s.
SYMBOLS = {"MX": ca.MX, "SX": ca.SX}


class PlannerError(RuntimeError):
    """A broken call into the jump solver (not an infeasible obstacle, which is a status)."""


# --------------------------------------------------------------------------- obstacle profile


def logistic(u: Any) -> Any:
    """Logistic function 1 / (1 + e^(−u)), written with tanh so it never overflows."""
    tanh = ca.tanh if isinstance(u, ca.SX | ca.MX) else np.tanh
    return 0.5 * (1.0 + tanh(0.5 * u))


def clearance_profile(x: Any, height: Any, d1: Any, d2: Any, sharpness: float) -> Any:
    """Desired clearance height h_obs(x) = h0 σ(x − d1) σ(d2 − x) (eq. 34).

    Args:
        x: Horizontal positions (numbers or CasADi expressions).
        height: h0 with the safety margin already added.
        d1: Rise position (near face minus w0/2).
        d2: Fall position (far face plus w0/2).
        sharpness: σ of the logistic functions, 1/m.

    Returns:
        h_obs at x.
    """
    return height * logistic(sharpness * (x - d1)) * logistic(sharpness * (d2 - x))


# --------------------------------------------------------------------------- blocks


@dataclass(frozen=True)
class ConstraintBlock:
    """One row of Table II: expressions g with lower ≤ g ≤ upper.

    Attributes:
        number: The constraint's number in Table II ("22" … "33"), or a name
            for the ones we add ("body", "objective").
        name: Short description.
        expr: CasADi column of constraint expressions (MX, or SX if built so).
        lower: Lower bounds, one per row.
        upper: Upper bounds, one per row.
    """

    number: str
    name: str
    expr: Any
    lower: np.ndarray
    upper: np.ndarray

    @property
    def size(self) -> int:
        """Number of rows."""
        return int(self.expr.shape[0])


def _block(number: str, name: str, rows: Sequence[Any], lower: Any, upper: Any) -> ConstraintBlock:
    expr = ca.vertcat(*[ca.vec(r) for r in rows])
    n = int(expr.shape[0])
    return ConstraintBlock(
        number, name, expr, np.broadcast_to(lower, n).astype(float), np.broadcast_to(upper, n)
    )


@dataclass(frozen=True)
class SampleGrid:
    """Normalised sample times s ∈ [0, 1] on each of the six stride pieces.

    Stance phases are split at mid-stance into two pieces, so each half gets
    half of the phase's samples.
    """

    per_piece: tuple[np.ndarray, ...]

    @classmethod
    def uniform(cls, samples_per_phase: int) -> SampleGrid:
        """``samples_per_phase`` intervals per gait phase, both ends included."""
        half = max(2, math.ceil(samples_per_phase / 2))
        counts = (half, half, samples_per_phase, half, half, samples_per_phase)
        return cls(tuple(np.linspace(0.0, 1.0, n + 1) for n in counts))


@dataclass(frozen=True)
class ObstacleSymbols:
    """The obstacle as it enters the constraints: window edges and clearance height."""

    near_m: Any  # near face x in the world
    far_m: Any  # far face x in the world
    height_m: Any  # sensed height + safety margin (+ the max-clearance bonus), for the feet
    body_height_m: Any  # sensed height + the body's safety margin (+ the bonus)
    d1_m: Any  # h_obs rise (eq. 34)
    d2_m: Any  # h_obs fall (eq. 34)
    leg_d1_m: Any = None  # h_obs rise for knees and links (narrower window)
    leg_d2_m: Any = None  # h_obs fall for knees and links
    leg_lo_m: Any = None  # slab of the link check: near face − link radius
    leg_hi_m: Any = None  # far face + link radius


def constraint_22_pitch(
    traj: StrideTrajectory, grid: SampleGrid, params: JumpParams
) -> ConstraintBlock:
    """(22) |θ(t)| ≤ Θ for 0 ≤ t ≤ t4: no excessive torso oscillation."""
    rows = [traj.sample_state(k, s)[2] for k, s in enumerate(grid.per_piece)]
    return _block("22", "pitch bound", rows, -params.max_pitch_rad, params.max_pitch_rad)


def _foot_clearance(
    traj: StrideTrajectory,
    pieces: Sequence[int],
    grid: SampleGrid,
    leg: str,
    obs: ObstacleSymbols,
    params: JumpParams,
    drop_last: bool,
) -> list[Any]:
    rows = []
    for k in pieces:
        s = grid.per_piece[k]
        if drop_last and k == pieces[-1]:
            s = s[:-1]  # the front foot meets the ground at t4 by (31)
        x, z = traj.sample_foot(k, s, leg)
        rows.append(
            z
            - clearance_profile(x, obs.height_m, obs.d1_m, obs.d2_m, params.sigmoid_sharpness_per_m)
        )
    return rows


def constraint_23_front_foot_clearance(
    traj: StrideTrajectory, grid: SampleGrid, obs: ObstacleSymbols, params: JumpParams
) -> ConstraintBlock:
    """(23) z_foot,f(t) ≥ h_obs(x_foot,f(t)) for t1 ≤ t < t4: the front foot does not trip.

    The landing instant t4 itself is left out: there (31) puts the front foot
    on the ground, where h_obs is positive (if tiny) past the obstacle.
    """
    rows = _foot_clearance(
        traj, (*AERIAL_1, *HIND_STANCE, *AERIAL_2), grid, FRONT, obs, params, True
    )
    return _block("23", "front foot clearance", rows, 0.0, np.inf)


def constraint_24_hind_foot_clearance(
    traj: StrideTrajectory, grid: SampleGrid, obs: ObstacleSymbols, params: JumpParams
) -> ConstraintBlock:
    """(24) z_foot,h(t) ≥ h_obs(x_foot,h(t)) for t3 ≤ t ≤ t4: the hind foot does not trip."""
    rows = _foot_clearance(traj, AERIAL_2, grid, HIND, obs, params, False)
    return _block("24", "hind foot clearance", rows, 0.0, np.inf)


def constraint_25_front_foot_past(
    traj: StrideTrajectory, grid: SampleGrid, obs: ObstacleSymbols
) -> ConstraintBlock:
    """(25) x_foot,f(t4) ≥ d2: the front foot lands past the obstacle window."""
    x, _ = traj.sample_foot(5, np.array([1.0]), FRONT)
    return _block("25", "front foot lands past d2", [x - obs.d2_m], 0.0, np.inf)


def constraint_26_hind_foot_past(
    traj: StrideTrajectory, grid: SampleGrid, obs: ObstacleSymbols
) -> ConstraintBlock:
    """(26) x_foot,h(t4) ≥ d2: the hind foot is past the obstacle window at landing."""
    x, _ = traj.sample_foot(5, np.array([1.0]), HIND)
    return _block("26", "hind foot past d2", [x - obs.d2_m], 0.0, np.inf)


def _shoulder_z(traj: StrideTrajectory, piece: int, leg: str) -> Any:
    p = traj.pieces[piece]
    return shoulder_position(p.x[-1], p.z[-1], p.pitch[-1], leg, traj.robot)[1]


def constraint_27_front_liftoff_shoulder(
    traj: StrideTrajectory, params: JumpParams
) -> ConstraintBlock:
    """(27) z_min ≤ z_shoulder,f(t1) ≤ z_max: front leg workspace at lift-off."""
    lo, hi = params.shoulder_height_bounds_m
    return _block("27", "front shoulder at t1", [_shoulder_z(traj, 1, FRONT)], lo, hi)


def constraint_28_hind_touchdown_shoulder(
    traj: StrideTrajectory, params: JumpParams
) -> ConstraintBlock:
    """(28) z_min^h ≤ z_shoulder,h(t2) ≤ z_max^h: the hind leg reaches the ground at t2."""
    lo, hi = params.hind_touchdown_shoulder_bounds_m
    return _block("28", "hind shoulder at t2", [_shoulder_z(traj, 2, HIND)], lo, hi)


def constraint_29_hind_liftoff_shoulder(
    traj: StrideTrajectory, params: JumpParams
) -> ConstraintBlock:
    """(29) z_min ≤ z_shoulder,h(t3) ≤ z_max: hind leg workspace at lift-off."""
    lo, hi = params.shoulder_height_bounds_m
    return _block("29", "hind shoulder at t3", [_shoulder_z(traj, 4, HIND)], lo, hi)


def constraint_30_landing_pitch(traj: StrideTrajectory, params: JumpParams) -> ConstraintBlock:
    """(30) θ_min ≤ θ(t4) ≤ θ_max: landing pitch."""
    lo, hi = params.landing_pitch_bounds_rad
    return _block("30", "landing pitch", [traj.final_state()[2]], lo, hi)


def constraint_31_landing_foot(traj: StrideTrajectory) -> ConstraintBlock:
    """(31) z_shoulder,f(t4) = −z̃_f: the front foot meets the ground at t4."""
    z_tilde = traj.gait.swing_front.z_m[-1]
    return _block(
        "31", "front foot on the ground at t4", [_shoulder_z(traj, 5, FRONT)], -z_tilde, -z_tilde
    )


def _shape_peak(shape: tuple[Any, Any]) -> Any:
    """Largest coefficient of a rise/fall shape: the force peak per unit α (convex hull)."""
    return ca.mmax(ca.vertcat(shape[0], shape[1]))


def constraint_32_vertical_force(
    scalings: StanceScalings, shapes: ForceShapes, force_max_n: float
) -> ConstraintBlock:
    """(32) 0 ≤ α_z^j ≤ F_max, j ∈ {f, h}.

    Written as 0 ≤ α_z^j · max_k β_k^j ≤ F_max: with the paper's shape
    (peak coefficient 1) this is (32) itself; for an edited shape the convex
    hull of its Bézier coefficients bounds the force peak.
    """
    rows = [
        scalings.alpha_z_front * _shape_peak(shapes.front_z),
        scalings.alpha_z_hind * _shape_peak(shapes.hind_z),
    ]
    return _block("32", "vertical force limit", rows, 0.0, force_max_n)


def constraint_33_friction(scalings: StanceScalings, params: JumpParams) -> ConstraintBlock:
    """(33) |α_x^j| ≤ μ α_z^j, j ∈ {f, h}: the friction cone (exact for a common shape)."""
    mu = params.friction_coefficient
    rows = []
    for ax, az in (
        (scalings.alpha_x_front, scalings.alpha_z_front),
        (scalings.alpha_x_hind, scalings.alpha_z_hind),
    ):
        rows += [mu * az - ax, mu * az + ax]
    return _block("33", "friction cone", rows, 0.0, np.inf)


def constraint_body_clearance(
    traj: StrideTrajectory, grid: SampleGrid, obs: ObstacleSymbols, params: JumpParams
) -> ConstraintBlock:
    """(body) The torso's lower edge stays above h_obs over the obstacle, 0 ≤ t ≤ t4.

    The paper checks only the feet. The lower edge is a straight segment, so
    over the box [x_near, x_far] its lowest point is at one of the two faces
    or at a corner: at every sample we take the edge's points at
    x = clamp(x_near) and x = clamp(x_far) (clamped to the edge's extent) and
    require z ≥ h_obs(x) there — exact for the edge, up to the time sampling.
    """
    half_l, half_h = 0.5 * traj.robot.body_length_m, 0.5 * traj.robot.body_height_m
    rows = []
    for k, s in enumerate(grid.per_piece):
        x, z, th = traj.sample_state(k, s)[:3]
        bx, bz = body_point(x, z, th, (0.0, -half_h))
        cos, sin = ca.cos(th), ca.sin(th)
        for face in (obs.near_m, obs.far_m):
            lam = ca.fmin(ca.fmax((face - bx) / cos, -half_l), half_l)
            px, pz = bx + lam * cos, bz + lam * sin
            rows.append(
                pz
                - clearance_profile(
                    px, obs.body_height_m, obs.d1_m, obs.d2_m, params.sigmoid_sharpness_per_m
                )
            )
    return _block("body", "body clearance", rows, 0.0, np.inf)


def knee_offset(dx: Any, dz: Any, robot: RobotParams, backward: bool = True) -> tuple[Any, Any]:
    """Knee position relative to the hip for a foot at (dx, dz) from the hip (2-link IK).

    With thigh l1, shank l2 and d = |p| the hip-foot distance, the knee lies at
    a = (l1² − l2² + d²) / (2d) along p̂ and h = √(l1² − a²) off it:
    knee = a p̂ + s h (p_z, −p_x)/d, s = +1 for a knee that points backward
    (behind the hip-foot line; for l1 = l2 = l this is p/2 + √(l² − d²/4) (p_z, −p_x)/d).
    The construction commutes with rotations, so a world-aligned offset gives
    the world-aligned knee directly (rotating into the body frame by −θ and back
    changes nothing). d is clipped to the reachable annulus, as the
    simulator's IK (``sim.model.leg_ik``) clips its target.

    Args:
        dx: Foot minus hip, x (numbers, arrays or CasADi expressions).
        dz: Foot minus hip, z.
        robot: Link lengths.
        backward: The knee points backward (the sim's ``knee_sign`` +1).

    Returns:
        (x, z) of the knee relative to the hip.
    """
    sym = isinstance(dx, ca.SX | ca.MX) or isinstance(dz, ca.SX | ca.MX)
    sqrt, fmin, fmax = (ca.sqrt, ca.fmin, ca.fmax) if sym else (np.sqrt, np.minimum, np.maximum)
    l1, l2 = robot.thigh_length_m, robot.shank_length_m
    d = fmin(fmax(sqrt(dx * dx + dz * dz), abs(l1 - l2) + 1e-6), l1 + l2 - 1e-6)
    a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d)
    h = sqrt(fmax(l1 * l1 - a * a, 1e-8))  # floored: √ has no derivative at 0 (NaN Hessian)
    s = 1.0 if backward else -1.0
    return (a * dx + s * h * dz) / d, (a * dz - s * h * dx) / d


def leg_points(
    hip: tuple[Any, Any], foot: tuple[Any, Any], robot: RobotParams, backward: bool = True
) -> dict[str, tuple[Any, Any]]:
    """World (x, z) of the knee and of the thigh's and shank's mid-points of one leg pair."""
    (xs, zs), (xf, zf) = hip, foot
    kx, kz = knee_offset(xf - xs, zf - zs, robot, backward)
    knee = (xs + kx, zs + kz)
    return {
        "knee": knee,
        "thigh_mid": (xs + 0.5 * kx, zs + 0.5 * kz),
        "shank_mid": (0.5 * (knee[0] + xf), 0.5 * (knee[1] + zf)),
    }


def segment_in_slab(
    a: tuple[Any, Any], b: tuple[Any, Any], x_lo: Any, x_hi: Any
) -> list[tuple[Any, Any]]:
    """The two ends of the part of segment a→b that lies in the slab x_lo ≤ x ≤ x_hi.

    With x(λ) = a_x + λ (b_x − a_x), the ends are at λ = clamp((x_lo − a_x)/Δx)
    and clamp((x_hi − a_x)/Δx), clamped to [0, 1]. A straight link's lowest
    point over the slab is one of them, so checking both is exact. A link that
    never enters the slab gives an end point outside it (where h_obs ≈ 0); a
    vertical one (Δx → 0) gives its two end points.
    """
    sym = any(isinstance(v, ca.SX | ca.MX) for v in (*a, *b))
    fmin, fmax = (ca.fmin, ca.fmax) if sym else (np.minimum, np.maximum)
    dx, dz = b[0] - a[0], b[1] - a[1]
    if sym:
        dx_safe = ca.if_else(ca.fabs(dx) < 1e-9, 1e-9, dx)
    else:
        dx_safe = np.where(np.abs(dx) < 1e-9, 1e-9, dx)
    out = []
    for edge in (x_lo, x_hi):
        lam = fmin(fmax((edge - a[0]) / dx_safe, 0.0), 1.0)
        out.append((a[0] + lam * dx, a[1] + lam * dz))
    return out


def _leg_clearance(
    traj: StrideTrajectory,
    pieces: Sequence[int],
    grid: SampleGrid,
    leg: str,
    obs: ObstacleSymbols,
    params: JumpParams,
) -> list[Any]:
    backward = params.front_knee_backward if leg == FRONT else params.hind_knee_backward
    rows = []
    for k in pieces:
        s = grid.per_piece[k]
        hip, foot = traj.sample_shoulder(k, s, leg), traj.sample_foot(k, s, leg)
        knee = leg_points(hip, foot, traj.robot, backward)["knee"]
        points = [knee]
        for a, b in ((hip, knee), (knee, foot)):
            points += segment_in_slab(a, b, obs.leg_lo_m, obs.leg_hi_m)
        for x, z in points:
            rows.append(
                z
                - clearance_profile(
                    x, obs.height_m, obs.leg_d1_m, obs.leg_d2_m, params.sigmoid_sharpness_per_m
                )
            )
    return rows


def constraint_legs_clearance(
    traj: StrideTrajectory, grid: SampleGrid, obs: ObstacleSymbols, params: JumpParams
) -> ConstraintBlock:
    """(legs) Knees, thighs and shanks stay above h_obs while their leg is in flight.

    The paper checks only the feet, but a tucked foot folds the leg and can put
    the knee far below it. With H the hip (shoulder), F the swing foot and K
    the knee (:func:`knee_offset`), at every sample of the leg's flight
    (front: t1 ≤ t ≤ t4, hind: t3 ≤ t ≤ t4) we require

        z_P(t) ≥ h_obs^leg(x_P(t))   for P ∈ {K} ∪ slab(H, K) ∪ slab(K, F),

    where slab(A, B) are the two ends of the part of link AB over the slab
    [x_near − r, x_far + r] (:func:`segment_in_slab`; r = ``leg_pad_m``, the
    link's capsule radius): a straight link is lowest at one of them, so this
    is exact for the links, up to the time sampling. h_obs^leg is (34) with
    the feet's height (sensed + safety margin) and the window ``leg_window_m``
    (wider than the slab so the profile is at full height over it, narrower
    than the feet's w0, which would forbid the landing knee, ~19 cm behind
    the front foot, from being near the far face).

    At t4 the hind leg is still tucked and keeps flying through the landing
    stance, which the NLP does not model; its hip, knee and foot must then be
    past the slab (x ≥ x_far + r), after which they only move forward (the
    tucked foot extends forward and down to its touchdown offset).
    """
    rows = _leg_clearance(traj, (*AERIAL_1, *HIND_STANCE, *AERIAL_2), grid, FRONT, obs, params)
    rows += _leg_clearance(traj, AERIAL_2, grid, HIND, obs, params)
    if params.hind_leg_past_at_landing:
        end = np.array([1.0])
        hip = traj.sample_shoulder(5, end, HIND)
        foot = traj.sample_foot(5, end, HIND)
        knee = leg_points(hip, foot, traj.robot, params.hind_knee_backward)["knee"]
        rows += [hip[0] - obs.leg_hi_m, knee[0] - obs.leg_hi_m, foot[0] - obs.leg_hi_m]
    return _block("legs", "knee, thigh and shank clearance", rows, 0.0, np.inf)


# --------------------------------------------------------------------------- formulation


@dataclass
class JumpNLP:
    """The jump NLP as built, ready for inspection or for ``ca.nlpsol``.

    Attributes:
        x: Decision variables (α's scaled by ``force_scale_n``, T_air2, and an
            objective variable for the non-feasibility objectives).
        p: Parameters: state (6), near face, far face, sensed height, 32 shape coefficients.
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


def pack_parameters(
    state: BodyState,
    obstacle: Obstacle,
    shapes: ForceShapes,
    landing_target: tuple[float, float] | None = None,
) -> np.ndarray:
    """NLP parameter vector.

    State, world near/far faces, sensed height, shape coefficients, and the landing pitch
    and pitch rate of the "nominal_landing" objective (the start's when ``landing_target``
    is None).
    """
    near = state.x_m + obstacle.distance_m
    target = landing_target or (state.pitch_rad, state.pitch_rate_radps)
    coeffs = [
        np.asarray(half, dtype=float).reshape(4)
        for pair in (shapes.front_x, shapes.front_z, shapes.hind_x, shapes.hind_z)
        for half in pair
    ]
    return np.concatenate(
        [state.as_array(), [near, near + obstacle.depth_m, obstacle.height_m], *coeffs, target]
    )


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

    # Variables (α's scaled to order one).
    w = sym.sym("w", 5)
    alphas = force_max * w[:4]
    scalings = StanceScalings(alphas[0], alphas[2], alphas[1], alphas[3])
    flight = w[4]
    mu = params.friction_coefficient
    lbx = [-mu, -mu, 0.0, 0.0, params.flight_time_bounds_s[0]]
    ubx = [mu, mu, 1.0, 1.0, params.flight_time_bounds_s[1]]
    names = list(VARIABLE_NAMES)
    extra = None
    if params.objective not in ("none", "nominal_landing"):
        extra = sym.sym("objective_variable")
        w = ca.vertcat(w, extra)
        if params.objective == "min_peak_force":
            names.append("peak_force_scaled")
            lbx.append(0.0)
            ubx.append(1.0)
        else:
            names.append("clearance_bonus_m")
            lbx.append(0.0)
            ubx.append(params.max_clearance_bonus_m)

    # Parameters.
    p = sym.sym("p", 11 + N_SHAPE)
    state = tuple(p[i] for i in range(6))
    near, far, height = p[6], p[7], p[8]
    sh = [p[9 + 4 * i : 13 + 4 * i] for i in range(8)]
    shapes = ForceShapes((sh[0], sh[1]), (sh[2], sh[3]), (sh[4], sh[5]), (sh[6], sh[7]))
    bonus = extra if params.objective == "max_clearance" else 0.0
    obs = ObstacleSymbols(
        near_m=near,
        far_m=far,
        height_m=height + params.safety_margin_m + bonus,
        body_height_m=height + params.body_margin() + bonus,
        d1_m=near - 0.5 * params.window_m,
        d2_m=far + 0.5 * params.window_m,
        leg_d1_m=near - 0.5 * params.leg_window_m,
        leg_d2_m=far + 0.5 * params.leg_window_m,
        leg_lo_m=near - params.leg_pad_m,
        leg_hi_m=far + params.leg_pad_m,
    )

    # Dynamics: the closed-form stride.
    traj = build_stride(state, scalings, flight, robot, jump_gait, shapes)
    grid = SampleGrid.uniform(params.samples_per_phase)

    # Path constraints, boundary conditions, input limits.
    blocks = [
        constraint_22_pitch(traj, grid, params),
        constraint_23_front_foot_clearance(traj, grid, obs, params),
        constraint_24_hind_foot_clearance(traj, grid, obs, params),
        *([constraint_body_clearance(traj, grid, obs, params)] if params.check_body else []),
        *([constraint_legs_clearance(traj, grid, obs, params)] if params.check_legs else []),
        constraint_25_front_foot_past(traj, grid, obs),
        constraint_26_hind_foot_past(traj, grid, obs),
        constraint_27_front_liftoff_shoulder(traj, params),
        constraint_28_hind_touchdown_shoulder(traj, params),
        constraint_29_hind_liftoff_shoulder(traj, params),
        constraint_30_landing_pitch(traj, params),
        constraint_31_landing_foot(traj),
        constraint_32_vertical_force(scalings, shapes, force_max),
        constraint_33_friction(scalings, params),
    ]

    # Objective.
    if params.objective == "none":
        f = sym(0.0)
    elif params.objective == "min_peak_force":
        peaks = constraint_32_vertical_force(scalings, shapes, force_max).expr / force_max
        blocks.append(_block("objective", "peak force epigraph", [extra - peaks], 0.0, np.inf))
        f = extra
    elif params.objective == "nominal_landing":
        # The start is a front touchdown of the bound and so is the landing: land in the
        # target pitch and pitch rate (the start's by default; the bound's when the jump
        # starts off it), scaled by the landing pitch bound and 1 rad/s.
        end = traj.final_state()
        pitch_target, rate_target = p[9 + N_SHAPE], p[10 + N_SHAPE]
        f = ((end[2] - pitch_target) / 0.1) ** 2 + (end[5] - rate_target) ** 2
    else:
        f = -extra / 0.01  # centimetres of extra clearance
    return JumpNLP(w, p, f, blocks, np.array(lbx), np.array(ubx), force_max, tuple(names))


# --------------------------------------------------------------------------- solution


@dataclass(frozen=True)
class JumpSolution:
    """Result of one jump plan.

    Attributes:
        success: A trajectory satisfying every constraint was found.
        status: The solver's return status (or our pre-check's).
        reason: Human-readable explanation when ``success`` is False ("" otherwise).
        alpha_x_front: Horizontal front scaling α_x^f (N).
        alpha_x_hind: Horizontal hind scaling α_x^h (N).
        alpha_z_front: Vertical front scaling α_z^f (N).
        alpha_z_hind: Vertical hind scaling α_z^h (N).
        flight_time_s: Jumping flight duration T_air2.
        trajectory: The analytic stride (state, shoulders, feet, forces at any t),
            built with the jump's swing curves (``trajectory.gait``); None when
            the solver returned no finite point.
        clearance_m: Smallest vertical gap between the feet, torso or legs and
            the true (sharp-edged) box while over it; negative means contact.
        clearance_by_part_m: The same per part: "front_foot", "hind_foot", "body",
            "front_knee", "hind_knee", "front_leg", "hind_leg" (see :func:`box_clearance`).
        solve_time_s: Wall time of the whole call (solver starts and verification), as
            measured on this machine.
        iterations: Solver iterations, all starts together.
        max_violation: Largest constraint violation of the returned point.
        starts: Number of initial guesses tried.
        state: The start state the plan was made from.
        obstacle: The obstacle it was made for.
        gait: The gait with the jump's swing curves, for the simulator.
        compute_time_s: The call's time on the compute clock it was solved with
            (:mod:`planner.clock`): the latency charged for its work by the modelled
            clock, or ``solve_time_s`` on the wall clock.
        timing: The name of that clock ("modelled" or "wall").
    """

    success: bool
    status: str
    reason: str
    alpha_x_front: float
    alpha_x_hind: float
    alpha_z_front: float
    alpha_z_hind: float
    flight_time_s: float
    trajectory: StrideTrajectory | None
    clearance_m: float
    clearance_by_part_m: dict[str, float]
    solve_time_s: float
    iterations: int
    max_violation: float
    starts: int
    state: BodyState
    obstacle: Obstacle
    gait: GaitParams
    compute_time_s: float = math.nan
    timing: str = ""

    @property
    def scalings(self) -> StanceScalings:
        """The four scalings as :class:`~planner.model.StanceScalings`."""
        return StanceScalings(
            self.alpha_x_front, self.alpha_z_front, self.alpha_x_hind, self.alpha_z_hind
        )

    @property
    def swing_front(self):
        """The front swing curve the simulator must execute."""
        return self.gait.swing_front

    @property
    def swing_hind(self):
        """The hind swing curve the simulator must execute."""
        return self.gait.swing_hind


def box_clearance(
    traj: StrideTrajectory,
    obstacle_near_m: float,
    obstacle: Obstacle,
    n: int = 4000,
    front_knee_backward: bool = True,
    hind_knee_backward: bool = True,
):
    """Vertical clearance of feet, torso and legs above the true box, on a fine time grid.

    For each foot: min over times with the foot over [near, far] of z − h0.
    For the torso: its lower edge at the two faces (see
    :func:`constraint_body_clearance`), min of z − h0 where the edge spans a face.
    For each leg pair: the knee ("front_knee", "hind_knee") and every point of
    thigh and shank ("front_leg", "hind_leg", knee included) over the box.

    Only the samples of the grid at which some part of the robot can be over the
    box are evaluated (``near_box_samples`` below); the others cannot change a
    minimum over the box, so the result is that of the whole grid, ~2× faster.

    Args:
        traj: Numeric stride.
        obstacle_near_m: World x of the near face.
        obstacle: The obstacle (height and depth).
        n: Number of time samples over the stride.
        front_knee_backward: Front knees point backward (:func:`knee_offset`).
        hind_knee_backward: Hind knees point backward.

    Returns:
        Dict with "front_foot", "hind_foot", "body", "front_knee", "hind_knee",
        "front_leg" and "hind_leg" clearances (inf when never over the box).
    """
    near, far = obstacle_near_m, obstacle_near_m + obstacle.depth_m
    n = int(check_range("n", n, 2, 10**6))
    robot = traj.robot

    def near_box_samples(t: np.ndarray, stride: int = 20) -> np.ndarray:
        """The samples of the grid ``t`` at which any part of the robot may be over [near, far].

        A coarse pass (every ``stride``-th sample) bounds the robot's horizontal extent
        at each coarse sample: the torso within its half-diagonal of the CoM, each knee
        within a thigh of its shoulder (so each leg within its shoulder, knee and foot),
        the feet where they are. Between two coarse samples the extent moves by at most
        what it moved over the neighbouring coarse steps (the motion is smooth: Bézier
        pieces, ~3 ms apart); twice that plus 1 cm is the margin. A coarse interval whose
        widened extent overlaps the box keeps all its fine samples.
        """
        k = np.unique(np.r_[np.arange(0, t.size, stride), t.size - 1])
        tc = t[k]
        state, feet = traj.state_and_feet(tc)
        x, z, th = state[:, 0], state[:, 1], state[:, 2]
        diag = math.hypot(0.5 * robot.body_length_m, 0.5 * robot.body_height_m)
        l1 = robot.thigh_length_m
        xf = shoulder_position(x, z, th, FRONT, robot)[0]
        xh = shoulder_position(x, z, th, HIND, robot)[0]
        lo = np.minimum.reduce([x - diag, xf - l1, xh - l1, feet[:, 0], feet[:, 2]])
        hi = np.maximum.reduce([x + diag, xf + l1, xh + l1, feet[:, 0], feet[:, 2]])
        if tc.size > 1:
            step = np.maximum(np.abs(np.diff(lo)), np.abs(np.diff(hi)))
            margin = 2.0 * np.maximum(np.r_[step, step[-1]], np.r_[step[0], step]) + 0.01
        else:
            margin = np.full(tc.size, 0.01)
        hit = (hi + margin >= near) & (lo - margin <= far)
        # The coarse intervals on both sides of a coarse sample that may touch the box: the
        # fine samples k[i - 1] … k[i + 1] of each hit i, marked by a running count.
        i = np.flatnonzero(hit)
        marks = np.zeros(t.size + 1, dtype=int)
        np.add.at(marks, k[np.maximum(i - 1, 0)], 1)
        np.add.at(marks, k[np.minimum(i + 1, k.size - 1)] + 1, -1)
        return t[np.cumsum(marks[:-1]) > 0]

    t = near_box_samples(np.linspace(0.0, float(traj.duration_s), n))
    return clearance_at_times(
        traj, t, obstacle_near_m, obstacle, front_knee_backward, hind_knee_backward
    )


def clearance_at_times(
    traj: StrideTrajectory,
    t: np.ndarray,
    obstacle_near_m: float,
    obstacle: Obstacle,
    front_knee_backward: bool = True,
    hind_knee_backward: bool = True,
):
    """The clearances of :func:`box_clearance` over the given sample times only.

    Args:
        traj: Numeric stride.
        t: Sample times (s from the stride start).
        obstacle_near_m: World x of the near face.
        obstacle: The obstacle (height and depth).
        front_knee_backward: Front knees point backward (:func:`knee_offset`).
        hind_knee_backward: Hind knees point backward.

    Returns:
        The dict of :func:`box_clearance`.
    """
    near, far, h = obstacle_near_m, obstacle_near_m + obstacle.depth_m, obstacle.height_m
    robot = traj.robot
    t = np.asarray(t, dtype=float)
    out = dict.fromkeys(
        ("front_foot", "hind_foot", "body", "front_knee", "front_leg", "hind_knee", "hind_leg"),
        math.inf,
    )
    if t.size == 0:
        return out
    state, feet = traj.state_and_feet(t)
    for name, (ix, iz) in (("front_foot", (0, 1)), ("hind_foot", (2, 3))):
        over = (feet[:, ix] >= near) & (feet[:, ix] <= far)
        out[name] = float(np.min(feet[over, iz]) - h) if np.any(over) else math.inf
    x, z, th = state[:, 0], state[:, 1], state[:, 2]
    half_l, half_h = 0.5 * robot.body_length_m, 0.5 * robot.body_height_m
    bx, bz = x + half_h * np.sin(th), z - half_h * np.cos(th)
    gaps = []
    for face in (near, far):
        lam = (face - bx) / np.cos(th)
        inside = np.abs(lam) <= half_l
        gaps.append(bz[inside] + lam[inside] * np.sin(th[inside]) - h)
    gaps = np.concatenate(gaps)
    out["body"] = float(np.min(gaps)) if gaps.size else math.inf
    # Legs: knee, and thigh and shank sampled every ~1 cm along the link.
    u = np.linspace(0.0, 1.0, 26)[:, None]
    for leg, side, cols, backward in (
        ("front", FRONT, (0, 1), front_knee_backward),
        ("hind", HIND, (2, 3), hind_knee_backward),
    ):
        hx, hz = shoulder_position(x, z, th, side, robot)
        fx, fz = feet[:, cols[0]], feet[:, cols[1]]
        kdx, kdz = knee_offset(fx - hx, fz - hz, robot, backward)
        kx, kz = hx + kdx, hz + kdz
        over = (kx >= near) & (kx <= far)
        out[f"{leg}_knee"] = float(np.min(kz[over]) - h) if np.any(over) else math.inf
        # Points along a link lie between its ends: only samples whose leg spans part
        # of [near, far] can have one over the box.
        span = (np.minimum.reduce([hx, kx, fx]) <= far) & (np.maximum.reduce([hx, kx, fx]) >= near)
        hx, hz, kx, kz, fx, fz, kdx, kdz = (a[span] for a in (hx, hz, kx, kz, fx, fz, kdx, kdz))
        px = np.concatenate([hx + u * kdx, kx + u * (fx - kx)])
        pz = np.concatenate([hz + u * kdz, kz + u * (fz - kz)])
        over = (px >= near) & (px <= far)
        out[f"{leg}_leg"] = float(np.min(pz[over]) - h) if np.any(over) else math.inf
    return out


# --------------------------------------------------------------------------- planner


def _solver_options(params: JumpParams, solver: str | None = None) -> tuple[str, dict[str, Any]]:
    """Plugin name and options of ``solver`` (default: the one ``params`` selects)."""
    solver = solver or params.solver
    # Common-subexpression elimination in the NLP's functions: the 1800 constraint rows
    # share the stride's polynomials; it halves the Jacobian evaluation (measured 10.5 →
    # 5.7 ms per SQP solve), which dominates the solve time.
    oracle = {"cse": True}
    if solver == "ipopt":
        return "ipopt", {
            "oracle_options": oracle,
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": params.tolerance,
            "ipopt.constr_viol_tol": params.tolerance,
            # No max_cpu_time: a CPU-time cut would make the plan depend on the machine. The
            # iteration cap bounds a call; the budget (ComputeClock) applies between starts.
            "ipopt.max_iter": params.max_iterations,
            "ipopt.hessian_approximation": params.hessian_approximation,
        }
    return "sqpmethod", {
        "oracle_options": oracle,
        "print_time": False,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol": params.qp_solver,
        "qpsol_options": (
            {"printLevel": "none", "error_on_fail": False}
            if params.qp_solver == "qpoases"
            # DAQP's default primal tolerance (1e-6) left equality (31) 9e-6 off.
            else {"error_on_fail": False, "daqp": {"primal_tol": 1e-9}}
        ),
        "hessian_approximation": params.hessian_approximation,
        "convexify_strategy": "regularize",
        "max_iter": params.max_iterations,
        "tol_pr": params.tolerance,
        "tol_du": 1e-6 if params.objective == "none" else 1e-4,
        "error_on_fail": False,
    }


CASADI_LOCK = threading.RLock()  # see JumpPlanner.__init__
# A failed solve's best point is polished on the plain NLP when its largest violation is at
# most this (a start stopped just short of feasible; farther ones diverge when polished).
POLISH_VIOLATION = 1e-3


class JumpPlanner:
    """Builds the jump NLP once and solves it for each new start state and obstacle.

    Example:
        >>> planner = JumpPlanner()
        >>> sol = planner.solve(nominal_touchdown_state(2.4), Obstacle(1.0, 0.33))
        >>> sol.success, round(sol.flight_time_s, 2)  # doctest: +SKIP
    """

    # Cold-start guesses (scaled α's, T_air2). The first three are the original generic guesses
    # (a symmetric strong push with no horizontal force; brake the hind leg and push forward with
    # the front for a near obstacle; the paper's Fig. 7 profile): when feasible they give short,
    # low jumps that executed best in MuJoCo. The others are solutions found by continuation over
    # v0 ∈ {2.4, 2.8} m/s × d ∈ [0.65, 1.2] m × h ∈ [0.25, 0.43] m with the knee-aware swing
    # curves, each feasible for several cells of that grid (a near-maximal push of both legs).
    COLD_GUESSES: tuple[tuple[float, ...], ...] = (
        (0.0, 0.0, 0.95, 0.95, 0.30),
        (0.2, -0.5, 0.95, 0.8, 0.20),
        (-0.18, -0.178, 0.756, 1.0, 0.30),
        (0.1318, -0.1812, 0.9992, 0.9969, 0.3074),
        (0.0605, -0.0396, 0.9989, 0.9976, 0.3241),
        (0.1029, -0.0464, 0.9988, 0.9984, 0.3516),
        (0.0941, -0.0115, 0.9989, 0.9988, 0.3636),
    )

    def __init__(
        self,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
        params: JumpParams = JumpParams(),
    ):
        # CasADi's symbolic core is not thread-safe (SX node reference counts): two planners
        # built at once in two threads (the studio's replanning worker and its simulation
        # runner) crashed the process. Building and solving hold one process-wide lock.
        with CASADI_LOCK:
            self._build(robot, gait, params)

    def _build(self, robot: RobotParams, gait: GaitParams, params: JumpParams) -> None:
        for name, value, kind in (
            ("robot", robot, RobotParams),
            ("gait", gait, GaitParams),
            ("params", params, JumpParams),
        ):
            if not isinstance(value, kind):
                raise ValueError(f"{name} must be a {kind.__name__}, got {value!r}")
        self.robot, self.gait, self.params = robot, gait, params
        self.jump_gait = params.jump_gait(gait)
        self.nlp = build_jump_nlp(robot, gait, params)
        plugin, options = _solver_options(params)
        problem, self._bounds = self.nlp.elastic_problem()
        self._solver = ca.nlpsol("jump", plugin, problem, options)
        # SQP is fast but stalls when a linearisation is infeasible far from the solution;
        # IPOPT (limited-memory, time-limited) is its last resort. (SQP's elastic mode adds a
        # slack per constraint to the dense QP and took tens of seconds on a failure.)
        self._robust = None
        if plugin == "sqpmethod":
            plugin, options = _solver_options(params, "ipopt")
            options["ipopt.hessian_approximation"] = "limited-memory"
            self._robust = ca.nlpsol("jump_fallback", plugin, problem, options)
        self._problem = problem
        self._quick: dict[int, Any] = {}  # iteration-capped SQPs of refine(), built on first use
        # The plain (non-elastic) NLP's SQP, which finishes a start the elastic SQP left
        # just short of feasible (see _solve_unlocked); None for IPOPT.
        self._polisher = None
        if self._robust is not None:
            plugin, options = _solver_options(params)
            self._polisher = ca.nlpsol("jump_polish", plugin, self.nlp.problem(), options)
        self._g = ca.Function("g", [self.nlp.x, self.nlp.p], [self.nlp.g], {"cse": True})
        self._lbg, self._ubg = self.nlp.lbg, self.nlp.ubg
        # The plain rows behind the elastic ones, in elastic_problem()'s order.
        self._elastic_rows = (
            np.flatnonzero(np.isfinite(self._lbg)),
            np.flatnonzero(np.isfinite(self._ubg)),
        )
        self._n = int(self.nlp.x.shape[0])
        self._last: dict[str, np.ndarray] | None = None
        # A solved reference problem. CasADi's SQP keeps state between calls: after a failed
        # start every later cold start failed too (measured: a 30 cm / 0.8 m solve that takes 3
        # iterations on a fresh planner hit the iteration limit after one failed 0.6 m solve).
        # Re-solving a known solution (0 iterations) after each failed start cleared it then;
        # DAQP (the default QP solver) keeps no such state, so only qpOASES does this.
        self._reference: tuple[np.ndarray, np.ndarray] | None = None
        ref_p = pack_parameters(
            _cached_touchdown(2.4, robot, gait), Obstacle(0.8, 0.275), ForceShapes.from_gait(gait)
        )
        self._reference = (ref_p, np.array([]))
        ref = self.solve(_cached_touchdown(2.4, robot, gait), Obstacle(0.8, 0.275))
        self._reference = (ref_p, self._last["x0"]) if ref.success and self._last else None
        self._last = None

    def reset(self) -> None:
        """Forget the last solution (the next solve starts cold).

        With ``qp_solver="daqp"`` the solver keeps no state of its own between calls, so
        the next solve is a fresh planner's. qpOASES hot-starts each QP from the last one
        solved, which nothing here undoes.
        """
        self._last = None

    # ------------------------------------------------------------------ helpers
    def _violation(self, w: np.ndarray, p: np.ndarray) -> float:
        """Largest violation of the plain (non-elastic) constraints and bounds."""
        w = w[: self._n]
        g = np.asarray(self._g(w, p)).ravel()
        viol = np.maximum(self._lbg - g, 0.0) + np.maximum(g - self._ubg, 0.0)
        viol = np.concatenate(
            [viol, np.maximum(self.nlp.lbx - w, 0.0), np.maximum(w - self.nlp.ubx, 0.0)]
        )
        return float(np.max(viol)) if np.all(np.isfinite(g)) else math.inf

    def _violation_of_result(self, res: dict[str, Any]) -> float:
        """:meth:`_violation` of a solver result's point, from the g the solver returned.

        The elastic rows are g + σ (rows with a lower bound) and g − σ (upper bound), so
        the plain g is recovered from them without evaluating it again (0.9 ms a start).
        """
        x = np.asarray(res["x"]).ravel()
        g = np.asarray(res["g"]).ravel()
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(g))):
            return math.inf
        w, sigma = x[: self._n], x[self._n]
        lo, hi = self._elastic_rows
        viol = np.concatenate(
            [
                np.maximum(self._lbg[lo] - (g[: lo.size] - sigma), 0.0),
                np.maximum((g[lo.size :] + sigma) - self._ubg[hi], 0.0),
                np.maximum(self.nlp.lbx - w, 0.0),
                np.maximum(w - self.nlp.ubx, 0.0),
            ]
        )
        return float(np.max(viol))

    def _starts(
        self, warm: bool, first: np.ndarray | None
    ) -> list[tuple[Any, dict[str, np.ndarray]]]:
        """(solver, initial guess) pairs in the order they are tried."""
        n_extra = len(self.nlp.variable_names) - 5
        extra = [1.0] if self.params.objective == "min_peak_force" else [0.0]
        guesses = ([tuple(first)] if first is not None else []) + list(self.COLD_GUESSES)
        cold = [{"x0": np.array([*g, *extra[:n_extra]])} for g in guesses]
        starts = [(self._solver, self._last)] if warm and self._last is not None else []
        starts += [(self._solver, g) for g in cold]
        if self._robust is not None:
            starts += [(self._robust, g) for g in cold[:1]]
        return starts

    def _clear_solver_state(self, solver: Any) -> None:
        """Re-solve the reference problem from its solution so a failed start leaves no trace."""
        if self.params.qp_solver != "qpoases" or solver is not self._solver:
            return  # DAQP keeps no state between calls; only the SQP's qpOASES does
        if self._reference is None or not self._reference[1].size:
            return
        p, w = self._reference
        try:
            solver(p=p, x0=w, lbx=self.nlp.lbx, ubx=self.nlp.ubx, lbg=self._lbg, ubg=self._ubg)
        except RuntimeError:
            pass

    def _precheck(self, state: BodyState, near: float) -> str:
        """Reasons that make the NLP hopeless before solving (fast failure)."""
        foot_x = state.x_m + self.robot.front_shoulder_in_body_m * math.cos(state.pitch_rad)
        foot_x += touchdown_offset_x(state.vx_mps, FRONT, self.gait)
        window_start = near - 0.5 * self.params.window_m
        if foot_x >= window_start - 1.0 / self.params.sigmoid_sharpness_per_m:
            return (
                f"the front foot stands at x = {foot_x:.3f} m, inside the clearance window that "
                f"starts at {window_start:.3f} m: the obstacle is too close to jump"
            )
        return ""

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        state: BodyState,
        obstacle: Obstacle,
        shapes: ForceShapes | None = None,
        warm_start: bool = True,
        initial_guess: Sequence[float] | None = None,
        landing_target: tuple[float, float] | None = None,
        clock: ComputeClock | None = None,
    ) -> JumpSolution:
        """Plan the jump stride from front touchdown over an obstacle (holds ``CASADI_LOCK``).

        Tries the last solution, then ``initial_guess``, then the cold guesses, until one
        satisfies every constraint or ``JumpParams.max_solve_time_s`` of ``clock``'s time
        has passed (no new start begins after it).

        Args:
            state: State at front touchdown (the start of the jump stride).
            obstacle: Obstacle with ``distance_m`` measured from the CoM in
                ``state`` to the near face, and its sensed height.
            shapes: Stance force shapes; the gait's common shape when None.
            warm_start: Start from the last successful solution first.
            initial_guess: (α_x^f, α_x^h, α_z^f, α_z^h in N, T_air2 in s) to try
                before the built-in cold guesses (after the warm start).
            landing_target: (pitch in rad, pitch rate in rad/s) the "nominal_landing"
                objective lands in; None: the start state's (a bound's touchdown).
            clock: The compute clock of the budget; the modelled one when None, so the
                result does not depend on the machine (:mod:`planner.clock`).

        Returns:
            The :class:`JumpSolution`; ``success`` False with a reason when no
            feasible jump was found within the time budget.

        Raises:
            ValueError: If the inputs are of the wrong type or out of range.
        """
        with CASADI_LOCK:
            return self._solve_unlocked(
                state, obstacle, shapes, warm_start, initial_guess, landing_target, clock
            )

    def refine(
        self,
        state: BodyState,
        obstacle: Obstacle,
        shapes: ForceShapes | None = None,
        landing_target: tuple[float, float] | None = None,
        max_iterations: int = 12,
        time_budget_s: float | None = None,
        clock: ComputeClock | None = None,
    ) -> JumpSolution:
        """Re-plan quickly, for a start state or obstacle a little off the last plan's.

        For when time is short (the loop's in-flight re-plan has the ~70 ms of the last
        flight). Every start, the last solution and then the cold guesses, runs an SQP
        capped at ``max_iterations`` and its point is accepted when it satisfies every
        constraint, optimal or not; no new start begins after ``time_budget_s``. The first
        cold guess goes before the last solution unless the last solution's constraint
        violation at the new start is under half the guess's (after a landing the guess
        is the better start: 38 of 40 single starts feasible, the last solution 18).
        Measured: a capped start takes 12–18 ms; from a start 2–3 cm and 0.03 rad off
        the last plan's the first one is feasible wherever the full solve is, and where
        the last plan is 9 cm off it often fails but a cold guess succeeds.

        Args:
            state: As for :meth:`solve`.
            obstacle: As for :meth:`solve`.
            shapes: As for :meth:`solve`.
            landing_target: As for :meth:`solve`.
            max_iterations: SQP iteration cap of each start, 1–100 (an SQP built for it
                on first use, ~1 s; IPOPT planners run :meth:`solve` instead).
            time_budget_s: Compute time (on ``clock``) after which no new start begins;
                ``JumpParams.max_solve_time_s`` when None.
            clock: As for :meth:`solve`.

        Returns:
            The :class:`JumpSolution`.

        Raises:
            ValueError: If the inputs are of the wrong type or out of range.
        """
        if not isinstance(max_iterations, int) or not 1 <= max_iterations <= 100:
            raise ValueError(
                f"max_iterations must be an integer in [1, 100], got {max_iterations!r}"
            )
        if time_budget_s is not None:
            check_range("time_budget_s", time_budget_s, 0.0, 60.0)
        with CASADI_LOCK:
            if self._robust is None:  # IPOPT: no SQP to cap
                return self._solve_unlocked(
                    state, obstacle, shapes, landing_target=landing_target, clock=clock
                )
            if max_iterations not in self._quick:
                plugin, options = _solver_options(self.params)
                options["max_iter"] = max_iterations
                self._quick[max_iterations] = ca.nlpsol(
                    "jump_quick", plugin, self._problem, options
                )
            quick = self._quick[max_iterations]
            # The last solution first, then the cold guesses, the continuation solutions (the
            # most widely feasible) first: on the in-flight re-plans of a two-box course,
            # 9 cm off the last plan, guesses 4-6 succeeded in 13 of 15 cases and 0-2 in 5.
            # The last solution and the first guess swap unless the last is much closer to
            # feasible (_solve_unlocked's _warm_if_closer). No IPOPT fallback (too slow).
            starts = [
                (quick, g) for solver, g in self._starts(True, None) if solver is self._solver
            ]
            warm = starts[:1] if self._last is not None else []
            starts = warm + starts[len(warm) :][::-1]
            return self._solve_unlocked(
                state,
                obstacle,
                shapes,
                landing_target=landing_target,
                clock=clock,
                _starts=starts,
                _budget_s=time_budget_s,
                _warm_if_closer=bool(warm),
                _polish=False,
            )

    def _solve_unlocked(
        self,
        state: BodyState,
        obstacle: Obstacle,
        shapes: ForceShapes | None = None,
        warm_start: bool = True,
        initial_guess: Sequence[float] | None = None,
        landing_target: tuple[float, float] | None = None,
        clock: ComputeClock | None = None,
        _starts: list[tuple[Any, dict[str, np.ndarray]]] | None = None,
        _budget_s: float | None = None,
        _warm_if_closer: bool = False,
        _polish: bool = True,
    ) -> JumpSolution:
        """:meth:`solve` without the lock; the underscored arguments are :meth:`refine`'s.

        With ``_warm_if_closer`` the first of ``_starts`` (the warm start) is tried first
        only if its constraint violation at the new parameters is under half that of the
        second (the first cold guess); otherwise the two swap. ``_polish`` False: no
        polishing start (refine: its time is better spent on the next capped start).
        """
        if not isinstance(state, BodyState):
            raise ValueError(f"state must be a BodyState, got {state!r}")
        if not isinstance(obstacle, Obstacle):
            raise ValueError(f"obstacle must be an Obstacle, got {obstacle!r}")
        check_range("state.z_m", state.z_m, 0.05, 2.0)
        check_range("state.vx_mps", state.vx_mps, 0.0, 10.0)
        check_range("state.pitch_rad", state.pitch_rad, -math.pi / 2, math.pi / 2)
        check_range("obstacle.distance_m", obstacle.distance_m, 0.0, 20.0)
        shapes = shapes or ForceShapes.from_gait(self.gait)
        if landing_target is not None:
            target = check_vector("landing_target", landing_target, 2)
            check_range("landing_target pitch", target[0], -math.pi / 2, math.pi / 2)
            check_range("landing_target pitch rate", target[1], -50.0, 50.0)
            landing_target = (float(target[0]), float(target[1]))
        p = pack_parameters(state, obstacle, shapes, landing_target)
        if not np.all(np.isfinite(p)):
            raise ValueError(f"shapes must contain only finite numbers, got {shapes!r}")
        near = float(p[6])
        first = None
        if initial_guess is not None:
            first = np.array(check_vector("initial_guess", initial_guess, 5))
            first[:4] /= self.nlp.force_scale_n

        clock = MODELLED if clock is None else clock
        if not isinstance(clock, ComputeClock):
            raise ValueError(f"clock must be a ComputeClock, got {clock!r}")
        watch = clock.start()
        watch.charge("jump_call")
        reason = self._precheck(state, near)
        iterations, starts = 0, 0
        best: tuple[float, np.ndarray, str] | None = None
        status = "precheck_failed" if reason else "not_solved"
        if not reason:
            budget = self.params.max_solve_time_s if _budget_s is None else _budget_s
            starts_list = list(_starts or self._starts(warm_start, first))
            known: dict[int, float] = {}  # start index → violation of its point at p
            if _warm_if_closer and len(starts_list) > 1:
                # Single capped starts from goal-box plans (bench/bench_jump.py's cases): the
                # warm start is the better first start after a small move (2 cm, 0.02 rad:
                # 24 of 24 feasible, the first cold guess 15; 4 cm, 0.05 rad: 20 vs 17 of 23)
                # and the worse one after a landing (9 cm, 0.1 rad, 0.1 m/s: 18 vs 38 of 40;
                # the two-box course's seeds 2 and 5: the warm start fails, the guess
                # succeeds). Their violations at the new parameters tell the cases apart:
                # warm/guess ~0.09 and 0.25-0.49 after the small moves, 0.7-1.6 after the
                # landings. The warm start goes first only when it is under half the guess's.
                known = {i: self._violation(starts_list[i][1]["x0"], p) for i in (0, 1)}
                if not known[0] < 0.5 * known[1]:
                    starts_list[:2] = starts_list[1::-1]
                    known = {0: known[1], 1: known[0]}
            tol = 10.0 * self.params.tolerance
            polish = self._polisher if _polish else None
            for index, (solver, guess) in enumerate(starts_list):
                if starts and watch.elapsed_s > budget:
                    break
                starts += 1
                watch.charge("jump_start")
                lbx, ubx, lbg, ubg = self._bounds
                if guess["x0"].size == self._n:  # a cold guess: start σ at its violation
                    viol0 = known[index] if index in known else self._violation(guess["x0"], p)
                    sigma0 = min(viol0, 9.0) + 1e-3
                    guess = {"x0": np.r_[guess["x0"], sigma0]}
                try:
                    res = solver(p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **guess)
                except RuntimeError as err:  # a backend failure on one start is not fatal
                    status = f"solver_error: {err}"
                    continue
                try:
                    stats = solver.stats()
                except RuntimeError as err:  # CasADi cannot report stats after a NaN failure
                    status = f"solver_error: {err}"
                    continue
                n_iter = int(stats.get("iter_count", 0))
                iterations += n_iter
                kind = "ipopt_iteration" if solver is self._robust else "jump_iteration"
                watch.charge(kind, n_iter)
                status = str(stats.get("return_status", "unknown"))
                w = np.asarray(res["x"]).ravel()
                viol = self._violation_of_result(res)
                last = {
                    "x0": w,
                    "lam_x0": np.asarray(res["lam_x"]).ravel(),
                    "lam_g0": np.asarray(res["lam_g"]).ravel(),
                }
                if (
                    polish is not None
                    and tol < viol <= POLISH_VIOLATION
                    and watch.elapsed_s <= budget
                ):
                    # The elastic SQP can stop just short of feasible, where the slack's
                    # weight no longer pays for the objective (measured 1.8e-5 and 5.3e-5 on
                    # two past-box cases of 105); the plain NLP's SQP from there reaches
                    # feasibility (5 and 21 iterations). Charged as one more start, and like
                    # one begun only within the budget.
                    watch.charge("jump_start")
                    w0 = np.clip(w[: self._n], self.nlp.lbx, self.nlp.ubx)
                    try:
                        res = polish(
                            p=p,
                            x0=w0,
                            lbx=self.nlp.lbx,
                            ubx=self.nlp.ubx,
                            lbg=self._lbg,
                            ubg=self._ubg,
                        )
                        n_iter = int(polish.stats().get("iter_count", 0))
                    except RuntimeError:  # as for a start: a backend failure is not fatal
                        res, n_iter = {"x": np.full(self._n, np.nan)}, 0
                    iterations += n_iter
                    watch.charge("jump_iteration", n_iter)
                    polished = np.asarray(res["x"]).ravel()
                    viol_p = (
                        self._violation(polished, p) if np.all(np.isfinite(polished)) else math.inf
                    )
                    if viol_p < viol:
                        status = str(polish.stats().get("return_status", "unknown"))
                        viol, w = viol_p, polished
                        last = {"x0": np.r_[polished, 0.0]}  # for the elastic SQP: σ = 0
                if best is None or viol < best[0]:
                    best = (viol, w, status)
                if viol > tol:
                    self._clear_solver_state(solver)
                else:
                    self._last = last
                    break
        sol = self._finish(state, obstacle, near, shapes, best, status, reason, iterations, starts)
        # Timed after the verification in _finish: the loop waits for that too.
        return replace(
            sol, solve_time_s=watch.measured_s, compute_time_s=watch.elapsed_s, timing=clock.name
        )

    def _finish(
        self, state, obstacle, near, shapes, best, status, reason, iterations, starts
    ) -> JumpSolution:
        nan, solve_time = math.nan, math.nan
        if best is None:
            return JumpSolution(
                False,
                status,
                reason or "the solver returned no point",
                nan,
                nan,
                nan,
                nan,
                nan,
                None,
                nan,
                {},
                solve_time,
                iterations,
                math.inf,
                starts,
                state,
                obstacle,
                self.jump_gait,
            )
        viol, w, status = best
        w = np.clip(w[: self._n], self.nlp.lbx, self.nlp.ubx)  # drop σ; stay in the bounds
        a = self.nlp.force_scale_n * w[:4]
        flight = float(w[4])
        traj = build_stride(
            state,
            StanceScalings(a[0], a[2], a[1], a[3]),
            flight,
            self.robot,
            self.jump_gait,
            shapes,
        )
        parts = box_clearance(
            traj,
            near,
            obstacle,
            front_knee_backward=self.params.front_knee_backward,
            hind_knee_backward=self.params.hind_knee_backward,
        )
        success = viol <= 10.0 * self.params.tolerance
        if not success:
            reason = (
                f"no feasible jump found (solver status {status}, largest constraint violation "
                f"{viol:.3g} after {starts} start(s)): the obstacle is out of reach"
            )
        return JumpSolution(
            success,
            status,
            "" if success else reason,
            float(a[0]),
            float(a[1]),
            float(a[2]),
            float(a[3]),
            flight,
            traj,
            float(min(parts.values())),
            parts,
            solve_time,
            iterations,
            viol,
            starts,
            state,
            obstacle,
            self.jump_gait,
        )


# --------------------------------------------------------------------------- prediction


@lru_cache(maxsize=64)
def _cached_touchdown(speed_mps: float, robot: RobotParams, gait: GaitParams) -> BodyState:
    return nominal_touchdown_state(speed_mps, robot, gait)


@dataclass(frozen=True)
class TouchdownPrediction:
    """Predicted start of the next stride.

    Attributes:
        state: Predicted state at the next front touchdown (x_m = 0 there).
        distance_m: Predicted distance from that CoM to the obstacle's near face.
    """

    state: BodyState
    distance_m: float


def predict_touchdown_state(
    distance_m: float,
    speed_mps: float,
    speed_change_mps: float = 0.0,
    robot: RobotParams = RobotParams(),
    gait: GaitParams = GaitParams(),
) -> TouchdownPrediction:
    """Predict the state and obstacle distance at the next stride start from the approach plan.

    The approach model (eq. 2) moves the robot by v0 T* + ½ Δv0 T* in one
    stride and changes its speed to v0 + Δv0 (the paper passes
    d0 − v0 T* − ½ Δv0 T* to the jump optimisation, Sec. V-C); the state at
    that touchdown is the periodic bound's at the new speed.

    Args:
        distance_m: Current distance from the CoM at this stride's touchdown to the near face.
        speed_mps: Current stride speed v0.
        speed_change_mps: Planned speed change Δv0* of this stride (ApproachPlan's first).
        robot: Robot parameters.
        gait: Gait parameters (T*).

    Returns:
        The :class:`TouchdownPrediction`.

    Raises:
        ValueError: If inputs are not finite or out of range.
    """
    d0 = check_range("distance_m", distance_m, 0.0, 100.0)
    v0 = check_range("speed_mps", speed_mps, 0.5, 6.0)
    dv = check_range("speed_change_mps", speed_change_mps, -v0 + 0.5, 6.0 - v0)
    period = gait.stride_period_s
    state = _cached_touchdown(round(v0 + dv, 9), robot, gait)
    return TouchdownPrediction(state, d0 - v0 * period - 0.5 * dv * period)
