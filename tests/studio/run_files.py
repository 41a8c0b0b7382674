"""Synthetic saved runs for the file tests: the right shapes, no simulation needed."""

from __future__ import annotations

import numpy as np

from studio.runner import (
    Frame,
    LiveScan,
    PlannedJump,
    RunRecord,
    SampledTrajectory,
    _LoadedSolution,
    robot_shape,
)
from studio.settings import StudioSettings

SHAPE = robot_shape()


def synthetic_record(n_frames: int = 40, n_scans: int = 3) -> RunRecord:
    """A run of ``n_frames`` frames with scans, one executed jump and a course."""
    nb = len(SHAPE.body_names)
    t = np.linspace(0.0, 0.3, 50)
    traj = SampledTrajectory(t, np.zeros((50, 6)), np.zeros((50, 4)), np.ones((50, 4)))
    jump = PlannedJump(2, 1.0, _LoadedSolution(traj), True)
    scans = [
        LiveScan(0.1 * k, np.full(541, 2.0), np.linspace(-1.0, 1.0, 541), 0.0, (0.1 * k, 0.4))
        for k in range(n_scans)
    ]
    course = ((4.0, 0.05, 0.3),)
    rec = RunRecord(StudioSettings(), 0.0, list(SHAPE.body_names))
    for i in range(n_frames):
        rec.frames.append(
            Frame(
                index=i,
                time_s=0.01 * i,
                qpos=np.full(SHAPE.nq, 0.001 * i),
                xpos=np.full((nb, 3), 0.01 * i),
                xquat=np.tile([1.0, 0.0, 0.0, 0.0], (nb, 1)),
                com=np.array([0.01 * i, 0.4, 0.0, 2.4]),
                feet=np.zeros((2, 2)),
                stance=(i % 2 == 0, i % 3 == 0),
                force_applied=np.zeros((2, 2)),
                force_profile=np.zeros((2, 2)),
                mode="running",
                stride=i // 10,
                touchdown=i % 10 == 0,
                scan=scans[min(i * n_scans // n_frames, n_scans - 1)],
                jump=jump if i >= n_frames // 2 else None,
                course=course,
            )
        )
    rec.strides = [
        {"index": k, "time_s": 0.1 * k, "mode": "running", "speed_mps": 2.4, "n_star": None}
        for k in range(n_frames // 10)
    ]
    rec.summary = {
        "outcome": "cleared",
        "reason": "all obstacles cleared",
        "obstacles": [
            {
                "obstacle": {"distance_m": 4.0, "height_m": 0.3, "depth_m": 0.05},
                "cleared": True,
                "min_clearance_m": 0.05,
            }
        ],
        "jump_solve_times_s": [0.02],
        "sim_time_s": 0.4,
        "wall_time_s": 0.5,
    }
    rec.changes = [(0.1, "speed 2.50 m/s applied from stride 1")]
    return rec
