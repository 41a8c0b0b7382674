"""The jump NLP's parameters (:class:`JumpParams`) and its named choices (Sec. V-C, Table II).

See :mod:`planner.params` (which re-exports every name here) for the conventions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

from planner.params.checks import check_positive, check_range, check_vector
from planner.params.robot import GaitParams, RobotParams, SwingCurve


class Choice(StrEnum):
    """A named choice among strings: each member equals (and hashes as) its string.

    So existing strings, TOML presets and JSON keep working, and the repr is the
    string's (a ``repr`` of parameters, e.g. the warm-start table's key, is unchanged).
    """

    def __repr__(self) -> str:
        return repr(self.value)

    @classmethod
    def parse(cls, name: str, value: object) -> Choice:
        """The member equal to ``value``.

        Raises:
            ValueError: Naming the field, the value and the allowed values.
        """
        allowed = tuple(m.value for m in cls)
        if isinstance(value, str) and value in allowed:
            return cls(value)
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


class JumpSolver(Choice):
    """The jump NLP's solver (``JumpParams.solver``)."""

    SQP = "sqpmethod"  # CasADi's SQP
    IPOPT = "ipopt"


class JumpQPSolver(Choice):
    """The QP solver inside the SQP (``JumpParams.qp_solver``)."""

    DAQP = "daqp"
    QPOASES = "qpoases"


class JumpObjective(Choice):
    """The jump NLP's objective (``JumpParams.objective``)."""

    NONE = "none"  # Sec. V-C: the paper's feasibility problem
    MIN_PEAK_FORCE = "min_peak_force"
    MAX_CLEARANCE = "max_clearance"
    NOMINAL_LANDING = "nominal_landing"


JUMP_SOLVERS = tuple(m.value for m in JumpSolver)
JUMP_QP_SOLVERS = tuple(m.value for m in JumpQPSolver)
JUMP_OBJECTIVES = tuple(m.value for m in JumpObjective)

# Jump swing curves (Fig. 6, estimate). Both knees of the robot point backward, so a foot
# tucked close under the hip folds the leg and hangs the knee ~25 cm below the hip: the curves
# are shaped by where they put the KNEE (see planner.jump.knee_offset and the "legs" block).
# Front: from lift-off the foot goes to (-0.03..0, -0.13) under the shoulder, which puts the thigh
# horizontal and the knee level with the hip behind it (under the torso); it extends forward to
# the landing offset z~ = -0.40 only at the end, so the knee drops after the box.
# Hind: the foot goes up and back to (-0.20, -0.05), which raises the thigh to point back and up
# (hip angle -2.47 rad of the +-2.7 range) with the knee ~20 cm above the hip; the leg's lowest
# point is then the foot, 5 cm below the hip. It extends to the touchdown offset late in its long
# flight (which lasts past the front landing). A forward tuck (thigh horizontal, pointing forward)
# was tried: the thigh must sweep through vertical-down on the way, and the knee, 25 cm below
# the hip during the sweep, reached the box before the sweep ended (NLP infeasible at 40 cm).
# Both end at the gait's touchdown offset (x: 0.0 beyond the neutral point, z -0.40).
JUMP_SWING_FRONT = SwingCurve(
    x_m=(-0.08, -0.03, -0.03, 0.0, 0.12, 0.0),  # last: offset beyond the neutral point
    z_m=(-0.13, -0.13, -0.13, -0.13, -0.30, -0.40),
)
JUMP_SWING_HIND = SwingCurve(
    x_m=(-0.22, -0.20, -0.20, -0.20, -0.20, -0.20, -0.10, 0.0),  # last: beyond the neutral point
    z_m=(-0.15, -0.05, -0.05, -0.05, -0.05, -0.05, -0.30, -0.40),
)


