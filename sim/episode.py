"""Episodes: a course of obstacles, run by the autonomy loop in MuJoCo, and their outcome.

``run_episode(Scenario(...))`` builds a simulator, places the obstacles (the
robot is told nothing about them), starts the robot on its periodic bound at
the scenario's speed and lets :class:`~sim.autonomy.Autonomy` run until the
course is done, the robot falls, the loop stops for lack of a feasible jump,
or the time is up. The result says what happened to each obstacle.

Clearance is measured in the simulator, not the plan: while the robot is
near an obstacle, :meth:`~sim.simulator.Simulator.obstacle_clearance_m`
(``mujoco.mj_geomDistance``) gives the signed distance from the robot's
collision geoms to each box; its minimum over the passage is the obstacle's
clearance margin (negative: penetration, i.e. a collision).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from planner.clock import ComputeClock, make_clock
from planner.jump import JumpPlanner
from planner.model import Obstacle
from planner.params import (
    ApproachParams,
    GaitParams,
    JumpParams,
    PerceptionParams,
    RobotParams,
    check_range,
)
from planner.tuned import ROBOT_JUMP
from sim.autonomy import Autonomy, AutonomyParams, Mode, StrideLog
from sim.lidar import LidarParams
from sim.simulator import Simulator

NEAR_WINDOW_M = 1.2  # measure clearance while the CoM is this close to an obstacle's faces
CLEAR_PAST_M = 0.8  # an obstacle is passed once the CoM is this far beyond its far face
TIPPED_OVER_RAD = 1.2  # |pitch| beyond ~70° is a fall


@dataclass(frozen=True)
class Scenario:
    """One episode's course and conditions.

    Attributes:
        obstacles: Boxes; ``distance_m`` is from the robot's initial CoM to the near face.
        speed_mps: Initial and nominal running speed.
        lidar_noise_m: Range noise (σ) of the lidar.
        lidar_dropout: Drop-out probability per beam.
        seed: Seed of every random process.
        duration_s: Simulated time limit; None: long enough for the course.
        timing: The compute clock the loop's decisions use: "modelled" (each plan is
            charged a latency from the work it did, so the episode is the same bit for
            bit on any machine) or "wall" (the wall time of this machine; results
            differ from run to run). See :mod:`planner.clock`.
        compute_scale: Multiplies the modelled clock's costs ("a computer 3× slower":
            3); must be 1 with the wall clock.
    """

    obstacles: Sequence[Obstacle] = ()
    speed_mps: float = 2.4  # Sec. VI
    lidar_noise_m: float = 0.01  # Hokuyo-like
    lidar_dropout: float = 0.0
    seed: int = 0
    duration_s: float | None = None
    timing: str = "modelled"
    compute_scale: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.obstacles, str | bytes) or not hasattr(self.obstacles, "__iter__"):
            raise ValueError(f"obstacles must be a sequence of Obstacle, got {self.obstacles!r}")
        obstacles = tuple(self.obstacles)
        for i, ob in enumerate(obstacles):
            if not isinstance(ob, Obstacle):
                raise ValueError(f"obstacles[{i}] must be an Obstacle, got {ob!r}")
            check_range(f"obstacles[{i}].distance_m", ob.distance_m, 0.5, 100.0)
        order = sorted(obstacles, key=lambda o: o.distance_m)
        for a, b in itertools.pairwise(order):
            if b.distance_m < a.far_face_m + 0.5:
                raise ValueError(
                    f"obstacles must be at least 0.5 m apart (far face to near face), got "
                    f"{a.far_face_m:g} m and {b.distance_m:g} m"
                )
        object.__setattr__(self, "obstacles", tuple(order))
        check_range("speed_mps", self.speed_mps, 1.0, 4.0)
        check_range("lidar_noise_m", self.lidar_noise_m, 0.0, 0.2)
        check_range("lidar_dropout", self.lidar_dropout, 0.0, 0.9)
        seed = self.seed
        if (
            isinstance(seed, bool)
            or not isinstance(seed, int | float | np.integer | np.floating)
            or not math.isfinite(seed)
            or int(seed) != seed
        ):
            raise ValueError(f"seed must be an integer, got {seed!r}")
        if self.duration_s is not None:
            check_range("duration_s", self.duration_s, 0.1, 600.0)
        make_clock(self.timing, self.compute_scale)  # raises on a bad name or scale

    def clock(self) -> ComputeClock:
        """The compute clock this scenario's loop decides with."""
        return make_clock(self.timing, self.compute_scale)

    @property
    def time_limit_s(self) -> float:
        """The duration, or the time to run the course at speed plus 3 s."""
        if self.duration_s is not None:
            return float(self.duration_s)
        end = max((o.far_face_m for o in self.obstacles), default=0.0) + 3.0
        return end / self.speed_mps + 3.0


