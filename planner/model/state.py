"""The model's states and inputs: body state, obstacle, force shapes and scalings.

Also the stride's piece layout (:data:`PIECES`) and the stance force shape's value
over a stance (:func:`stance_shape_value`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from planner import bezier
from planner.params import GaitParams, check_finite, check_range

FRONT, HIND = "front", "hind"
# Piece index → (phase name, leg in stance or None). Stances are split at mid-stance.
PIECES: tuple[tuple[str, str | None], ...] = (
    ("front_stance", FRONT),
    ("front_stance", FRONT),
    ("aerial_1", None),
    ("hind_stance", HIND),
    ("hind_stance", HIND),
    ("aerial_2", None),
)
STATE_NAMES = ("x_m", "z_m", "pitch_rad", "vx_mps", "vz_mps", "pitch_rate_radps")


@dataclass(frozen=True)
class BodyState:
    """Planar CoM state in the world frame; pitch θ positive nose-up (Sec. V-A).

    Attributes:
        x_m: Horizontal CoM position.
        z_m: CoM height above the ground.
        pitch_rad: Body pitch θ, positive nose-up.
        vx_mps: Horizontal CoM velocity.
        vz_mps: Vertical CoM velocity.
        pitch_rate_radps: Pitch rate θ̇.
    """

    x_m: float
    z_m: float
    pitch_rad: float
    vx_mps: float
    vz_mps: float
    pitch_rate_radps: float

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, check_finite(f.name, getattr(self, f.name)))

    def as_array(self) -> np.ndarray:
        """The state as (x, z, θ, ẋ, ż, θ̇)."""
        return np.array([getattr(self, name) for name in STATE_NAMES], dtype=float)

    @classmethod
    def from_array(cls, values: Any) -> BodyState:
        """Build a state from (x, z, θ, ẋ, ż, θ̇)."""
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size != 6:
            raise ValueError(f"a body state has 6 entries, got {values.size}")
        return cls(*(float(v) for v in values))


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned box obstacle on flat ground.

    Attributes:
        distance_m: Horizontal distance from a reference point named by the
            caller to the obstacle's near face (for ``JumpPlanner.solve``: the
            CoM at front touchdown; for ``Scenario``: the robot's initial CoM).
        height_m: Height of the top face above the ground, in (0, 2] m.
        depth_m: Extent along the track (near face to far face), in (0, 5] m.
    """

    distance_m: float
    height_m: float
    depth_m: float = 0.05  # Sec. VI: a thin board-like obstacle

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance_m", check_finite("distance_m", self.distance_m))
        object.__setattr__(
            self, "height_m", check_range("height_m", self.height_m, 0.0, 2.0, low_open=True)
        )
        object.__setattr__(
            self, "depth_m", check_range("depth_m", self.depth_m, 0.0, 5.0, low_open=True)
        )

    @property
    def far_face_m(self) -> float:
        """Distance to the far face."""
        return self.distance_m + self.depth_m


@dataclass(frozen=True)
class ForceShapes:
    """Bézier shapes of the four stance force channels, rise and fall halves.

    Each entry is 4 cubic coefficients; the channel's force is α · shape. The
    paper uses one common shape for all channels (Sec. V-C); the studio can
    edit each one.
    """

    front_x: tuple[Any, Any]
    front_z: tuple[Any, Any]
    hind_x: tuple[Any, Any]
    hind_z: tuple[Any, Any]

    @classmethod
    def from_gait(cls, gait: GaitParams) -> ForceShapes:
        """All four channels with the gait's common rise and fall shapes."""
        pair = (np.asarray(gait.shape_rise, dtype=float), np.asarray(gait.shape_fall, dtype=float))
        return cls(pair, pair, pair, pair)


def stance_shape_value(shape_pair: tuple[Any, Any], s: Any) -> np.ndarray:
    """A stance force shape at normalised stance times s ∈ [0, 1] (rise half, then fall half).

    The planner's reference for one channel of :class:`ForceShapes` over a whole
    stance: :func:`build_stride` puts the rise curve on the first half-stance piece and
    the fall curve on the second, so the shape at stance time s is the rise curve at 2s
    for s < 0.5 and the fall curve at 2s − 1 from mid-stance on. The force is α times
    this value. Times outside [0, 1] are clamped into it.

    Args:
        shape_pair: (rise, fall), each 4 cubic Bézier coefficients.
        s: Normalised stance time, scalar or 1-D array.

    Returns:
        The shape's values, one per entry of s (a 1-D array).
    """
    s = np.atleast_1d(np.asarray(s, dtype=float))
    rise = bezier.evaluate(np.asarray(shape_pair[0], dtype=float), np.clip(2.0 * s, 0.0, 1.0))
    fall = bezier.evaluate(np.asarray(shape_pair[1], dtype=float), np.clip(2.0 * s - 1.0, 0.0, 1.0))
    return np.where(s < 0.5, rise, fall)


@dataclass(frozen=True)
class StanceScalings:
    """Scalings α of the Bézier force shapes (N), one per leg pair and axis (Sec. V-C)."""

    alpha_x_front: Any
    alpha_z_front: Any
    alpha_x_hind: Any
    alpha_z_hind: Any