@dataclass(frozen=True)
class JumpParams:
    """Constraints, swing curves and solver settings of the jump NLP (Sec. V-C, Table II).

    Table II was lost from our copy of the paper; the constraint set is the
    reconstruction of docs/design.md ("The jump"), numbered as there.

    Attributes:
        max_pitch_rad: Θ of (22), |θ(t)| ≤ Θ over the whole stride.
        window_m: w0 of (34): fore-aft clearance window; h_obs rises at
            d1 = d_near − w0/2 and falls at d2 = d_far + w0/2.
        sigmoid_sharpness_per_m: σ of the logistic functions in h_obs (34).
        safety_margin_m: Added to the sensed obstacle height (Sec. VI).
        body_safety_margin_m: Margin of the body-clearance constraint; None takes
            ``safety_margin_m``.
        check_legs: Add the knee/thigh/shank clearance block "legs" (ours, for the
            simulator's two-link legs; False with ``check_body`` False gives
            Table II's feet-only constraint set).
        check_body: Add the body-clearance constraint (ours; False gives the
            paper's feet-only constraint set).
        shoulder_height_bounds_m: (z_min, z_max) of (27) and (29): shoulder
            height of the stance leg at lift-off.
        hind_touchdown_shoulder_bounds_m: (z_min^h, z_max^h) of (28): hind
            shoulder height at hind touchdown t2.
        landing_pitch_bounds_rad: (θ_min, θ_max) of (30) at landing t4.
        landing_foot_offset_m: z̃_f of (31): front foot height relative to the
            front shoulder at landing (negative: below). None takes the front
            swing curve's last point; a value replaces that point.
        max_force_n: F_max of (32), the largest vertical force of one leg pair.
            None takes ``RobotParams.max_leg_force_n`` so sim and NLP agree.
        friction_coefficient: μ of (33), |α_x| ≤ μ α_z.
        flight_time_bounds_s: Bounds on the jumping flight duration T_air2.
        samples_per_phase: Constraint samples per gait phase (paper: 50-100).
        swing_front: Front swing-foot curve of the jump (Fig. 6); None takes
            the gait's. Its touchdown offset should equal the gait's.
        swing_hind: Hind swing-foot curve of the jump; None takes the gait's.
        solver: "sqpmethod" (CasADi SQP) or "ipopt".
        qp_solver: The QP solver of "sqpmethod": "daqp" (dual active set, no state
            between calls) or "qpoases" (CasADi hot-starts every QP from the last one
            solved, so a solve depends on the solves before it).
        hessian_approximation: "exact" (CasADi's second derivatives) or "limited-memory" (BFGS).
        objective: "none" (the paper's feasibility problem), "min_peak_force"
            (least largest vertical scaling), "max_clearance" (largest extra
            clearance over the obstacle) or "nominal_landing" (land in the pitch
            and pitch rate the jump started from: a front touchdown of the bound,
            so the landing stride starts as close to the gait as the jump allows).
        tolerance: Solver tolerance on constraint violation and optimality.
        max_iterations: Iteration limit of the solver.
        max_solve_time_s: Compute-time budget of one ``solve`` call, all starts, on the
            call's compute clock (:mod:`planner.clock`): no new start begins after it.
        max_clearance_bonus_m: Upper bound of the extra clearance that the
            "max_clearance" objective maximises.
        leg_window_m: Fore-aft window of the knee/thigh/shank clearance
            profile (the "legs" block), narrower than the feet's ``window_m``.
        leg_pad_m: Half-width added to the box for the link check (the
            links' capsule radius): links are checked over
            [near − pad, far + pad].
        front_knee_backward: The front knees point backward (knee behind the
            hip-foot line), as in the simulator's model.
        hind_knee_backward: The hind knees point backward.
        hind_leg_past_at_landing: Require the hind knee past the obstacle at
            t4 (the hind leg keeps flying, tucked, through the landing stance).
    """

    max_pitch_rad: float = math.radians(45.0)  # Sec. V-C: Θ = 45°
    window_m: float = 0.15  # Sec. V-C: w0 = 15 cm
    sigmoid_sharpness_per_m: float = 200.0  # Sec. V-C, eq. 34: σ = 200
    safety_margin_m: float = 0.03  # Sec. VI: 3 cm added to the sensed height
    body_safety_margin_m: float | None = None  # None: the feet's safety_margin_m
    check_body: bool = True  # ours: the paper (Table II) checks only the feet
    check_legs: bool = True  # ours: the knees of the simulator's legs
    shoulder_height_bounds_m: tuple[float, float] = (0.25, 0.48)  # estimate: 0.5 m leg, (27), (29)
    hind_touchdown_shoulder_bounds_m: tuple[float, float] = (0.30, 0.46)  # estimate, (28)
    landing_pitch_bounds_rad: tuple[float, float] = (-0.35, 0.35)  # estimate, (30): ±20°
    landing_foot_offset_m: float | None = None  # (31): the front swing curve's last z (-0.40)
    max_force_n: float | None = None  # (32): RobotParams.max_leg_force_n (1000 N per pair)
    friction_coefficient: float = 0.8  # estimate, (33): rubber foot on a floor
    flight_time_bounds_s: tuple[float, float] = (0.05, 0.8)  # estimate
    samples_per_phase: int = 50  # Sec. V-C: 50-100 per phase
    swing_front: SwingCurve | None = JUMP_SWING_FRONT  # estimate, Fig. 6 with a deeper tuck
    swing_hind: SwingCurve | None = JUMP_SWING_HIND  # estimate, "similar pattern"
    # bench/bench_jump.py, 100 random obstacles: SQP solved 45/45 feasible ones warm (median
    # 7.5 ms with DAQP, 8.4 ms with qpOASES), IPOPT 42/45 within the 0.3 s budget (median
    # 110 ms, 15x slower).
    solver: JumpSolver = JumpSolver.SQP
    # The autonomy sweep (100 episodes, seed 7) cleared 56 with qpOASES and 87 with DAQP: one
    # worker's planner, hot-started from an earlier episode's QPs, failed every later jump
    # that a fresh planner solved in 50 ms. With DAQP a used planner, reset, solves bit for
    # bit like a new one; the speed is the same (bench/bench_jump.py).
    qp_solver: JumpQPSolver = JumpQPSolver.DAQP
    objective: JumpObjective = JumpObjective.NONE  # Sec. V-C: zero objective
    hessian_approximation: str = "limited-memory"  # or "exact"; measured, see bench_jump.py
    tolerance: float = 1e-6  # estimate
    max_iterations: int = 40  # estimate: SQP converges in < 20 when it converges
    max_solve_time_s: float = 0.3  # the stride budget: a plan must be ready at the next touchdown
    max_clearance_bonus_m: float = 0.2  # estimate
    leg_window_m: float = 0.10  # estimate: h_obs at full height over the slab (pad + 3/σ)
    leg_pad_m: float = 0.02  # sim: thigh capsule radius (shank 1.2 cm, foot 2 cm)
    front_knee_backward: bool = True  # must match sim.model.ModelParams.front_knee_backward
    hind_knee_backward: bool = True  # must match sim.model.ModelParams.hind_knee_backward
    hind_leg_past_at_landing: bool = True  # hind knee past the obstacle at t4

    def __post_init__(self) -> None:
        check_range("max_pitch_rad", self.max_pitch_rad, 0.0, math.pi / 2, low_open=True)
        check_range("window_m", self.window_m, 0.0, 2.0)
        check_positive("sigmoid_sharpness_per_m", self.sigmoid_sharpness_per_m)
        check_range("safety_margin_m", self.safety_margin_m, 0.0, 0.5)
        for name in ("check_body", "check_legs"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if self.body_safety_margin_m is not None:
            check_range("body_safety_margin_m", self.body_safety_margin_m, 0.0, 0.5)
        for name, low, high in (
            ("shoulder_height_bounds_m", 0.0, 2.0),
            ("hind_touchdown_shoulder_bounds_m", 0.0, 2.0),
            ("landing_pitch_bounds_rad", -math.pi / 2, math.pi / 2),
            ("flight_time_bounds_s", 0.0, 5.0),
        ):
            lo, hi = check_vector(name, getattr(self, name), 2)
            check_range(f"{name}[0]", lo, low, high)
            check_range(f"{name}[1]", hi, low, high)
            if lo > hi:
                raise ValueError(f"{name} must have lower <= upper, got {getattr(self, name)!r}")
            object.__setattr__(self, name, (lo, hi))
        if self.landing_foot_offset_m is not None:
            check_range("landing_foot_offset_m", self.landing_foot_offset_m, -2.0, 0.0)
        if self.max_force_n is not None:
            check_positive("max_force_n", self.max_force_n)
        check_range("friction_coefficient", self.friction_coefficient, 0.0, 5.0, low_open=True)
        if not isinstance(self.samples_per_phase, int) or not 4 <= self.samples_per_phase <= 500:
            raise ValueError(
                f"samples_per_phase must be an integer in [4, 500], got {self.samples_per_phase!r}"
            )
        for name in ("swing_front", "swing_hind"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, SwingCurve):
                raise ValueError(f"{name} must be a SwingCurve or None, got {value!r}")
        for name, kind in (
            ("solver", JumpSolver),
            ("qp_solver", JumpQPSolver),
            ("objective", JumpObjective),
        ):
            object.__setattr__(self, name, kind.parse(name, getattr(self, name)))
        if self.hessian_approximation not in ("exact", "limited-memory"):
            raise ValueError(
                "hessian_approximation must be 'exact' or 'limited-memory', "
                f"got {self.hessian_approximation!r}"
            )
        check_range("tolerance", self.tolerance, 0.0, 1e-2, low_open=True)
        if not isinstance(self.max_iterations, int) or not 1 <= self.max_iterations <= 10000:
            raise ValueError(
                f"max_iterations must be an integer in [1, 10000], got {self.max_iterations!r}"
            )
        check_range("max_solve_time_s", self.max_solve_time_s, 0.0, 60.0, low_open=True)
        check_range("max_clearance_bonus_m", self.max_clearance_bonus_m, 0.0, 1.0, low_open=True)
        check_range("leg_window_m", self.leg_window_m, 0.0, 2.0)
        check_range("leg_pad_m", self.leg_pad_m, 0.0, 0.5 * self.leg_window_m)
        for name in ("front_knee_backward", "hind_knee_backward", "hind_leg_past_at_landing"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")

    def jump_gait(self, gait: GaitParams) -> GaitParams:
        """The gait with this jump's swing curves (and z̃_f of (31) as the front touchdown z)."""
        front = self.swing_front or gait.swing_front
        hind = self.swing_hind or gait.swing_hind
        if self.landing_foot_offset_m is not None:
            front = SwingCurve(front.x_m, (*front.z_m[:-1], self.landing_foot_offset_m))
        return replace(gait, swing_front=front, swing_hind=hind)

    def body_margin(self) -> float:
        """Safety margin of the body-clearance constraint."""
        if self.body_safety_margin_m is None:
            return self.safety_margin_m
        return float(self.body_safety_margin_m)

    def force_limit_n(self, robot: RobotParams) -> float:
        """F_max of (32): this value, or the robot's leg-pair force limit."""
        return robot.max_leg_force_n if self.max_force_n is None else float(self.max_force_n)
