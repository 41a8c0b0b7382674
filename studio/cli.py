"""The ``cheetah-jump`` command line (tyro subcommands).

Each subcommand (``studio``, ``run``, ``evaluate``, ``stride``) is a plain function
with typed keyword arguments; tyro turns them into ``cheetah-jump <name> --flag value``.

``--help`` is fast because nothing heavy is imported to build it: the planner
(CasADi) and the simulator (MuJoCo) are imported inside each command, and
``evaluate``'s flags are read from the source of :mod:`sim.commands` (its
signature and docstring, via :mod:`ast`) without importing it
(docs/design.md, "Command line").
"""

from __future__ import annotations

import ast
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, NoReturn

import tyro

if TYPE_CHECKING:  # the commands import these themselves, when they run
    from sim.episode import EpisodeResult, Scenario

EXIT_USAGE = 2  # as sim.commands.EXIT_USAGE (checked by tests/sim/test_commands.py)
JSON_FLAG = Annotated[bool, tyro.conf.arg(aliases=("--json-output",))]


def usage_error(text: str) -> NoReturn:
    """Say what is wrong with the command line on stderr and exit with status 2."""
    print(f"error: {text}", file=sys.stderr, flush=True)
    raise SystemExit(EXIT_USAGE)


def version() -> str:
    """The installed package's version."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _version

    try:
        return _version("cheetah-jump-studio")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown (not installed)"


def stride(speed: float = 2.4, samples: int = 12, json: JSON_FLAG = False) -> None:
    """Plan one nominal bounding stride with the analytic model and print it.

    Finds the periodic bound at the given speed (touchdown state and force
    scalings) and prints the closed-form CoM, pitch and foot trajectory at
    evenly spaced times, without numerical integration.

    Args:
        speed: Forward speed in m/s [0.5, 5].
        samples: Number of evenly spaced times to print [2, 10000].
        json: Print JSON instead of a table (--json-output: the same, deprecated).
    """
    import json as _json

    import numpy as np

    from planner.model import build_stride, periodic_bound
    from planner.params import GaitParams, RobotParams, check_range

    if samples < 2 or samples > 10000:
        usage_error(f"--samples must be in [2, 10000], got {samples}")
    try:
        check_range("speed", speed, 0.5, 5.0)
    except ValueError as err:
        usage_error(str(err))
    robot, gait = RobotParams(), GaitParams()
    try:
        bound = periodic_bound(speed, robot, gait)
    except (ValueError, RuntimeError) as err:
        raise SystemExit(f"error: {err}") from None
    traj = build_stride(bound.state, bound.scalings, bound.flight_time_s, robot, gait)
    t = np.linspace(0.0, float(traj.duration_s), samples)
    state, feet = traj.state(t), traj.feet(t)
    if json:
        print(
            _json.dumps(
                {
                    "speed_mps": speed,
                    "touchdown_state": vars(bound.state),
                    "scalings_n": vars(bound.scalings),
                    "phase_times_s": [float(v) for v in traj.phase_times],
                    "t_s": t.tolist(),
                    "state": state.tolist(),
                    "feet": feet.tolist(),
                },
                indent=2,
            )
        )
        return
    s0 = bound.state
    print(f"Periodic bound at {speed:.2f} m/s (stride T* = {gait.stride_period_s:.3f} s)")
    print(
        f"  touchdown state: z = {s0.z_m:.4f} m, θ = {np.degrees(s0.pitch_rad):.2f}°, "
        f"ż = {s0.vz_mps:.4f} m/s, θ̇ = {s0.pitch_rate_radps:.4f} rad/s"
    )
    sc = bound.scalings
    print(
        f"  scalings: α_z^f = α_z^h = {sc.alpha_z_front:.1f} N, "
        f"α_x^f = {sc.alpha_x_front:.2e} N, α_x^h = {sc.alpha_x_hind:.2e} N"
    )
    print("  phases t1..t4 [s]: " + ", ".join(f"{float(v):.3f}" for v in traj.phase_times))
    print(
        f"{'t [s]':>7} {'phase':>13} {'x [m]':>7} {'z [m]':>7} {'θ [deg]':>8} "
        f"{'front foot x, z [m]':>21} {'hind foot x, z [m]':>21}"
    )
    for ti, st, ft in zip(t, state, feet, strict=True):
        print(
            f"{ti:7.3f} {traj.phase_at(ti):>13} {st[0]:7.3f} {st[1]:7.3f} "
            f"{np.degrees(st[2]):8.2f} {ft[0]:10.3f} {ft[1]:10.3f} {ft[2]:10.3f} {ft[3]:10.3f}"
        )


def studio(host: str = "127.0.0.1", port: int = 8080, data_dir: str = "cheetah-jump-data") -> None:
    """Launch the Cheetah Jump Studio (viser) and print its URL; Ctrl-C stops it.

    Args:
        host: Interface to bind; 127.0.0.1 keeps it on this machine. Any other (0.0.0.0
            exposes it) prints a warning, and every connection then needs the token of
            the printed URL.
        port: Port to ask for (1024-65535); when it is busy the next free one is used
            (and printed).
        data_dir: The folder every preset and run is read from and written to (created
            on first use); the studio's file fields take names in it, never paths.
    """
    if isinstance(port, bool) or not 1024 <= port <= 65535:
        usage_error(f"--port must be in [1024, 65535], got {port}")
    if not host.strip():
        usage_error("--host must name an interface, got ''")
    from studio.datafiles import DataFolder
    from studio.guard import bind_problem

    why = bind_problem(host, port)  # viser would retry port after port on a foreign host
    if why:
        usage_error(f"--host: {why}")
    why = DataFolder(data_dir).problem()
    if why:
        usage_error(f"--data-dir: {why}")
    from studio.app import serve  # viser is imported only for this subcommand

    serve(host=host, port=port, data_dir=data_dir)


def run(
    height: tuple[float, ...] = (0.33,),
    distance: tuple[float, ...] = (5.0,),
    speed: float = 2.4,
    depth: tuple[float, ...] = (0.05,),
    noise: float = 0.01,
    dropout: float = 0.0,
    seed: int = 0,
    gap: tuple[float, ...] = (0.0,),
    timing: Literal["modelled", "wall"] = "modelled",
    compute_scale: float = 1.0,
    json: bool = False,
    save: str = "",
) -> None:
    """Run one autonomous running-jump episode in MuJoCo and print what happened.

    The robot bounds at the given speed, is told nothing about the obstacle,
    detects it with its lidar, adjusts its approach, jumps and lands. The
    table ends with one sentence on what happened. For a course of several
    boxes, give one height per box and the gaps between them (e.g. --height 0.30
    0.35 0.32 --gap 4 6.5: the first box at --distance, each next one a gap
    beyond the previous one's far face).

    Exit status: 0 the course was cleared; 1 the robot collided, fell, stopped
    or did not finish; 2 usage error (a flag out of range).

    Args:
        height: Obstacle height in m, (0, 1]; one value per box for a course (one: all
            the same).
        distance: Distance from the robot's initial CoM to the first obstacle's near
            face, m [0.5, 50]; or one per box (each box's near face, [0.5, 100]) instead
            of --gap.
        speed: Running speed in m/s [1, 4].
        depth: Obstacle depth along the track, m (0, 2]; one for all boxes or one per box.
        noise: Lidar range noise σ, m [0, 0.2].
        dropout: Lidar drop-out probability per beam [0, 0.9].
        seed: Random seed [0, 2³¹ − 1].
        gap: Gap from an obstacle's far face to the next one's near face, m [0.5, 50]
            (0: one obstacle): one value (one more box of the same size, or all the gaps
            of a course of several --height values) or one per gap (a course of one
            more box than gaps).
        timing: The compute clock of the loop's decisions: modelled (the same episode on
            any machine) or wall (this machine's wall time; results may differ from run
            to run).
        compute_scale: Scale of the modelled clock's costs (3: a computer 3× slower),
            [0.01, 100].
        json: Print the full result as JSON instead of a table.
        save: Also record the run's frames and save them to this .npz file, which the
            studio's Run tab loads for replay (the episode is run as the studio's Run
            runs it).
    """
    from sim import commands

    flags = dict(
        height=height, distance=distance, speed=speed, depth=depth, noise=noise,
        dropout=dropout, seed=seed, gap=gap, timing=timing, compute_scale=compute_scale,
    )  # fmt: skip
    if not save:
        commands.run(**flags, json=json)
        return
    target = check_save_path(save)
    scenario = commands.run_scenario(**flags)
    with commands.stdout_to_stderr():
        result = record_run(scenario, target)
    commands.report_run(result, json, saved=str(target))


def check_save_path(path: str) -> Path:
    """A ``--save`` target: an ``.npz`` file in a folder that exists and can be written."""
    import os

    target = Path(path)
    if target.suffix != ".npz":
        usage_error(f"--save must name an .npz file, got {path!r}")
    if target.is_dir():
        usage_error(f"--save: {path!r} is a folder")
    folder = target.parent
    if not folder.is_dir():
        usage_error(f"--save: the folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        usage_error(f"--save: {path!r} is not writable")
    return target


def record_run(scenario: Scenario, target: Path) -> EpisodeResult:
    """Run a scenario as the studio's Run does (frames recorded) and save it to ``target``.

    Returns:
        The episode's result (:class:`sim.episode.EpisodeResult`).
    """
    from studio.runner import LiveRunner
    from studio.settings import (
        ComputeSettings,
        LidarSettings,
        ObstacleSet,
        RobotStart,
        StudioSettings,
    )

    try:
        settings = StudioSettings(
            obstacles=ObstacleSet(tuple(scenario.obstacles)),
            robot=RobotStart(speed_mps=scenario.speed_mps, start_x_m=0.0),
            lidar=LidarSettings(
                noise_m=scenario.lidar_noise_m, dropout=scenario.lidar_dropout, seed=scenario.seed
            ),
            compute=ComputeSettings(timing=scenario.timing, scale=scenario.compute_scale),
        )
    except ValueError as err:
        usage_error(f"--save: the studio cannot hold this course: {err}")
    runner = LiveRunner(lambda: settings)
    runner.set_rate(None)  # as fast as possible
    if not runner.start():
        raise SystemExit(f"error: {runner.message}")
    runner.wait(timeout_s=24 * 3600.0)
    rec = runner.record
    if rec is None or rec.error or rec.result is None:
        raise SystemExit(f"error: the run failed: {getattr(rec, 'error', '') or 'no result'}")
    runner.save(target)
    return rec.result


# ---------------------------------------------------------------------- evaluate
_SOURCE_TYPES = {"Literal": Literal, "Sequence": Sequence, "Path": Path}


def _plain(doc: str) -> str:
    """A docstring without reStructuredText markup (tyro prints it as it is)."""
    doc = re.sub(r":(?:func|class|meth|mod|attr):`~?([^`]+)`", r"\1", doc)
    return doc.replace("``", "")


def lazy_command(module: str, name: str) -> Callable[..., Any]:
    """A stand-in for ``module.name`` built from its source, without importing the module.

    The stand-in has the function's signature (defaults and annotations, which must be
    literals and simple types) and its docstring, so tyro builds the same flags; called,
    it imports the module and calls the real function.
    """
    root = Path(__file__).resolve().parents[1]
    source = (root / Path(*module.split("."))).with_suffix(".py").read_text(encoding="utf-8")
    node = next(
        n for n in ast.parse(source).body if isinstance(n, ast.FunctionDef) and n.name == name
    )
    # Continuation lines of an argument joined: tyro reads a stand-in's help from the text.
    doc = re.sub(r"\n {8,}", " ", _plain(ast.get_docstring(node) or ""))
    stub = ast.FunctionDef(
        name=name,
        args=node.args,
        body=[
            ast.Expr(ast.Constant(doc)),
            ast.Return(
                ast.Call(
                    ast.Name("_call", ast.Load()),
                    [ast.Constant(module), ast.Constant(name),
                     ast.Call(ast.Name("locals", ast.Load()), [], [])],
                    [],
                )
            ),
        ],
        decorator_list=[],
        returns=node.returns,
        type_params=[],
    )  # fmt: skip
    tree = ast.fix_missing_locations(ast.Module([stub], type_ignores=[]))
    namespace: dict[str, Any] = {**_SOURCE_TYPES, "_call": _call}
    exec(compile(tree, f"<{module}.{name}>", "exec"), namespace)
    return namespace[name]


def _call(module: str, name: str, kwargs: dict[str, Any]) -> Any:
    import importlib

    return getattr(importlib.import_module(module), name)(**kwargs)


for _command in (studio, stride, run):
    # tyro prints an argument's continuation lines as line breaks: join them.
    _command.__doc__ = re.sub(r"\n {12,}", " ", _command.__doc__ or "")

COMMANDS = {
    "studio": studio,
    "stride": stride,
    "run": run,
    "evaluate": lazy_command("sim.commands", "evaluate"),
}


def entrypoint(argv: Sequence[str] | None = None) -> None:
    """Run the ``cheetah-jump`` command line."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in ("--version", "-V"):
        print(f"cheetah-jump {version()}")
        return
    if "--json-output" in args:
        print("note: --json-output is deprecated; use --json", file=sys.stderr, flush=True)
    tyro.extras.subcommand_cli_from_dict(
        COMMANDS,
        prog="cheetah-jump",
        description=f"Cheetah Jump Studio {version()}: plan, simulate and watch running "
        "jumps over obstacles (Park, Wensing, Kim, RSS 2015). cheetah-jump --version "
        "prints the version.",
        args=args,
    )


if __name__ == "__main__":
    entrypoint()
