"""The decision chain: estimate → approach → biased jump start → jump (docs/design.md, "Data flow").

One call plans the approach and the jump for a box at a distance::

    from planner import plan_running_jump

    plan = plan_running_jump(distance_m=3.0, height_m=0.30, speed_mps=2.4)
    print(plan.status, plan.reason)  # "planned", or which stage failed and why
    print(plan.approach.plan.n_steps, plan.jump.flight_time_s)  # strides to the jump; flight
    paper = plan_running_jump(3.0, 0.30, 2.4, preset="paper")  # Table I's parameters
    print(paper.warnings)  # its plan ends outside the box this robot can jump from

The same pieces make the autonomy loop's decision (``sim.autonomy.Autonomy``, one
stride at a time, with its compute-time budget between them) and the studio's
preview (``studio.planning.compute_plan``), so that what the preview draws is
what the run would plan for the same scene:

1. :func:`jump_kind`: the predicted distance to the obstacle at the next stride's
   start decides whether that stride jumps ("final" in the goal box, "emergency"
   inside its near edge), is too close for any jump, or needs an approach;
2. :func:`plan_approach_with_fallback`: the approach MPC into the goal box, or
   into the wider fallback box when the goal box is out of reach;
3. :func:`jump_stride` and :func:`jump_start_state`: the jump stride's distance
   and speed, and its touchdown state, the model's periodic orbit at that speed
   plus the touchdown bias (the simulated robot touches down off the model's orbit);
4. :func:`jump_obstacle` and the jump NLP (:class:`~planner.jump.JumpPlanner`), from a
   planner of :data:`JUMP_PLANNERS`, built once per parameter set.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from planner.approach import ApproachPlan, plan_approach
from planner.clock import ComputeClock
from planner.jump import JumpPlanner, JumpSolution
from planner.model import BodyState, ForceShapes, Obstacle, nominal_touchdown_state
from planner.params import ApproachParams, Choice, GaitParams, JumpParams, RobotParams
from planner.tuned import (
    ROBOT_GOAL_DISTANCE_M,
    ROBOT_GOAL_SPEED_MPS,
    ROBOT_JUMP,
    ROBOT_REFINE_MAX_ITERATIONS,
    ROBOT_TOUCHDOWN_BIAS,
    Defaults,
    defaults,
)

MIN_JUMP_DISTANCE_M = 0.35  # sim.autonomy.AutonomyParams.min_jump_distance_m
MAX_JUMP_DISTANCE_M = 1.1  # sim.autonomy.AutonomyParams.max_jump_distance_m
# The robot preset's fallback box (sim.autonomy.AutonomyParams.fallback_goal_*_m).
ROBOT_FALLBACK_DISTANCE_M = (0.70, 0.95)
ROBOT_FALLBACK_SPEED_MPS = (2.3, 3.0)

Orbit = Callable[[float], BodyState]  # speed -> the periodic orbit's touchdown state


class JumpKind(Choice):
    """How the jump stride's distance was reached (``StrideLog.jump_kind``)."""

    FINAL = "final"  # an approach, or the prediction, put the stride in the goal box
    EMERGENCY = "emergency"  # inside the goal box's near edge: jump now or never
    STRETCH = "stretch"  # beyond the far edge, too close for an approach into it
    PRECAUTIONARY = "precautionary"  # one stride early (the paper's N* = 2)
    TOO_CLOSE = "too_close"  # closer than any jump: stop
    APPROACH = "approach"  # beyond the goal box: the approach MPC decides


class PlanStatus(Choice):
    """The outcome of :func:`plan_running_jump`; ``reason`` says more."""

    PLANNED = "planned"
    TOO_CLOSE = "too_close"  # the obstacle is closer than any jump starts
    APPROACH_INFEASIBLE = "approach_infeasible"  # no horizon reaches the goal box
    OUTSIDE_ROBOT_BOX = "outside_robot_box"  # the jump failed from a start outside it
    JUMP_INFEASIBLE = "jump_infeasible"
    NO_ORBIT = "no_orbit"  # no periodic bound at the jump stride's speed
    REJECTED = "rejected"  # a planner rejected the input


@dataclass(frozen=True)
class ApproachChoice:
    """The approach a decision goes with, and every MPC call it took to find it.

    Attributes:
        plan: The plan used (the fallback's when the goal box was out of reach and the
            fallback box was not).
        tried: Every plan computed, in order (one per call of the approach MPC).
        used_fallback: Whether ``plan`` aims for the fallback box.
    """

    plan: ApproachPlan
    tried: tuple[ApproachPlan, ...]
    used_fallback: bool = False


