"""The planning pipeline the studio draws: settings in, one :class:`StudioPlan` out.

Pure Python (no viser): the studio's worker thread calls :func:`compute_plan`
and the tests call it directly. It runs the autonomy loop's decision chain
(:mod:`planner.pipeline`; docs/design.md, "Data flow"): synthetic lidar scan →
perception → approach MPC → jump NLP from the predicted, touchdown-biased
state of the jump stride, with the loop's goal, fallback box and bias, so that
the preview shows what a run would plan for the same scene.

World frame: x along the track from the origin (the ground's distance
marks), z up. The robot's CoM is at ``start_x_m`` at front touchdown of
stride 0; the approach distance d is from the CoM to the obstacle's near face.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.approach import ApproachPlan
from planner.jump import JumpSolution
from planner.model import (
    BodyState,
    Obstacle,
    PeriodicBound,
    StrideTrajectory,
    build_stride,
)
from planner.params import JumpParams, PerceptionParams, RobotParams
from planner.perception import (
    Detection,
    ScanAnalysis,
    analyse_scan,
    sensor_in_world,
    synthetic_scan,
)
from planner.pipeline import (
    JUMP_PLANNERS,
    JumpKind,
    PlanStatus,
    RunningJumpPlan,
    fallback_params,
    jump_obstacle,
    plan_running_jump,
)
from planner.tuned import ROBOT_TOUCHDOWN_BIAS, robot_goal_box
from sim.bounding import known_periodic_orbit, periodic_orbit
from studio.settings import LidarSettings, ShapeParams, StudioSettings


@dataclass(frozen=True)
class ScanResult:
    """A synthetic scan and what perception made of it.

    Attributes:
        sensor_xz_m: Sensor position in the world.
        pitch_rad: Body pitch at the scan.
        ranges_m: Beam ranges (NaN or inf for no return).
        angles_rad: Beam angles in the sensor frame.
        detection: The perception result (None when nothing was detected).
        solve_time_s: Scan plus detection time.
        analysis: Every intermediate result of the detection.
    """

    sensor_xz_m: tuple[float, float]
    pitch_rad: float
    ranges_m: np.ndarray
    angles_rad: np.ndarray
    detection: Detection | None
    solve_time_s: float
    analysis: ScanAnalysis | None = None


@dataclass(frozen=True)
class StudioPlan:
    """One planning result, everything the studio draws.

    Attributes:
        settings: The parameter set this plan was made from.
        feasible: Whether every stage produced a feasible plan.
        reason: Why not, when infeasible; otherwise a short summary.
        start_state: Periodic bound state at stride 0 (x = start_x_m in the world).
        nominal: The nominal stride at v0 from the start (None if no bound exists).
        obstacle: The obstacle the plan targets (world distances), or None.
        d0_m: CoM-to-obstacle distance at the start used by the approach.
        d0_source: "lidar" or "ground truth" (when the lidar saw nothing).
        scan: Lidar scan and detection, or None.
        approach: The approach MPC's plan, or None (none needed: the first stride jumps).
        jump: The jump NLP's solution, or None.
        jump_start_x_m: World x of the CoM at the start of the jump stride.
        jump_obstacle: The obstacle relative to the jump start (as the jump planner saw it).
        notes: Per stage: a message when a stage is skipped or falls back.
        timings_s: Per stage wall time.
        total_time_s: Time of the whole pipeline.
        jump_pending: True for the intermediate plan handed to ``on_stage``.
        chain: The decision chain's result (status, reason, jump start state).
    """

    settings: StudioSettings
    feasible: bool
    reason: str
    start_state: BodyState | None
    nominal: StrideTrajectory | None
    obstacle: Obstacle | None
    d0_m: float | None
    d0_source: str
    scan: ScanResult | None
    approach: ApproachPlan | None
    jump: JumpSolution | None
    jump_start_x_m: float | None
    jump_obstacle: Obstacle | None
    notes: dict[str, str] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)
    total_time_s: float = 0.0
    jump_pending: bool = False
    chain: RunningJumpPlan | None = None

    @property
    def n_star(self) -> int | None:
        """The approach horizon N* (None without a feasible approach plan)."""
        if self.approach is None or not self.approach.feasible:
            return None
        return int(self.approach.n_steps)

    @property
    def jump_trajectory(self) -> StrideTrajectory | None:
        """The jump's analytic trajectory, if the jump planner produced one."""
        return None if self.jump is None else self.jump.trajectory


