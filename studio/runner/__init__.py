"""The studio's runs: the simulation thread, what it records, live changes, run files.

- :mod:`studio.runner.thread`: :class:`LiveRunner`, the paced, pausable run thread.
- :mod:`studio.runner.record`: :class:`Frame`, :class:`RunRecord` and the frame recorder.
- :mod:`studio.runner.changes`: parameter changes applied mid-run, at the next stride.
- :mod:`studio.runner.scenario`: the episode and the scanner the panels describe.
- :mod:`studio.runner.runfile` and :mod:`studio.runner.file_checks`: a finished run
  as an ``.npz`` file, and the checks a file passes before it is loaded.
"""

from studio.runner.changes import (
    BUILD_TRIES,
    CHANGE_AHEAD_M,
    CHANGE_BEHIND_M,
    MOVE_FARTHER_M,
    LiveChanges,
)
from studio.runner.file_checks import (
    MAX_RUN_BYTES,
    MAX_RUN_MEMBERS,
    MAX_RUN_UNPACKED_BYTES,
    RunFileError,
)
from studio.runner.record import (
    Frame,
    FrameRecorder,
    LiveScan,
    PlannedJump,
    RunRecord,
    SampledTrajectory,
    _LoadedSolution,
    phase_label,
    stride_value,
)
from studio.runner.runfile import (
    RUN_FORMAT,
    RUN_SUFFIX,
    RunShape,
    load_run,
    parse_run,
    robot_shape,
    run_bytes,
    save_run,
)
from studio.runner.scenario import MIN_GAP_M, lidar_params, scenario_from_settings
from studio.runner.thread import FRAME_PERIOD_S, RATES, LiveRunner

__all__ = [
    "BUILD_TRIES",
    "CHANGE_AHEAD_M",
    "CHANGE_BEHIND_M",
    "FRAME_PERIOD_S",
    "MAX_RUN_BYTES",
    "MAX_RUN_MEMBERS",
    "MAX_RUN_UNPACKED_BYTES",
    "MIN_GAP_M",
    "MOVE_FARTHER_M",
    "RATES",
    "RUN_FORMAT",
    "RUN_SUFFIX",
    "Frame",
    "FrameRecorder",
    "LiveChanges",
    "LiveRunner",
    "LiveScan",
    "PlannedJump",
    "RunFileError",
    "RunRecord",
    "RunShape",
    "SampledTrajectory",
    "_LoadedSolution",
    "lidar_params",
    "load_run",
    "parse_run",
    "phase_label",
    "robot_shape",
    "run_bytes",
    "save_run",
    "scenario_from_settings",
    "stride_value",
]
