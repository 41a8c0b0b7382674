"""The simplified planar bounding model with closed-form dynamics (Sec. V-A, V-B).

A planar rigid body with massless legs, q = (x, z, θ):

    ẍ = u_x,   z̈ = u_z − g,   θ̈ = α (−(x − p_foot) u_z + z u_x),   α = m / I,

with u = F / m and p_foot the horizontal position of the stance foot, fixed
for the whole stance (the paper's "fixed horizontal foot placement relative
to the hip at the beginning of stance"): the shoulder's position at touchdown
plus the neutral-point offset ẋ·T_stance/2 plus the swing curve's extra
offset (see :func:`touchdown_offset_x`). A jump stride runs through four phases: front
stance [0, t1], aerial I [t1, t2], hind stance [t2, t3] and the jumping
aerial [t3, t4]. Each stance force is two adjoined cubic Béziers (rise and
fall shapes of :class:`~planner.params.GaitParams`) scaled by α_x, α_z of
that leg pair, so the stride has six polynomial pieces. On each piece x and z
are degree-5 Béziers and θ is degree 10, found by repeated antidifferentiation
(the closed form of the paper's eqs. 18, 19, 21); aerial pieces use the same
formulas with zero force. The state at any time follows without numerical
integration.

:func:`build_stride` accepts numbers or CasADi symbols for the state, the
scalings, the flight time and the shapes; the resulting
:class:`StrideTrajectory` answers sample queries per piece in either backend,
and time queries (``state(t)``, ``feet(t)``...) when numeric.

Modules: :mod:`~planner.model.state` (body state, obstacle, shapes, scalings),
:mod:`~planner.model.pieces` (one piece in closed form, the body's geometry),
:mod:`~planner.model.stride` (:func:`build_stride`, :class:`StrideTrajectory`) and
:mod:`~planner.model.periodic` (the periodic bound).
"""

from planner.model.periodic import PeriodicBound, nominal_touchdown_state, periodic_bound
from planner.model.pieces import (
    Piece,
    body_lower_corners,
    body_point,
    integrate_piece,
    shoulder_position,
    touchdown_offset_x,
)
from planner.model.state import (
    FRONT,
    HIND,
    PIECES,
    STATE_NAMES,
    BodyState,
    ForceShapes,
    Obstacle,
    StanceScalings,
    stance_shape_value,
)
from planner.model.stride import StrideTrajectory, build_stride

__all__ = [
    "FRONT",
    "HIND",
    "PIECES",
    "STATE_NAMES",
    "BodyState",
    "ForceShapes",
    "Obstacle",
    "PeriodicBound",
    "Piece",
    "StanceScalings",
    "StrideTrajectory",
    "body_lower_corners",
    "body_point",
    "build_stride",
    "integrate_piece",
    "nominal_touchdown_state",
    "periodic_bound",
    "shoulder_position",
    "stance_shape_value",
    "touchdown_offset_x",
]
