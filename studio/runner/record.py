"""What a run records: its frames, scans, planned jumps and log, and the recorder.

A :class:`RunRecord` holds everything about one run; the run's thread appends a
:class:`Frame` every few control periods through a :class:`FrameRecorder`, which
reads the autonomy loop and the simulator and never changes them. Frames share
one scan, one planned jump and one course object while these do not change, so
drawing and saving a run can tell them apart by identity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.jump import JumpSolution
from planner.perception import Detection
from sim import constants as C
from sim.autonomy import Autonomy, JumpRecord
from sim.episode import EpisodeResult
from studio.settings import StudioSettings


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
        solution: The planner's solution, or the sampled one of a loaded run (both
            have a ``trajectory`` with ``duration_s``, ``state``, ``feet`` and ``forces``).
        executed: The jump stride has begun.
    """

    stride_index: int
    x_offset_m: float
    solution: JumpSolution | _LoadedSolution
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
    detection: Detection | None = None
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


@dataclass(frozen=True)
class SampledTrajectory:
    """A jump trajectory restored from a file: sampled, linearly interpolated."""

    t: np.ndarray
    states: np.ndarray
    feet_xz: np.ndarray
    force_samples: np.ndarray

    @property
    def duration_s(self) -> float:
        """The jump's duration (its last sample's time)."""
        return float(self.t[-1])

    def _interp(self, table: np.ndarray, t: Any) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.column_stack([np.interp(t, self.t, table[:, k]) for k in range(table.shape[1])])

    def state(self, t: Any) -> np.ndarray:
        """The planned body state at times ``t``, one row per time."""
        return self._interp(self.states, t)

    def feet(self, t: Any) -> np.ndarray:
        """The planned feet (x, z) at times ``t``, one row per time."""
        return self._interp(self.feet_xz, t)

    def forces(self, t: Any) -> np.ndarray:
        """The planned ground forces at times ``t``, one row per time."""
        return self._interp(self.force_samples, t)


@dataclass(frozen=True)
class _LoadedSolution:
    trajectory: SampledTrajectory


class FrameRecorder:
    """Makes the frames of one run from its autonomy loop (reads it, never changes it).

    Args:
        rec: The run's record: its body names and track offset are set here.
        loop: The run's autonomy loop, at its first step.
    """

    def __init__(self, rec: RunRecord, loop: Autonomy):
        sim = loop.sim
        m = sim.model
        torso = m.body(C.TORSO_BODY).id
        ids = [b for b in range(m.nbody) if int(m.body_rootid[b]) == torso]
        rec.body_names = [m.body(b).name for b in ids]
        rec.x_offset_m = rec.settings.robot.start_x_m - sim.obstacle_x0
        self._body_ids = np.array(ids)
        legs = sim.controller.telemetry().legs  # front, hind (sim.constants.LEGS)
        self._site_ids = [leg.foot_site_id for leg in legs]
        self._scan: LiveScan | None = None
        self._jump: PlannedJump | None = None
        self._course_of: Any = None  # the simulator's obstacle list the course was made from
        self._course: tuple[tuple[float, float, float], ...] | None = None

    def frame(self, loop: Autonomy, index: int, touchdown: bool) -> Frame:
        """The frame of the loop's present instant."""
        sim = loop.sim
        d = sim.data
        controller = sim.controller.telemetry()
        legs = controller.legs
        s = sim.state()
        scan = self._live_scan(loop)
        jump = self._planned_jump(loop)
        course = self._course_now(loop)
        return Frame(
            index=index,
            time_s=sim.time_s,
            qpos=d.qpos.copy(),
            xpos=d.xpos[self._body_ids].copy(),
            xquat=d.xquat[self._body_ids].copy(),
            com=np.array([s.x_m, s.z_m, s.pitch_rad, s.vx_mps]),
            feet=np.array([[d.site_xpos[i][0], d.site_xpos[i][2]] for i in self._site_ids]),
            stance=tuple(leg.in_stance for leg in legs),
            # The controller's measured impulse of the last tick over its period.
            force_applied=np.array([leg.measured_force_n for leg in legs]),
            force_profile=np.array([leg.profile_force_n for leg in legs]),
            mode=str(loop.mode),
            stride=controller.stride_index,
            touchdown=touchdown,
            scan=scan,
            detection=loop.last_detection,
            jump=jump,
            course=course,
        )

    def _live_scan(self, loop: Autonomy) -> LiveScan | None:
        """The loop's last scan, copied once per scan."""
        scan = loop.last_scan
        if scan is not None and (self._scan is None or self._scan.time_s != scan.time_s):
            self._scan = LiveScan(
                float(scan.time_s),
                np.asarray(scan.ranges_m, dtype=float).copy(),
                np.asarray(scan.angles_rad, dtype=float),
                float(scan.pitch_rad),
                (float(scan.origin_m[0]), float(scan.origin_m[1])),
            )
        return self._scan

    def _planned_jump(self, loop: Autonomy) -> PlannedJump | None:
        """The armed jump, or the last executed one, placed in the world."""
        armed: JumpRecord | None = loop.armed_jump
        if armed is not None:
            if self._jump is None or self._jump.solution is not armed.solution:
                entry = loop.log[-1]
                d = entry.jump_distance_m if entry.jump_distance_m is not None else 0.0
                self._jump = PlannedJump(
                    armed.stride_index, armed.face_x_m - d, armed.solution, False
                )
        elif loop.jumps and (self._jump is None or not self._jump.executed):
            done = loop.jumps[-1]
            x0 = next((e.x_m for e in loop.log if e.index == done.stride_index), None)
            if x0 is not None:
                self._jump = PlannedJump(done.stride_index, x0, done.solution, True)
        return self._jump

    def _course_now(self, loop: Autonomy) -> tuple[tuple[float, float, float], ...] | None:
        """The MuJoCo boxes, one tuple object while they stay where they are."""
        sim = loop.sim
        if self._course_of is not sim.obstacles:  # place_obstacles replaces the list
            self._course_of = sim.obstacles
            x0 = sim.obstacle_x0
            self._course = tuple(
                (x0 + ob.distance_m, ob.depth_m, ob.height_m) for ob in sim.obstacles
            )
        return self._course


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
