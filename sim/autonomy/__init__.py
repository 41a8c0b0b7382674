"""The autonomy loop: detect → approach → jump → land → run (paper Fig. 2, Sec. VI-B).

:class:`Autonomy` drives a :class:`~sim.simulator.Simulator` one control
period at a time. Lidar scans arrive at the sensor rate and go through
:func:`planner.perception.detect_obstacle` into an
:class:`~planner.perception.ObstacleEstimator`. One decision is made per
stride, at the front touchdown that starts it, by the decision chain of
:mod:`planner.pipeline` (the studio's preview runs the same chain):

- the approach MPC (:func:`planner.approach.plan_approach`) runs on the
  *predicted* state at the start of the next stride, and its first speed
  change is commanded for that stride;
- when the jump is due at the next stride (the predicted distance is in the
  goal box, or the MPC says one stride remains and the next is the jump), the
  jump NLP is solved from the predicted touchdown state of the jump stride
  and its force profiles are handed to the controller as an override of
  that stride; a precautionary plan is made one stride earlier (the paper's
  N* = 2) and used if the final one fails;
- after the jump stride, the landing stride's profiles come from
  :func:`landing_override`; then the robot recovers at the nominal speed and
  forgets the obstacle, ready for the next.

The modes and their transitions are a table (:mod:`sim.autonomy.transitions`).

Timing is honest: every plan is applied at the stride *after* the one in
which it was computed (as on the hardware, where the jump plan computed at
(f) is applied 100 ms later), and a plan whose compute time exceeds the time
left before that stride starts is discarded as late. The compute time comes
from the loop's :class:`~planner.clock.ComputeClock`: by default the modelled
one, which charges each planner call for the work it did, so that an episode
does not depend on the machine that simulates it (docs/design.md, "Compute
clock"); the wall clock is the other choice.

Step counts use the paper's convention: N* is the number of strides from the
current touchdown to the jump stride (the MPC runs one stride ahead, so the
paper's N* is the MPC's horizon plus one).

Modules: :mod:`~sim.autonomy.loop` (:class:`Autonomy`), :mod:`~sim.autonomy.jumps`
(its jump stages), :mod:`~sim.autonomy.params`, :mod:`~sim.autonomy.records`,
:mod:`~sim.autonomy.flight` (the landing override, the touchdown prediction) and
:mod:`~sim.autonomy.transitions`. The robot's tuned planner presets are
:mod:`planner.tuned`'s; the loop's jump planner is
:func:`planner.pipeline.build_jump_planner`.
"""

from sim.autonomy.flight import LANDING_SHAPE, landing_override, predict_front_touchdown
from sim.autonomy.loop import KEEP, Autonomy
from sim.autonomy.params import (
    DEEP_DEPTH_M,
    LANDING_FRONT_SHARE,
    REFINE_MODES,
    AutonomyParams,
    RefineMode,
)
from sim.autonomy.records import JumpRecord, StrideLog
from sim.autonomy.transitions import TRANSITIONS, Event, Mode, Transition, next_mode

__all__ = [
    "DEEP_DEPTH_M",
    "KEEP",
    "LANDING_FRONT_SHARE",
    "LANDING_SHAPE",
    "REFINE_MODES",
    "TRANSITIONS",
    "Autonomy",
    "AutonomyParams",
    "Event",
    "JumpRecord",
    "Mode",
    "RefineMode",
    "StrideLog",
    "Transition",
    "landing_override",
    "next_mode",
    "predict_front_touchdown",
]
