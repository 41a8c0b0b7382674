"""The planning pipeline the studio draws: settings in, one :class:`StudioPlan` out.

Pure Python (no viser): the studio's worker thread calls :func:`compute_plan`
and the tests call it directly. It chains the planner's parts the way the
autonomy loop does (DESIGN.md, "Data flow"): synthetic lidar scan →
perception → approach MPC → jump NLP from the predicted state at the last
approach stride. Parts of the planner that are not installed yet are
reported as "not available yet" instead of being imitated.

World frame: x along the track from the origin (the ground's distance
marks), z up. The robot's CoM is at ``start_x_m`` at front touchdown of
stride 0; the approach distance d is from the CoM to the obstacle's near face.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import importlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.model import (
    BodyState,
    Obstacle,
    PeriodicBound,
    StrideTrajectory,
    build_stride,
    periodic_bound,
)
from planner.params import GaitParams, RobotParams
from studio.settings import ShapeParams, StudioSettings

NOT_AVAILABLE = "not available yet"


def planner_api(module: str, name: str) -> Any | None:
    """A public name of a planner module, or None while that module has not landed."""
    try:
        return getattr(importlib.import_module(f"planner.{module}"), name)
    except (ImportError, AttributeError):
        return None


def availability() -> dict[str, bool]:
    """Which planner parts are installed: approach, perception, jump."""
    return {
        "approach": planner_api("approach", "plan_approach") is not None,
        "perception": planner_api("perception", "detect_obstacle") is not None
        and planner_api("perception", "synthetic_scan") is not None,
        "jump": planner_api("jump", "JumpPlanner") is not None,
    }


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
        analysis: Every intermediate result of the detection (``ScanAnalysis``).
    """

    sensor_xz_m: tuple[float, float]
    pitch_rad: float
    ranges_m: np.ndarray
    angles_rad: np.ndarray
    detection: Any
    solve_time_s: float
    analysis: Any = None


@dataclass(frozen=True)
class StudioPlan:
    """One planning result, everything the studio draws.

    Attributes:
        settings: The parameter set this plan was made from.
        feasible: Whether every available stage produced a feasible plan.
        reason: Why not, when infeasible; otherwise a short summary.
        start_state: Periodic bound state at stride 0 (x = start_x_m in the world).
        nominal: The nominal stride at v0 from the start (None if no bound exists).
        obstacle: The obstacle the plan targets (world distances), or None.
        d0_m: CoM-to-obstacle distance at the start used by the approach.
        d0_source: "lidar" or "ground truth" (while perception is not available).
        scan: Lidar scan and detection, or None.
        approach: ``ApproachPlan`` or None.
        jump: ``JumpSolution`` or None.
        jump_start_x_m: World x of the CoM at the start of the jump stride.
        jump_obstacle: The obstacle relative to the jump start (as the jump planner saw it).
        notes: Per stage: a message when a stage is unavailable or skipped.
        timings_s: Per stage wall time.
        total_time_s: Time of the whole pipeline.
        jump_pending: True for the intermediate plan handed to ``on_stage``.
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
    approach: Any
    jump: Any
    jump_start_x_m: float | None
    jump_obstacle: Obstacle | None
    notes: dict[str, str] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)
    total_time_s: float = 0.0
    jump_pending: bool = False

    @property
    def n_star(self) -> int | None:
        """The approach horizon N* (None without a feasible approach plan)."""
        if self.approach is None or not getattr(self.approach, "feasible", False):
            return None
        return int(self.approach.n_steps)

    @property
    def jump_trajectory(self) -> StrideTrajectory | None:
        """The jump's analytic trajectory, if the jump planner produced one."""
        if self.jump is None:
            return None
        return getattr(self.jump, "trajectory", None)


# Keyed by (speed, front z shape): the bound's gait takes its common shape from front_z
# (ShapeParams.gait), so edits of the other channels reuse it.
_ORBITS: collections.OrderedDict[tuple[float, Any], PeriodicBound] = collections.OrderedDict()
_ORBITS_KEPT = 512  # a few shape sets × the speed grid
_ORBITS_LOCK = threading.Lock()
_ORBITS_WANTED: set[tuple[float, Any]] = set()  # being found in the background
_SHAPES_MISSED: set[Any] = set()  # front z shapes whose grid bounds were missing once


def _cached_bound(speed_mps: float, shapes: ShapeParams) -> PeriodicBound | None:
    """The periodic bound at a speed if it has been found already, else None."""
    key = (float(speed_mps), shapes.front_z)
    with _ORBITS_LOCK:
        found = _ORBITS.get(key)
        if found is not None:
            _ORBITS.move_to_end(key)
        return found


def _bound(speed_mps: float, shapes: ShapeParams) -> PeriodicBound:
    """Periodic bound at a speed (cached: 15–25 ms to find)."""
    found = _cached_bound(speed_mps, shapes)
    if found is not None:
        return found
    bound = periodic_bound(speed_mps, RobotParams(), shapes.gait())
    with _ORBITS_LOCK:
        _ORBITS[(float(speed_mps), shapes.front_z)] = bound
        while len(_ORBITS) > _ORBITS_KEPT:
            _ORBITS.popitem(last=False)
    return bound