@dataclass(frozen=True)
class RunningJumpPlan:
    """What :func:`plan_running_jump` planned, and why it stopped where it did.

    Attributes:
        status: The outcome.
        reason: A sentence: what was planned, or which stage failed and why.
        kind: How the jump stride was reached (:class:`JumpKind`).
        approach: The approach's choice, None when the jump is the next stride.
        jump_distance_m: Distance from the jump stride's CoM to the near face.
        jump_speed_mps: Speed at the jump stride's touchdown.
        start: The jump stride's predicted touchdown state (orbit plus touchdown bias).
        obstacle: The obstacle as the jump planner saw it (from the jump stride's CoM).
        jump: The jump NLP's solution.
        warnings: Things that may explain a failure (a plan outside the robot's box).
    """

    status: PlanStatus
    reason: str
    kind: JumpKind
    approach: ApproachChoice | None = None
    jump_distance_m: float | None = None
    jump_speed_mps: float | None = None
    start: BodyState | None = None
    obstacle: Obstacle | None = None
    jump: JumpSolution | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)

    @property
    def feasible(self) -> bool:
        """Whether an approach and a jump were planned."""
        return self.status == PlanStatus.PLANNED


def jump_kind(
    distance_m: float,
    goal_distance_m: tuple[float, float],
    min_jump_distance_m: float = MIN_JUMP_DISTANCE_M,
) -> JumpKind:
    """What the stride starting at ``distance_m`` from the obstacle's face does.

    In the goal box it is the jump stride ("final"); inside the box's near edge it
    jumps too ("emergency", now or never) unless the obstacle is closer than
    ``min_jump_distance_m`` ("too_close": seen too late); beyond the box the
    approach MPC decides ("approach").
    """
    lo, hi = goal_distance_m
    if lo <= distance_m <= hi:
        return JumpKind.FINAL
    if distance_m < min_jump_distance_m:
        return JumpKind.TOO_CLOSE
    if distance_m < lo:
        return JumpKind.EMERGENCY
    return JumpKind.APPROACH


def fallback_params(
    approach: ApproachParams,
    distance_m: tuple[float, float] | None,
    speed_mps: tuple[float, float],
) -> ApproachParams | None:
    """The approach parameters aiming for a wider box, or None without one."""
    if distance_m is None:
        return None
    return replace(approach, goal_distance_m=distance_m, goal_speed_mps=speed_mps)


def plan_approach_with_fallback(
    distance_m: float,
    speed_mps: float,
    approach: ApproachParams,
    fallback: ApproachParams | None = None,
    search: str | None = None,
) -> ApproachChoice:
    """The approach MPC into the goal box, else into the fallback box (if it reaches it).

    The robot drifts off a plan (it tracks a speed step to ~90 % in one stride), and
    then the goal box may be out of reach while the wider box, where the jump is still
    feasible at some heights, is not.
    """
    kw = {} if search is None else {"search": search}
    v = max(speed_mps, 1e-3)
    plan = plan_approach(distance_m, v, approach, **kw)
    if plan.feasible or fallback is None:
        return ApproachChoice(plan, (plan,))
    wide = plan_approach(distance_m, v, fallback, **kw)
    if wide.feasible:
        return ApproachChoice(wide, (plan, wide), used_fallback=True)
    return ApproachChoice(plan, (plan, wide))


def jump_stride(
    plan: ApproachPlan | None, distance_m: float, speed_mps: float
) -> tuple[float, float]:
    """Distance and speed of the jump stride at the end of an approach plan.

    Without a plan (the next stride jumps) they are the given ones; after N* strides
    the plan's last distance and the last commanded speed v_{N*−1} + Δv_{N*−1}, the
    speed the loop commands for the stride before the jump.
    """
    if plan is None or not plan.n_steps:
        return distance_m, speed_mps
    return float(plan.distances_m[-1]), float(plan.speeds_mps[-2] + plan.speed_changes_mps[-1])


