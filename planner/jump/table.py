"""A warm-start table of jump solutions over (speed, distance, height), built once.

A cold SQP start of the jump NLP takes 20-40 iterations (limited-memory BFGS from a
generic guess); from a neighbouring problem's solution it takes a few. The table holds
the solutions of a grid of problems (the bound's touchdown state at speed v plus a fixed
offset, an obstacle d ahead and h tall) and :meth:`WarmStartTable.guess` interpolates
them multilinearly at a new (v, d, h): the jump planner's first start.

The table depends on everything that defines the NLP (robot, gait, jump parameters, the
start offset, the grid), hashed into :func:`table_key`; a table whose key does not match
the planner's is not used. Tables are stored as ``.npz`` files in :data:`TABLE_DIR`
(the ones the repository ships) or the user's cache directory.

Build: ``python -m planner.jump.table`` (the loop's configuration).
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

TABLE_DIR = Path(__file__).resolve().parent / "data"
FORMAT_VERSION = 1
# The grid: speeds of the loop's jump strides, the obstacle distances from that stride's
# touchdown the approach aims at and around it, and the heights the loop jumps.
GRID_SPEEDS_MPS = tuple(np.round(np.arange(2.2, 2.95, 0.1), 3))
GRID_DISTANCES_M = tuple(np.round(np.arange(0.64, 1.085, 0.04), 3))
GRID_HEIGHTS_M = tuple(np.round(np.arange(0.225, 0.4505, 0.025), 3))


def cache_dir() -> Path:
    """The user's cache directory for tables built on this machine."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cheetah-jump"


def table_key(robot: Any, gait: Any, params: Any, offset: tuple[float, ...], grid: Any) -> str:
    """A hash of everything the table's solutions depend on."""
    text = repr((FORMAT_VERSION, robot, gait, params, tuple(offset), grid))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class WarmStartTable:
    """Jump solutions on a (speed, distance, height) grid.

    Attributes:
        speeds_mps: Grid speeds v.
        distances_m: Grid obstacle distances d (CoM at touchdown to the near face).
        heights_m: Grid obstacle heights h.
        solutions: (v, d, h, 5) scaled decision vectors (NaN where no feasible jump
            was found).
        key: :func:`table_key` of the planner the table was built for.
    """

    speeds_mps: np.ndarray
    distances_m: np.ndarray
    heights_m: np.ndarray
    solutions: np.ndarray
    key: str

    def guess(self, speed_mps: float, distance_m: float, height_m: float) -> np.ndarray | None:
        """Multilinear interpolation of the grid's solutions at (v, d, h), or None.

        Corners without a solution are left out and the weights renormalised; None
        when the point is outside the grid by more than one cell or no corner has one.
        """
        index, frac = [], []
        for axis, value in (
            (self.speeds_mps, speed_mps),
            (self.distances_m, distance_m),
            (self.heights_m, height_m),
        ):
            step = axis[1] - axis[0]
            if not axis[0] - step <= value <= axis[-1] + step:
                return None
            i = int(np.clip(np.searchsorted(axis, value) - 1, 0, axis.size - 2))
            index.append(i)
            frac.append(float(np.clip((value - axis[i]) / (axis[i + 1] - axis[i]), 0.0, 1.0)))
        (i, j, k), (a, b, c) = index, frac
        cube = self.solutions[i : i + 2, j : j + 2, k : k + 2]
        weights = np.einsum("i,j,k->ijk", [1 - a, a], [1 - b, b], [1 - c, c])
        ok = np.all(np.isfinite(cube), axis=-1)
        total = float(np.sum(weights[ok]))
        if total < 1e-9:
            return None
        return np.einsum("ijk,ijkn->n", np.where(ok, weights, 0.0), np.nan_to_num(cube)) / total

    def save(self, path: Path) -> None:
        """Write the table as ``.npz``."""
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(
            tmp,
            speeds_mps=self.speeds_mps,
            distances_m=self.distances_m,
            heights_m=self.heights_m,
            solutions=self.solutions,
            key=np.array(self.key),
        )
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> WarmStartTable:
        """Read a table written by :meth:`save`."""
        with np.load(path) as z:
            return cls(
                z["speeds_mps"], z["distances_m"], z["heights_m"], z["solutions"], str(z["key"])
            )


