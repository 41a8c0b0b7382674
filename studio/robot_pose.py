"""Robot pose for drawing: body, shoulders, knees and feet from a planned trajectory.

Pure numpy. The planner's model has massless legs and reports only shoulder
and foot positions; the knees follow from two-link inverse kinematics with
the thigh and shank lengths of :class:`~planner.params.RobotParams` (front
knees bend backward like an elbow, hind knees forward, as in a quadruped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.model import StrideTrajectory
from planner.params import RobotParams


def knee_position(
    hip_xz: np.ndarray, foot_xz: np.ndarray, thigh_m: float, shank_m: float, forward: bool
) -> np.ndarray:
    """Knee (x, z) of a planar two-link leg reaching from the hip towards the foot.

    A foot beyond reach is treated as at full extension along the hip–foot line.

    Args:
        hip_xz: Hip position.
        foot_xz: Foot position.
        thigh_m: Hip–knee length.
        shank_m: Knee–foot length.
        forward: Knee ahead of the hip–foot line (else behind it).

    Returns:
        The knee position.
    """
    hip, foot = np.asarray(hip_xz, float), np.asarray(foot_xz, float)
    delta = foot - hip
    dist = float(np.hypot(*delta))
    reach = thigh_m + shank_m
    if dist < 1e-9:
        return hip + np.array([0.0, -thigh_m])
    u = delta / dist
    dist = float(np.clip(dist, abs(thigh_m - shank_m) + 1e-9, reach))
    a = (thigh_m**2 - shank_m**2 + dist**2) / (2.0 * dist)
    h = float(np.sqrt(max(thigh_m**2 - a**2, 0.0)))
    normal = np.array([-u[1], u[0]])  # u rotated +90°: points forward for a leg pointing down
    return hip + a * u + (h if forward else -h) * normal


@dataclass(frozen=True)
class RobotPose:
    """One drawable pose in the world's x–z plane.

    Attributes:
        com_xz: CoM position.
        pitch_rad: Body pitch θ, nose-up positive.
        shoulders: (front, hind) hip positions, shape (2, 2).
        knees: (front, hind) knee positions, shape (2, 2).
        feet: (front, hind) foot positions, shape (2, 2).
    """

    com_xz: np.ndarray
    pitch_rad: float
    shoulders: np.ndarray
    knees: np.ndarray
    feet: np.ndarray


def pose_at(
    traj: StrideTrajectory, t_s: float, x_offset_m: float = 0.0, robot: RobotParams | None = None
) -> RobotPose:
    """The robot pose at time ``t_s`` of a numeric stride trajectory.

    Args:
        traj: The trajectory.
        t_s: Time from the stride's start (clipped to the stride).
        x_offset_m: Added to every x (the trajectory's origin in the world).
        robot: Link lengths (the trajectory's robot when None).

    Returns:
        The pose.
    """
    robot = robot or traj.robot
    state = traj.state(t_s)[0]
    sh = traj.shoulders(t_s)[0].reshape(2, 2)
    ft = traj.feet(t_s)[0].reshape(2, 2)
    sh[:, 0] += x_offset_m
    ft[:, 0] += x_offset_m
    knees = np.array(
        [
            knee_position(sh[0], ft[0], robot.thigh_length_m, robot.shank_length_m, False),
            knee_position(sh[1], ft[1], robot.thigh_length_m, robot.shank_length_m, False),
        ]
    )
    return RobotPose(np.array([state[0] + x_offset_m, state[1]]), float(state[2]), sh, knees, ft)