# Front z shapes whose grid bounds were missing once, and grid bounds being found in the
# background (the orbits themselves are sim.bounding.periodic_orbit's, cached there).
_ORBITS_LOCK = threading.Lock()
_ORBITS_WANTED: set[tuple[float, Any]] = set()
_SHAPES_MISSED: set[Any] = set()


def _cached_bound(speed_mps: float, shapes: ShapeParams) -> PeriodicBound | None:
    """The periodic bound at a speed if it has been found already, else None."""
    return known_periodic_orbit(float(speed_mps), RobotParams(), shapes.gait())


def _bound(speed_mps: float, shapes: ShapeParams) -> PeriodicBound:
    """Periodic bound at a speed (cached by :func:`sim.bounding.periodic_orbit`: 15–25 ms)."""
    return periodic_orbit(float(speed_mps), RobotParams(), shapes.gait())


# Speed step of the cached bounds the jump's start state is interpolated between.
BOUND_GRID_MPS = 0.05


def orbit_touchdown_state(speed_mps: float, shapes: ShapeParams) -> BodyState:
    """The periodic bound's touchdown state at a speed, from cached bounds on a grid.

    The approach ends at a new speed for nearly every edit, and finding the orbit
    anew costs 15–25 ms; the orbit is smooth in the speed, so (z, θ, ż, θ̇) are
    interpolated linearly between the two bounds at the neighbouring multiples of
    ``BOUND_GRID_MPS``. The result differs from the orbit solved at that speed by
    < 1e-5 m in z, < 5e-5 rad in θ and < 2e-3 rad/s in θ̇, which is the scatter of
    the orbit solve itself (measured: halving the grid step does not shrink it; the
    orbit is weakly determined along one direction); ẋ is exact. While the two grid
    bounds are not found yet (new shapes), the orbit at the speed itself is solved
    (one solve instead of two); from the second such miss with the same shapes the
    grid pair is found in a background thread (a shape slider being dragged passes
    through shapes that are never used again: finding their grids would only slow
    the next edit down). The jump's start adds the touchdown bias to this
    (:func:`planner.pipeline.jump_start_state`).

    Raises:
        ValueError: If the speed is outside (0, 6] m/s.
        RuntimeError: If no periodic bound exists at the speed.
    """
    k = math.floor(speed_mps / BOUND_GRID_MPS + 1e-9)
    lo, hi = round(k * BOUND_GRID_MPS, 9), round((k + 1) * BOUND_GRID_MPS, 9)
    if lo <= 0.0 or hi > 6.0 or abs(speed_mps - lo) < 1e-9:
        return _bound(speed_mps, shapes).state
    a, b = _cached_bound(lo, shapes), _cached_bound(hi, shapes)
    if a is None or b is None:
        with _ORBITS_LOCK:
            again = shapes.front_z in _SHAPES_MISSED
            _SHAPES_MISSED.add(shapes.front_z)
        if again:  # shapes in use, not a slider passing by: worth a grid in the background
            _find_later(shapes, (lo, hi))
        return _bound(speed_mps, shapes).state
    w = (speed_mps - lo) / (hi - lo)

    def mix(name: str) -> float:
        return (1.0 - w) * getattr(a.state, name) + w * getattr(b.state, name)

    return BodyState(
        0.0, mix("z_m"), mix("pitch_rad"), float(speed_mps), mix("vz_mps"), mix("pitch_rate_radps")
    )