@dataclass
class ObstacleOutcome:
    """What happened at one obstacle.

    Attributes:
        obstacle: The obstacle (distance from the initial CoM).
        cleared: Passed with no robot–obstacle contact and no fall.
        passed: The robot got past its far face, with or without a contact or a
            later fall.
        collided: Any robot geom touched it.
        contact_geoms: Robot geoms that touched it.
        min_clearance_m: Smallest signed distance robot–obstacle during the passage.
        jumped: A jump stride was executed for it.
        predicted_apex_m: Highest CoM of the planned jump (None without a jump).
        simulated_apex_m: Highest torso height of the jump's flight in MuJoCo.
        speed_after_mps: Mean speeds of the strides after the landing stride.
    """

    obstacle: Obstacle
    cleared: bool = False
    passed: bool = False
    collided: bool = False
    contact_geoms: list[str] = field(default_factory=list)
    min_clearance_m: float = math.inf
    jumped: bool = False
    predicted_apex_m: float | None = None
    simulated_apex_m: float | None = None
    speed_after_mps: list[float] = field(default_factory=list)


@dataclass
class EpisodeResult:
    """Outcome of one episode.

    Attributes:
        cleared: Every obstacle was passed with no contact, and the robot did not fall.
        collided: Some robot geom touched an obstacle.
        fell: The torso touched the ground.
        infeasible: The loop stopped before impact because no jump was feasible.
        reason: One line saying what happened.
        min_clearance_m: Per obstacle, the smallest robot–obstacle distance.
        obstacles: Per-obstacle details.
        strides: The autonomy loop's stride log.
        apex_error_m: Per jump, simulated minus predicted apex height.
        jump_solve_times_s: Compute times of every jump NLP solve on the scenario's
            clock (``scenario.timing``; charged for their work by the modelled clock).
        approach_solve_times_s: Compute times of every approach MPC decision.
        sim_time_s: Simulated time.
        wall_time_s: Wall time of the episode.
        scenario: The scenario.
        jump_wall_times_s: Wall times of the same jump solves, as measured here.
        approach_wall_times_s: Wall times of the same approach decisions.
        end_x_m: The robot's CoM x when the run ended, from its initial CoM (the
            obstacles' distances are from there too); None when not judged.
    """

    cleared: bool
    collided: bool
    fell: bool
    infeasible: bool
    reason: str
    min_clearance_m: list[float]
    obstacles: list[ObstacleOutcome]
    strides: list[StrideLog]
    apex_error_m: list[float]
    jump_solve_times_s: list[float]
    approach_solve_times_s: list[float]
    sim_time_s: float
    wall_time_s: float
    scenario: Scenario
    jump_wall_times_s: list[float] = field(default_factory=list)
    approach_wall_times_s: list[float] = field(default_factory=list)
    end_x_m: float | None = None

    @property
    def timing(self) -> str:
        """The compute clock the episode's decisions used ("modelled" or "wall")."""
        return self.scenario.timing

    @property
    def outcome(self) -> str:
        """One word: cleared, collided, fell, infeasible or incomplete."""
        if self.fell:
            return "fell"
        if self.collided:
            return "collided"
        if self.infeasible:
            return "infeasible"
        return "cleared" if self.cleared else "incomplete"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary of the result."""
        out = asdict(self)
        out["outcome"] = self.outcome
        out["timing"] = self.timing
        return _jsonable(out)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float | np.floating):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value


class ClearanceMonitor:
    """Smallest robot–obstacle distance per obstacle, measured while the robot is near it."""

    def __init__(self, sim: Simulator):
        self.sim = sim
        self._course = sim.obstacles
        self.min_distance = [math.inf] * len(sim.obstacles)
        self._windows: list[tuple[float, float]] = []
        self._windows_of: tuple = (None, math.nan)  # (course, x0) of the windows

    def update(self) -> None:
        """Measure the current distances (skipped when far from every obstacle)."""
        sim = self.sim
        if sim.obstacles is not self._course:
            # The course changed mid-run (the studio): unchanged boxes keep their record,
            # moved or new ones start afresh.
            old = dict(zip(self._course, self.min_distance, strict=True))
            self._course = sim.obstacles
            self.min_distance = [old.get(ob, math.inf) for ob in sim.obstacles]
        course, x0 = self._windows_of
        if course is not self._course or x0 != sim.obstacle_x0:
            # Each box's measuring window in x, computed once per course (it runs every step).
            x0 = sim.obstacle_x0
            self._windows_of = (self._course, x0)
            self._windows = [
                (x0 + ob.distance_m - NEAR_WINDOW_M, x0 + ob.far_face_m + NEAR_WINDOW_M)
                for ob in self._course
            ]
        x = float(sim.data.qpos[0])
        near = [lo <= x <= hi for lo, hi in self._windows]
        if not any(near):
            return
        for i, dist in enumerate(sim.obstacle_clearance_m()):
            if near[i]:
                self.min_distance[i] = min(self.min_distance[i], dist)


def run_episode(
    scenario: Scenario,
    on_step: Callable[[Autonomy], None] | None = None,
    *,
    robot: RobotParams = RobotParams(),
    gait: GaitParams = GaitParams(),
    approach: ApproachParams | None = None,
    jump: JumpParams = ROBOT_JUMP,
    perception: PerceptionParams = PerceptionParams(),
    autonomy: AutonomyParams | None = None,
    jump_planner: JumpPlanner | None = None,
    step_every: int = 1,
) -> EpisodeResult:
    """Run one episode of the autonomous running jump.

    Args:
        scenario: Course and conditions.
        on_step: Called with the :class:`Autonomy` every ``step_every`` control
            periods (the studio streams from here); exceptions it raises stop the episode.
        robot: Robot parameters.
        gait: Gait parameters.
        approach: Approach MPC parameters; None: the robot's goal box at the loop's nominal
            speed (:func:`planner.tuned.robot_approach`).
        jump: Jump NLP parameters.
        perception: Detection parameters.
        autonomy: Loop parameters; when None, the robot's at the scenario's speed
            (:meth:`AutonomyParams.for_speed`).
        jump_planner: A built planner to reuse across episodes (saves ~1 s each).
        step_every: Control periods between ``on_step`` calls.

    Returns:
        The :class:`EpisodeResult`.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {scenario!r}")
    wall0 = time.perf_counter()
    sim = Simulator(
        robot,
        gait,
        lidar_params=LidarParams(noise_m=scenario.lidar_noise_m, dropout=scenario.lidar_dropout),
        seed=scenario.seed,
    )
    sim.reset(scenario.speed_mps, seed=scenario.seed)
    sim.place_obstacles(list(scenario.obstacles), relative_to_x_m=sim.state().x_m)
    params = autonomy or AutonomyParams.for_speed(scenario.speed_mps)
    loop = Autonomy(
        sim, robot, gait, approach, jump, perception, params, jump_planner, clock=scenario.clock()
    )
    monitor = ClearanceMonitor(sim)
    limit = scenario.time_limit_s
    steps = 0
    data = sim.data
    qpos, com = data.qpos, data.subtree_com  # views into MjData, read every step
    boxes, boxes_x0 = None, math.nan  # the course the finish line below was computed for
    finish = math.inf
    while data.time < limit:
        loop.step()
        monitor.update()
        steps += 1
        if on_step is not None and steps % step_every == 0:
            on_step(loop)
        if abs(qpos[2]) > TIPPED_OVER_RAD:
            sim.fell = True  # tipped over in the air: a fall, whatever touches the ground
        if sim.fell or loop.mode == Mode.STOPPED:
            break
        # Five strides past the last obstacle: the recovery after the landing is measured too.
        # (From the simulator's boxes: the studio may move, add or remove them mid-run.)
        # place_obstacles assigns a new list, so the list's identity and x0 tell a new course.
        if sim.obstacles is not boxes or sim.obstacle_x0 != boxes_x0:
            boxes, boxes_x0 = sim.obstacles, sim.obstacle_x0
            last_far = max(
                (sim.obstacle_x0 + o.far_face_m for o in sim.obstacles), default=-math.inf
            )
            finish = last_far + CLEAR_PAST_M + 5.0 * scenario.speed_mps * 0.33
        # The whole robot's CoM x, as sim.state().x_m has it (without building a BodyState);
        # a non-finite value goes through sim.state(), which raises as before.
        x = float(com[1, 0])
        if not math.isfinite(x):
            x = sim.state().x_m
        if x > finish and loop.mode in (Mode.RUNNING, Mode.RECOVERING):
            break
    monitor.update()  # follow a course changed in the last step
    if tuple(sim.obstacles) != tuple(scenario.obstacles):
        scenario = replace(scenario, obstacles=tuple(sim.obstacles))  # judged as it ended
    return judge_episode(scenario, sim, loop, monitor, time.perf_counter() - wall0)


