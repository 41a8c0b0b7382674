"""The Robustness tab's sweeps as data: what is sampled, how an episode runs, the results.

A :class:`SweepRequest` samples courses of one box around the panels' settings
(:func:`sweep_settings`); :func:`studio_episode` runs one in a worker process as
the Run view runs it; a :class:`SweepResult` collects the rows and bins them into
the success map (:func:`map_figure`). The tab itself is
:class:`studio.panels.robustness.RobustnessPanel`. See docs/design.md, "Sweeps".
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.model import Obstacle
from planner.params import check_range
from sim.report import bin_index, heatmap, success_grid
from studio.settings import ObstacleSet, StudioSettings

HEIGHT_BINS, DISTANCE_BINS = 4, 4  # cells of the success map (a row of buttons fits)
MAX_EPISODES = 500
MAX_WORKERS = 16


@dataclass(frozen=True)
class SweepRequest:
    """What the tab samples around the panels' settings.

    Attributes:
        episodes: Courses to run [1, 500].
        height_range_m: Box heights, uniform (rounded to mm) in [0.05, 0.8] m.
        distance_range_m: Start distances (robot start to the near face), uniform
            (rounded to mm) in [1, 10] m.
        seed: Seed of the sampling; episode k's lidar seed is seed + k.
        workers: Background processes [1, 16].
    """

    episodes: int = 12
    height_range_m: tuple[float, float] = (0.25, 0.45)
    distance_range_m: tuple[float, float] = (3.0, 6.0)
    seed: int = 0
    workers: int = 2

    def __post_init__(self) -> None:
        for name, value, lo, hi in (
            ("episodes", self.episodes, 1, MAX_EPISODES),
            ("workers", self.workers, 1, MAX_WORKERS),
            ("seed", self.seed, 0, 2**31 - 1 - MAX_EPISODES),
        ):
            check_range(name, value, lo, hi)
            if int(value) != value:
                raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
        h0, h1 = self.height_range_m
        check_range("height min", h0, 0.05, 0.8)
        check_range("height max", h1, h0, 0.8)
        d0, d1 = self.distance_range_m
        check_range("distance min", d0, 1.0, 10.0)
        check_range("distance max", d1, d0, 10.0)

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """The map's bin edges: (heights, distances), fixed by the ranges, not the data."""
        h0, h1 = self.height_range_m
        d0, d1 = self.distance_range_m
        return (
            np.linspace(h0, max(h1, h0 + 1e-3), HEIGHT_BINS + 1),
            np.linspace(d0, max(d1, d0 + 1e-3), DISTANCE_BINS + 1),
        )


def sweep_settings(base: StudioSettings, request: SweepRequest) -> list[StudioSettings]:
    """Each episode's whole parameter set: the panels' with one sampled box and lidar seed.

    The box keeps the depth of the panels' first box; heights and distances are
    rounded to the millimetre so the panels show them exactly when one is replayed.
    """
    rng = np.random.default_rng(request.seed)
    depth = base.obstacles.obstacles[0].depth_m if base.obstacles.obstacles else 0.05
    start = base.robot.start_x_m
    out = []
    for k in range(request.episodes):
        h = round(float(rng.uniform(*request.height_range_m)), 3)
        d = round(float(rng.uniform(*request.distance_range_m)), 3)
        out.append(
            dataclasses.replace(
                base,
                obstacles=ObstacleSet((Obstacle(round(start + d, 3), h, depth),)),
                lidar=dataclasses.replace(base.lidar, seed=request.seed + k),
            )
        )
    return out


# ---------------------------------------------------------------------- the workers
_RUNNER: Any = None  # one LiveRunner per worker process: it keeps its jump planners
_CURRENT: StudioSettings | None = None


def studio_episode(task: tuple[int, StudioSettings]) -> dict:
    """Run one episode in a worker process as the Run view runs it; its summarised row.

    Args:
        task: (index in the sweep, the episode's parameters).
    """
    global _RUNNER, _CURRENT
    from sim.evaluate import summarise
    from studio.runner import LiveRunner, scenario_from_settings

    index, settings = task
    _CURRENT = settings
    try:
        if _RUNNER is None:
            _RUNNER = LiveRunner(lambda: _CURRENT)
            _RUNNER.set_rate(None)  # as fast as possible: nothing watches it
        if not _RUNNER.start():
            raise RuntimeError(_RUNNER.message)
        _RUNNER.wait(timeout_s=1800.0)
        rec = _RUNNER.record
        if rec is None or rec.result is None:
            raise RuntimeError((rec.error if rec else "") or "the run did not finish")
        row = summarise(rec.result)
    except Exception as err:  # the studio shows a crashed episode, it does not stop the sweep
        from sim.evaluate import _scenario_row

        try:
            scenario = _scenario_row(scenario_from_settings(settings)[0])
        except Exception:
            scenario = {"height_m": None, "distance_m": None, "seed": settings.lidar.seed}
        row = {"error": f"{type(err).__name__}: {err}", "scenario": scenario, "cleared": False}
    row["index"] = index
    return row