def _find_later(shapes: ShapeParams, speeds: tuple[float, ...]) -> None:
    """Find the bounds at these speeds in a background thread (once per key)."""
    with _ORBITS_LOCK:
        keys = [(v, shapes.front_z) for v in speeds]
        keys = [key for key in keys if key not in _ORBITS_WANTED]
        _ORBITS_WANTED.update(keys)
    if keys:

        def find() -> None:
            for key in keys:
                try:
                    _bound(key[0], shapes)
                except (RuntimeError, ValueError):
                    pass  # no orbit there: orbit_touchdown_state solves the speed itself
                finally:
                    with _ORBITS_LOCK:
                        _ORBITS_WANTED.discard(key)

        threading.Thread(target=find, name="find-orbits", daemon=True).start()


def warm_bounds(shapes: ShapeParams, lo_mps: float = 1.0, hi_mps: float = 4.0) -> None:
    """Find the grid bounds of :func:`orbit_touchdown_state` over a speed range ahead of time."""
    for k in range(math.floor(lo_mps / BOUND_GRID_MPS), math.ceil(hi_mps / BOUND_GRID_MPS) + 1):
        speed = round(k * BOUND_GRID_MPS, 9)
        if 0.0 < speed <= 6.0:
            try:
                _bound(speed, shapes)
            except (RuntimeError, ValueError):
                continue  # no orbit there: orbit_touchdown_state reports it when asked


def prepare_jump_planner(params: JumpParams | None) -> None:
    """Build (and warm up) the jump planner for these parameters now, not at the first plan.

    The planners are :data:`planner.pipeline.JUMP_PLANNERS`' (the NLP is built once per
    process and shared with the runner's planners, :mod:`planner.jump.solver`).
    """
    if params is not None:
        JUMP_PLANNERS.prepare(params)


def jump_planner_ready(params: JumpParams | None) -> bool:
    """Whether the jump NLP for these parameters is built already (else the next plan builds it)."""
    return params is None or JUMP_PLANNERS.ready(params)


def perception_params(settings: StudioSettings) -> PerceptionParams:
    """The perception parameters with the lidar panel's beam resolution applied."""
    params = settings.perception
    resolution = math.radians(settings.lidar.resolution_deg)
    if params.resolution_rad != resolution:
        params = dataclasses.replace(params, resolution_rad=resolution)
    return params


def _scan(
    settings: StudioSettings, state: BodyState, obstacles: tuple[Obstacle, ...]
) -> ScanResult:
    """The scan from ``state``, reused while its inputs are unchanged (so is its drawing)."""
    return _scan_cached(settings.lidar, perception_params(settings), state, obstacles)


@functools.lru_cache(maxsize=16)
def _scan_cached(
    lidar: LidarSettings,
    params: PerceptionParams,
    state: BodyState,
    obstacles: tuple[Obstacle, ...],
) -> ScanResult:
    t0 = time.perf_counter()
    sx, sz = sensor_in_world(state.x_m, state.z_m, state.pitch_rad, params)
    # World boxes (x_near, x_far, height): Obstacle distances here are from the track origin.
    boxes = [(o.distance_m, o.far_face_m, o.height_m) for o in obstacles]
    ranges, angles = synthetic_scan(
        sx,
        sz,
        state.pitch_rad,
        boxes,
        params,
        noise_m=lidar.noise_m,
        dropout=lidar.dropout,
        seed=lidar.seed,
    )
    analysis = analyse_scan(ranges, angles, state.pitch_rad, params)
    return ScanResult(
        (float(sx), float(sz)),
        state.pitch_rad,
        np.asarray(ranges, dtype=float),
        np.asarray(angles, dtype=float),
        analysis.detection,
        time.perf_counter() - t0,
        analysis,
    )