# Speed step of the cached bounds the jump's start state is interpolated between.
BOUND_GRID_MPS = 0.05


def jump_start_state(speed_mps: float, shapes: ShapeParams) -> BodyState:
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
    the next edit down).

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
                    pass  # no orbit there: jump_start_state solves the speed itself
                finally:
                    with _ORBITS_LOCK:
                        _ORBITS_WANTED.discard(key)

        threading.Thread(target=find, name="find-orbits", daemon=True).start()


def warm_bounds(shapes: ShapeParams, lo_mps: float = 1.0, hi_mps: float = 4.0) -> None:
    """Find the grid bounds of :func:`jump_start_state` over a speed range ahead of time."""
    for k in range(math.floor(lo_mps / BOUND_GRID_MPS), math.ceil(hi_mps / BOUND_GRID_MPS) + 1):
        speed = round(k * BOUND_GRID_MPS, 9)
        if 0.0 < speed <= 6.0:
            try:
                _bound(speed, shapes)
            except (RuntimeError, ValueError):
                continue  # no orbit there: jump_start_state reports it when asked


_JUMP_PLANNERS: collections.OrderedDict[Any, Any] = collections.OrderedDict()
_JUMP_PLANNERS_KEPT = 4
_JUMP_LOCK = threading.Lock()


def _jump_planner(params: Any) -> Any:
    """One JumpPlanner per parameter set (its NLP is built once, then warm-started).

    The force shapes are NLP parameters, passed to each solve. The last few
    planners are kept, so going back to earlier parameters is fast.
    """
    with _JUMP_LOCK:
        if params in _JUMP_PLANNERS:
            _JUMP_PLANNERS.move_to_end(params)
            return _JUMP_PLANNERS[params]
    cls = planner_api("jump", "JumpPlanner")
    # The NLP is built once per process and shared with the runner's planners
    # (planner.jump.solver); the warm-start table of the loop's starts gives the first start.
    planner = cls(robot=RobotParams(), gait=GaitParams(), params=params)
    if hasattr(planner, "use_warm_table"):
        from sim.autonomy import AutonomyParams

        planner.use_warm_table(AutonomyParams().touchdown_bias)
    with _JUMP_LOCK:
        _JUMP_PLANNERS[params] = planner
        while len(_JUMP_PLANNERS) > _JUMP_PLANNERS_KEPT:
            _JUMP_PLANNERS.popitem(last=False)
    return planner


def prepare_jump_planner(params: Any) -> None:
    """Build (and warm up) the jump planner for these parameters now, not at the first plan."""
    if params is not None and availability()["jump"]:
        _jump_planner(params)


def jump_planner_ready(params: Any) -> bool:
    """Whether the jump NLP for these parameters is built already (else the next plan builds it)."""
    if params is None or not availability()["jump"]:
        return True
    with _JUMP_LOCK:
        return params in _JUMP_PLANNERS


def perception_params(settings: StudioSettings) -> Any:
    """The perception parameters with the lidar panel's beam resolution applied."""
    params = settings.perception
    if params is None:
        return None
    resolution = math.radians(settings.lidar.resolution_deg)
    if getattr(params, "resolution_rad", resolution) != resolution:
        params = dataclasses.replace(params, resolution_rad=resolution)
    return params


def _scan(settings: StudioSettings, state: BodyState, obstacles: tuple[Obstacle, ...]):
    """The scan from ``state``, reused while its inputs are unchanged (so is its drawing)."""
    return _scan_cached(settings.lidar, perception_params(settings), state, obstacles)


@functools.lru_cache(maxsize=16)
def _scan_cached(lidar: Any, params: Any, state: BodyState, obstacles: tuple[Obstacle, ...]):
    synthetic_scan = planner_api("perception", "synthetic_scan")
    analyse_scan = planner_api("perception", "analyse_scan")
    sensor_in_world = planner_api("perception", "sensor_in_world")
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