# ---------------------------------------------------------------------- results
@dataclass
class SweepResult:
    """One sweep of the tab: what was asked, each episode's settings, the rows so far.

    Attributes:
        request: The sampling.
        base: The panels' settings it was started with.
        tasks: Each episode's settings (what a replay loads into the panels).
        rows: Finished rows by episode index.
        finished: The sweep ended (all done, stopped, or failed).
        stopped: Stopped by the user before the end.
        error: Why the sweep itself failed ("" if it did not).
    """

    request: SweepRequest
    base: StudioSettings
    tasks: list[StudioSettings]
    rows: dict[int, dict] = field(default_factory=dict)
    finished: bool = False
    stopped: bool = False
    error: str = ""

    @property
    def cleared(self) -> int:
        """Episodes cleared so far."""
        return sum(bool(r.get("cleared")) for r in list(self.rows.values()))

    def ordered(self) -> list[dict]:
        """The finished rows, in episode order."""
        return [self.rows[k] for k in sorted(self.rows)]

    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        """(cleared, total) per (height, distance) cell of the map."""
        h_e, d_e = self.request.edges()
        rows = [r for r in self.ordered() if r["scenario"].get("height_m") is not None]
        return success_grid(rows, "distance_m", d_e, "height_m", h_e)

    def cell_of(self, row: dict) -> tuple[int, int]:
        """The (height, distance) cell of a row."""
        h_e, d_e = self.request.edges()
        s = row["scenario"]
        return bin_index(s["height_m"], h_e), bin_index(s["distance_m"], d_e)

    def pick(self, cell: tuple[int, int]) -> int | None:
        """The episode a click on a cell replays: its first failure, else its first episode."""
        inside = [r for r in self.ordered() if self.cell_of(r) == cell]
        failed = [r for r in inside if not r.get("cleared")]
        chosen = (failed or inside or [None])[0]
        return None if chosen is None else int(chosen["index"])


def changed_panels(a: StudioSettings, b: StudioSettings) -> list[str]:
    """The panels whose parameters differ between two sweeps' settings (the course aside)."""
    names = []
    for f in dataclasses.fields(StudioSettings):
        if f.name != "obstacles" and getattr(a, f.name) != getattr(b, f.name):
            names.append(f.name)
    return names


def _label(result: SweepResult, name: str) -> str:
    n = len(result.rows)
    return f"{name}: {result.cleared}/{n} cleared" + (
        "" if result.finished else f" ({n} of {len(result.tasks)})"
    )


def map_figure(results: list[tuple[str, SweepResult]]) -> Any:
    """The success map of each result side by side, with every finished episode marked."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    fig = make_subplots(
        rows=1,
        cols=max(1, len(results)),
        subplot_titles=[_label(r, name) for name, r in results] or ["no sweep yet"],
        shared_yaxes=True,
        horizontal_spacing=0.06,
    )
    for col, (name, result) in enumerate(results, 1):
        h_e, d_e = result.request.edges()
        cleared, total = result.grid()
        hm = heatmap(
            cleared,
            total,
            (d_e[:-1] + d_e[1:]) / 2,
            100 * (h_e[:-1] + h_e[1:]) / 2,
            f"{name} · height %{{y:.0f}} cm · start %{{x:.1f}} m",
            showscale=col == 1,
            opacity=0.85,
        )
        fig.add_trace(hm, row=1, col=col)
        rows = [r for r in result.ordered() if r["scenario"].get("height_m") is not None]
        for ok, symbol, colour in ((True, "circle", "#0b3d1a"), (False, "x", "#000000")):
            sel = [r for r in rows if bool(r.get("cleared")) == ok]
            fig.add_trace(
                go.Scatter(
                    x=[r["scenario"]["distance_m"] for r in sel],
                    y=[100 * r["scenario"]["height_m"] for r in sel],
                    mode="markers",
                    marker={"symbol": symbol, "size": 7, "color": colour},
                    text=[f"#{r['index']} {r.get('outcome', 'error')}" for r in sel],
                    hovertemplate="%{text}<extra></extra>",
                    showlegend=False,
                ),
                row=1,
                col=col,
            )
        fig.update_xaxes(title_text="start distance [m]", row=1, col=col)
    fig.update_yaxes(title_text="box height [cm]", row=1, col=1)
    fig.update_layout(margin={"l": 50, "r": 10, "t": 40, "b": 40})
    return fig