class _Plan:
    """A plan being made: the fields so far, the notes and timings, and the result's builder."""

    def __init__(self, settings: StudioSettings) -> None:
        self.settings = settings
        self.t_start = time.perf_counter()
        self.notes: dict[str, str] = {}
        self.timings: dict[str, float] = {}
        self.fields: dict[str, Any] = dict(
            start_state=None,
            nominal=None,
            obstacle=None,
            d0_m=None,
            d0_source="",
            scan=None,
            approach=None,
            jump=None,
            jump_start_x_m=None,
            jump_obstacle=None,
            chain=None,
        )

    def result(self, feasible: bool, reason: str, jump_pending: bool = False) -> StudioPlan:
        return StudioPlan(
            self.settings,
            feasible,
            reason,
            notes=dict(self.notes),
            timings_s=dict(self.timings),
            total_time_s=time.perf_counter() - self.t_start,
            jump_pending=jump_pending,
            **self.fields,
        )


def compute_plan(
    settings: StudioSettings,
    on_stage: Callable[[StudioPlan], None] | None = None,
    *,
    solve_jump: bool = True,
) -> StudioPlan:
    """Run the whole planning pipeline on one parameter set.

    Never raises for a parameter set that validated: an infeasible or failed
    stage becomes ``feasible=False`` with a reason.

    Args:
        settings: The studio's parameters.
        on_stage: Called with the plan so far (perception and approach, the
            jump still to come, ``jump_pending`` set) just before the jump NLP
            is solved, so a GUI can show the fast stages at once.
        solve_jump: False stops before the jump NLP (the approach stages alone, e.g.
            to time what the studio adds to the jump's solve).

    Returns:
        The plan.
    """
    plan = _Plan(settings)
    failed = _nominal_stage(plan)
    if failed is not None:
        return failed
    start_x = settings.robot.start_x_m
    target = settings.obstacles.first_ahead_of(start_x + 0.5 * RobotParams().body_length_m)
    plan.fields["obstacle"] = target
    if target is None:
        plan.notes["approach"] = "no obstacle ahead: running at v0"
        return plan.result(True, "no obstacle ahead of the robot")
    d0, h0 = _perception_stage(plan, target)
    return _chain_stage(plan, target, d0, h0, on_stage, solve_jump)


def _nominal_stage(plan: _Plan) -> StudioPlan | None:
    """The nominal bound at v0: the start state of the approach and of the drawing.

    Returns:
        The failed plan, or None when the stage succeeded.
    """
    settings, robot = plan.settings, RobotParams()
    v0, start_x = settings.robot.speed_mps, settings.robot.start_x_m
    t0 = time.perf_counter()
    try:
        bound = _bound(v0, settings.shapes)
    except (RuntimeError, ValueError) as err:
        plan.timings["bound"] = time.perf_counter() - t0
        return plan.result(False, f"no periodic bound at v0 = {v0:.2f} m/s: {err}")
    start = BodyState(
        start_x,
        bound.state.z_m,
        bound.state.pitch_rad,
        v0,
        bound.state.vz_mps,
        bound.state.pitch_rate_radps,
    )
    nominal = build_stride(
        start,
        bound.scalings,
        bound.flight_time_s,
        robot,
        settings.shapes.gait(),
        settings.shapes.force_shapes(),
    )
    plan.timings["bound"] = time.perf_counter() - t0
    plan.fields.update(start_state=start, nominal=nominal)
    # The bound's force profiles must be within what the legs can push (RobotParams).
    t = np.linspace(0.0, float(nominal.duration_s), 241)
    peak = float(np.max(np.abs(nominal.forces(t)[:, [1, 3]])))
    if peak > robot.max_leg_force_n * (1.0 + 1e-9):
        return plan.result(
            False,
            f"the nominal bound at v0 needs a vertical force of {peak:.0f} N per leg pair, "
            f"above F_max = {robot.max_leg_force_n:.0f} N: make the z shapes fuller",
        )
    return None


