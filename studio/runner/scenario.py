"""The episode and the simulated scanner the panels describe."""

from __future__ import annotations

import dataclasses

import numpy as np

from planner.model import Obstacle
from sim.episode import Scenario
from sim.lidar import LidarParams
from studio.settings import LidarSettings, StudioSettings

MIN_GAP_M = 0.5  # Scenario's smallest distance from the start CoM to a face


def scenario_from_settings(settings: StudioSettings) -> tuple[Scenario, list[str]]:
    """The episode the panels describe, with notes on what had to be adapted.

    Obstacle distances in the studio are from the track origin; the scenario's are
    from the robot's start. Obstacles behind, or closer than 0.5 m to, the start are
    left out (and said so).
    """
    notes: list[str] = []
    start = settings.robot.start_x_m
    obstacles = []
    for ob in settings.obstacles.obstacles:
        d = ob.distance_m - start
        if d < MIN_GAP_M:
            notes.append(
                f"the obstacle at {ob.distance_m:.2f} m is too close to the start: left out"
            )
            continue
        obstacles.append(Obstacle(d, ob.height_m, ob.depth_m))
    speed = float(np.clip(settings.robot.speed_mps, 1.0, 4.0))
    if speed != settings.robot.speed_mps:
        notes.append(f"speed {settings.robot.speed_mps:.2f} m/s clipped to {speed:.2f} m/s")
    lidar = settings.lidar
    scenario = Scenario(
        obstacles=obstacles,
        speed_mps=speed,
        lidar_noise_m=lidar.noise_m,
        lidar_dropout=lidar.dropout,
        seed=lidar.seed,
        timing=settings.compute.timing,
        compute_scale=settings.compute.scale,
    )
    return scenario, notes


def lidar_params(lidar: LidarSettings, base: LidarParams) -> LidarParams:
    """The simulated scanner the Lidar panel describes: its noise, drop-outs and beam step.

    The field of view stays ``base``'s; the beam count is the one of
    ``PerceptionParams.n_beams`` for the same step (541 at 0.25° over 135°).
    """
    span = base.angle_max_deg - base.angle_min_deg
    n_beams = max(2, round(span / lidar.resolution_deg) + 1)
    return dataclasses.replace(base, noise_m=lidar.noise_m, dropout=lidar.dropout, n_beams=n_beams)
