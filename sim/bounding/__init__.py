"""Low-level bounding controller after Park, Wensing & Kim, IJRR 2017 (the paper's [17]).

One stride runs from a front touchdown to the next (the phases of
:mod:`planner.model`): front stance, aerial I, hind stance, aerial II.

* **Gait clock.** Each stance lasts ``GaitParams.stance_duration_s`` from its
  start; a stride starts at the detected front touchdown. Gait-pattern
  stabiliser: in normal strides a stance starts at the touchdown whenever it
  comes after half the expected flight (an early foot held against the moving
  ground would only brake the robot; a late one keeps extending until it
  lands), and the stance plan below steers the lift-off state back to the
  periodic orbit, which restores the pattern. In overridden strides the hind
  stance's force starts on the model's clock at t2 = T_stance + T_air (an early
  hind foot waits, limp), exactly the time-switched pattern the planner assumes.
* **Stance.** The vertical force is the Bézier profile α_z·shape, the
  horizontal force α_x·shape. In normal strides the pair (α_x, α_z) is planned
  at touchdown on the planner's own model from the measured state: α_z starts
  from the vertical impulse scaling (both stances supply m·g·T* per stride) and
  corrects the lift-off vertical velocity, α_x stabilises the pitch (lift-off
  pitch rate of the periodic orbit) and tracks the commanded speed (with an
  integral over strides against leg and impact losses); a weighted least
  squares picks both (the lift-off state is affine/bilinear in them, computed
  in closed form, :func:`stance_basis`). A pitch PD about the model's predicted
  pitch of that stance acts through the horizontal force. Forces respect the
  friction cone and ``RobotParams.max_leg_force_n``.
* **Overridden strides** (jump, landing): the given α's and shapes are applied
  open loop, with an impulse servo that makes the measured ground impulse
  equal the profile's (the model's legs are massless; the simulated ones lose
  momentum at touchdown).
* **Swing.** The foot follows the swing Bézier curve relative to the
  shoulder (world-aligned axes, first point = lift-off offset, completed in
  ``swing_fraction`` of the expected flight, then held; see
  :class:`planner.params.SwingCurve`) with a Cartesian PD, so the foot lands
  at shoulder x + the curve's touchdown offset, the model's placement rule
  (a correction learned from each touchdown removes the PD's overshoot; at
  speeds other than 2.4 m/s the touchdown point moves to the neutral point,
  :func:`gait_for_speed`, except before an overridden stride).
* **Torques.** Every force goes to the hip and knee through the transpose of
  the foot Jacobian (closed form, equal to ``mujoco.mj_jacSite`` on the foot
  site, tested), plus the legs' own gravity/Coriolis terms, clipped to the
  motor limits.

Inputs per stride: a desired speed (:meth:`BoundingController.set_speed`) and
an optional :class:`StrideOverride` for the next stride (jump or landing).
Outputs: a :class:`StrideRecord` per stride (``BoundingController.records``,
``.current``) and, after any tick, :meth:`BoundingController.telemetry`.

Modules, one concept each: :mod:`~sim.bounding.params` (gains, the per-stride
override), :mod:`~sim.bounding.stance` (stance basis, stance plan, pitch law,
impulse servo), :mod:`~sim.bounding.swing` (swing curve and PD),
:mod:`~sim.bounding.legs` (per-leg state, 1 kHz kinematics),
:mod:`~sim.bounding.records` (stride records, telemetry, the measured state),
:mod:`~sim.bounding.orbit` (the nominal stride on a speed grid) and
:mod:`~sim.bounding.controller` (:class:`BoundingController`). Every public name is
importable from ``sim.bounding``.
"""

from sim.bounding.controller import BoundingController
from sim.bounding.orbit import (
    NominalStride,
    known_periodic_orbit,
    nominal_stride,
    nominal_stride_on_grid,
    periodic_orbit,
)
from sim.bounding.params import BoundingParams, StrideOverride
from sim.bounding.records import (
    STANCE,
    SWING,
    ControllerTelemetry,
    LegTelemetry,
    StrideRecord,
    robot_state,
)
from sim.bounding.stance import StanceBasis, stance_basis
from sim.bounding.swing import absolute_curve, gait_for_speed
from sim.constants import FRONT, HIND

__all__ = [
    "FRONT",
    "HIND",
    "STANCE",
    "SWING",
    "BoundingController",
    "BoundingParams",
    "ControllerTelemetry",
    "LegTelemetry",
    "NominalStride",
    "StanceBasis",
    "StrideOverride",
    "StrideRecord",
    "absolute_curve",
    "gait_for_speed",
    "known_periodic_orbit",
    "nominal_stride",
    "nominal_stride_on_grid",
    "periodic_orbit",
    "robot_state",
    "stance_basis",
]
