"""A finished run as an ``.npz`` file: frames, scans, jumps, stride log, outcome, parameters.

:func:`run_bytes` packs a :class:`~studio.runner.record.RunRecord`,
:func:`parse_run` unpacks one from untrusted bytes (every array and field checked
by :mod:`studio.runner.file_checks` first), and :func:`save_run` /
:func:`load_run` do the same with a path, for scripts: the studio itself reads
and writes only its data folder.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.params import RobotParams
from sim import constants as C
from sim.model import load_model
from studio.datafiles import DataFileError, read_regular_file
from studio.presets import from_toml, to_toml
from studio.runner.file_checks import (
    MAX_RUN_BYTES,
    RunFileError,
    brief,
    check_strides,
    check_summary,
    checked_array,
    checked_index,
    meta_field,
    npz_arrays,
    number,
)
from studio.runner.record import (
    Frame,
    LiveScan,
    PlannedJump,
    RunRecord,
    SampledTrajectory,
    _LoadedSolution,
)

RUN_FORMAT = "cheetah-jump-run/1"
RUN_SUFFIX = ".npz"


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
    m = load_model(robot)
    torso = m.body(C.TORSO_BODY).id
    names = tuple(m.body(b).name for b in range(m.nbody) if int(m.body_rootid[b]) == torso)
    return RunShape(int(m.nq), names)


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
    """:func:`parse_run` without its catch-all; the checks run in the file's order."""
    arrays = npz_arrays(raw)
    meta = _description(arrays)
    settings = from_toml(meta_field(meta, "settings_toml", str))
    body_names = meta_field(meta, "body_names", list)
    if not all(isinstance(b, str) for b in body_names):
        raise RunFileError("body_names is not a list of names")
    if expect is not None and tuple(body_names) != expect.body_names:
        raise RunFileError("its robot bodies are not this robot's")
    per_frame = _frame_arrays(arrays, meta, len(body_names), expect)
    n = len(per_frame["time_s"])
    scans = _scans(arrays)
    scan_index = checked_index(
        checked_array(arrays, "scan_index", (n,), "i"), "scan_index", len(scans)
    )
    jumps = _jumps(arrays, meta)
    jump_index = checked_index(
        checked_array(arrays, "jump_index", (n,), "i"), "jump_index", len(jumps)
    )
    courses, course_index = _courses(meta, n)
    strides = check_strides(meta_field(meta, "strides", list))
    summary = meta.get("summary")
    check_summary(summary)
    changes = meta_field(meta, "changes", list)
    if not all(isinstance(c, list) and len(c) == 2 and isinstance(c[1], str) for c in changes):
        raise RunFileError("changes must be (time, text) pairs")
    changes = [(number(c[0], "changes[].time"), c[1]) for c in changes]

    rec = RunRecord(settings, number(meta.get("x_offset_m"), "x_offset_m"), list(body_names))
    rec.frames = _frames(
        per_frame,
        [scans[i] if i >= 0 else None for i in scan_index.tolist()],
        [jumps[i] if i >= 0 else None for i in jump_index.tolist()],
        [courses[i] if i >= 0 else None for i in course_index],
    )
    rec.strides = list(strides)
    rec.summary = summary
    rec.changes = changes
    rec.stopped = meta_field(meta, "stopped", bool, False)
    rec.error = meta_field(meta, "error", str, "")
    return rec


def _description(arrays: dict[str, np.ndarray]) -> dict:
    """The run's description (its ``meta`` JSON), of this file format."""
    meta_array = arrays.get("meta")
    if meta_array is None or meta_array.shape != () or meta_array.dtype.kind != "U":
        raise RunFileError("it has no run description (meta)")
    meta = json.loads(str(meta_array))
    if not isinstance(meta, dict):
        raise RunFileError("its description is not a table")
    fmt = meta.get("format")
    if fmt != RUN_FORMAT:
        raise RunFileError(f"format {brief(fmt)}, expected {RUN_FORMAT!r}")
    return meta


def _frame_arrays(
    arrays: dict[str, np.ndarray], meta: dict, nb: int, expect: RunShape | None
) -> dict[str, Any]:
    """The per-frame arrays (and modes), checked to hold one row per frame."""
    time_s = checked_array(arrays, "time_s", (None,))
    n = time_s.shape[0]
    if n == 0:
        raise RunFileError("it has no frames")
    if np.any(np.diff(time_s) < 0):
        raise RunFileError("its frame times go backwards")
    out: dict[str, Any] = {"time_s": time_s}
    out["qpos"] = checked_array(arrays, "qpos", (n, expect.nq if expect else None))
    for key, shape, kind in (
        ("xpos", (n, nb, 3), "f"),
        ("xquat", (n, nb, 4), "f"),
        ("com", (n, 4), "f"),
        ("feet", (n, 2, 2), "f"),
        ("force_applied", (n, 2, 2), "f"),
        ("force_profile", (n, 2, 2), "f"),
        ("stance", (n, 2), "b"),
        ("touchdown", (n,), "b"),
        ("stride", (n,), "i"),
    ):
        out[key] = checked_array(arrays, key, shape, kind)
    modes = meta_field(meta, "modes", list)
    if len(modes) != n or not all(isinstance(m, str) for m in modes):
        raise RunFileError(f"modes must be {n} names, one per frame")
    out["modes"] = modes
    return out