def jump_start_state(
    speed_mps: float, touchdown_bias: Sequence[float], orbit: Orbit | None = None
) -> BodyState:
    """Predicted touchdown state of the jump stride: the orbit at that speed plus the bias.

    Args:
        speed_mps: The jump stride's speed (at least 0.5 m/s is used).
        touchdown_bias: (z, θ, ż, θ̇) added to the orbit's state.
        orbit: The orbit's touchdown state at a speed (default: the robot's
            :func:`planner.model.nominal_touchdown_state`, solved afresh).
    """
    s = (orbit or nominal_touchdown_state)(max(speed_mps, 0.5))
    b = touchdown_bias
    return replace(
        s,
        z_m=s.z_m + b[0],
        pitch_rad=s.pitch_rad + b[1],
        vz_mps=s.vz_mps + b[2],
        pitch_rate_radps=s.pitch_rate_radps + b[3],
    )


def jump_obstacle(distance_m: float, height_m: float, depth_m: float | None = None) -> Obstacle:
    """The obstacle as the jump NLP sees it: from the jump stride's CoM, never behind it.

    ``depth_m`` None is the 5 cm board of Sec. VI; the loop passes the depth it plans for
    (the lidar's bound on it, ``sim.autonomy.AutonomyParams.depth_margin_m``).
    """
    distance, height = max(distance_m, 0.0), max(height_m, 1e-3)
    return Obstacle(distance, height) if depth_m is None else Obstacle(distance, height, depth_m)


def solve_jump(
    planner: JumpPlanner,
    state: BodyState,
    obstacle: Obstacle,
    shapes: ForceShapes | None = None,
    clock: ComputeClock | None = None,
    time_budget_s: float | None = None,
) -> JumpSolution:
    """The jump NLP from a start state over an obstacle (the loop's and the preview's call).

    ``time_budget_s``: no new start begins after it (``JumpParams.max_solve_time_s`` when
    None).
    """
    budget = {} if time_budget_s is None else {"time_budget_s": time_budget_s}
    if clock is None:
        return planner.solve(state, obstacle, shapes=shapes, **budget)
    return planner.solve(state, obstacle, shapes=shapes, clock=clock, **budget)


def build_jump_planner(
    robot: RobotParams = RobotParams(),
    gait: GaitParams = GaitParams(),
    params: JumpParams = ROBOT_JUMP,
) -> JumpPlanner:
    """Build the jump NLP once and warm it up on a nominal jump.

    Building takes ~1 s and a cold SQP solve can take as long again; a robot
    would do both before it starts running, so the loop never pays them mid-run.
    Each solve starts from the warm-start table built for the loop's starts (the
    bound's touchdown plus the touchdown bias's prior), when one matches.
    """
    planner = JumpPlanner(robot, gait, params)
    planner.use_warm_table(ROBOT_TOUCHDOWN_BIAS)
    start = nominal_touchdown_state(2.4, robot, gait)
    planner.solve(start, Obstacle(0.8, 0.3))
    planner.refine(start, Obstacle(0.8, 0.3), max_iterations=ROBOT_REFINE_MAX_ITERATIONS)
    return planner


class PlannerPool:
    """The process's jump planners by (robot, gait, parameters), each lent to one user at a time.

    A planner warm-starts each solve from its last solution, which is state: two threads
    (the studio's preview and a sweep run beside it) must not share one. A lease takes
    a free planner for the key, or builds one (the NLP itself is built once per process
    and shared, :mod:`planner.jump.solver`); the planner returns to the pool after.
    The pool keeps the ``kept`` most recently returned planners.

    Args:
        kept: How many free planners are kept.
        build: Builds a planner for (robot, gait, params).
    """

    def __init__(
        self,
        kept: int = 4,
        build: Callable[[RobotParams, GaitParams, JumpParams], JumpPlanner] | None = None,
    ) -> None:
        self.kept = kept
        self.build = build or build_jump_planner
        self._free: collections.OrderedDict[int, tuple[tuple, JumpPlanner]] = (
            collections.OrderedDict()
        )
        self._known: collections.Counter[tuple] = collections.Counter()  # built, not dropped
        self._lock = threading.Lock()

    @contextmanager
    def lease(
        self,
        params: JumpParams = ROBOT_JUMP,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
    ) -> Iterator[JumpPlanner]:
        """A planner for these parameters for the ``with`` block, then back to the pool."""
        key = (robot, gait, params)
        with self._lock:  # the most recently returned first: its warm start is the newest
            found = next((i for i, (k, _) in reversed(self._free.items()) if k == key), None)
            planner = None if found is None else self._free.pop(found)[1]
        if planner is None:
            planner = self.build(robot, gait, params)
            with self._lock:
                self._known[key] += 1
        try:
            yield planner
        finally:
            with self._lock:
                self._free[id(planner)] = (key, planner)
                while len(self._free) > self.kept:
                    old, _ = self._free.popitem(last=False)[1]
                    self._known[old] -= 1

    def ready(
        self,
        params: JumpParams = ROBOT_JUMP,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
    ) -> bool:
        """Whether a planner for these parameters is built (free or lent): a lease is quick."""
        with self._lock:
            return self._known[(robot, gait, params)] > 0

    def prepare(
        self,
        params: JumpParams = ROBOT_JUMP,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
    ) -> None:
        """Build a planner for these parameters now, not at the first lease."""
        with self.lease(params, robot, gait):
            pass