def judge_episode(
    scenario: Scenario, sim: Simulator, loop: Autonomy, monitor: ClearanceMonitor, wall: float
) -> EpisodeResult:
    """The outcome of a run: each obstacle's contacts, clearance and jump, and the verdict.

    Args:
        scenario: The course as it ended (the boxes the simulator has now).
        sim: The simulator after the run.
        loop: The loop that ran it (its log, jumps and stop reason).
        monitor: The clearances measured during the run (its ``min_distance`` per box).
        wall: Wall time of the run, s (reported, never judged).

    Returns:
        The :class:`EpisodeResult`.
    """
    x_end = sim.state().x_m
    contacts = sim.obstacle_contacts()
    outcomes: list[ObstacleOutcome] = []
    apex_errors: list[float] = []
    for i, ob in enumerate(scenario.obstacles):
        near = sim.obstacle_x0 + ob.distance_m
        geom_name = sim.model.geom(sim._obstacle_geoms[i]).name
        hits = [c.robot_geom for c in contacts if c.other_geom == geom_name]
        out = ObstacleOutcome(ob, collided=bool(hits), contact_geoms=sorted(set(hits)))
        out.min_clearance_m = monitor.min_distance[i]
        out.passed = x_end > near + ob.depth_m + CLEAR_PAST_M
        out.cleared = out.passed and not out.collided and not sim.fell
        for jrec in loop.jumps:
            if abs(jrec.face_x_m - near) < 0.5:
                out.jumped = True
                out.predicted_apex_m = jrec.predicted_apex_m
                records = sim.strides
                if jrec.stride_index < len(records):
                    out.simulated_apex_m = records[jrec.stride_index].apex_height_m
                    if out.simulated_apex_m is not None:
                        apex_errors.append(out.simulated_apex_m - out.predicted_apex_m)
                after = [
                    r.mean_speed_mps
                    for r in records[jrec.stride_index + 2 : jrec.stride_index + 5]
                    if r.mean_speed_mps is not None
                ]
                out.speed_after_mps = after
        outcomes.append(out)
    collided = any(o.collided for o in outcomes)
    infeasible = loop.mode == Mode.STOPPED
    cleared = (bool(outcomes) and all(o.cleared for o in outcomes)) or (
        not outcomes and not sim.fell
    )
    if sim.fell:
        reason = f"fell at t = {sim.time_s:.2f} s, x = {x_end:.2f} m"
    elif collided:
        first = next(o for o in outcomes if o.collided)
        parts = ", ".join(first.contact_geoms)
        reason = f"collided with the {first.obstacle.height_m * 100:.1f} cm obstacle ({parts})"
    elif infeasible:
        reason = f"infeasible: {loop.stop_reason}"
    elif cleared:
        reason = f"cleared {len(outcomes)} obstacle(s)"
    else:
        reason = f"time limit {scenario.time_limit_s:.1f} s reached at x = {x_end:.2f} m"
    return EpisodeResult(
        cleared=cleared and not infeasible,
        collided=collided,
        fell=sim.fell,
        infeasible=infeasible,
        reason=reason,
        min_clearance_m=[o.min_clearance_m for o in outcomes],
        obstacles=outcomes,
        strides=loop.log,
        apex_error_m=apex_errors,
        jump_solve_times_s=[e.jump_solve_s for e in loop.log if e.jump_solve_s is not None],
        approach_solve_times_s=[
            e.approach_solve_s for e in loop.log if e.approach_solve_s is not None
        ],
        sim_time_s=sim.time_s,
        wall_time_s=wall,
        scenario=scenario,
        jump_wall_times_s=[e.jump_wall_s for e in loop.log if e.jump_wall_s is not None],
        approach_wall_times_s=[
            e.approach_wall_s for e in loop.log if e.approach_wall_s is not None
        ],
        end_x_m=x_end - sim.obstacle_x0,
    )
