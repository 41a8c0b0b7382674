"""The studio's whole parameter set: one frozen object per panel, gathered in one.

Panels hand these objects out; the planning pipeline, the preset files and
the tests only ever see them, never a viser handle. Everything here is a
frozen dataclass validated in ``__post_init__`` (ValueError naming the field,
the value and the allowed range), so a preset file is validated simply by
building these objects from it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.clock import TIMINGS
from planner.model import ForceShapes, Obstacle
from planner.params import (
    ApproachParams,
    GaitParams,
    JumpParams,
    PerceptionParams,
    check_range,
    check_vector,
)
from planner.tuned import ROBOT_APPROACH, ROBOT_JUMP
from planner.tuned import paper_defaults as tuned_paper_defaults

SHAPE_CHANNELS = ("front_x", "front_z", "hind_x", "hind_z")
APPROACH_SEARCHES = ("estimate", "window", "exhaustive")  # planner.approach.SEARCHES


@dataclass(frozen=True)
class ObstacleSet:
    """The obstacles on the track.

    Attributes:
        obstacles: Boxes on the ground; ``distance_m`` is measured from the
            track origin (x = 0, the ground's distance marks) to the near face.
    """

    obstacles: tuple[Obstacle, ...] = (Obstacle(4.0, 0.40, 0.05),)  # Sec. VI: a 40 cm board

    def __post_init__(self) -> None:
        obstacles = tuple(self.obstacles)
        if len(obstacles) > 8:
            raise ValueError(f"obstacles must hold at most 8 boxes, got {len(obstacles)}")
        for k, obs in enumerate(obstacles):
            if not isinstance(obs, Obstacle):
                raise ValueError(f"obstacles[{k}] must be an Obstacle, got {obs!r}")
            check_range(f"obstacles[{k}].distance_m", obs.distance_m, 0.0, 50.0)
        object.__setattr__(self, "obstacles", tuple(sorted(obstacles, key=lambda o: o.distance_m)))

    def first_ahead_of(self, x_m: float) -> Obstacle | None:
        """The nearest obstacle whose near face is ahead of the world position ``x_m``."""
        for obs in self.obstacles:
            if obs.distance_m > x_m:
                return obs
        return None


@dataclass(frozen=True)
class RobotStart:
    """Where the robot starts and how fast it runs.

    Attributes:
        speed_mps: Running speed v0 at the start (front touchdown of stride 0).
        start_x_m: World x of the CoM at the start; d0 = obstacle distance − start_x_m.
    """

    speed_mps: float = 2.4  # Sec. VI: 2.4 m/s
    start_x_m: float = 0.0  # estimate: start at the track origin

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed_mps", check_range("speed_mps", self.speed_mps, 0.5, 5.0))
        object.__setattr__(self, "start_x_m", check_range("start_x_m", self.start_x_m, -5.0, 45.0))


@dataclass(frozen=True)
class ApproachSettings:
    """Approach MPC weights and bounds plus the horizon search of eq. 8 / eq. 9.

    Attributes:
        params: The MPC parameters: Table I, but with the goal box of this robot
            (``planner.tuned.ROBOT_APPROACH``: 0.76–0.86 m from the CoM at 2.4–2.65 m/s,
            where its knee-aware jump is feasible for 27.5–40 cm; Table I's 0.5–0.9 m and
            1.8–3.2 m/s are for the paper's robot).
        search: "window" (N̂ ± 1, eq. 9), "estimate" (that window, extended until it
            brackets the optimum) or "exhaustive" (every feasible horizon, eq. 8).
    """

    params: ApproachParams = field(default_factory=lambda: ROBOT_APPROACH)
    search: str = "estimate"  # Sec. IV: the paper runs the N̂ ± 1 search online

    def __post_init__(self) -> None:
        if not isinstance(self.params, ApproachParams):
            raise ValueError(f"params must be ApproachParams, got {self.params!r}")
        if self.search not in APPROACH_SEARCHES:
            raise ValueError(f"search must be one of {APPROACH_SEARCHES}, got {self.search!r}")


def _shape_pair(name: str, value: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    try:
        rise, fall = value
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a (rise, fall) pair of 4 numbers each, got {value!r}"
        ) from None
    rise = check_vector(f"{name}.rise", rise, 4)
    fall = check_vector(f"{name}.fall", fall, 4)
    for part, coeffs in (("rise", rise), ("fall", fall)):
        for k, c in enumerate(coeffs):
            check_range(f"{name}.{part}[{k}]", c, -2.0, 2.0)
    return rise, fall


@dataclass(frozen=True)
class ShapeParams:
    """Bézier force shapes of the four stance channels (Sec. V-C), rise and fall halves.

    Each channel is a pair (rise, fall) of 4 cubic Bézier coefficients,
    scaled by the channel's α in the planner. Paper default: one common shape
    [0 0.8 1 1] then [1 1 0.8 0] for all channels.
    """

    front_x: tuple[tuple[float, ...], tuple[float, ...]] = (
        GaitParams().shape_rise,
        GaitParams().shape_fall,
    )  # Sec. V-C
    front_z: tuple[tuple[float, ...], tuple[float, ...]] = (
        GaitParams().shape_rise,
        GaitParams().shape_fall,
    )  # Sec. V-C
    hind_x: tuple[tuple[float, ...], tuple[float, ...]] = (
        GaitParams().shape_rise,
        GaitParams().shape_fall,
    )  # Sec. V-C
    hind_z: tuple[tuple[float, ...], tuple[float, ...]] = (
        GaitParams().shape_rise,
        GaitParams().shape_fall,
    )  # Sec. V-C

    def __post_init__(self) -> None:
        for name in SHAPE_CHANNELS:
            object.__setattr__(self, name, _shape_pair(name, getattr(self, name)))
        gait = self.gait()
        if gait.stance_impulse_factor <= 0.05:
            raise ValueError(
                "front_z shape must have a mean above 0.05 to carry the weight, got "
                f"{gait.stance_impulse_factor:.3g}"
            )

    def channel(self, name: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The (rise, fall) pair of one channel."""
        if name not in SHAPE_CHANNELS:
            raise ValueError(f"channel must be one of {SHAPE_CHANNELS}, got {name!r}")
        return getattr(self, name)

    @property
    def uniform(self) -> bool:
        """True when all four channels share one shape (the paper's choice)."""
        return all(self.channel(c) == self.front_x for c in SHAPE_CHANNELS)

    def force_shapes(self) -> ForceShapes:
        """The shapes as the model's :class:`~planner.model.ForceShapes` (numpy arrays)."""
        pairs = [
            tuple(np.asarray(half, dtype=float) for half in self.channel(c)) for c in SHAPE_CHANNELS
        ]
        return ForceShapes(*pairs)

    def gait(self, base: GaitParams | None = None) -> GaitParams:
        """A gait whose common shape is the vertical front shape (used by the periodic bound)."""
        base = base or GaitParams()
        rise, fall = self.front_z
        return dataclasses.replace(base, shape_rise=rise, shape_fall=fall)


@dataclass(frozen=True)
class LidarSettings:
    """Synthetic lidar scan settings (the sensor of Sec. III, Hokuyo-like).

    Attributes:
        noise_m: Standard deviation of the range noise.
        dropout: Fraction of beams that return nothing.
        resolution_deg: Angular step between beams (0.25° for 541 beams over 135°).
        seed: Random seed of the noise and drop-outs.
    """

    noise_m: float = 0.01  # docs/design.md: ~1 cm Hokuyo noise
    dropout: float = 0.0  # estimate: no drop-outs by default
    resolution_deg: float = 0.25  # docs/design.md: 0.25° (541 beams)
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise_m", check_range("noise_m", self.noise_m, 0.0, 0.2))
        object.__setattr__(self, "dropout", check_range("dropout", self.dropout, 0.0, 0.9))
        object.__setattr__(
            self,
            "resolution_deg",
            check_range("resolution_deg", self.resolution_deg, 0.05, 5.0),
        )
        seed = check_range("seed", self.seed, 0, 2**31 - 1)
        if seed != int(seed):
            raise ValueError(f"seed must be an integer in [0, 2147483647], got {self.seed!r}")
        object.__setattr__(self, "seed", int(seed))


@dataclass(frozen=True)
class ComputeSettings:
    """The compute clock a run's decisions use (docs/design.md, "Compute clock").

    Attributes:
        timing: "modelled" (each plan is charged for its work: the run is the same on
            any machine) or "wall" (this machine's wall clock: runs differ).
        scale: Multiplies the modelled clock's costs (3: an onboard computer 3×
            slower than the CI machine); 1 with the wall clock.
    """

    timing: str = "modelled"  # reproducible by default, as the command line
    scale: float = 1.0

    def __post_init__(self) -> None:
        if self.timing not in TIMINGS:
            raise ValueError(f"timing must be one of {TIMINGS}, got {self.timing!r}")
        scale = check_range("scale", self.scale, 0.01, 100.0)
        if self.timing == "wall" and scale != 1.0:
            raise ValueError(f"scale applies to the modelled clock only, got {scale!r}")
        object.__setattr__(self, "scale", float(scale))


@dataclass(frozen=True)
class StudioSettings:
    """Everything the user can tune, one field per panel.

    Attributes:
        obstacles: Obstacles panel.
        robot: Robot state panel (v0 and start position).
        approach: Approach MPC panel.
        jump: Jump NLP panel.
        shapes: Bézier shapes panel.
        lidar: Lidar panel.
        perception: Perception parameters (Lidar panel).
        compute: The runs' compute clock (Run tab).
    """

    obstacles: ObstacleSet = field(default_factory=ObstacleSet)
    robot: RobotStart = field(default_factory=RobotStart)
    approach: ApproachSettings = field(default_factory=ApproachSettings)
    # The loop's jump NLP (nominal-landing objective), so preview and run agree.
    jump: JumpParams = field(default_factory=lambda: ROBOT_JUMP)
    shapes: ShapeParams = field(default_factory=ShapeParams)
    lidar: LidarSettings = field(default_factory=LidarSettings)
    perception: PerceptionParams = field(default_factory=PerceptionParams)
    compute: ComputeSettings = field(default_factory=ComputeSettings)


def robot_defaults() -> StudioSettings:
    """Every panel's default: the simulated robot's tuned approach and jump presets.

    The approach goal box and the jump NLP are :func:`planner.tuned.robot_defaults`'
    (see :class:`ApproachSettings`); the rest is the paper's (Sec. V-C, Sec. VI).
    """
    return StudioSettings()


def paper_defaults() -> StudioSettings:
    """The robot's defaults with the paper's approach MPC and jump NLP (Table I).

    These are :func:`planner.tuned.paper_defaults`': Table I's goal box and speeds
    are the paper's robot's (see :class:`ApproachSettings`), not the simulated one's.
    """
    paper = tuned_paper_defaults()
    return StudioSettings(
        approach=ApproachSettings(paper.approach),
        jump=paper.jump,
    )
