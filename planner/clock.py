"""Compute clocks: how long the robot's computer takes to plan (docs/design.md, "Compute clock").

The loop runs the simulation and the planners in one thread: the simulated
robot waits while a plan is computed, and a plan is applied only if the robot's
computer would have finished it in the time the robot had (the stride's
budget, the flight before a touchdown). That comparison needs a compute time.
Two clocks give one:

- :class:`ModelledClock` (the default everywhere but the studio's live runs)
  charges every planner call a latency computed from the work it did: a fixed
  cost per call, per approach QP, per jump-NLP start and per SQP iteration,
  calibrated once on the CI machine class (:data:`CALIBRATED`) and scaled by
  ``scale`` ("what if the onboard computer were 3× slower": ``scale=3``). An
  episode is then a function of its scenario and seed alone, bit for bit,
  whatever CPU runs it and whatever else that CPU is doing.
- :class:`WallClock` uses ``time.perf_counter``: today's honest timing of the
  machine the simulation runs on, for realism studies. Its results differ from
  run to run.

Both measure the wall time as well, so every plan's record can show the
charged and the measured time side by side.

Example:
    >>> clock = ModelledClock()
    >>> watch = clock.start()
    >>> watch.charge("approach_qp", 3)
    >>> watch.elapsed_s == 3 * CALIBRATED.approach_qp_s
    True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields

TIMINGS = ("modelled", "wall")  # the clock names, as the command line and Scenario spell them

# The units of work a planner call is charged for (LatencyModel's fields without "_s").
WORK = (
    "approach_call",
    "approach_qp",
    "jump_call",
    "jump_start",
    "jump_iteration",
    "ipopt_iteration",
)


@dataclass(frozen=True)
class LatencyModel:
    """Compute time charged per unit of planner work, in seconds.

    Attributes:
        approach_call_s: One ``plan_approach`` call, besides its QPs (horizon
            search, templates, the plan's distances and speeds).
        approach_qp_s: One horizon's PIQP QP (``len(plan.costs_by_horizon)`` of them).
        jump_call_s: One jump-NLP call, besides its starts: the pre-check, the
            warm-start table's guess and the solution's stride (the verification,
            ``box_clearance``, runs when the solution's clearance is read, not in the call).
        jump_start_s: One start of the NLP solver, besides its iterations: the
            elastic slack's initial violation, the call's set-up and the
            violation check of its point.
        jump_iteration_s: One SQP iteration (a Jacobian and Hessian evaluation
            and one DAQP QP).
        ipopt_iteration_s: One iteration of the limited-memory IPOPT fallback.
    """

    approach_call_s: float
    approach_qp_s: float
    jump_call_s: float
    jump_start_s: float
    jump_iteration_s: float
    ipopt_iteration_s: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{f.name} must be a number of seconds, got {value!r}")
            if not (math.isfinite(value) and 0.0 <= value <= 10.0):
                raise ValueError(f"{f.name} must be in [0, 10] s, got {value!r}")

    def cost_s(self, work: str, count: float = 1.0) -> float:
        """Seconds charged for ``count`` units of ``work`` (one of :data:`WORK`).

        Raises:
            ValueError: On an unknown work name or a negative or non-finite count.
        """
        if work not in WORK:
            raise ValueError(f"work must be one of {WORK}, got {work!r}")
        if not (math.isfinite(count) and count >= 0.0):
            raise ValueError(f"count must be a finite number >= 0, got {count!r}")
        return getattr(self, f"{work}_s") * float(count)


# Calibrated on the CI machine class (2-core AMD EPYC, CPython 3.11, CasADi 3.8.2 with DAQP,
# PIQP 0.7.0; the jump NLP in MX symbols, the warm-start table's projection as its first
# start) by `python bench/calibrate_clock.py --n 60` (2026-12-17, load ~9 on 2 cores): a
# least-squares fit of each call's CPU time on its work counts, over the loop's own planner
# (planner.pipeline.build_jump_planner: ROBOT_JUMP, the nominal_landing objective) on
# goal-box and after-landing cases and over plan_approach on the loop's starts.
# docs/design.md lists the fit's residuals.
CALIBRATED = LatencyModel(
    approach_call_s=0.0,
    approach_qp_s=0.000112,
    jump_call_s=0.00204,
    jump_start_s=0.00585,
    jump_iteration_s=0.00187,
    ipopt_iteration_s=0.02606,
)


class Stopwatch:
    """Compute time of one decision, from :meth:`ComputeClock.start`.

    Work is charged as it is done (:meth:`charge`, :meth:`charge_s`); the modelled
    clock's :attr:`elapsed_s` is the sum of the charges, the wall clock's the wall
    time since the start. :attr:`measured_s` is always the wall time.
    """

    def __init__(self, clock: ComputeClock):
        self._clock = clock
        self._t0 = time.perf_counter()
        self._charged = 0.0

    def charge(self, work: str, count: float = 1.0) -> None:
        """Charge ``count`` units of ``work`` (see :data:`WORK`)."""
        self._charged += self._clock.cost_s(work, count)

    def charge_s(self, seconds: float) -> None:
        """Charge the compute time of a call timed by its own stopwatch of the same clock."""
        if not (math.isfinite(seconds) and seconds >= 0.0):
            raise ValueError(f"seconds must be a finite number >= 0, got {seconds!r}")
        self._charged += seconds

    @property
    def measured_s(self) -> float:
        """Wall time since the start, s (reported, never decided on by the modelled clock)."""
        return time.perf_counter() - self._t0

    @property
    def elapsed_s(self) -> float:
        """The compute time the clock says has passed since the start, s."""
        return self.measured_s if self._clock.name == "wall" else self._charged


class ComputeClock:
    """Base of the two clocks; :func:`make_clock` builds one by name."""

    name = ""

    def start(self) -> Stopwatch:
        """A stopwatch for one decision."""
        return Stopwatch(self)

    def cost_s(self, work: str, count: float = 1.0) -> float:
        """Modelled seconds of ``count`` units of ``work``; 0 for the wall clock."""
        raise NotImplementedError

    def capped_start_s(self, max_iterations: int) -> float:
        """The longest one start of an SQP capped at ``max_iterations`` can take, s.

        A start begun later than this before a deadline may end after it; the
        in-flight re-plan begins none then.
        """
        raise NotImplementedError


class ModelledClock(ComputeClock):
    """Charges each planner call from the work it did (deterministic).

    Args:
        model: Seconds per unit of work; :data:`CALIBRATED` by default.
        scale: Multiplies every cost: 3 asks what a computer 3× slower would do.

    Raises:
        ValueError: If ``model`` is not a :class:`LatencyModel` or ``scale`` is not
            in (0, 100].
    """

    name = "modelled"

    def __init__(self, model: LatencyModel = CALIBRATED, scale: float = 1.0):
        if not isinstance(model, LatencyModel):
            raise ValueError(f"model must be a LatencyModel, got {model!r}")
        if isinstance(scale, bool) or not isinstance(scale, int | float):
            raise ValueError(f"scale must be a number in (0, 100], got {scale!r}")
        if not (math.isfinite(scale) and 0.0 < scale <= 100.0):
            raise ValueError(f"scale must be in (0, 100], got {scale!r}")
        self.model, self.scale = model, float(scale)

    def cost_s(self, work: str, count: float = 1.0) -> float:
        """Modelled seconds of ``count`` units of ``work``, scaled."""
        return self.scale * self.model.cost_s(work, count)

    def capped_start_s(self, max_iterations: int) -> float:
        """The start's charge with every iteration of the cap used."""
        return self.cost_s("jump_start") + self.cost_s("jump_iteration", max_iterations)

    def __repr__(self) -> str:
        return f"ModelledClock(scale={self.scale:g})"


class WallClock(ComputeClock):
    """The wall clock of the machine the simulation runs on (not reproducible)."""

    name = "wall"

    def cost_s(self, work: str, count: float = 1.0) -> float:
        """Nothing is charged: the wall time is what counts."""
        if work not in WORK:
            raise ValueError(f"work must be one of {WORK}, got {work!r}")
        return 0.0

    def capped_start_s(self, max_iterations: int) -> float:
        """A measured bound: a 12-iteration start took 12–18 ms (plus its check)."""
        return WALL_CAPPED_START_S * max(max_iterations, 1) / 12.0

    def __repr__(self) -> str:
        return "WallClock()"


# Wall time of one 12-iteration start of the in-flight re-plan's capped SQP on the CI machine
# class (measured 12–18 ms, plus the solution's evaluation).
WALL_CAPPED_START_S = 0.02

MODELLED = ModelledClock()  # the default clock of the planners and the loop


def clock_label(timing: str, scale: float = 1.0) -> str:
    """How the command line and the studio name a clock: "modelled", "modelled ×3" or "wall"."""
    if timing == "wall":
        return "wall"
    return "modelled" if scale == 1.0 else f"modelled ×{scale:g}"


def make_clock(timing: str = "modelled", scale: float = 1.0) -> ComputeClock:
    """The clock named ``timing`` ("modelled" or "wall"); ``scale`` for the modelled one.

    Raises:
        ValueError: On another name, or a scale out of (0, 100] (a scale other than 1
            with the wall clock is refused too: it would be silently ignored).
    """
    if timing not in TIMINGS:
        raise ValueError(f"timing must be one of {TIMINGS}, got {timing!r}")
    if timing == "wall":
        if scale != 1.0:
            raise ValueError(f"compute scale applies to the modelled clock only, got {scale!r}")
        return WallClock()
    return ModelledClock(scale=scale)