def _scans(arrays: dict[str, np.ndarray]) -> list[LiveScan]:
    """The run's distinct lidar scans."""
    scan_time = checked_array(arrays, "scan_time_s", (None,))
    n_scans = scan_time.shape[0]
    pitch = checked_array(arrays, "scan_pitch_rad", (n_scans,))
    origin = checked_array(arrays, "scan_origin_m", (n_scans, 2))
    if "scan_lengths" in arrays:
        lengths = checked_array(arrays, "scan_lengths", (n_scans,), "i")
        total = int(lengths.sum()) if n_scans else 0
        if np.any(lengths < 0):
            raise RunFileError("scan_lengths holds negative counts")
        # NaN ranges are the scanner's misses: only the angles must be finite.
        r = arrays.get("scan_ranges_m")
        if r is None or r.shape != (total,) or r.dtype.kind != "f":
            raise RunFileError(f"scan_ranges_m must be {total} floats (the scans' beams)")
        ranges_flat = r
        angles_flat = checked_array(arrays, "scan_angles_rad", (total,))
        cuts = np.cumsum(lengths)[:-1]
        ranges = np.split(ranges_flat, cuts) if n_scans else []
        angles = np.split(angles_flat, cuts) if n_scans else []
    else:  # files from before the per-scan beam counts: one beam set for all scans
        angles_one = checked_array(arrays, "scan_angles_rad", (None,))
        r = arrays.get("scan_ranges_m")
        if r is None or r.shape != (n_scans, angles_one.size) or r.dtype.kind != "f":
            raise RunFileError("scan_ranges_m does not match the scans and their beams")
        ranges, angles = list(r), [angles_one] * n_scans
    return [
        LiveScan(
            float(scan_time[k]),
            ranges[k],
            angles[k],
            float(pitch[k]),
            (float(origin[k, 0]), float(origin[k, 1])),
        )
        for k in range(n_scans)
    ]


def _jumps(arrays: dict[str, np.ndarray], meta: dict) -> list[PlannedJump]:
    """The run's planned jumps, their trajectories as the file's samples."""
    jumps = []
    for k, j in enumerate(meta_field(meta, "jumps", list)):
        if not isinstance(j, dict):
            raise RunFileError("a jump's description is not a table")
        t = np.asarray([number(v, "jumps[].t") for v in meta_field(j, "t", list)])
        if t.size < 2 or np.any(np.diff(t) <= 0):
            raise RunFileError("a jump's sample times must increase")
        traj = SampledTrajectory(
            t,
            checked_array(arrays, f"jump_{k}_state", (t.size, None)),
            checked_array(arrays, f"jump_{k}_feet", (t.size, 4)),
            checked_array(arrays, f"jump_{k}_forces", (t.size, 4)),
        )
        index = number(meta_field(j, "stride_index", int), "stride_index")
        x_offset = number(j.get("x_offset_m"), "jumps[].x_offset_m")
        executed = meta_field(j, "executed", bool)
        jumps.append(PlannedJump(int(index), x_offset, _LoadedSolution(traj), executed))
    return jumps


def _courses(meta: dict, n: int) -> tuple[list[tuple], list[int]]:
    """The run's distinct courses, and each frame's index into them (-1: none)."""
    courses = []
    for c in meta_field(meta, "courses", list, []):
        if not isinstance(c, list) or not all(isinstance(b, list) and len(b) == 3 for b in c):
            raise RunFileError("a course is not a list of (x, depth, height) boxes")
        courses.append(tuple(tuple(number(v, "courses") for v in box) for box in c))
    course_index = meta_field(meta, "course_index", list, [-1] * n)  # older files: none
    if len(course_index) != n or not all(
        isinstance(i, int) and not isinstance(i, bool) and -1 <= i < len(courses)
        for i in course_index
    ):
        raise RunFileError(f"course_index must be {n} indices into the {len(courses)} courses")
    return courses, course_index


def _frames(
    per_frame: dict[str, Any],
    scans: list[LiveScan | None],
    jumps: list[PlannedJump | None],
    courses: list[tuple | None],
) -> list[Frame]:
    """The frames, in one pass over arrays already in memory (rows are views)."""
    times, strides_of = per_frame["time_s"].tolist(), per_frame["stride"].tolist()
    stance_of, touchdown_of = per_frame["stance"].tolist(), per_frame["touchdown"].tolist()
    qpos, xpos, xquat = per_frame["qpos"], per_frame["xpos"], per_frame["xquat"]
    com, feet, modes = per_frame["com"], per_frame["feet"], per_frame["modes"]
    force_applied, force_profile = per_frame["force_applied"], per_frame["force_profile"]
    return [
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
            scan=scans[i],
            detection=None,
            jump=jumps[i],
            course=courses[i],
        )
        for i in range(len(times))
    ]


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
