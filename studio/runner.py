"""The studio's simulation thread: runs the autonomy loop in MuJoCo and records frames.

:class:`LiveRunner` builds a :class:`~sim.episode.Scenario` from the panels'
current parameters, runs :func:`sim.episode.run_episode` in its own thread
and, from its ``on_step`` hook, records a :class:`Frame` every few control
periods (and at every front touchdown). It paces the simulation to a
playback rate (0.1×–4× real time, or as fast as possible), pauses, steps one
stride, and stops on reset. Nothing here touches viser: the GUI reads
:attr:`LiveRunner.frames` and :meth:`LiveRunner.latest` whenever it likes,
so a slow browser can never slow the simulation, and the simulation never
waits for a GUI callback.

Parameter changes made while a run is going are applied at the next stride
and logged in :attr:`RunRecord.changes`: the approach MPC, perception and the
jump's force shapes at the next decision, a new jump NLP as soon as it is built
in the background, the speed as the next stride's command, the lidar noise,
drop-outs and beam step in the simulated scanner, and the obstacles' distance,
height and depth by moving and resizing the MuJoCo boxes, added or removed
ones through the scene's pool of boxes (never under or next to the robot). The
start position and the lidar seed apply from the next run.

A finished run can be saved to, and loaded from, an ``.npz`` file with the
frames, the stride log, the outcome and the parameters (TOML).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import sys
import threading
import time
import traceback
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.model import Obstacle
from planner.params import GaitParams, RobotParams, check_range
from sim import constants as C
from sim.autonomy import Autonomy, AutonomyParams, JumpRecord, Mode, make_jump_planner
from sim.bounding import STANCE
from sim.episode import EpisodeResult, Scenario, run_episode
from sim.lidar import LidarParams
from studio.datafiles import DataFileError, DataFolder, read_regular_file
from studio.presets import from_toml, to_toml
from studio.settings import LidarSettings, StudioSettings

RATES = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0)  # playback rates offered, × real time
FRAME_PERIOD_S = 0.01  # simulated time between recorded frames (100 Hz of sim time)
MIN_GAP_M = 0.5  # Scenario's smallest distance from the start CoM to a face
# A box is not moved mid-run when it (or its new place) is this close ahead of the CoM or
# behind it: the legs reach ~0.5 m forward, and a box teleported into them is no test.
CHANGE_AHEAD_M = 1.0
CHANGE_BEHIND_M = 0.6
# How far past the course's last face at the start a box may be moved mid-run: the
# episode ends ~3 m past that face once the robot runs freely, and the lidar sees
# ~7 m ahead (PerceptionParams.max_distance_m), so a box this far is seen in time.
MOVE_FARTHER_M = 8.0
BUILD_TRIES = 2  # a failed mid-run NLP build is retried once, then reported as given up
RUN_FORMAT = "cheetah-jump-run/1"
RUN_SUFFIX = ".npz"
# Bounds on a run file: a 10 000-frame run (100 s of sim) is ~10 MB packed, ~40 MB unpacked.
MAX_RUN_BYTES = 256 << 20
MAX_RUN_UNPACKED_BYTES = 1 << 30
MAX_RUN_MEMBERS = 64 + 3 * 1000  # the frame arrays and three per planned jump


class _Stopped(Exception):
    """Raised from the step hook to end a run (reset, or a new run)."""


@dataclass(frozen=True)
class LiveScan:
    """The lidar scan shown with a frame (the sim's LidarScan fields that are drawn)."""

    time_s: float
    ranges_m: np.ndarray
    angles_rad: np.ndarray
    pitch_rad: float
    origin_m: tuple[float, float]

    def hits_world(self) -> np.ndarray:
        """World (x, z) of every beam's hit; NaN rows for misses."""
        world = self.angles_rad + self.pitch_rad
        return np.column_stack(
            [
                self.origin_m[0] + self.ranges_m * np.cos(world),
                self.origin_m[1] + self.ranges_m * np.sin(world),
            ]
        )


@dataclass(frozen=True)
class PlannedJump:
    """A jump plan placed in the world: trajectory time 0 is the jump stride's touchdown.

    Attributes:
        stride_index: Stride the jump drives.
        x_offset_m: World x of the CoM at the jump stride's touchdown (sim world).
        solution: The planner's JumpSolution.
        executed: The jump stride has begun.
    """

    stride_index: int
    x_offset_m: float
    solution: Any
    executed: bool


@dataclass(frozen=True)
class Frame:
    """One recorded instant of a run.

    Attributes:
        index: Frame number in the run.
        time_s: Simulated time.
        qpos: MuJoCo generalised positions.
        xpos: World positions of the robot's bodies, (n_bodies, 3).
        xquat: World orientations (wxyz) of the robot's bodies, (n_bodies, 4).
        com: (x, z, pitch, vx) of the robot.
        feet: World (x, z) of the front and hind feet, (2, 2).
        stance: Whether each leg is in stance.
        force_applied: Measured ground force (x, z) per leg pair, (2, 2), N: the
            controller's measured impulse of the last control tick over its period.
        force_profile: The profile force commanded for it, (2, 2), N.
        mode: Autonomy mode.
        stride: Index of the current stride (−1 before the first touchdown).
        touchdown: This frame is the front touchdown that starts ``stride``.
        scan: The latest lidar scan.
        detection: The latest detection (None: no obstacle in that scan).
        jump: The planned (armed or executing) jump, if any.
        course: The MuJoCo boxes as (near face x in the sim world, depth, height),
            the same tuple object until a change moves them (None when not recorded).
    """

    index: int
    time_s: float
    qpos: np.ndarray
    xpos: np.ndarray
    xquat: np.ndarray
    com: np.ndarray
    feet: np.ndarray
    stance: tuple[bool, bool]
    force_applied: np.ndarray
    force_profile: np.ndarray
    mode: str
    stride: int
    touchdown: bool
    scan: LiveScan | None = None
    detection: Any = None
    jump: PlannedJump | None = None
    course: tuple[tuple[float, float, float], ...] | None = None


@dataclass
class RunRecord:
    """Everything about one run: the frames, the log, the outcome and the parameters.

    Attributes:
        settings: The parameters it started with.
        x_offset_m: Add to a sim-world x to get the studio's track x.
        body_names: Names of the robot bodies of ``Frame.xpos``.
        frames: Recorded frames, oldest first.
        strides: The autonomy loop's stride log (``StrideLog`` objects or dicts when loaded).
        result: The episode's outcome (None while running or when stopped early).
        summary: The outcome as a JSON-ready dict (kept when loaded from a file).
        changes: (sim time, text) of every parameter change applied during the run.
        stopped: The run was stopped by the user before it ended.
        error: The exception text when the run crashed.
    """

    settings: StudioSettings
    x_offset_m: float
    body_names: list[str]
    frames: list[Frame] = field(default_factory=list)
    strides: list[Any] = field(default_factory=list)
    result: EpisodeResult | None = None
    summary: dict[str, Any] | None = None
    changes: list[tuple[float, str]] = field(default_factory=list)
    stopped: bool = False
    error: str = ""

    def frame_at(self, t_s: float) -> Frame | None:
        """The last frame at or before ``t_s`` (the first when before it)."""
        frames = self.frames
        if not frames:
            return None
        lo, hi = 0, len(frames) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if frames[mid].time_s <= t_s:
                lo = mid
            else:
                hi = mid - 1
        return frames[lo]


def scenario_from_settings(settings: StudioSettings) -> tuple[Scenario, list[str]]:
    """The episode the panels describe, with notes on what had to be adapted.

    Obstacle distances in the studio are from the track origin; the scenario's are
    from the robot's start. Obstacles behind, or closer than 0.5 m to, the start are
    left out (and said so).
    """
    notes: list[str] = []
    start = settings.robot.start_x_m
    obstacles = []
    for ob in settings.obstacles.obstacles:
        d = ob.distance_m - start
        if d < MIN_GAP_M:
            notes.append(
                f"the obstacle at {ob.distance_m:.2f} m is too close to the start: left out"
            )
            continue
        obstacles.append(Obstacle(d, ob.height_m, ob.depth_m))
    speed = float(np.clip(settings.robot.speed_mps, 1.0, 4.0))
    if speed != settings.robot.speed_mps:
        notes.append(f"speed {settings.robot.speed_mps:.2f} m/s clipped to {speed:.2f} m/s")
    lidar = settings.lidar
    scenario = Scenario(
        obstacles=obstacles,
        speed_mps=speed,
        lidar_noise_m=lidar.noise_m,
        lidar_dropout=lidar.dropout,
        seed=lidar.seed,
        timing=settings.compute.timing,
        compute_scale=settings.compute.scale,
    )
    return scenario, notes


class LiveRunner:
    """Runs episodes in a background thread, paced, pausable, steppable; records frames.

    Args:
        settings: Callable returning the panels' current parameters (polled once per stride).
        robot: Robot parameters (the simulator's).
        gait: Running gait of the simulator's controller.
        frame_period_s: Simulated time between recorded frames.
        on_event: Called (from the sim thread) with a short text when a run starts,
            a stride begins, a parameter change is applied, or the run ends. Must not block.
    """

    def __init__(
        self,
        settings: Callable[[], StudioSettings],
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
        frame_period_s: float = FRAME_PERIOD_S,
        on_event: Callable[[str], None] | None = None,
    ):
        self._settings = settings
        self.robot, self.gait = robot, gait
        self.frame_period_s = check_range("frame_period_s", frame_period_s, 0.001, 0.1)
        self._on_event = on_event or (lambda _text: None)
        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self._thread: threading.Thread | None = None
        self._stop = False
        self._paused = False
        self._step_until: int | None = None
        self._rate: float | None = 1.0
        self._anchor: tuple[float, float] | None = None  # (wall, sim) of the pacing
        self._planners: dict[Any, Any] = {}
        self._building: set[Any] = set()
        self._build_failures: dict[Any, tuple[int, str]] = {}
        self._shape: RunShape | None = None
        self.record: RunRecord | None = None
        self.loop: Autonomy | None = None  # the current run's loop: read it, never step it
        self.strides_seen = 0
        self.message = ""
        # For tests: called in the sim thread with each frame as it is recorded, before the
        # pause check, so a pause asked for there holds the run at that very frame.
        self.on_frame: Callable[[Frame], None] | None = None

    # ------------------------------------------------------------------ controls
    @property
    def running(self) -> bool:
        """A run's thread is alive (running or paused)."""
        t = self._thread
        return t is not None and t.is_alive()

    @property
    def paused(self) -> bool:
        """The run waits for resume or step."""
        return self._paused

    @property
    def rate(self) -> float | None:
        """Playback rate (× real time); None: as fast as possible."""
        return self._rate

    def set_rate(self, rate: float | None) -> None:
        """Set the playback rate: 0.1 – 4 × real time, or None for as fast as possible."""
        if rate is not None:
            rate = check_range("rate", rate, 0.1, 4.0)
        with self._cond:
            self._rate = rate
            self._anchor = None  # re-anchor the pacing at the new rate
            self._cond.notify_all()

    def start(self, paused: bool = False) -> bool:
        """Start a run with the panels' parameters; refused (False) while one is running.

        Returns immediately; the jump NLP is built (once per runner and parameter
        set) in the run's thread.
        """
        with self._cond:
            if self.running:
                self.message = "a run is already going: press Reset to stop it first"
                return False
            settings = self._settings()
            try:
                scenario, notes = scenario_from_settings(settings)
            except ValueError as err:
                self.message = f"cannot run: {err}"
                return False
            # Time for boxes moved farther during the run (at most MOVE_FARTHER_M).
            slack = MOVE_FARTHER_M / scenario.speed_mps
            scenario = dataclasses.replace(scenario, duration_s=scenario.time_limit_s + slack)
            self._stop = False
            self._paused = paused
            self._step_until = None
            self._anchor = None
            self.strides_seen = 0
            self.loop = None
            self.record = RunRecord(settings, settings.robot.start_x_m, [])
            self.message = "; ".join(notes)
            self._thread = threading.Thread(
                target=self._run, args=(scenario, settings), name="studio-sim", daemon=True
            )
            self._thread.start()
            return True

    def pause(self) -> None:
        """Hold the simulation (the frames stay)."""
        with self._cond:
            self._paused = True
            self._step_until = None

    def resume(self) -> None:
        """Continue a paused run."""
        with self._cond:
            self._paused = False
            self._step_until = None
            self._anchor = None
            self._cond.notify_all()

    def step_stride(self) -> None:
        """Run to the next front touchdown, then pause (starts a paused run if none is going)."""
        with self._cond:
            if not self.running:
                if not self.start(paused=True):
                    return
            self._step_until = self.strides_seen + 1
            self._paused = False
            self._anchor = None
            self._cond.notify_all()

    def stop(self, timeout_s: float | None = None) -> bool:
        """Stop the run (it ends within one control period, or after a solve in progress).

        Args:
            timeout_s: Wait this long for the thread to end; None: do not wait.

        Returns:
            Whether no run is going any more.
        """
        with self._cond:
            self._stop = True
            self._paused = False
            self._cond.notify_all()
            thread = self._thread
        if thread is not None and timeout_s is not None:
            thread.join(timeout_s)
        return not self.running

    def wait(self, timeout_s: float = 120.0) -> bool:
        """Block until the run ends (for tests and scripts, never from a GUI callback)."""
        thread = self._thread
        if thread is not None:
            thread.join(timeout_s)
        return not self.running

    def latest(self) -> Frame | None:
        """The newest frame of the current (or last) run."""
        rec = self.record
        if rec is None or not rec.frames:
            return None
        return rec.frames[-1]

    # ------------------------------------------------------------------ planners
    def jump_planner(self, params: Any, block: bool = True) -> Any | None:
        """The runner's JumpPlanner for these parameters (built once, then reused).

        Args:
            params: JumpParams.
            block: Build it here when missing; else start a background build and return None.
        """
        with self._lock:
            if params in self._planners:
                return self._planners[params]
            if not block:
                tries = self._build_failures.get(params, (0, ""))[0]
                if params not in self._building and tries < BUILD_TRIES:
                    self._building.add(params)
                    threading.Thread(
                        target=self._build_in_background,
                        args=(params,),
                        name="jump-nlp",
                        daemon=True,
                    ).start()
                return None
        # Built and warmed up as the loop expects (the in-flight re-plan's capped SQP too,
        # whose first build would otherwise make the first re-plan late).
        planner = make_jump_planner(self.robot, self.gait, params)
        with self._lock:
            self._planners.setdefault(params, planner)
            self._building.discard(params)
            self._build_failures.pop(params, None)
            while len(self._planners) > 3:  # a few parameter sets, not an unbounded cache
                self._planners.pop(next(iter(self._planners)))
            return self._planners[params]

    def _build_in_background(self, params: Any) -> None:
        """Build a planner for a mid-run change; a failure is kept for the run log."""
        try:
            self.jump_planner(params)
        except Exception as err:  # reported in the run log, the run goes on
            with self._lock:
                tries = self._build_failures.get(params, (0, ""))[0] + 1
                self._build_failures[params] = (tries, f"{type(err).__name__}: {err}")
                self._building.discard(params)
            self._on_event(f"jump NLP build failed ({tries} of {BUILD_TRIES}): {err}")

    def build_failure(self, params: Any) -> tuple[int, str] | None:
        """(tries, error text) of the failed builds for these jump parameters, if any."""
        with self._lock:
            return self._build_failures.get(params)

    # ------------------------------------------------------------------ the run
    def _run(self, scenario: Scenario, settings: StudioSettings) -> None:
        rec = self.record
        assert rec is not None
        try:
            self._on_event("building the jump NLP…" if settings.jump not in self._planners else "")
            planner = self.jump_planner(settings.jump)
            self._on_event("running")
            state = _HookState(settings)
            result = run_episode(
                scenario,
                on_step=lambda loop: self._on_step(loop, state),
                robot=self.robot,
                gait=self.gait,
                approach=settings.approach.params,
                jump=settings.jump,
                perception=_perception(settings),
                autonomy=AutonomyParams(nominal_speed_mps=scenario.speed_mps),
                jump_planner=planner,
                step_every=1,
            )
            result = _judged_on_final_course(result, state)
            rec.result = result
            rec.summary = result.to_dict()
            rec.strides = list(result.strides)
            if self.message.startswith("a run is already going"):
                self.message = ""
            self._on_event(f"done: {result.reason}")
        except _Stopped:
            rec.stopped = True
            self._on_event("stopped")
        except Exception as err:  # a sim bug must not take the studio down
            rec.error = f"{type(err).__name__}: {err}"
            # The panel shows the message; the server log keeps the traceback to debug it.
            traceback.print_exc(file=sys.stderr)
            self._on_event(f"error: {rec.error}")

    def _on_step(self, loop: Autonomy, state: _HookState) -> None:
        rec = self.record
        sim = loop.sim
        if state.steps == 0:
            self._setup_record(rec, loop)
            state.loop = self.loop = loop
            loop.jump_shapes = state.settings.shapes.force_shapes()
            # The scenario carries noise and drop-outs; the beam step is set here (the
            # scan at t = 0 was taken already, with the scanner's default 0.25°).
            sim.lidar.configure(lidar_params(state.settings.lidar, sim.lidar.params))
        state.steps += 1
        new_stride = len(loop.log) > state.strides
        if new_stride:
            state.strides = len(loop.log)
            self.strides_seen = state.strides
            rec.strides = loop.log  # the loop's own list: grows as it logs
            self._apply_changes(loop, rec, state)
            self._on_event(f"stride {loop.log[-1].index}")
        due = sim.time_s + 1e-9 >= state.next_frame_s
        if due or new_stride:
            if due:
                state.next_frame_s += self.frame_period_s
            rec.frames.append(self._frame(loop, state, len(rec.frames), new_stride))
            if self.on_frame is not None:
                self.on_frame(rec.frames[-1])
        self._pace(sim.time_s, state.strides)

    def _setup_record(self, rec: RunRecord, loop: Autonomy) -> None:
        sim = loop.sim
        m = sim.model
        torso = m.body(C.TORSO_BODY).id
        ids = [b for b in range(m.nbody) if int(m.body_rootid[b]) == torso]
        rec.body_names = [m.body(b).name for b in ids]
        rec.x_offset_m = rec.settings.robot.start_x_m - sim.obstacle_x0
        self._body_ids = np.array(ids)
        self._site_ids = [sim.controller.legs[leg].site_id for leg in C.LEGS]

    def _frame(self, loop: Autonomy, state: _HookState, index: int, touchdown: bool) -> Frame:
        sim = loop.sim
        d = sim.data
        legs = [sim.controller.legs[leg] for leg in C.LEGS]
        s = sim.state()
        scan = loop.last_scan
        if scan is not None and (state.scan is None or state.scan.time_s != scan.time_s):
            state.scan = LiveScan(
                float(scan.time_s),
                np.asarray(scan.ranges_m, dtype=float).copy(),
                np.asarray(scan.angles_rad, dtype=float),
                float(scan.pitch_rad),
                (float(scan.origin_m[0]), float(scan.origin_m[1])),
            )
        jump = self._planned_jump(loop, state)
        if state.course_of is not sim.obstacles:  # place_obstacles replaces the list
            state.course_of = sim.obstacles
            x0 = sim.obstacle_x0
            state.course = tuple(
                (x0 + ob.distance_m, ob.depth_m, ob.height_m) for ob in sim.obstacles
            )
        # Ground force per leg pair from the controller's measured impulse of the last
        # tick (the robot's momentum change split by contact force; grf_x is not kept).
        dt = sim.controller.params.control_period_s
        return Frame(
            index=index,
            time_s=sim.time_s,
            qpos=d.qpos.copy(),
            xpos=d.xpos[self._body_ids].copy(),
            xquat=d.xquat[self._body_ids].copy(),
            com=np.array([s.x_m, s.z_m, s.pitch_rad, s.vx_mps]),
            feet=np.array([[d.site_xpos[i][0], d.site_xpos[i][2]] for i in self._site_ids]),
            stance=tuple(leg.phase == STANCE for leg in legs),
            force_applied=np.array([[leg.imp_x / dt, leg.imp_z / dt] for leg in legs]),
            force_profile=np.array([[leg.des_x, leg.des_z] for leg in legs]),
            mode=str(loop.mode),
            stride=sim.controller.stride_index,
            touchdown=touchdown,
            scan=state.scan,
            detection=loop.last_detection,
            jump=jump,
            course=state.course,
        )

    def _planned_jump(self, loop: Autonomy, state: _HookState) -> PlannedJump | None:
        armed: JumpRecord | None = loop.armed_jump
        if armed is not None:
            if state.jump is None or state.jump.solution is not armed.solution:
                entry = loop.log[-1]
                d = entry.jump_distance_m if entry.jump_distance_m is not None else 0.0
                state.jump = PlannedJump(
                    armed.stride_index, armed.face_x_m - d, armed.solution, False
                )
        elif loop.jumps and (state.jump is None or not state.jump.executed):
            done = loop.jumps[-1]
            x0 = next((e.x_m for e in loop.log if e.index == done.stride_index), None)
            if x0 is not None:
                state.jump = PlannedJump(done.stride_index, x0, done.solution, True)
        return state.jump

    def _apply_changes(self, loop: Autonomy, rec: RunRecord, state: _HookState) -> None:
        """At a touchdown: apply what the panels changed since the last stride, and log it.

        The autonomy loop has already decided this stride, so planning parameters act
        from the next stride's decision and a speed command from its touchdown; the
        world (obstacles, lidar noise) changes at once, in the stride that starts here,
        and is first acted on by the next decision. What cannot change mid-run is logged
        as applying from the next run.
        """
        settings = self._settings()
        if settings == state.settings and not state.waiting:
            return
        old, state.settings = state.settings, settings
        t = loop.sim.time_s
        changed: list[str] = []  # decisions and commands: from the next stride
        world: list[str] = []  # the simulated world: from this touchdown on
        later: list[str] = []
        if settings.approach != old.approach:
            loop.approach_params = settings.approach.params
            changed.append("approach MPC")
        perception = _perception(settings)
        if perception is not None and perception != loop.perception:
            loop.perception = perception
            changed.append("perception")
        if settings.jump != old.jump:
            state.waiting["jump"] = settings.jump
            state.announced -= {"jump", "jump retry"}  # news about this set, not the last
        if "jump" in state.waiting:
            wanted = state.waiting["jump"]
            planner = self.jump_planner(wanted, block=False)
            failed = self.build_failure(wanted)
            if planner is not None:
                loop.planner, loop.jump_params = planner, state.waiting.pop("jump")
                state.announced.discard("jump")
                changed.append("jump NLP")
            elif failed is not None and failed[0] >= BUILD_TRIES:
                # Given up: say so once, and keep jumping with the NLP the run has.
                del state.waiting["jump"]
                state.announced.discard("jump")
                rec.changes.append(
                    (t, f"jump NLP build failed {failed[0]}×: {failed[1]}; the run keeps its NLP")
                )
            elif failed is not None and "jump retry" not in state.announced:
                state.announced.add("jump retry")
                rec.changes.append((t, f"jump NLP build failed ({failed[1]}): retrying"))
            elif "jump" not in state.announced:
                state.announced.add("jump")
                rec.changes.append((t, "jump parameters changed: NLP building, applies when built"))
        if settings.shapes != old.shapes:
            state.waiting["shapes"] = settings.shapes
        if "shapes" in state.waiting:
            entry = loop.log[-1]
            if entry.jump_kind == "precautionary" and entry.jump_success:
                # A precautionary plan made with the old shapes may still be executed at
                # the next stride: keep plan and controller on the same shapes until then.
                if "shapes" not in state.announced:
                    state.announced.add("shapes")
                    rec.changes.append((t, "force shapes changed: applied after this jump"))
            else:
                loop.jump_shapes = state.waiting.pop("shapes").force_shapes()
                state.announced.discard("shapes")
                changed.append("force shapes")
        if settings.robot != old.robot:
            changed += self._apply_speed(loop, settings, old, later)
        if settings.lidar != old.lidar:
            lidar, before = settings.lidar, old.lidar
            scanner = lidar_params(lidar, loop.sim.lidar.params)
            if scanner != loop.sim.lidar.params:
                loop.sim.lidar.configure(scanner)
                world.append(
                    f"lidar noise {lidar.noise_m * 100:.1f} cm, drop-out {lidar.dropout:.0%}, "
                    f"{scanner.n_beams} beams"
                )
            if lidar.seed != before.seed:
                later.append("lidar seed")
        if settings.obstacles != old.obstacles:
            try:
                moved = self._apply_course(loop, rec, settings)
                if moved:
                    world.append(moved)
            except ValueError as err:
                later.append(f"obstacles ({err})")
        if later:
            rec.changes.append((t, f"{'; '.join(later)}: applies from the next run"))
        index = loop.log[-1].index
        for parts, text in (
            (world, f"in the world from stride {index}"),
            (changed, f"applied from stride {index + 1}"),
        ):
            if parts:
                text = f"{', '.join(parts)} {text}"
                rec.changes.append((t, text))
                loop.log[-1].note = (loop.log[-1].note + "; " if loop.log[-1].note else "") + text
                self._on_event(text)

    @staticmethod
    def _apply_speed(
        loop: Autonomy, settings: StudioSettings, old: StudioSettings, later: list[str]
    ) -> list[str]:
        """The panel's v0 becomes the loop's nominal speed (commanded now when it owns it)."""
        out = []
        if settings.robot.start_x_m != old.robot.start_x_m:
            later.append("start position")
        if settings.robot.speed_mps == old.robot.speed_mps:
            return out
        speed = float(np.clip(settings.robot.speed_mps, 1.0, 4.0))  # Scenario's range
        loop.params = dataclasses.replace(loop.params, nominal_speed_mps=speed)
        if loop.mode in (Mode.RUNNING, Mode.RECOVERING):
            loop.sim.set_speed(speed)  # taken up at the next front touchdown
            out.append(f"speed {speed:.2f} m/s")
        else:  # the approach MPC commands the speed until the landing
            out.append(f"nominal speed {speed:.2f} m/s (after the landing)")
        return out

    @staticmethod
    def _apply_course(loop: Autonomy, rec: RunRecord, settings: StudioSettings) -> str:
        """Move and resize the MuJoCo boxes to the panel's obstacles.

        Returns:
            The log text ("" when the boxes are already there).

        Raises:
            ValueError: If the change cannot be made during a run (a box that would
                move, appear or vanish under or next to the robot, one too far past the
                course, or more boxes than the MuJoCo pool holds).
        """
        start = dataclasses.replace(settings.robot, start_x_m=rec.settings.robot.start_x_m)
        scenario, _ = scenario_from_settings(dataclasses.replace(settings, robot=start))
        sim = loop.sim
        new, old = list(scenario.obstacles), list(sim.obstacles)
        if new == old:
            return ""  # e.g. a refused change undone in the panel
        x = sim.state().x_m
        at_start = scenario_from_settings(rec.settings)[0].obstacles
        end = max((ob.far_face_m for ob in at_start), default=0.0) + MOVE_FARTHER_M
        if any(ob.far_face_m > end for ob in new):
            far = sim.obstacle_x0 + end + rec.x_offset_m
            raise ValueError(f"a box beyond {far:.2f} m needs a new run")
        # Boxes moved, added or removed: none of them may be under or next to the robot.
        for ob in [o for o in old if o not in new] + [o for o in new if o not in old]:
            near = sim.obstacle_x0 + ob.distance_m
            if near < x + CHANGE_AHEAD_M and near + ob.depth_m > x - CHANGE_BEHIND_M:
                raise ValueError(
                    f"the box at {near + rec.x_offset_m:.2f} m is next to the robot: not changed"
                )
        sim.place_obstacles(new, relative_to_x_m=None)  # ValueError past the pool's size
        track_x0 = sim.obstacle_x0 + rec.x_offset_m  # sim distances → the studio's track x
        return "obstacles " + ", ".join(
            f"{ob.height_m * 100:.0f} cm at {track_x0 + ob.distance_m:.2f} m" for ob in new
        )

    def _pace(self, sim_t: float, strides: int) -> None:
        """Hold the sim thread to the playback rate, while paused, and for stop requests."""
        with self._cond:
            if self._stop:
                raise _Stopped
            if self._step_until is not None and strides >= self._step_until:
                self._step_until = None
                self._paused = True
            while self._paused and not self._stop:
                self._anchor = None
                self._cond.wait(0.1)
            if self._stop:
                raise _Stopped
            rate = self._rate
            if rate is None:
                return
            now = time.perf_counter()
            if self._anchor is None:
                self._anchor = (now, sim_t)
                return
            ahead = self._anchor[0] + (sim_t - self._anchor[1]) / rate - now
            if ahead > 0.002:  # sleep in chunks so pause / stop / rate act at once
                self._cond.wait(min(ahead, 0.05))
            elif ahead < -0.25:
                self._anchor = (now, sim_t)  # fell behind (a solve): do not rush to catch up

    # ------------------------------------------------------------------ files
    def _finished_record(self) -> RunRecord:
        rec = self.record
        if rec is None or not rec.frames:
            raise ValueError("there is no run to save")
        if self.running:
            raise ValueError("a run is going: save it when it has ended (or Reset)")
        return rec

    def save(self, path: str | Path) -> Path:
        """Save the last run (frames, stride log, outcome, parameters) to an ``.npz`` file."""
        return save_run(self._finished_record(), path)

    def save_to(self, folder: DataFolder, name: str) -> Path:
        """Save the last run as ``name`` (``.npz`` added) in the data folder.

        Raises:
            ValueError: No finished run, or a refused name or write (DataFileError).
        """
        return folder.write_bytes(name, RUN_SUFFIX, run_bytes(self._finished_record()))

    @property
    def shape(self) -> RunShape:
        """What a loaded run must fit: this runner's robot model (built once)."""
        if self._shape is None:
            self._shape = robot_shape(self.robot)
        return self._shape

    def load(self, path: str | Path) -> RunRecord:
        """Load a saved run as the runner's last run (refused while a run is going).

        On any failure the last run stays as it was.

        Raises:
            ValueError: A run is going, or the file is refused or not a valid run.
        """
        if self.running:
            raise ValueError("a run is going: press Reset before loading one")
        rec = load_run(path, self.shape)
        self.record = rec
        return rec

    def load_from(self, folder: DataFolder, name: str) -> RunRecord:
        """Load the run ``name`` (``.npz`` added) of the data folder; see :meth:`load`."""
        if self.running:
            raise ValueError("a run is going: press Reset before loading one")
        raw = folder.read_bytes(name, RUN_SUFFIX, MAX_RUN_BYTES)
        try:
            rec = parse_run(raw, self.shape)
        except RunFileError as err:
            raise RunFileError(f"{name} is not a saved studio run: {err}") from None
        self.record = rec
        return rec


@dataclass
class _HookState:
    settings: StudioSettings
    steps: int = 0
    strides: int = 0
    next_frame_s: float = 0.0
    scan: LiveScan | None = None
    jump: PlannedJump | None = None
    waiting: dict[str, Any] = field(default_factory=dict)  # changes not applied yet
    loop: Autonomy | None = None
    course_of: Any = None  # the simulator's obstacle list the course was made from
    course: tuple[tuple[float, float, float], ...] | None = None
    announced: set = field(default_factory=set)


def lidar_params(lidar: LidarSettings, base: LidarParams) -> LidarParams:
    """The simulated scanner the Lidar panel describes: its noise, drop-outs and beam step.

    The field of view stays ``base``'s; the beam count is the one of
    ``PerceptionParams.n_beams`` for the same step (541 at 0.25° over 135°).
    """
    span = base.angle_max_deg - base.angle_min_deg
    n_beams = max(2, round(span / lidar.resolution_deg) + 1)
    return dataclasses.replace(base, noise_m=lidar.noise_m, dropout=lidar.dropout, n_beams=n_beams)


def _judged_on_final_course(result: EpisodeResult, state: _HookState) -> EpisodeResult:
    """The outcome judged against the course as it was at the end of the run.

    ``run_episode`` judges each obstacle at the distance its scenario had at the start;
    when boxes were moved mid-run, the same judgement is redone (by the episode's own
    rule) on the moved boxes, with the clearances measured on them in MuJoCo.
    """
    loop = state.loop
    if loop is None or tuple(loop.sim.obstacles) == tuple(result.scenario.obstacles):
        return result
    from sim.episode import _result as judge

    course = dataclasses.replace(result.scenario, obstacles=tuple(loop.sim.obstacles))
    monitor = _Clearances(list(result.min_clearance_m))
    return judge(course, loop.sim, loop, monitor, result.wall_time_s)


@dataclass
class _Clearances:
    """The episode's clearance monitor as far as the judgement reads it."""

    min_distance: list[float]


def _perception(settings: StudioSettings) -> Any:
    from studio.planning import perception_params

    return perception_params(settings)


# ---------------------------------------------------------------------- files
def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value


def _runs_of(frames: list[Any], attr: str) -> tuple[list[Any], list[int]]:
    """The distinct consecutive values of a frame attribute, and each frame's index into them.

    Frames share one object while it does not change (a scan, the course), so it is
    stored once; -1 marks frames without one.
    """
    values: list[Any] = []
    index = []
    for f in frames:
        v = getattr(f, attr)
        if v is not None and (not values or values[-1] is not v):
            values.append(v)
        index.append(len(values) - 1 if v is not None else -1)
    return values, index


def run_bytes(rec: RunRecord) -> bytes:
    """A run as the bytes of an ``.npz`` file: frame arrays, scans, log, outcome, parameters."""
    frames = rec.frames
    scans, scan_index = _runs_of(frames, "scan")
    jumps: list[PlannedJump] = []
    for f in frames:
        if f.jump is not None and all(j is not f.jump for j in jumps):
            jumps.append(f.jump)
    courses, course_index = _runs_of(frames, "course")
    meta = {
        "format": RUN_FORMAT,
        "courses": [[list(box) for box in c] for c in courses],
        "course_index": course_index,
        "settings_toml": to_toml(rec.settings),
        "x_offset_m": rec.x_offset_m,
        "body_names": rec.body_names,
        "modes": [f.mode for f in frames],
        "strides": _jsonable(list(rec.strides)),
        "summary": rec.summary,
        "changes": rec.changes,
        "stopped": rec.stopped,
        "error": rec.error,
        "jumps": [
            {
                "stride_index": j.stride_index,
                "x_offset_m": j.x_offset_m,
                "executed": j.executed,
                "t": np.linspace(0, float(j.solution.trajectory.duration_s), 200).tolist(),
            }
            for j in jumps
        ],
    }
    samples: dict[str, np.ndarray] = {}
    for k, j in enumerate(jumps):
        t, traj = np.asarray(meta["jumps"][k]["t"]), j.solution.trajectory
        samples[f"jump_{k}_state"] = np.asarray(traj.state(t))
        samples[f"jump_{k}_feet"] = np.asarray(traj.feet(t))
        samples[f"jump_{k}_forces"] = np.asarray(traj.forces(t))
    jump_of_frame = [next((k for k, j in enumerate(jumps) if j is f.jump), -1) for f in frames]
    out = io.BytesIO()
    np.savez_compressed(
        out,
        meta=np.array(json.dumps(meta)),
        time_s=np.array([f.time_s for f in frames]),
        qpos=np.array([f.qpos for f in frames]),
        xpos=np.array([f.xpos for f in frames]),
        xquat=np.array([f.xquat for f in frames]),
        com=np.array([f.com for f in frames]),
        feet=np.array([f.feet for f in frames]),
        stance=np.array([f.stance for f in frames], dtype=bool),
        force_applied=np.array([f.force_applied for f in frames]),
        force_profile=np.array([f.force_profile for f in frames]),
        stride=np.array([f.stride for f in frames], dtype=int),
        touchdown=np.array([f.touchdown for f in frames], dtype=bool),
        scan_index=np.array(scan_index, dtype=int),
        scan_time_s=np.array([s.time_s for s in scans]),
        # Flat, with each scan's beam count: the resolution may change during a run.
        scan_lengths=np.array([s.ranges_m.size for s in scans], dtype=int),
        scan_ranges_m=np.concatenate([s.ranges_m for s in scans]) if scans else np.zeros(0),
        scan_angles_rad=np.concatenate([s.angles_rad for s in scans]) if scans else np.zeros(0),
        scan_pitch_rad=np.array([s.pitch_rad for s in scans]),
        scan_origin_m=np.array([s.origin_m for s in scans]).reshape(len(scans), 2),
        jump_index=np.array(jump_of_frame, dtype=int),
        **samples,
    )
    return out.getvalue()


def save_run(rec: RunRecord, path: str | Path) -> Path:
    """Write a run to ``path`` (``.npz`` added) — for scripts; the studio uses its data folder."""
    path = Path(path)
    if path.suffix != RUN_SUFFIX:
        path = path.with_suffix(RUN_SUFFIX)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(run_bytes(rec))
    return path


@dataclass(frozen=True)
class SampledTrajectory:
    """A jump trajectory restored from a file: sampled, linearly interpolated."""

    t: np.ndarray
    states: np.ndarray
    feet_xz: np.ndarray
    force_samples: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])

    def _interp(self, table: np.ndarray, t: Any) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.column_stack([np.interp(t, self.t, table[:, k]) for k in range(table.shape[1])])

    def state(self, t: Any) -> np.ndarray:
        return self._interp(self.states, t)

    def feet(self, t: Any) -> np.ndarray:
        return self._interp(self.feet_xz, t)

    def forces(self, t: Any) -> np.ndarray:
        return self._interp(self.force_samples, t)


