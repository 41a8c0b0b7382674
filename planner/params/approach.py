"""The approach MPC's parameters (:class:`ApproachParams`, Sec. IV, Table I)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.params.checks import check_positive, check_range, check_vector
from planner.params.robot import GaitParams


@dataclass(frozen=True)
class ApproachParams:
    """Multiple-horizon approach MPC parameters (Sec. IV, Table I).

    Attributes:
        beta: Largest relative speed change per stride, |Δv_i| ≤ β v_i.
        mu: Discount base of the input weights r_i = max(μ^(i−(N−1)), μ_min) (eq. 7).
        mu_min: Floor of the input weights.
        q_final: Terminal weight Q_F as a 2×2 nested tuple (symmetric positive definite).
        goal_distance_m: Goal box on the final distance (d_F lower, upper).
        goal_speed_mps: Goal box on the final speed (v_F lower, upper).
        speed_bounds_mps: Speed bounds (v_min, v_max) on every predicted stride speed.
        step_period_s: The stride period T* of the model (eq. 2).
        speed_change_travel: κ, the share of a stride's speed change Δv_i that counts
            in its travel: d_{i+1} = d_i − T*(v_i + κ Δv_i). Eq. (2) is κ = ½ (the speed
            changes at an even rate over the stride); a robot whose stride stretches when
            it brakes and shortens when it speeds up covers less of the change (κ < ½).
        max_steps: Longest horizon N the planner considers. Eq. (8) bounds N for
            any finite d0; this cap keeps a far obstacle (beyond the horizon) a
            status instead of a QP with hundreds of variables.
    """

    beta: float = 0.3  # Table I
    mu: float = 1.1  # Table I (the text says μ < 1; Table I prints 1.1 — see approach.py)
    mu_min: float = 0.4  # Table I
    q_final: tuple[tuple[float, float], tuple[float, float]] = ((2.5, 0.0), (0.0, 1.0))  # Table I
    goal_distance_m: tuple[float, float] = (0.5, 0.9)  # Table I
    goal_speed_mps: tuple[float, float] = (1.8, 3.2)  # Table I
    speed_bounds_mps: tuple[float, float] = (1.0, 4.0)  # Table I
    step_period_s: float = GaitParams().stride_period_s  # Sec. IV: T*, from GaitParams
    speed_change_travel: float = 0.5  # Sec. IV, eq. 2
    # estimate: covers Fig. 4 (d0 ≤ 8 m needs N ≤ (8 − 0.5)/(1.0·0.33) ≈ 22.7) with margin
    max_steps: int = 30

    def __post_init__(self) -> None:
        steps = check_range("max_steps", self.max_steps, 1, 500)
        if isinstance(self.max_steps, bool) or steps != int(steps):
            raise ValueError(f"max_steps must be an integer in [1, 500], got {self.max_steps!r}")
        object.__setattr__(self, "max_steps", int(steps))
        check_range("beta", self.beta, 0.0, 1.0, low_open=True, high_open=True)
        check_range("speed_change_travel", self.speed_change_travel, 0.0, 1.0)
        check_range("mu", self.mu, 0.0, math.inf, low_open=True)
        check_range("mu_min", self.mu_min, 0.0, self.mu, low_open=True, high_open=True)
        try:
            q = np.asarray(self.q_final, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"q_final must be a 2x2 matrix, got {self.q_final!r}") from None
        if q.shape != (2, 2) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_final must be a finite 2x2 matrix, got {self.q_final!r}")
        if not np.allclose(q, q.T, atol=1e-12) or np.linalg.eigvalsh(q).min() <= 0.0:
            raise ValueError(f"q_final must be symmetric positive definite, got {self.q_final!r}")
        object.__setattr__(self, "q_final", tuple(tuple(float(v) for v in row) for row in q))
        for name, low in (
            ("goal_distance_m", 0.0),
            ("goal_speed_mps", 0.0),
            ("speed_bounds_mps", 0.0),
        ):
            lo, hi = check_vector(name, getattr(self, name), 2)
            check_range(f"{name}[0]", lo, low, math.inf)
            if lo > hi:
                raise ValueError(f"{name} must have lower <= upper, got {getattr(self, name)!r}")
            object.__setattr__(self, name, (lo, hi))
        check_range("speed_bounds_mps[0]", self.speed_bounds_mps[0], 0.0, math.inf, low_open=True)
        check_positive("step_period_s", self.step_period_s)

    @property
    def goal_center(self) -> np.ndarray:
        """The desired final state x_N^d, the middle of the goal box (eq. 5)."""
        return np.array(
            [sum(self.goal_distance_m) / 2.0, sum(self.goal_speed_mps) / 2.0], dtype=float
        )
