"""Verification of a jump plan: its clearance above the true box on a fine time grid.

Independent of the NLP's constraint samples and of its smooth clearance profile (34):
the sharp-edged box, every foot, the torso's lower edge and every point of the legs'
links, on a grid of thousands of instants (:func:`box_clearance`).
"""

from __future__ import annotations

import math

import numpy as np

from planner.kinematics import knee_offset
from planner.model import (
    FRONT,
    HIND,
    Obstacle,
    StrideTrajectory,
    shoulder_position,
)
from planner.params import (
    check_range,
)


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