JUMP_PLANNERS = PlannerPool()  # the studio's preview and the sweeps' loops lease from here


def robot_box_warning(plan: ApproachPlan | None, distance_m: float, speed_mps: float) -> str:
    """Why a jump from (distance, speed) may fail on this robot: outside its goal box, or ""."""
    (dlo, dhi), (vlo, vhi) = ROBOT_GOAL_DISTANCE_M, ROBOT_GOAL_SPEED_MPS
    if dlo <= distance_m <= dhi and vlo <= speed_mps <= vhi:
        return ""
    where = "the approach ends" if plan is not None and plan.n_steps else "the jump starts"
    return (
        f"{where} at {distance_m:.3f} m, {speed_mps:.2f} m/s: outside the box this robot can "
        f"jump from ({dlo:g}–{dhi:g} m, {vlo:g}–{vhi:g} m/s; planner.tuned.ROBOT_GOAL_*), "
        "which the approach's goal box does not require"
    )


def plan_running_jump(
    distance_m: float,
    height_m: float,
    speed_mps: float = 2.4,
    *,
    preset: str = "robot",
    depth_m: float | None = None,
    approach: ApproachParams | None = None,
    jump: JumpParams | None = None,
    touchdown_bias: Sequence[float] | None = None,
    fallback: ApproachParams | str | None = "preset",
    planner: JumpPlanner | None = None,
    shapes: ForceShapes | None = None,
    search: str | None = None,
    orbit: Orbit | None = None,
    clock: ComputeClock | None = None,
    on_approach: Callable[[RunningJumpPlan], None] | None = None,
) -> RunningJumpPlan:
    """Plan the approach and the jump for a box ``distance_m`` ahead (the whole chain).

    The robot is at the front touchdown that starts a stride, ``distance_m`` from the
    box's near face (from its CoM) at ``speed_mps``; the approach plans the strides from
    here to the jump stride, the jump NLP that stride's flight over the box.

    Args:
        distance_m: CoM to the obstacle's near face, m.
        height_m: Obstacle height, m.
        speed_mps: Forward speed, m/s.
        preset: "robot" (:func:`planner.tuned.robot_defaults`) or "paper"
            (:func:`planner.tuned.paper_defaults`): the parameters not given here.
        depth_m: Obstacle depth (None: the 5 cm board the loop assumes).
        approach: Approach MPC parameters (default: the preset's).
        jump: Jump NLP parameters (default: the preset's).
        touchdown_bias: Added to the orbit's touchdown state (default: the preset's).
        fallback: The wider box's approach parameters, None for none, "preset": the
            robot preset's fallback box (none for the paper's).
        planner: A built planner for ``jump`` (default: one leased from
            :data:`JUMP_PLANNERS`, built on first use in ~1 s).
        shapes: Stance force shapes of the jump (None: the gait's).
        search: The approach MPC's horizon search (None: its default).
        orbit: The orbit's touchdown state at a speed (default: solved afresh).
        clock: The compute clock the jump solve is charged on.
        on_approach: Called with the result so far (no jump yet) before the jump NLP.

    Returns:
        The plan, with a status and a reason.

    Raises:
        ValueError: If the preset is unknown.
    """
    preset_values = defaults(preset)
    approach = approach or preset_values.approach
    jump = jump or preset_values.jump
    bias = preset_values.touchdown_bias if touchdown_bias is None else touchdown_bias
    if isinstance(fallback, str):
        fallback = _preset_fallback(preset_values, approach)
    so_far = _approach_stage(distance_m, speed_mps, approach, fallback, search)
    if so_far.jump_distance_m is None:  # stopped before the jump stride
        return so_far
    if on_approach is not None:
        on_approach(so_far)
    return _plan_jump(so_far, bias, jump, planner, height_m, depth_m, shapes, orbit, clock)


