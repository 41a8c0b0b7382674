"""The studio's simulation thread: runs the autonomy loop in MuJoCo and records frames.

:class:`LiveRunner` builds a :class:`~sim.episode.Scenario` from the panels'
current parameters, runs :func:`sim.episode.run_episode` in its own thread
and, from its ``on_step`` hook, records a :class:`~studio.runner.record.Frame`
every few control periods (and at every front touchdown). It paces the
simulation to a playback rate (0.1×–4× real time, or as fast as possible),
pauses, steps one stride, and stops on reset. Nothing here touches viser: the
GUI reads :attr:`LiveRunner.record` and :meth:`LiveRunner.latest` whenever it
likes, so a slow browser can never slow the simulation, and the simulation
never waits for a GUI callback.

Parameter changes made while a run is going are applied at the next stride by
:class:`~studio.runner.changes.LiveChanges`; a finished run is saved and loaded
through :mod:`studio.runner.runfile`.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from planner.jump import JumpPlanner
from planner.params import GaitParams, JumpParams, RobotParams, check_range
from planner.pipeline import build_jump_planner
from sim.autonomy import Autonomy, AutonomyParams
from sim.episode import EpisodeResult, Scenario, run_episode
from sim.episode import judge_episode as judge
from studio.datafiles import DataFolder
from studio.planning import perception_params
from studio.runner.changes import BUILD_TRIES, MOVE_FARTHER_M, LiveChanges
from studio.runner.file_checks import MAX_RUN_BYTES, RunFileError
from studio.runner.record import Frame, FrameRecorder, RunRecord
from studio.runner.runfile import (
    RUN_SUFFIX,
    RunShape,
    load_run,
    parse_run,
    robot_shape,
    run_bytes,
    save_run,
)
from studio.runner.scenario import scenario_from_settings
from studio.settings import StudioSettings

RATES = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0)  # playback rates offered, × real time
FRAME_PERIOD_S = 0.01  # simulated time between recorded frames (100 Hz of sim time)


class _Stopped(Exception):
    """Raised from the step hook to end a run (reset, or a new run)."""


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
        self._planners: dict[JumpParams, JumpPlanner] = {}
        self._building: set[JumpParams] = set()
        self._build_failures: dict[JumpParams, tuple[int, str]] = {}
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
        with self._cond:  # start() assigns and starts the thread under it: never half-made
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
    def jump_planner(self, params: JumpParams, block: bool = True) -> JumpPlanner | None:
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
        planner = build_jump_planner(self.robot, self.gait, params)
        with self._lock:
            self._planners.setdefault(params, planner)
            self._building.discard(params)
            self._build_failures.pop(params, None)
            while len(self._planners) > 3:  # a few parameter sets, not an unbounded cache
                self._planners.pop(next(iter(self._planners)))
            return self._planners[params]

    def _build_in_background(self, params: JumpParams) -> None:
        """Build a planner for a mid-run change; a failure is kept for the run log."""
        try:
            self.jump_planner(params)
        except Exception as err:  # reported in the run log, the run goes on
            with self._lock:
                tries = self._build_failures.get(params, (0, ""))[0] + 1
                self._build_failures[params] = (tries, f"{type(err).__name__}: {err}")
                self._building.discard(params)
            self._on_event(f"jump NLP build failed ({tries} of {BUILD_TRIES}): {err}")

    def build_failure(self, params: JumpParams) -> tuple[int, str] | None:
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
            state = _HookState(LiveChanges(settings, self, self._on_event))
            result = run_episode(
                scenario,
                on_step=lambda loop: self._on_step(loop, state),
                robot=self.robot,
                gait=self.gait,
                approach=settings.approach.params,
                jump=settings.jump,
                perception=perception_params(settings),
                # The loop's reach and fallback box at this speed, as cheetah-jump evaluate.
                autonomy=AutonomyParams.for_speed(scenario.speed_mps),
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
        if state.recorder is None:
            state.recorder = FrameRecorder(rec, loop)
            state.loop = self.loop = loop
            state.changes.begin(loop)
        state.steps += 1
        new_stride = len(loop.log) > state.strides
        if new_stride:
            state.strides = len(loop.log)
            self.strides_seen = state.strides
            rec.strides = loop.log  # the loop's own list: grows as it logs
            state.changes.apply(loop, rec, self._settings())
            self._on_event(f"stride {loop.log[-1].index}")
        due = sim.time_s + 1e-9 >= state.next_frame_s
        if due or new_stride:
            if due:
                state.next_frame_s += self.frame_period_s
            rec.frames.append(state.recorder.frame(loop, len(rec.frames), new_stride))
            if self.on_frame is not None:
                self.on_frame(rec.frames[-1])
        self._pace(sim.time_s, state.strides)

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
    """What the step hook keeps between the steps of one run."""

    changes: LiveChanges
    recorder: FrameRecorder | None = None  # made at the first step
    loop: Autonomy | None = None
    steps: int = 0
    strides: int = 0
    next_frame_s: float = 0.0


def _judged_on_final_course(result: EpisodeResult, state: _HookState) -> EpisodeResult:
    """The outcome judged against the course as it was at the end of the run.

    ``run_episode`` judges each obstacle at the distance its scenario had at the start;
    when boxes were moved mid-run, the same judgement is redone (by the episode's own
    rule) on the moved boxes, with the clearances measured on them in MuJoCo.
    """
    loop = state.loop
    if loop is None or tuple(loop.sim.obstacles) == tuple(result.scenario.obstacles):
        return result
    course = dataclasses.replace(result.scenario, obstacles=tuple(loop.sim.obstacles))
    monitor = _Clearances(list(result.min_clearance_m))
    return judge(course, loop.sim, loop, monitor, result.wall_time_s)


@dataclass
class _Clearances:
    """The episode's clearance monitor as far as the judgement reads it."""

    min_distance: list[float]