def _perception_stage(plan: _Plan, target: Obstacle) -> tuple[float, float]:
    """Where the robot believes the obstacle is: (d0 from the CoM, height).

    The true obstacle stands in when the scan fails or sees nothing (with a note).
    """
    settings = plan.settings
    start_x = settings.robot.start_x_m
    d0, h0, source = target.distance_m - start_x, target.height_m, "ground truth"
    try:
        scan = _scan(settings, plan.fields["start_state"], settings.obstacles.obstacles)
    except ValueError as err:
        scan = None
        plan.notes["perception"] = f"scan failed: {err}"
    plan.fields["scan"] = scan
    if scan is not None:
        plan.timings["perception"] = scan.solve_time_s
        det = scan.detection
        if det is None:
            why = (scan.analysis.reason if scan.analysis is not None else "") or (
                "no obstacle in the scan"
            )
            plan.notes["perception"] = f"lidar: {why}; using the true obstacle"
        else:
            d0 = float(det.com_distance_m)  # the approach measures from the CoM
            h0 = float(det.height_m)
            source = "lidar"
    plan.fields.update(d0_m=d0, d0_source=source)
    return d0, h0


def _chain_stage(
    plan: _Plan,
    target: Obstacle,
    d0: float,
    h0: float,
    on_stage: Callable[[StudioPlan], None] | None,
    solve_jump: bool,
) -> StudioPlan:
    """The loop's decision chain from (d0, v0): approach, biased jump start, jump NLP."""
    settings = plan.settings
    t0 = time.perf_counter()
    stage = {"approach_done": t0}

    def approach_done(so_far: RunningJumpPlan) -> None:
        stage["approach_done"] = time.perf_counter()
        plan.timings["approach"] = stage["approach_done"] - t0
        _fill(plan, target, h0, so_far)
        if not solve_jump:
            raise _StopBeforeJump
        if on_stage is not None:
            on_stage(plan.result(True, "approach planned; solving the jump NLP…", True))

    box = robot_goal_box(min(settings.robot.speed_mps, 4.0))  # the loop's fallback there
    try:
        chain = plan_running_jump(
            d0,
            h0,
            settings.robot.speed_mps,
            depth_m=target.depth_m,
            approach=settings.approach.params,
            jump=settings.jump,
            # The run's loop (sim.autonomy.AutonomyParams): its prior bias and fallback box.
            touchdown_bias=ROBOT_TOUCHDOWN_BIAS,
            fallback=fallback_params(
                settings.approach.params, box.fallback_distance_m, box.fallback_speed_mps
            ),
            shapes=settings.shapes.force_shapes(),
            search=settings.approach.search,
            orbit=functools.partial(orbit_touchdown_state, shapes=settings.shapes),
            on_approach=approach_done,
        )
    except _StopBeforeJump:
        plan.notes["jump"] = "jump NLP not solved (approach only)"
        return plan.result(True, "approach planned")
    if "approach" not in plan.timings:
        plan.timings["approach"] = time.perf_counter() - t0
    else:
        plan.timings["jump"] = time.perf_counter() - stage["approach_done"]
    _fill(plan, target, h0, chain)
    if chain.approach is None and chain.jump_distance_m is not None:
        plan.notes["approach"] = f"{chain.kind} jump: the first stride is the jump stride"
    if chain.status == PlanStatus.PLANNED:
        return plan.result(True, "jump planned")
    return plan.result(False, chain.reason)


class _StopBeforeJump(Exception):
    """Raised by the chain's approach callback when the jump is not to be solved."""


def _fill(plan: _Plan, target: Obstacle, height_m: float, chain: RunningJumpPlan) -> None:
    """The plan's fields from the chain's result so far."""
    choice = chain.approach
    # A stretch jump follows no approach (none reached the goal box); its plan is the chain's.
    plan.fields.update(
        approach=None if choice is None or chain.kind == JumpKind.STRETCH else choice.plan,
        jump=chain.jump,
        chain=chain,
    )
    if chain.jump_distance_m is not None:
        plan.fields["jump_start_x_m"] = target.distance_m - chain.jump_distance_m
        plan.fields["jump_obstacle"] = chain.obstacle or jump_obstacle(
            chain.jump_distance_m, height_m, target.depth_m
        )
