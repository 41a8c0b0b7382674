"""Why a jump is infeasible, in words and numbers a user can act on.

For the point a failed solve ended at (the least violating of its starts), every
constraint row is named: its block (Table II's number and name), what it constrains
(a foot, a knee, the torso, a shoulder...) and when (the stride time of its sample),
so the largest violation reads e.g. "front foot 4.1 cm below the clearance profile
at t = 0.21 s (23)" or "α_z^h at F_max (32)". The rows' order mirrors the builders
of :mod:`planner.jump.constraints` (a test checks the counts against the NLP).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.jump.constraints import AERIAL_1, AERIAL_2, HIND_STANCE, SampleGrid, constraint_names
from planner.params import GaitParams, JumpParams

# What each block's rows measure and the unit its violation is printed in (scale, unit).
_UNITS = {"rad": (1.0, "rad"), "m": (100.0, "cm"), "N": (1.0, "N")}
_BLOCK_UNITS = {
    "22": "rad",
    "23": "m",
    "24": "m",
    "body": "m",
    "legs": "m",
    "25": "m",
    "26": "m",
    "27": "m",
    "28": "m",
    "29": "m",
    "30": "rad",
    "31": "m",
    "32": "N",
    "33": "N",
}


@dataclass(frozen=True)
class RowLabel:
    """What one constraint row constrains.

    Attributes:
        block: Table II number (or our block's name).
        what: The part and the quantity, in words.
        piece: Stride piece of its sample (None when not a time sample).
        s: Normalised time of the sample on that piece.
    """

    block: str
    what: str
    piece: int | None = None
    s: float = 1.0


def _sampled(block: str, what: str, pieces, grid: SampleGrid, drop_last_of=None):
    rows = []
    for k in pieces:
        s = grid.per_piece[k]
        if drop_last_of is not None and k == drop_last_of:
            s = s[:-1]
        rows += [RowLabel(block, what, k, float(v)) for v in s]
    return rows


def row_labels(params: JumpParams) -> list[RowLabel]:
    """A :class:`RowLabel` for every row of the NLP's constraints, in the NLP's order."""
    grid = SampleGrid.uniform(params.samples_per_phase)
    all_pieces = range(6)
    front_flight = (*AERIAL_1, *HIND_STANCE, *AERIAL_2)
    out: list[RowLabel] = []
    for name in constraint_names(params):
        if name == "22":
            out += _sampled(name, "pitch beyond ±Θ", all_pieces, grid)
        elif name == "23":
            out += _sampled(name, "front foot below the clearance profile", front_flight, grid, 5)
        elif name == "24":
            out += _sampled(name, "hind foot below the clearance profile", AERIAL_2, grid)
        elif name == "body":
            for k in all_pieces:
                for face in ("near", "far"):
                    out += _sampled(name, f"torso below the profile at the {face} face", [k], grid)
        elif name == "legs":
            points = ("knee", "thigh", "thigh", "shank", "shank")
            for leg, pieces in (("front", front_flight), ("hind", AERIAL_2)):
                for k in pieces:
                    for point in points:
                        out += _sampled(
                            name, f"{leg} {point} below the clearance profile", [k], grid
                        )
            if params.hind_leg_past_at_landing:
                out += [
                    RowLabel(name, f"hind {p} not past the box at landing", 5, 1.0)
                    for p in ("hip", "knee", "foot")
                ]
        elif name == "25":
            out.append(RowLabel(name, "front foot lands before the window's end d2", 5, 1.0))
        elif name == "26":
            out.append(RowLabel(name, "hind foot not past d2 at landing", 5, 1.0))
        elif name == "27":
            out.append(RowLabel(name, "front shoulder height at lift-off t1", 1, 1.0))
        elif name == "28":
            out.append(RowLabel(name, "hind shoulder height at touchdown t2", 2, 1.0))
        elif name == "29":
            out.append(RowLabel(name, "hind shoulder height at lift-off t3", 4, 1.0))
        elif name == "30":
            out.append(RowLabel(name, "landing pitch", 5, 1.0))
        elif name == "31":
            out.append(RowLabel(name, "front foot height at landing", 5, 1.0))
        elif name == "32":
            out += [RowLabel(name, "α_z^f at F_max"), RowLabel(name, "α_z^h at F_max")]
        elif name == "33":
            out += [
                RowLabel(name, f"|α_x^{j}| at the friction cone μ α_z^{j}")
                for j in ("f", "f", "h", "h")
            ]
    return out


def sample_time_s(label: RowLabel, flight_time_s: float, gait: GaitParams) -> float | None:
    """Stride time of a row's sample, or None for a row that is not one."""
    if label.piece is None:
        return None
    half = 0.5 * gait.stance_duration_s
    durations = (half, half, gait.aerial_duration_s, half, half, flight_time_s)
    return float(sum(durations[: label.piece]) + label.s * durations[label.piece])


def describe_violations(
    g: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    labels: list[RowLabel],
    flight_time_s: float,
    gait: GaitParams,
    count: int = 2,
) -> list[str]:
    """The ``count`` worst-violated blocks at a point, worst first, one phrase each."""
    below, above = lower - g, g - upper
    viol = np.maximum(below, above)
    worst: dict[str, int] = {}
    for i in np.argsort(-viol):
        if viol[i] <= 1e-6 or len(worst) >= count:
            break
        worst.setdefault(labels[i].block, int(i))
    phrases = []
    for block, i in worst.items():
        label = labels[i]
        scale, unit = _UNITS[_BLOCK_UNITS.get(block, "m")]
        side = "below its lower bound" if below[i] >= above[i] else "above its upper bound"
        amount = f"{viol[i] * scale:.1f} {unit}" if unit != "rad" else f"{viol[i]:.3f} rad"
        t = sample_time_s(label, flight_time_s, gait)
        when = "" if t is None else f" at t = {t:.2f} s"
        if block == "31":
            where = "into the ground" if side.startswith("below") else "above the ground"
            phrases.append(f"the front foot {amount} {where} at landing{when} ({block})")
        elif "clearance profile" in label.what or "profile at the" in label.what:
            phrases.append(f"{label.what.replace('below', f'{amount} below')}{when} ({block})")
        elif label.what.endswith("F_max") or "friction" in label.what:
            phrases.append(f"{label.what}, {amount} beyond ({block})")
        else:
            phrases.append(f"{label.what} {amount} {side}{when} ({block})")
    return phrases


def tallest_clearable_m(table, speed_mps: float, distance_m: float) -> float | None:
    """The tallest box of the warm-start table's grid solved at the nearest (v, d), m."""
    if table is None:
        return None
    i = int(np.argmin(np.abs(table.speeds_mps - speed_mps)))
    j = int(np.argmin(np.abs(table.distances_m - distance_m)))
    if abs(table.speeds_mps[i] - speed_mps) > 0.1 or abs(table.distances_m[j] - distance_m) > 0.08:
        return None
    ok = np.isfinite(table.solutions[i, j, :, 0])
    return float(table.heights_m[ok].max()) if np.any(ok) else math.nan
