"""The nominal stride: the periodic bound at a speed, cached and tabulated on a speed grid.

:func:`periodic_orbit` caches :func:`planner.model.periodic_bound` (shared by the
controller, the simulator and the studio); :func:`nominal_stride` gives the
controller's table of it (stance scalings, lift-off velocities), interpolated
between :func:`nominal_stride_on_grid` at multiples of a grid step.
"""

from __future__ import annotations

import collections
import math
import threading
from dataclasses import dataclass
from functools import lru_cache

from planner.model import PeriodicBound, build_stride, periodic_bound
from planner.params import GaitParams, RobotParams, check_range


@dataclass(frozen=True)
class NominalStride:
    """The periodic bound at one speed, tabulated for the controller."""

    speed_mps: float
    alpha_x_front: float
    alpha_x_hind: float
    alpha_z: float
    liftoff_front: tuple[float, float]  # (ż, θ̇) at the end of the front stance
    liftoff_hind: tuple[float, float]  # (ż, θ̇) at the end of the hind stance


_ORBITS: collections.OrderedDict[tuple, PeriodicBound] = collections.OrderedDict()
_ORBITS_KEPT = 512  # a few gaits × a speed grid
_ORBITS_LOCK = threading.Lock()


def periodic_orbit(
    speed_mps: float, robot: RobotParams = RobotParams(), gait: GaitParams = GaitParams()
) -> PeriodicBound:
    """:func:`planner.model.periodic_bound`, cached by its (hashable) inputs.

    The orbit is a pure function of the exact speed and the frozen parameter sets,
    and a solve costs 15–25 ms; the cached object is the one the solver returned,
    so results are the same bit for bit. Thread-safe (the studio finds orbits in a
    background thread); the least recently used of more than 512 are dropped.

    Raises:
        ValueError: If the speed is out of range.
        RuntimeError: If no periodic orbit is found.
    """
    found = known_periodic_orbit(speed_mps, robot, gait)
    if found is not None:
        return found
    bound = periodic_bound(speed_mps, robot, gait)
    with _ORBITS_LOCK:
        _ORBITS[(float(speed_mps), robot, gait)] = bound
        while len(_ORBITS) > _ORBITS_KEPT:
            _ORBITS.popitem(last=False)
    return bound


def known_periodic_orbit(
    speed_mps: float, robot: RobotParams = RobotParams(), gait: GaitParams = GaitParams()
) -> PeriodicBound | None:
    """The cached :func:`periodic_orbit` at a speed if it has been found already, else None."""
    key = (float(speed_mps), robot, gait)
    with _ORBITS_LOCK:
        found = _ORBITS.get(key)
        if found is not None:
            _ORBITS.move_to_end(key)
        return found


@lru_cache(maxsize=128)
def nominal_stride_on_grid(speed_mps: float, robot: RobotParams, gait: GaitParams) -> NominalStride:
    """:class:`NominalStride` of the periodic orbit at exactly this speed (cached).

    :func:`nominal_stride` interpolates between these at multiples of its grid step.
    """
    pb = periodic_orbit(speed_mps, robot, gait)
    traj = build_stride(pb.state, pb.scalings, pb.flight_time_s, robot, gait)
    t1, _, t3, _ = traj.phase_times
    lo_f, lo_h = traj.state(t1)[0], traj.state(t3)[0]
    return NominalStride(
        speed_mps,
        float(pb.scalings.alpha_x_front),
        float(pb.scalings.alpha_x_hind),
        float(pb.scalings.alpha_z_front),
        (float(lo_f[4]), float(lo_f[5])),
        (float(lo_h[4]), float(lo_h[5])),
    )


def nominal_stride(
    speed_mps: float, robot: RobotParams, gait: GaitParams, grid_mps: float = 0.1
) -> NominalStride:
    """Periodic bound at a speed, linearly interpolated between cached grid speeds."""
    speed = check_range("speed_mps", speed_mps, 0.05, 6.0)
    lo = math.floor(speed / grid_mps + 1e-9) * grid_mps
    lo = max(round(lo, 6), grid_mps)
    hi = round(lo + grid_mps, 6)
    a = nominal_stride_on_grid(lo, robot, gait)
    if abs(speed - lo) < 1e-9:
        return a
    b = nominal_stride_on_grid(hi, robot, gait)
    w = (speed - lo) / grid_mps
    mix = lambda u, v: (1.0 - w) * u + w * v  # noqa: E731
    return NominalStride(
        speed,
        mix(a.alpha_x_front, b.alpha_x_front),
        mix(a.alpha_x_hind, b.alpha_x_hind),
        mix(a.alpha_z, b.alpha_z),
        (mix(a.liftoff_front[0], b.liftoff_front[0]), mix(a.liftoff_front[1], b.liftoff_front[1])),
        (mix(a.liftoff_hind[0], b.liftoff_hind[0]), mix(a.liftoff_hind[1], b.liftoff_hind[1])),
    )