def compute_plan(
    settings: StudioSettings, on_stage: Callable[[StudioPlan], None] | None = None
) -> StudioPlan:
    """Run the whole planning pipeline on one parameter set.

    Never raises for a parameter set that validated: an infeasible or failed
    stage becomes ``feasible=False`` with a reason.

    Args:
        settings: The studio's parameters.
        on_stage: Called with the plan so far (perception and approach, the
            jump still to come, ``jump_pending`` set) just before the jump NLP
            is solved, so a GUI can show the fast stages at once.

    Returns:
        The plan.
    """
    t_start = time.perf_counter()
    avail = availability()
    notes: dict[str, str] = {}
    timings: dict[str, float] = {}
    robot = RobotParams()
    v0, start_x = settings.robot.speed_mps, settings.robot.start_x_m

    def result(feasible: bool, reason: str, jump_pending: bool = False, **kw: Any) -> StudioPlan:
        base = dict(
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
        )
        base.update(kw)
        return StudioPlan(
            settings,
            feasible,
            reason,
            notes=dict(notes),
            timings_s=dict(timings),
            total_time_s=time.perf_counter() - t_start,
            jump_pending=jump_pending,
            **base,
        )

    # Nominal bound at v0: the start state of the approach and of the drawing.
    t0 = time.perf_counter()
    try:
        bound = _bound(v0, settings.shapes)
    except (RuntimeError, ValueError) as err:
        timings["bound"] = time.perf_counter() - t0
        return result(False, f"no periodic bound at v0 = {v0:.2f} m/s: {err}")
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
    timings["bound"] = time.perf_counter() - t0
    kw: dict[str, Any] = {"start_state": start, "nominal": nominal}
    # The bound's force profiles must be within what the legs can push (RobotParams).
    t = np.linspace(0.0, float(nominal.duration_s), 241)
    peak = float(np.max(np.abs(nominal.forces(t)[:, [1, 3]])))
    if peak > robot.max_leg_force_n * (1.0 + 1e-9):
        return result(
            False,
            f"the nominal bound at v0 needs a vertical force of {peak:.0f} N per leg pair, "
            f"above F_max = {robot.max_leg_force_n:.0f} N: make the z shapes fuller",
            **kw,
        )

    target = settings.obstacles.first_ahead_of(start_x + 0.5 * robot.body_length_m)
    kw["obstacle"] = target
    if target is None:
        notes["approach"] = "no obstacle ahead: running at v0"
        return result(True, "no obstacle ahead of the robot", **kw)

    # Perception: where the robot believes the obstacle is.
    d0, h0, source = target.distance_m - start_x, target.height_m, "ground truth"
    if avail["perception"] and settings.perception is not None:
        try:
            scan = _scan(settings, start, settings.obstacles.obstacles)
        except ValueError as err:
            scan = None
            notes["perception"] = f"scan failed: {err}"
        kw["scan"] = scan
        if scan is not None:
            timings["perception"] = scan.solve_time_s
            det = scan.detection
            if det is None:
                why = getattr(scan.analysis, "reason", "") or "no obstacle in the scan"
                notes["perception"] = f"lidar: {why}; using the true obstacle"
            else:
                d0 = float(det.com_distance_m)  # the approach measures from the CoM
                h0 = float(det.height_m)
                source = "lidar"
    else:
        notes["perception"] = f"perception {NOT_AVAILABLE}: using the true obstacle"
    kw.update(d0_m=d0, d0_source=source)

    # Approach MPC.
    jump_speed, jump_d = v0, d0
    if avail["approach"]:
        plan_approach = planner_api("approach", "plan_approach")
        t0 = time.perf_counter()
        try:
            approach = plan_approach(
                d0, v0, settings.approach.params, search=settings.approach.search
            )
        except ValueError as err:
            timings["approach"] = time.perf_counter() - t0
            return result(False, f"approach MPC rejected the input: {err}", **kw)
        timings["approach"] = time.perf_counter() - t0
        kw["approach"] = approach
        if not approach.feasible:
            return result(False, f"approach infeasible: {approach.reason}", **kw)
        jump_d = float(approach.distances_m[-1])
        jump_speed = float(approach.speeds_mps[-1])
    else:
        notes["approach"] = f"approach MPC {NOT_AVAILABLE}"

    # Jump NLP from the predicted state at the last approach stride.
    if not avail["jump"] or settings.jump is None:
        notes["jump"] = f"jump NLP {NOT_AVAILABLE}"
        summary = "nominal stride only" if not avail["approach"] else "approach planned"
        return result(True, f"{summary}; jump NLP {NOT_AVAILABLE}", **kw)
    if on_stage is not None:
        on_stage(result(True, "approach planned; solving the jump NLP…", jump_pending=True, **kw))
    t0 = time.perf_counter()
    try:
        jump_state = jump_start_state(jump_speed, settings.shapes)
    except (RuntimeError, ValueError) as err:
        return result(False, f"no periodic bound at the jump speed {jump_speed:.2f}: {err}", **kw)
    jump_obstacle = Obstacle(jump_d, h0, target.depth_m)
    kw.update(jump_start_x_m=target.distance_m - jump_d, jump_obstacle=jump_obstacle)
    try:
        planner = _jump_planner(settings.jump)
        jump = planner.solve(jump_state, jump_obstacle, settings.shapes.force_shapes())
    except ValueError as err:
        timings["jump"] = time.perf_counter() - t0
        return result(False, f"jump NLP rejected the input: {err}", **kw)
    timings["jump"] = time.perf_counter() - t0
    kw["jump"] = jump
    if not jump.success:
        return result(False, f"jump infeasible: {jump.reason or jump.status}", **kw)
    return result(True, "jump planned", **kw)