def _approach_stage(
    distance_m: float,
    speed_mps: float,
    approach: ApproachParams,
    fallback: ApproachParams | None,
    search: str | None,
) -> RunningJumpPlan:
    """The chain up to the jump stride: its kind, the approach and the stride's (d, v)."""
    kind = jump_kind(distance_m, approach.goal_distance_m)
    if kind == JumpKind.TOO_CLOSE:
        why = f"the obstacle is {distance_m:.2f} m ahead: closer than any jump starts"
        return RunningJumpPlan(PlanStatus.TOO_CLOSE, why, kind)
    choice = None
    if kind == JumpKind.APPROACH:
        try:
            choice = plan_approach_with_fallback(distance_m, speed_mps, approach, fallback, search)
        except ValueError as err:
            why = f"approach MPC rejected the input: {err}"
            return RunningJumpPlan(PlanStatus.REJECTED, why, kind)
        if choice.plan.feasible:
            kind = JumpKind.FINAL
        elif distance_m <= MAX_JUMP_DISTANCE_M:
            kind = JumpKind.STRETCH  # too close to approach, maybe within the jump's reach
        else:
            why = f"approach infeasible: {choice.plan.reason}"
            return RunningJumpPlan(PlanStatus.APPROACH_INFEASIBLE, why, kind, choice)
    plan = choice.plan if choice is not None and choice.plan.feasible else None
    d_jump, v_jump = jump_stride(plan, distance_m, speed_mps)
    warning = robot_box_warning(plan, d_jump, v_jump)
    so_far = RunningJumpPlan(
        PlanStatus.PLANNED,
        "approach planned; the jump NLP to come",
        kind,
        choice,
        d_jump,
        v_jump,
        warnings=(warning,) if warning else (),
    )
    return so_far


def _preset_fallback(values: Defaults, approach: ApproachParams) -> ApproachParams | None:
    """The robot preset's fallback box around these approach parameters; none for the paper's."""
    if values.preset != "robot":
        return None
    return fallback_params(approach, ROBOT_FALLBACK_DISTANCE_M, ROBOT_FALLBACK_SPEED_MPS)


def _plan_jump(
    so_far: RunningJumpPlan,
    bias: Sequence[float],
    params: JumpParams,
    planner: JumpPlanner | None,
    height_m: float,
    depth_m: float | None,
    shapes: ForceShapes | None,
    orbit: Orbit | None,
    clock: ComputeClock | None,
) -> RunningJumpPlan:
    """The chain's last stages: the jump stride's start state and the jump NLP."""
    d_jump, v_jump = so_far.jump_distance_m, so_far.jump_speed_mps
    try:
        start = jump_start_state(v_jump, np.asarray(bias, dtype=float), orbit)
    except (RuntimeError, ValueError) as err:
        why = f"no periodic bound at the jump speed {v_jump:.2f} m/s: {err}"
        return replace(so_far, status=PlanStatus.NO_ORBIT, reason=why)
    obstacle = jump_obstacle(d_jump, height_m, depth_m)
    so_far = replace(so_far, start=start, obstacle=obstacle)
    try:
        if planner is not None:
            sol = solve_jump(planner, start, obstacle, shapes, clock)
        else:
            with JUMP_PLANNERS.lease(params) as leased:
                sol = solve_jump(leased, start, obstacle, shapes, clock)
    except ValueError as err:
        why = f"jump NLP rejected the input: {err}"
        return replace(so_far, status=PlanStatus.REJECTED, reason=why)
    so_far = replace(so_far, jump=sol)
    if sol.success:
        n = 0 if so_far.approach is None else so_far.approach.plan.n_steps
        why = f"{n} approach stride(s), then a jump from {d_jump:.3f} m at {v_jump:.2f} m/s"
        if so_far.warnings:
            why = f"{why} (note: {so_far.warnings[0]})"
        return replace(so_far, reason=why)
    why = f"jump infeasible: {sol.reason or sol.status}"
    if so_far.warnings:
        why = f"{why}; {so_far.warnings[0]}"
        return replace(so_far, status=PlanStatus.OUTSIDE_ROBOT_BOX, reason=why)
    return replace(so_far, status=PlanStatus.JUMP_INFEASIBLE, reason=why)