def table_path(key: str, directory: Path | None = None) -> Path:
    """Where the table with ``key`` is stored in ``directory`` (default :data:`TABLE_DIR`)."""
    return (directory or TABLE_DIR) / f"jump_warm_{key}.npz"


def find_table(key: str) -> WarmStartTable | None:
    """The table with ``key`` from the shipped tables or the user's cache, or None."""
    for directory in (TABLE_DIR, cache_dir()):
        path = table_path(key, directory)
        if path.exists():
            try:
                table = WarmStartTable.load(path)
            except (OSError, ValueError, KeyError):
                continue
            if table.key == key:
                return table
    return None


def grid() -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """The grid's axes (speeds, distances, heights)."""
    return GRID_SPEEDS_MPS, GRID_DISTANCES_M, GRID_HEIGHTS_M


def _solve_row(args: tuple[Any, ...]) -> np.ndarray:
    """Solutions of the grid at one speed (a fresh planner per process), shape (d, h, 5)."""
    robot, gait, params, offset, v = args
    from planner.jump import JumpPlanner
    from planner.model import BodyState, Obstacle, nominal_touchdown_state

    planner = JumpPlanner(robot, gait, params)
    _, distances, heights = (np.array(a) for a in grid())
    out = np.full((distances.size, heights.size, 5), np.nan)
    s = nominal_touchdown_state(float(v), robot, gait).as_array()
    s[[1, 2, 4, 5]] += np.asarray(offset, dtype=float)
    state = BodyState.from_array(s)
    for j, d in enumerate(distances):
        planner.reset()
        failures = 0
        for k, h in enumerate(heights):
            if failures >= 2:  # two taller boxes in a row failed: the rest are out of reach
                break
            obstacle = Obstacle(float(d), float(h))
            # The SQP starts only (the IPOPT fallback takes seconds on a hopeless cell).
            starts = [st for st in planner._starts(True, None) if st[0] is planner._solver]
            with_lock = planner._solve_unlocked
            res = with_lock(state, obstacle, _starts=starts)
            if not res.success:
                failures += 1
                continue
            failures = 0
            alphas = [res.alpha_x_front, res.alpha_x_hind, res.alpha_z_front, res.alpha_z_hind]
            out[j, k, :4] = np.array(alphas) / planner.nlp.force_scale_n
            out[j, k, 4] = res.flight_time_s
    return out


def build_table(
    robot: Any, gait: Any, params: Any, offset: tuple[float, ...], workers: int = 2
) -> WarmStartTable:
    """Solve every grid problem (continuation along the height) and tabulate.

    Args:
        robot: Robot parameters of the planner.
        gait: Its gait.
        params: Its jump parameters.
        offset: (z, θ, ż, θ̇) added to the bound's touchdown state at each speed.
        workers: Processes (one speed each at a time).

    Returns:
        The table.
    """
    from concurrent.futures import ProcessPoolExecutor

    from planner.jump import JumpPlanner

    speeds, distances, heights = (np.array(a) for a in grid())
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(workers) as pool:
        jobs = [(robot, gait, params, tuple(offset), float(v)) for v in speeds]
        for v, row in zip(speeds, pool.map(_solve_row, jobs), strict=True):
            rows.append(row)
            print(
                f"  warm-start table: v = {v:.2f} m/s, {int(np.sum(np.isfinite(row[..., 0])))}"
                f"/{distances.size * heights.size} feasible, {time.perf_counter() - t0:.0f} s",
                file=sys.stderr,
                flush=True,
            )
    sol = np.stack(rows)
    key = table_key(robot, gait, params, tuple(offset), grid())
    del JumpPlanner
    return WarmStartTable(speeds, distances, heights, sol, key)


def main() -> None:
    """Build the loop's table into the repository's data directory."""
    from planner.params import GaitParams, RobotParams
    from planner.tuned import ROBOT_JUMP, ROBOT_TOUCHDOWN_BIAS

    offset = ROBOT_TOUCHDOWN_BIAS  # the loop's prior (sim.autonomy.AutonomyParams)
    table = build_table(RobotParams(), GaitParams(), ROBOT_JUMP, offset)
    path = table_path(table.key)
    table.save(path)
    n = int(np.sum(np.isfinite(table.solutions[..., 0])))
    print(f"wrote {path} ({n}/{math.prod(table.solutions.shape[:3])} feasible)")


if __name__ == "__main__":
    main()
