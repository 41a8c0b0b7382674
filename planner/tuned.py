"""Parameter presets: tuned for the simulated robot, or the paper's as published.

Two sets of planner parameters exist side by side:

- :func:`robot_defaults` (``preset="robot"``): tuned on the MuJoCo robot of
  :mod:`sim` (its goal box, stride model, terminal weight and jump objective),
  and what the autonomy loop, the sweeps and the studio use;
- :func:`paper_defaults` (``preset="paper"``): Table I's ``ApproachParams()``
  and the paper's ``JumpParams()`` (its zero objective, plus this project's body
  and knee clearance checks, which the paper's feet-only constraints lack),
  planned from the model's orbit without a touchdown bias. Table I's goal box
  (0.5–0.9 m, 1.8–3.2 m/s) is the paper's, for its robot and its reference point:
  a plan that ends in it may end outside the box this robot can jump from.

The measurements behind each tuned value are in docs/tuning.md (a table per
parameter, with the command that produced it); the comments here keep the reasons.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from planner.params import ApproachParams, JumpParams, check_range

# Goal box of the approach for this robot: where the knee-aware jump NLP is feasible from
# the nominal bound's touchdown state for every height 27.5–40 cm (+3 cm margin); below
# 2.3 m/s the jump's reach collapses (docs/tuning.md, "Goal box").
ROBOT_GOAL_DISTANCE_M = (0.76, 0.86)
ROBOT_GOAL_SPEED_MPS = (2.4, 2.65)
# κ of eq. 2: the stride that changes the speed stretches when braking and shortens when
# speeding up, so it covers about v_i T* whatever Δv_i; κ = 0 predicts one stride best of
# the valid 0–1 (docs/tuning.md, "Speed-change travel").
ROBOT_SPEED_CHANGE_TRAVEL = 0.0
# Terminal weight on the distance: Table I's 2.5 /m² is for its 40 cm wide box; in this
# 10 cm box plans ended on the box's edge, and the robot's 10–15 % speed-tracking lag then
# put the jump stride outside it (docs/tuning.md, "Terminal weight").
ROBOT_Q_FINAL = ((25.0, 0.0), (0.0, 1.0))
ROBOT_APPROACH = ApproachParams(
    goal_distance_m=ROBOT_GOAL_DISTANCE_M,
    goal_speed_mps=ROBOT_GOAL_SPEED_MPS,
    speed_change_travel=ROBOT_SPEED_CHANGE_TRAVEL,
    q_final=ROBOT_Q_FINAL,
)


@dataclass(frozen=True)
class GoalBox:
    """Where the approach aims and how far the loop reaches, for one nominal running speed.

    Attributes:
        nominal_speed_mps: The running speed the row is for.
        distance_m: Goal box on the jump stride's distance (CoM to the near face), m.
        speed_mps: Goal box on the jump stride's speed, m/s.
        fallback_distance_m: The wider box aimed for when the goal box is out of reach.
        fallback_speed_mps: Its speeds.
        max_jump_distance_m: Farthest jump-stride distance a "stretch" jump is tried from.
        max_approach_speed_mps: Highest speed of any approach stride (the approach MPC's
            ``speed_bounds_mps[1]``).
    """

    nominal_speed_mps: float
    distance_m: tuple[float, float]
    speed_mps: tuple[float, float]
    fallback_distance_m: tuple[float, float]
    fallback_speed_mps: tuple[float, float]
    max_jump_distance_m: float
    max_approach_speed_mps: float


# The goal box by nominal speed (docs/tuning.md, "Speed range"). A 3.2 m/s bound braking into
# the 2.4 m/s box took −0.9 m/s strides, off the orbit the jump is planned from, and then had
# to speed up 0.7 m/s after the landing; jumping at 3.0–3.35 m/s instead (where the NLP's
# reach is widest, 0.95–1.3 m for 46 cm) hit the motors' limits in the jump stride and fell
# after the landing. So a fast bound brakes to 2.6–2.9 m/s, where the box is a 10 cm window
# inside the reach for 27.5–43 cm. Below 2.4 m/s the reach collapses, so a slow bound speeds
# up into the 2.4 m/s box. Linear in between; the 2.4 m/s row is the one tuned there
# ("Goal box"), so the loop at 2.4 m/s is unchanged.
ROBOT_GOAL_BOXES = (
    GoalBox(2.4, ROBOT_GOAL_DISTANCE_M, ROBOT_GOAL_SPEED_MPS, (0.70, 0.95), (2.3, 3.0), 1.1, 4.0),
    GoalBox(2.8, (0.85, 0.95), (2.6, 2.85), (0.75, 1.02), (2.45, 3.1), 1.15, 3.1),
    GoalBox(3.2, (0.87, 0.97), (2.65, 2.9), (0.78, 1.05), (2.5, 3.1), 1.2, 3.3),
)


def robot_goal_box(nominal_speed_mps: float) -> GoalBox:
    """The goal box for a nominal running speed: :data:`ROBOT_GOAL_BOXES` interpolated.

    Speeds below the first row take the first row's box, above the last the last's.

    Raises:
        ValueError: If the speed is outside 0.5–4 m/s (the loop's nominal speeds).
    """
    v = check_range("nominal_speed_mps", nominal_speed_mps, 0.5, 4.0)
    rows = ROBOT_GOAL_BOXES
    speeds = [r.nominal_speed_mps for r in rows]
    if v <= speeds[0]:
        return replace(rows[0], nominal_speed_mps=v)
    if v >= speeds[-1]:
        return replace(rows[-1], nominal_speed_mps=v)
    i = int(np.searchsorted(speeds, v)) - 1
    a, b = rows[i], rows[i + 1]
    w = (v - a.nominal_speed_mps) / (b.nominal_speed_mps - a.nominal_speed_mps)

    def mix(x, y):
        if isinstance(x, tuple):
            return tuple(mix(p, q) for p, q in zip(x, y, strict=True))
        return float(round((1.0 - w) * x + w * y, 6))

    return GoalBox(
        v,
        mix(a.distance_m, b.distance_m),
        mix(a.speed_mps, b.speed_mps),
        mix(a.fallback_distance_m, b.fallback_distance_m),
        mix(a.fallback_speed_mps, b.fallback_speed_mps),
        mix(a.max_jump_distance_m, b.max_jump_distance_m),
        mix(a.max_approach_speed_mps, b.max_approach_speed_mps),
    )


def robot_approach(nominal_speed_mps: float) -> ApproachParams:
    """:data:`ROBOT_APPROACH` with the goal box of :func:`robot_goal_box` at this speed."""
    box = robot_goal_box(nominal_speed_mps)
    low = ROBOT_APPROACH.speed_bounds_mps[0]
    return replace(
        ROBOT_APPROACH,
        goal_distance_m=box.distance_m,
        goal_speed_mps=box.speed_mps,
        speed_bounds_mps=(low, box.max_approach_speed_mps),
    )


# The loop's jump NLP: the paper's constraints with the "nominal_landing" objective (land in
# the pitch and pitch rate the jump started from; the paper's zero objective's arbitrary
# feasible point landed more nose-down than the bound). The torso gets 6 cm instead of the
# feet's 3: the simulator's state is the whole robot's CoM, and with the legs tucked the
# torso flies ~1.3 cm below it, which the NLP's body (centred on the CoM) does not model
# (docs/tuning.md, "Jump objective" and "Body margin").
ROBOT_JUMP = JumpParams(objective="nominal_landing", body_safety_margin_m=0.06)

# Prior of the (z, θ, ż, θ̇) offset of the simulated touchdown state from the model's
# periodic orbit: the simulated bound touches down higher and pitching down slower (legs
# with mass, the foot PD). Jump plans start from the orbit plus this (docs/tuning.md,
# "Touchdown bias").
ROBOT_TOUCHDOWN_BIAS = (0.011, 0.009, 0.076, 0.38)
# SQP iteration cap of the in-flight re-plan: from a warm start 2–3 cm off, 12 iterations
# take ≤ 18 ms and are feasible wherever the full solve is (see JumpPlanner.refine).
ROBOT_REFINE_MAX_ITERATIONS = 12

NO_BIAS = (0.0, 0.0, 0.0, 0.0)


class Preset(StrEnum):
    """The parameter presets: equal to their names ("robot", "paper")."""

    ROBOT = "robot"
    PAPER = "paper"


@dataclass(frozen=True)
class Defaults:
    """One preset's planner parameters.

    Attributes:
        preset: Which preset.
        approach: Approach MPC parameters.
        jump: Jump NLP parameters.
        touchdown_bias: (z, θ, ż, θ̇) added to the orbit's touchdown state to give the
            jump plan's start.
    """

    preset: Preset
    approach: ApproachParams
    jump: JumpParams
    touchdown_bias: tuple[float, float, float, float]


def robot_defaults() -> Defaults:
    """The parameters tuned for the simulated robot (what the loop and the studio use)."""
    return Defaults(Preset.ROBOT, ROBOT_APPROACH, ROBOT_JUMP, ROBOT_TOUCHDOWN_BIAS)


def paper_defaults() -> Defaults:
    """The paper's parameters: Table I's ``ApproachParams()``, ``JumpParams()``, no bias."""
    return Defaults(Preset.PAPER, ApproachParams(), JumpParams(), NO_BIAS)


def defaults(preset: str) -> Defaults:
    """The preset's parameters by name.

    Raises:
        ValueError: If the name is not one of :class:`Preset`'s.
    """
    if preset not in tuple(Preset):
        allowed = ", ".join(repr(str(p)) for p in Preset)
        raise ValueError(f"preset must be one of {allowed}, got {preset!r}")
    return robot_defaults() if preset == Preset.ROBOT else paper_defaults()