@dataclass(frozen=True)
class _LoadedSolution:
    trajectory: SampledTrajectory


@dataclass(frozen=True)
class RunShape:
    """What a loaded run must match to be shown: the drawn robot's model.

    Attributes:
        nq: MuJoCo generalised positions per frame.
        body_names: The robot bodies of ``Frame.xpos``, in order.
    """

    nq: int
    body_names: tuple[str, ...]


def robot_shape(robot: RobotParams = RobotParams()) -> RunShape:
    """The :class:`RunShape` of the simulator's model for these robot parameters."""
    from sim.model import load_model

    m = load_model(robot)
    torso = m.body(C.TORSO_BODY).id
    names = tuple(m.body(b).name for b in range(m.nbody) if int(m.body_rootid[b]) == torso)
    return RunShape(int(m.nq), names)


class RunFileError(ValueError):
    """A file that is not a readable saved run; the message says what is wrong."""


def _npz_arrays(raw: bytes) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, each decompressed once, sizes checked first.

    The zip directory and each array's header are checked before anything is
    allocated: a header claiming more data than its member holds, more members
    than a run has, or more than ``MAX_RUN_UNPACKED_BYTES`` in all is refused.
    """
    try:
        zf = zipfile.ZipFile(io.BytesIO(raw))
    except zipfile.BadZipFile as err:
        raise RunFileError(f"not an .npz file ({err})") from None
    infos = zf.infolist()
    if len(infos) > MAX_RUN_MEMBERS:
        raise RunFileError(f"{len(infos)} arrays, more than a run has")
    if sum(i.file_size for i in infos) > MAX_RUN_UNPACKED_BYTES:
        raise RunFileError(f"unpacks to more than {MAX_RUN_UNPACKED_BYTES} bytes")
    arrays: dict[str, np.ndarray] = {}
    for info in infos:
        key = info.filename.removesuffix(".npy")
        with zf.open(info) as fp:
            version = np.lib.format.read_magic(fp)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fp)
            else:
                shape, _, dtype = np.lib.format.read_array_header_2_0(fp)
            if dtype.hasobject:
                raise RunFileError(f"{key}: object arrays are never loaded")
            if math.prod(shape) * dtype.itemsize > info.file_size:
                raise RunFileError(f"{key}: its header claims more data than it holds")
        with zf.open(info) as fp:
            arrays[key] = np.lib.format.read_array(fp, allow_pickle=False)
    return arrays


def _array(arrays: dict[str, np.ndarray], key: str, shape: tuple, kind: str = "f") -> np.ndarray:
    """``arrays[key]``, checked: its shape (None: any length) and dtype kind, finite floats."""
    if key not in arrays:
        raise RunFileError(f"the array {key!r} is missing")
    a = arrays[key]
    if a.ndim != len(shape) or any(
        w is not None and s != w for s, w in zip(a.shape, shape, strict=True)
    ):
        want = "(" + ", ".join("n" if w is None else str(w) for w in shape) + ")"
        raise RunFileError(f"{key} has shape {a.shape}, expected {want}")
    kinds, name = {"f": ("fiu", "numbers"), "i": ("iu", "integers"), "b": ("b", "booleans")}[kind]
    if a.dtype.kind not in kinds:
        raise RunFileError(f"{key} holds {a.dtype}, expected {name}")
    if kind == "f":
        a = a.astype(float, copy=False)
        if not np.all(np.isfinite(a)):
            raise RunFileError(f"{key} holds NaN or infinite values")
    return a


def _index(a: np.ndarray, key: str, size: int) -> np.ndarray:
    if a.size and (a.min() < -1 or a.max() >= size):
        raise RunFileError(f"{key} points outside its {size} entries")
    return a


def _meta_field(meta: dict, key: str, types: type | tuple[type, ...], default: Any = ...) -> Any:
    if key not in meta:
        if default is ...:
            raise RunFileError(f"the run's description has no {key!r}")
        return default
    value = meta[key]
    if not isinstance(value, types) or (isinstance(value, bool) and bool not in _tuple(types)):
        raise RunFileError(f"{key} has the wrong type ({type(value).__name__})")
    return value


def _tuple(types: type | tuple[type, ...]) -> tuple[type, ...]:
    return types if isinstance(types, tuple) else (types,)


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise RunFileError(f"{key} must be a finite number, got {_brief(value)}")
    return float(value)


def _brief(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:39] + "…"


def _check_plain(value: Any, key: str) -> None:
    """A stride log entry or outcome summary: JSON of finite numbers, text, lists, dicts."""
    if value is None or isinstance(value, bool | str):
        return
    if isinstance(value, int | float):
        _number(value, key)
    elif isinstance(value, list):
        for v in value:
            _check_plain(v, key)
    elif isinstance(value, dict):
        for k, v in value.items():
            _check_plain(v, f"{key}.{k}")
    else:
        raise RunFileError(f"{key} holds {type(value).__name__}")


def _check_summary(summary: Any) -> None:
    """The outcome as the banner reads it (``banner_html``)."""
    if summary is None:
        return
    if not isinstance(summary, dict):
        raise RunFileError("the summary is not a table")
    _check_plain(summary, "summary")
    for key in ("outcome", "reason"):
        if not isinstance(summary.get(key, ""), str):
            raise RunFileError(f"summary.{key} is not text")
    obstacles = summary.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise RunFileError("summary.obstacles is not a list")
    for ob in obstacles:
        if not isinstance(ob, dict) or not isinstance(ob.get("obstacle"), dict):
            raise RunFileError("summary.obstacles holds an entry without its obstacle")
        for key in ("height_m", "distance_m"):
            _number(ob["obstacle"].get(key), f"summary.obstacles[].obstacle.{key}")
        if not all(isinstance(g, str) for g in ob.get("contact_geoms", []) or []):
            raise RunFileError("summary.obstacles[].contact_geoms is not a list of names")
    if not isinstance(summary.get("jump_solve_times_s") or [], list):
        raise RunFileError("summary.jump_solve_times_s is not a list")


def _check_strides(strides: list) -> list[dict]:
    for e in strides:
        if not isinstance(e, dict):
            raise RunFileError("a stride log entry is not a table")
        _check_plain(e, "strides[]")
        _number(e.get("index"), "strides[].index")
        _number(e.get("time_s"), "strides[].time_s")
    return strides


def parse_run(raw: bytes, expect: RunShape | None = None) -> RunRecord:
    """A run from the bytes of a file written by :func:`run_bytes`.

    Every array is decompressed once (loading is linear in the run's length),
    and its shape, type and values are checked, as is the description.

    Args:
        raw: The file's bytes.
        expect: The model the frames must fit (None: any consistent shape).

    Raises:
        RunFileError: Saying what is wrong (never another exception).
    """
    try:
        return _parse_run(raw, expect)
    except RunFileError:
        raise
    except RecursionError:
        raise RunFileError("its description is nested too deep") from None
    except Exception as err:
        # Untrusted bytes fail inside zipfile, zlib and NumPy's header parser in more
        # ways than can be listed (BadZipFile, zlib.error, EOFError, SyntaxError, …):
        # whatever they raise, the file is not a run, and the panel says why.
        text = str(err) if len(str(err)) <= 120 else str(err)[:119] + "…"
        raise RunFileError(f"damaged ({type(err).__name__}: {text})") from None


def _parse_run(raw: bytes, expect: RunShape | None) -> RunRecord:
    arrays = _npz_arrays(raw)
    meta_array = arrays.get("meta")
    if meta_array is None or meta_array.shape != () or meta_array.dtype.kind != "U":
        raise RunFileError("it has no run description (meta)")
    meta = json.loads(str(meta_array))
    if not isinstance(meta, dict):
        raise RunFileError("its description is not a table")
    fmt = meta.get("format")
    if fmt != RUN_FORMAT:
        raise RunFileError(f"format {_brief(fmt)}, expected {RUN_FORMAT!r}")
    settings = from_toml(_meta_field(meta, "settings_toml", str))
    body_names = _meta_field(meta, "body_names", list)
    if not all(isinstance(b, str) for b in body_names):
        raise RunFileError("body_names is not a list of names")
    if expect is not None and tuple(body_names) != expect.body_names:
        raise RunFileError("its robot bodies are not this robot's")
    time_s = _array(arrays, "time_s", (None,))
    n = time_s.shape[0]
    if n == 0:
        raise RunFileError("it has no frames")
    if np.any(np.diff(time_s) < 0):
        raise RunFileError("its frame times go backwards")
    nb = len(body_names)
    qpos = _array(arrays, "qpos", (n, expect.nq if expect else None))
    xpos = _array(arrays, "xpos", (n, nb, 3))
    xquat = _array(arrays, "xquat", (n, nb, 4))
    com = _array(arrays, "com", (n, 4))
    feet = _array(arrays, "feet", (n, 2, 2))
    force_applied = _array(arrays, "force_applied", (n, 2, 2))
    force_profile = _array(arrays, "force_profile", (n, 2, 2))
    stance = _array(arrays, "stance", (n, 2), "b")
    touchdown = _array(arrays, "touchdown", (n,), "b")
    stride = _array(arrays, "stride", (n,), "i")
    modes = _meta_field(meta, "modes", list)
    if len(modes) != n or not all(isinstance(m, str) for m in modes):
        raise RunFileError(f"modes must be {n} names, one per frame")

    scan_time = _array(arrays, "scan_time_s", (None,))
    n_scans = scan_time.shape[0]
    pitch = _array(arrays, "scan_pitch_rad", (n_scans,))
    origin = _array(arrays, "scan_origin_m", (n_scans, 2))
    if "scan_lengths" in arrays:
        lengths = _array(arrays, "scan_lengths", (n_scans,), "i")
        total = int(lengths.sum()) if n_scans else 0
        if np.any(lengths < 0):
            raise RunFileError("scan_lengths holds negative counts")
        # NaN ranges are the scanner's misses: only the angles must be finite.
        r = arrays.get("scan_ranges_m")
        if r is None or r.shape != (total,) or r.dtype.kind != "f":
            raise RunFileError(f"scan_ranges_m must be {total} floats (the scans' beams)")
        ranges_flat = r
        angles_flat = _array(arrays, "scan_angles_rad", (total,))
        cuts = np.cumsum(lengths)[:-1]
        ranges = np.split(ranges_flat, cuts) if n_scans else []
        angles = np.split(angles_flat, cuts) if n_scans else []
    else:  # files from before the per-scan beam counts: one beam set for all scans
        angles_one = _array(arrays, "scan_angles_rad", (None,))
        r = arrays.get("scan_ranges_m")
        if r is None or r.shape != (n_scans, angles_one.size) or r.dtype.kind != "f":
            raise RunFileError("scan_ranges_m does not match the scans and their beams")
        ranges, angles = list(r), [angles_one] * n_scans
    scans = [
        LiveScan(
            float(scan_time[k]),
            ranges[k],
            angles[k],
            float(pitch[k]),
            (float(origin[k, 0]), float(origin[k, 1])),
        )
        for k in range(n_scans)
    ]
    scan_index = _index(_array(arrays, "scan_index", (n,), "i"), "scan_index", n_scans)

    jumps = []
    for k, j in enumerate(_meta_field(meta, "jumps", list)):
        if not isinstance(j, dict):
            raise RunFileError("a jump's description is not a table")
        t = np.asarray([_number(v, "jumps[].t") for v in _meta_field(j, "t", list)])
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise RunFileError("a jump's sample times must increase")
        traj = SampledTrajectory(
            t,
            _array(arrays, f"jump_{k}_state", (t.size, None)),
            _array(arrays, f"jump_{k}_feet", (t.size, 4)),
            _array(arrays, f"jump_{k}_forces", (t.size, 4)),
        )
        index = _number(_meta_field(j, "stride_index", int), "stride_index")
        x_offset = _number(j.get("x_offset_m"), "jumps[].x_offset_m")
        executed = _meta_field(j, "executed", bool)
        jumps.append(PlannedJump(int(index), x_offset, _LoadedSolution(traj), executed))
    jump_index = _index(_array(arrays, "jump_index", (n,), "i"), "jump_index", len(jumps))

    courses = []
    for c in _meta_field(meta, "courses", list, []):
        if not isinstance(c, list) or not all(isinstance(b, list) and len(b) == 3 for b in c):
            raise RunFileError("a course is not a list of (x, depth, height) boxes")
        courses.append(tuple(tuple(_number(v, "courses") for v in box) for box in c))
    course_index = _meta_field(meta, "course_index", list, [-1] * n)  # older files: none
    if len(course_index) != n or not all(
        isinstance(i, int) and not isinstance(i, bool) and -1 <= i < len(courses)
        for i in course_index
    ):
        raise RunFileError(f"course_index must be {n} indices into the {len(courses)} courses")

    strides = _check_strides(_meta_field(meta, "strides", list))
    summary = meta.get("summary")
    _check_summary(summary)
    changes = _meta_field(meta, "changes", list)
    if not all(isinstance(c, list) and len(c) == 2 and isinstance(c[1], str) for c in changes):
        raise RunFileError("changes must be (time, text) pairs")
    changes = [(_number(c[0], "changes[].time"), c[1]) for c in changes]

    rec = RunRecord(settings, _number(meta.get("x_offset_m"), "x_offset_m"), list(body_names))
    # One pass over arrays already in memory: rows are views, nothing is decompressed again.
    scan_list, jump_list = scan_index.tolist(), jump_index.tolist()
    times, strides_of = time_s.tolist(), stride.tolist()
    stance_of, touchdown_of = stance.tolist(), touchdown.tolist()
    rec.frames = [
        Frame(
            index=i,
            time_s=times[i],
            qpos=qpos[i],
            xpos=xpos[i],
            xquat=xquat[i],
            com=com[i],
            feet=feet[i],
            stance=(stance_of[i][0], stance_of[i][1]),
            force_applied=force_applied[i],
            force_profile=force_profile[i],
            mode=modes[i],
            stride=strides_of[i],
            touchdown=touchdown_of[i],
            scan=scans[scan_list[i]] if scan_list[i] >= 0 else None,
            detection=None,
            jump=jumps[jump_list[i]] if jump_list[i] >= 0 else None,
            course=courses[course_index[i]] if course_index[i] >= 0 else None,
        )
        for i in range(n)
    ]
    rec.strides = list(strides)
    rec.summary = summary
    rec.changes = changes
    rec.stopped = _meta_field(meta, "stopped", bool, False)
    rec.error = _meta_field(meta, "error", str, "")
    return rec


def load_run(path: str | Path, expect: RunShape | None = None) -> RunRecord:
    """Read a run written by :func:`save_run` (for scripts; the studio reads its data folder).

    Raises:
        RunFileError: Naming the file and what is wrong with it.
    """
    path = Path(path)
    try:
        raw = read_regular_file(path, MAX_RUN_BYTES)
        return parse_run(raw, expect)
    except DataFileError as err:
        raise RunFileError(f"cannot read {err}") from None
    except RunFileError as err:
        raise RunFileError(f"{path.name} is not a saved studio run: {err}") from None


def phase_label(frame: Frame) -> str:
    """What the robot is doing, for people: the loop's mode, told by the planned jump.

    A jump is armed one stride before it is executed (the loop still says
    "approaching" then); the jump and landing strides are named by their index.
    """
    jump = frame.jump
    if jump is not None and jump.executed:
        if frame.stride == jump.stride_index:
            return "jump stride"
        if frame.stride == jump.stride_index + 1:
            return "landing stride"
    if jump is not None and not jump.executed:
        return "jump armed"
    return frame.mode


def stride_value(entry: Any, name: str) -> Any:
    """A field of a stride log entry (a StrideLog, or its dict when loaded from a file)."""
    if isinstance(entry, dict):
        return entry.get(name)
    return getattr(entry, name, None)


__all__ = [
    "RATES",
    "Frame",
    "LiveRunner",
    "LiveScan",
    "PlannedJump",
    "RunRecord",
    "load_run",
    "phase_label",
    "save_run",
    "scenario_from_settings",
    "stride_value",
]
