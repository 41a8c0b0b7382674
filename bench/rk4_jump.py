"""Baseline for bench_jump.py: the jump NLP with the stride integrated by RK4 inside the NLP.

Same variables, parameters and constraint blocks as :mod:`planner.jump`; only
the dynamics differ: instead of the closed-form Bézier pieces, the state at
each constraint sample comes from explicit RK4 steps (one per sample
interval) of eqs. 11-13. This is what the paper's closed form replaces.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner import bezier, jump
from planner.model import (
    FRONT,
    HIND,
    PIECES,
    StrideTrajectory,
    shoulder_position,
    touchdown_offset_x,
)
from planner.params import GaitParams, JumpParams, RobotParams


@dataclass
class _Piece:
    leg: str | None
    t_start_s: Any
    duration_s: Any
    foot_x_m: Any
    x: list
    z: list
    pitch: list
    vx: list
    states: list  # (x, z, θ, ẋ, ż, θ̇) at each sample


class RK4Stride:
    """Duck-typed stand-in for StrideTrajectory whose samples come from RK4.

    Only the state samples differ: feet, shoulders and body corners use
    StrideTrajectory's own geometry on them, so both NLPs have the same constraints.
    """

    symbolic = True
    _swing = StrideTrajectory._swing
    sample_time = StrideTrajectory.sample_time
    sample_shoulder = StrideTrajectory.sample_shoulder
    sample_foot = StrideTrajectory.sample_foot
    sample_body_corners = StrideTrajectory.sample_body_corners

    def __init__(self, state, scalings, flight, robot, gait, shapes, grid):
        self.robot, self.gait = robot, gait
        m, g, alpha = robot.mass_kg, robot.gravity_mps2, robot.inertia_ratio
        half = 0.5 * gait.stance_duration_s
        durations = (half, half, gait.aerial_duration_s, half, half, flight)
        channel = {
            FRONT: (scalings.alpha_x_front, scalings.alpha_z_front, shapes.front_x, shapes.front_z),
            HIND: (scalings.alpha_x_hind, scalings.alpha_z_hind, shapes.hind_x, shapes.hind_z),
        }
        self.pieces = []
        q = list(state)
        t_start = 0.0
        foot_x = None
        for k, ((_, leg), duration) in enumerate(zip(PIECES, durations, strict=True)):
            s_grid = grid.per_piece[k]
            h = duration / (len(s_grid) - 1)
            if leg is not None:
                ax, az, sx, sz = channel[leg]
                half_index = 0 if PIECES[k - 1][1] != leg else 1
                if half_index == 0:
                    # The neutral-point placement of the closed form (planner.model).
                    foot_x = shoulder_position(q[0], q[1], q[2], leg, robot)[0]
                    foot_x = foot_x + touchdown_offset_x(q[3], leg, gait)
                cx = [sx[half_index][i] for i in range(4)]
                cz = [sz[half_index][i] for i in range(4)]

                def u(s, ax=ax, az=az, cx=cx, cz=cz):
                    return ax / m * bezier.evaluate_at(cx, s), az / m * bezier.evaluate_at(cz, s)
            else:
                foot_x = None

                def u(s):
                    return 0.0, 0.0

            def f(y, s, u=u, foot_x=foot_x):
                ux, uz = u(s)
                lever = 0.0 if foot_x is None else foot_x
                return [y[3], y[4], y[5], ux, uz - g, alpha * (-(y[0] - lever) * uz + y[1] * ux)]

            states = [q]
            ds = 1.0 / (len(s_grid) - 1)
            for i in range(len(s_grid) - 1):
                s0 = i * ds
                k1 = f(q, s0)
                k2 = f([a + 0.5 * h * b for a, b in zip(q, k1, strict=True)], s0 + 0.5 * ds)
                k3 = f([a + 0.5 * h * b for a, b in zip(q, k2, strict=True)], s0 + 0.5 * ds)
                k4 = f([a + h * b for a, b in zip(q, k3, strict=True)], s0 + ds)
                q = [
                    a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
                    for a, b1, b2, b3, b4 in zip(q, k1, k2, k3, k4, strict=True)
                ]
                states.append(q)
            self.pieces.append(
                _Piece(
                    leg,
                    t_start,
                    duration,
                    foot_x,
                    [s[0] for s in states],
                    [s[1] for s in states],
                    [s[2] for s in states],
                    [s[3] for s in states],
                    states,
                )
            )
            t_start = t_start + duration
        self.grid = grid

    @property
    def phase_times(self):
        """(t1, t2, t3, t4)."""
        ends = [p.t_start_s + p.duration_s for p in self.pieces]
        return ends[1], ends[2], ends[4], ends[5]

    def final_state(self):
        """State at t4."""
        return tuple(self.pieces[-1].states[-1])

    def _index(self, k, s):
        n = len(self.grid.per_piece[k]) - 1
        return [round(float(v) * n) for v in np.atleast_1d(s)]

    def _column(self, k, s, j):
        import casadi as ca

        return ca.vertcat(*[self.pieces[k].states[i][j] for i in self._index(k, s)])

    def sample_state(self, k, s):
        """State at grid samples s of piece k."""
        return tuple(self._column(k, s, j) for j in range(6))


class RK4JumpPlanner(jump.JumpPlanner):
    """JumpPlanner whose NLP integrates the stride with RK4 (benchmark baseline only)."""

    def __init__(self, robot=RobotParams(), gait=GaitParams(), params=JumpParams()):
        original = jump.build_stride

        def rk4_build(state, scalings, flight, robot_, gait_, shapes):
            grid = jump.SampleGrid.uniform(params.samples_per_phase)
            return RK4Stride(state, scalings, flight, robot_, gait_, shapes, grid)

        original_nlp = jump.build_jump_nlp

        def rk4_nlp(*args):
            jump.build_stride = rk4_build  # only while the NLP is formulated
            try:
                return original_nlp(*args)
            finally:
                jump.build_stride = original

        # Solutions (and the planner's warm-up solve) are still evaluated in closed form.
        jump.build_jump_nlp = rk4_nlp
        try:
            super().__init__(robot, gait, params)
        finally:
            jump.build_jump_nlp = original_nlp
