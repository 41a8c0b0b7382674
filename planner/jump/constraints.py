"""The constraint blocks of the jump NLP: one function per row of Table II.

Each function returns a :class:`ConstraintBlock` (expressions and bounds) and carries
its equation in its docstring; the numbering is Table II's (our reconstruction, see
``docs/design.md``), plus the blocks we add ("body", "legs"). :data:`CONSTRAINTS` maps each
name to its builder and :func:`constraint_names` lists the ones a ``JumpParams`` asks
for, in the order the formulation stacks them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.kinematics import leg_points
from planner.model import (
    FRONT,
    HIND,
    ForceShapes,
    StanceScalings,
    StrideTrajectory,
    body_point,
    shoulder_position,
)
from planner.params import JumpParams

# Pieces of the stride (see planner.model.PIECES) and the phase each belongs to.
FRONT_STANCE, AERIAL_1, HIND_STANCE, AERIAL_2 = (0, 1), (2,), (3, 4), (5,)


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
    the knee (:func:`planner.kinematics.knee_offset`), at every sample of the leg's flight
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


@dataclass(frozen=True)
class ConstraintTerms:
    """What the constraint builders of :data:`CONSTRAINTS` are given."""

    traj: StrideTrajectory
    grid: SampleGrid
    obs: ObstacleSymbols
    params: JumpParams
    scalings: StanceScalings
    shapes: ForceShapes
    force_max_n: float


# Each block's builder by its Table II number (or our name).
CONSTRAINTS: dict[str, Callable[[ConstraintTerms], ConstraintBlock]] = {
    "22": lambda t: constraint_22_pitch(t.traj, t.grid, t.params),
    "23": lambda t: constraint_23_front_foot_clearance(t.traj, t.grid, t.obs, t.params),
    "24": lambda t: constraint_24_hind_foot_clearance(t.traj, t.grid, t.obs, t.params),
    "body": lambda t: constraint_body_clearance(t.traj, t.grid, t.obs, t.params),
    "legs": lambda t: constraint_legs_clearance(t.traj, t.grid, t.obs, t.params),
    "25": lambda t: constraint_25_front_foot_past(t.traj, t.grid, t.obs),
    "26": lambda t: constraint_26_hind_foot_past(t.traj, t.grid, t.obs),
    "27": lambda t: constraint_27_front_liftoff_shoulder(t.traj, t.params),
    "28": lambda t: constraint_28_hind_touchdown_shoulder(t.traj, t.params),
    "29": lambda t: constraint_29_hind_liftoff_shoulder(t.traj, t.params),
    "30": lambda t: constraint_30_landing_pitch(t.traj, t.params),
    "31": lambda t: constraint_31_landing_foot(t.traj),
    "32": lambda t: constraint_32_vertical_force(t.scalings, t.shapes, t.force_max_n),
    "33": lambda t: constraint_33_friction(t.scalings, t.params),
}


def constraint_names(params: JumpParams) -> tuple[str, ...]:
    """The blocks of the NLP for ``params``, in the order the formulation stacks them.

    Table II's, with "body" and "legs" when ``check_body`` and ``check_legs`` ask for them.
    """
    return (
        "22",
        "23",
        "24",
        *(("body",) if params.check_body else ()),
        *(("legs",) if params.check_legs else ()),
        "25",
        "26",
        "27",
        "28",
        "29",
        "30",
        "31",
        "32",
        "33",
    )
