"""Kinematics of the sagittal two-link leg, the one copy the planner and the sim share.

Each leg pair is a thigh of length l1 from the hip (shoulder) axis and a shank of
length l2 to the foot. Joint convention of the sim's MJCF: both hinges have axis
``0 -1 0``, so a positive hip angle q1 swings the foot forward and a positive knee
angle q2 bends the knee backward; the thigh direction is (sin q1, −cos q1), the
shank direction (sin(q1+q2), −cos(q1+q2)), in the body frame (x forward, z up).

The knee's direction is a flag: ``backward=True`` (the knee behind the hip-foot
line) is the knee sign +1 of :func:`knee_sign`, the positive knee angles.

* :func:`leg_fk`, :func:`leg_ik`: joint angles ↔ foot relative to the hip (floats).
* :func:`leg_jacobian`: ∂foot/∂(q1, q2) (floats).
* :func:`knee_offset`, :func:`leg_points`: the knee (and link mid-points) from the
  hip and foot positions alone, for numbers, numpy arrays or CasADi expressions
  (the jump NLP's knee and link clearance, see docs/design.md).

The reachable annulus is |l1 − l2| < d < l1 + l2 for the hip-foot distance d; the
inverse maps clip d into it (1 µm inside), so an unreachable target gives the
stretched or folded leg rather than a NaN.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from planner.params import RobotParams

REACH_MARGIN_M = 1e-6  # the inverse maps clip d this far inside the annulus


def knee_sign(backward: bool = True) -> float:
    """+1 for a knee that points backward (knee angle > 0), −1 for one that points forward."""
    return 1.0 if backward else -1.0


def leg_fk(hip: float, knee: float, robot: RobotParams = RobotParams()) -> tuple[float, float]:
    """Foot position relative to the hip axis in the body frame (inverse of :func:`leg_ik`).

    Args:
        hip: Hip angle q1 (rad).
        knee: Knee angle q2 (rad).
        robot: Link lengths.

    Returns:
        (x, z) of the foot relative to the hip.
    """
    l1, l2 = robot.thigh_length_m, robot.shank_length_m
    return (
        l1 * math.sin(hip) + l2 * math.sin(hip + knee),
        -l1 * math.cos(hip) - l2 * math.cos(hip + knee),
    )


def leg_jacobian(
    hip: float, knee: float, robot: RobotParams = RobotParams()
) -> tuple[float, float, float, float]:
    """Derivative of :func:`leg_fk` with respect to the joint angles.

    Args:
        hip: Hip angle q1 (rad).
        knee: Knee angle q2 (rad).
        robot: Link lengths.

    Returns:
        (∂x/∂q1, ∂z/∂q1, ∂x/∂q2, ∂z/∂q2) of the foot in the body frame.
    """
    l1, l2 = robot.thigh_length_m, robot.shank_length_m
    q12 = hip + knee
    a2, b2 = l2 * math.cos(q12), l2 * math.sin(q12)
    return l1 * math.cos(hip) + a2, l1 * math.sin(hip) + b2, a2, b2


def leg_ik(
    foot_in_hip: tuple[float, float], robot: RobotParams = RobotParams(), sign: float = 1.0
) -> tuple[float, float]:
    """Hip and knee angles that put the foot at a point in the body frame.

    Args:
        foot_in_hip: Foot (x forward, z up) relative to the hip axis, body frame.
        robot: Link lengths.
        sign: Knee branch, :func:`knee_sign` (+1 knee backward, −1 knee forward).

    Returns:
        (hip, knee) angles in rad; the target is clipped to the reachable annulus.
    """
    l1, l2 = robot.thigh_length_m, robot.shank_length_m
    px, pz = foot_in_hip
    d = min(max(math.hypot(px, pz), abs(l1 - l2) + REACH_MARGIN_M), l1 + l2 - REACH_MARGIN_M)
    cos_knee = (d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    knee = math.copysign(math.acos(min(max(cos_knee, -1.0), 1.0)), sign)
    hip = math.atan2(px, -pz) - math.atan2(l2 * math.sin(knee), l1 + l2 * math.cos(knee))
    return hip, knee


def knee_offset(dx: Any, dz: Any, robot: RobotParams, backward: bool = True) -> tuple[Any, Any]:
    """Knee position relative to the hip for a foot at (dx, dz) from the hip (2-link IK).

    With thigh l1, shank l2 and d = |p| the hip-foot distance, the knee lies at
    a = (l1² − l2² + d²) / (2d) along p̂ and h = √(l1² − a²) off it:
    knee = a p̂ + s h (p_z, −p_x)/d, s = +1 for a knee that points backward
    (behind the hip-foot line; for l1 = l2 = l this is p/2 + √(l² − d²/4) (p_z, −p_x)/d).
    The construction commutes with rotations, so a world-aligned offset gives
    the world-aligned knee directly (rotating into the body frame by −θ and back
    changes nothing). d is clipped to the reachable annulus, as :func:`leg_ik`
    clips its target.

    Args:
        dx: Foot minus hip, x (numbers, arrays or CasADi expressions).
        dz: Foot minus hip, z.
        robot: Link lengths.
        backward: The knee points backward (:func:`knee_sign` +1).

    Returns:
        (x, z) of the knee relative to the hip.
    """
    sym = isinstance(dx, ca.SX | ca.MX) or isinstance(dz, ca.SX | ca.MX)
    sqrt, fmin, fmax = (ca.sqrt, ca.fmin, ca.fmax) if sym else (np.sqrt, np.minimum, np.maximum)
    l1, l2 = robot.thigh_length_m, robot.shank_length_m
    d = fmin(fmax(sqrt(dx * dx + dz * dz), abs(l1 - l2) + REACH_MARGIN_M), l1 + l2 - REACH_MARGIN_M)
    a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d)
    h = sqrt(fmax(l1 * l1 - a * a, 1e-8))  # floored: √ has no derivative at 0 (NaN Hessian)
    s = knee_sign(backward)
    return (a * dx + s * h * dz) / d, (a * dz - s * h * dx) / d


def leg_points(
    hip: tuple[Any, Any], foot: tuple[Any, Any], robot: RobotParams, backward: bool = True
) -> dict[str, tuple[Any, Any]]:
    """World (x, z) of the knee and of the thigh's and shank's mid-points of one leg pair.

    Args:
        hip: World (x, z) of the hip axis (numbers, arrays or CasADi expressions).
        foot: World (x, z) of the foot.
        robot: Link lengths.
        backward: The knee points backward.

    Returns:
        Dict with "knee", "thigh_mid" and "shank_mid".
    """
    (xs, zs), (xf, zf) = hip, foot
    kx, kz = knee_offset(xf - xs, zf - zs, robot, backward)
    knee = (xs + kx, zs + kz)
    return {
        "knee": knee,
        "thigh_mid": (xs + 0.5 * kx, zs + 0.5 * kz),
        "shank_mid": (0.5 * (knee[0] + xf), 0.5 * (knee[1] + zf)),
    }
