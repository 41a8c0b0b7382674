"""The jump NLP's decision vector and its named parameter layout.

Decision variables: the four force scalings α_x^f, α_x^h, α_z^f, α_z^h (scaled by
F_max to order one) and the jumping flight time T_air2, plus one objective variable
for the objectives that need one (:mod:`planner.jump.costs`).

Parameters: everything that changes between solves without a rebuild. Their layout is
:data:`PARAMETERS`, named fields instead of bare indices: :func:`pack_parameters` fills
a numeric vector, :func:`unpack_parameters` views a symbolic one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planner.model import BodyState, ForceShapes, Obstacle

VARIABLE_NAMES = ("alpha_x_front", "alpha_x_hind", "alpha_z_front", "alpha_z_hind", "flight_time_s")
STATE_SLICE = slice(0, 6)
N_SHAPE = 32  # 4 channels × (rise, fall) × 4 cubic coefficients
# The NLP's symbols. With MX each piece's constraint samples are one vector expression (the
# stride's Bézier algebra and the sample bases are matrix products), so CasADi's virtual
# machine steps once per vector operation instead of once per scalar (SX: 315 000
# instructions for the Jacobian of the 1863 rows). Measured on the loop's planner (10
# goal-box cases, same iterations): Jacobian 2.13 -> 0.89 ms a call, full solve 120 -> 61 ms
# median, in-flight refine 53 -> 30 ms, build and warm-up 9.9 -> 1.9 s.
SYMBOLS = {"MX": ca.MX, "SX": ca.SX}


class ParameterLayout:
    """Where each parameter of the NLP sits in its parameter vector.

    Attributes:
        state: The start state (x, z, θ, ẋ, ż, θ̇) at front touchdown.
        near_m: World x of the obstacle's near face.
        far_m: World x of its far face.
        height_m: Its sensed height.
        shapes: The 32 force-shape coefficients: channels front x, front z, hind x,
            hind z, each rise then fall, 4 cubic coefficients each.
        landing_pitch_rad: Target landing pitch of the "nominal_landing" objective.
        landing_pitch_rate_radps: Its target landing pitch rate.
    """

    state = STATE_SLICE
    near_m = 6
    far_m = 7
    height_m = 8
    shapes = slice(9, 9 + N_SHAPE)
    landing_pitch_rad = 9 + N_SHAPE
    landing_pitch_rate_radps = 10 + N_SHAPE

    @property
    def size(self) -> int:
        """Length of the parameter vector."""
        return self.landing_pitch_rate_radps + 1


PARAMETERS = ParameterLayout()


@dataclass(frozen=True)
class ParameterSymbols:
    """A parameter vector (symbolic or numeric) read through :data:`PARAMETERS`."""

    state: tuple[Any, ...]
    near_m: Any
    far_m: Any
    height_m: Any
    shapes: ForceShapes
    landing_pitch_rad: Any
    landing_pitch_rate_radps: Any


def unpack_parameters(p: Any) -> ParameterSymbols:
    """The named parts of parameter vector ``p``."""
    lay = PARAMETERS
    s0 = lay.shapes.start
    halves = [p[s0 + 4 * i : s0 + 4 * i + 4] for i in range(8)]
    shapes = ForceShapes(
        (halves[0], halves[1]),
        (halves[2], halves[3]),
        (halves[4], halves[5]),
        (halves[6], halves[7]),
    )
    return ParameterSymbols(
        state=tuple(p[i] for i in range(lay.state.start, lay.state.stop)),
        near_m=p[lay.near_m],
        far_m=p[lay.far_m],
        height_m=p[lay.height_m],
        shapes=shapes,
        landing_pitch_rad=p[lay.landing_pitch_rad],
        landing_pitch_rate_radps=p[lay.landing_pitch_rate_radps],
    )


def pack_parameters(
    state: BodyState,
    obstacle: Obstacle,
    shapes: ForceShapes,
    landing_target: tuple[float, float] | None = None,
) -> np.ndarray:
    """NLP parameter vector, laid out as :data:`PARAMETERS`.

    State, world near/far faces, sensed height, shape coefficients, and the landing pitch
    and pitch rate of the "nominal_landing" objective (the start's when ``landing_target``
    is None).
    """
    lay = PARAMETERS
    p = np.empty(lay.size)
    near = state.x_m + obstacle.distance_m
    p[lay.state] = state.as_array()
    p[lay.near_m] = near
    p[lay.far_m] = near + obstacle.depth_m
    p[lay.height_m] = obstacle.height_m
    p[lay.shapes] = np.concatenate(
        [
            np.asarray(half, dtype=float).reshape(4)
            for pair in (shapes.front_x, shapes.front_z, shapes.hind_x, shapes.hind_z)
            for half in pair
        ]
    )
    target = landing_target or (state.pitch_rad, state.pitch_rate_radps)
    p[lay.landing_pitch_rad], p[lay.landing_pitch_rate_radps] = target
    return p
