"""Robustness tab: how often do the panels' settings clear a box, and where do they fail?

"Evaluate these settings" samples N courses of one box (height × start
distance, each with its own lidar seed) around the panels' current parameters
and runs them in background processes (:func:`sim.evaluate.iter_rows`, the
local backend, started with ``spawn`` because the studio runs threads). Each
worker runs an episode exactly as the Run view does (a
:class:`~studio.runner.LiveRunner` without pacing, kept per process with its
jump planners), so a replayed episode is the very episode of the map. The
success map (plotly, via viser's ``add_plotly``) fills as rows come in; viser
does not forward clicks on a plotly figure, so the map is also a grid of
viser buttons (one row per height bin, each button a distance bin with its
count): a click loads the cell's first failed episode (else its first
episode) into the panels and runs it in the Run view; "Replay this failure"
does the same for a failed episode picked in a list. "Keep as A" keeps a
result as the baseline: the next sweep (same seed, same courses) is drawn
beside it. See docs/design.md, "Sweeps".
"""

from __future__ import annotations

import html
import threading
from collections.abc import Callable
from typing import Any

import viser

from sim.evaluate import iter_rows
from studio.settings import StudioSettings
from studio.sweep import (
    DISTANCE_BINS,
    HEIGHT_BINS,
    MAX_EPISODES,
    MAX_WORKERS,
    SweepRequest,
    SweepResult,
    changed_panels,
    map_figure,
    studio_episode,
    sweep_settings,
)
from studio.view import on_group_click


# ---------------------------------------------------------------------- the panel
class RobustnessPanel:
    """The Robustness tab's widgets and its background sweep.

    Args:
        gui: Where to add the widgets (inside the tab).
        settings: Returns the panels' current parameters.
        apply: Shows a parameter set in every panel (a replay loads its episode so).
        replay: Starts a run of the panels' parameters in the Run view (True: started).
        stop_run: Stops the Run view's run, waiting up to the given seconds.
        start_method: The worker processes' start method ("spawn": the studio runs
            threads, and a forked copy of them could deadlock).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        settings: Callable[[], StudioSettings],
        apply: Callable[[StudioSettings], None],
        replay: Callable[[], bool],
        stop_run: Callable[[float], Any] | None = None,
        start_method: str = "spawn",
    ):
        self._settings, self._apply, self._replay = settings, apply, replay
        self._stop_run = stop_run or (lambda _t: None)
        self.start_method = start_method
        self.current: SweepResult | None = None
        self.baseline: SweepResult | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.RLock()
        self.message = ""
        d = SweepRequest()
        with gui.add_folder("Sweep"):
            self._episodes = gui.add_number("episodes", d.episodes, min=1, max=MAX_EPISODES, step=1)
            self._h = gui.add_vector2(
                "height min/max [cm]",
                tuple(100 * v for v in d.height_range_m),
                min=(5.0, 5.0), max=(80.0, 80.0), step=0.5,
                hint="Box heights, uniform in this range.",
            )  # fmt: skip
            self._d = gui.add_vector2(
                "start distance min/max [m]", d.distance_range_m,
                min=(1.0, 1.0), max=(10.0, 10.0), step=0.1,
                hint="From the robot's start to the box's near face, uniform in this range.",
            )  # fmt: skip
            self._seed = gui.add_number(
                "seed", d.seed, min=0, max=2**31 - 1 - MAX_EPISODES, step=1,
                hint="Sampling seed; episode k's lidar seed is seed + k. Keep it to compare.",
            )  # fmt: skip
            self._workers = gui.add_number("processes", d.workers, min=1, max=MAX_WORKERS, step=1)
            self._run = gui.add_button(
                "Evaluate these settings", icon=viser.Icon.CHART_DOTS, color="green",
                hint="Runs the episodes in background processes with every panel's parameters.",
            )  # fmt: skip
            self._stop_button = gui.add_button("Stop the sweep", icon=viser.Icon.PLAYER_STOP)
            self._progress = gui.add_progress_bar(0.0, animated=False)
            self._status = gui.add_html(self._status_html())
        self._plot = gui.add_plotly(map_figure([]), aspect=0.8)
        with gui.add_folder("Replay an episode"):
            gui.add_markdown("A cell's button replays its first failed episode (else its first).")
            self._grid = [  # one row of buttons per height bin, tallest first
                gui.add_button_group(f"row {i}", self._row_options(None, i))
                for i in reversed(range(HEIGHT_BINS))
            ]
            self._failures = gui.add_dropdown("failed episode", ("(none yet)",))
            self._replay_button = gui.add_button("Replay this failure", icon=viser.Icon.PLAYER_PLAY)
        with gui.add_folder("Compare"):
            self._keep = gui.add_button(
                "Keep as A (before)", icon=viser.Icon.PIN,
                hint="Keep it; the next sweep (same seed, same courses) is drawn beside it.",
            )  # fmt: skip
            self._clear = gui.add_button("Clear A", icon=viser.Icon.TRASH)
            self._compare = gui.add_markdown("")
        self._run.on_click(lambda _e: self.start())
        self._stop_button.on_click(lambda _e: self.stop_sweep())
        for group, i in zip(self._grid, reversed(range(HEIGHT_BINS)), strict=True):
            on_group_click(group, lambda _e, option, i=i: self._on_cell(i, option))
        self._replay_button.on_click(lambda _e: self._on_failure())
        self._keep.on_click(lambda _e: self.keep_as_baseline())
        self._clear.on_click(lambda _e: self.clear_baseline())
        self._refresh()

    # ------------------------------------------------------------------ reading the form
    def request(self) -> SweepRequest:
        """The sweep the widgets describe (ValueError naming a bad field)."""
        h0, h1 = (float(v) / 100.0 for v in self._h.value)
        d0, d1 = (float(v) for v in self._d.value)
        return SweepRequest(
            episodes=_integer("episodes", self._episodes.value),
            height_range_m=(h0, h1),
            distance_range_m=(d0, d1),
            seed=_integer("seed", self._seed.value),
            workers=_integer("processes", self._workers.value),
        )

    def set_request(self, request: SweepRequest) -> None:
        """Fill the form with a request (as a user would type it)."""
        self._episodes.value = request.episodes
        self._h.value = tuple(100.0 * v for v in request.height_range_m)
        self._d.value = tuple(request.distance_range_m)
        self._seed.value = request.seed
        self._workers.value = request.workers

    # ------------------------------------------------------------------ the sweep
    @property
    def running(self) -> bool:
        """A sweep is going."""
        t = self._thread
        return t is not None and t.is_alive()

    def start(self) -> bool:
        """Start a sweep of the panels' settings; refused (with a message) when one runs."""
        with self._lock:
            if self.running:
                self.message = "a sweep is going: stop it first"
                self._refresh()
                return False
            try:
                request = self.request()
                base = self._settings()
                tasks = sweep_settings(base, request)
            except (ValueError, TypeError) as err:
                self.message = f"cannot evaluate: {err}"
                self._refresh()
                return False
            self.current = SweepResult(request, base, tasks)
            self.message = ""
            self._stop.clear()
            self._thread = threading.Thread(
                target=self._sweep, args=(self.current,), name="robustness", daemon=True
            )
            self._thread.start()
            self._refresh()
            return True

    def _sweep(self, result: SweepResult) -> None:
        rows = iter_rows(
            list(enumerate(result.tasks)),
            result.request.workers,
            episode=studio_episode,
            start_method=self.start_method,
        )
        try:
            for row in rows:
                result.rows[int(row["index"])] = row
                self._refresh()
                if self._stop.is_set():
                    result.stopped = True
                    break
        except Exception as err:  # a broken pool: say so, the studio goes on
            result.error = f"{type(err).__name__}: {err}"
        finally:
            rows.close()  # stops the workers (those running finish their episode)
            result.finished = True
            self._refresh()

    def stop_sweep(self) -> None:
        """Stop the sweep after the episodes being run (what finished stays on the map)."""
        self._stop.set()

    def wait(self, timeout_s: float = 600.0) -> bool:
        """Block until the sweep ends (tests and scripts; never from a GUI callback)."""
        with self._lock:  # start() assigns and starts the thread under it: never half-made
            t = self._thread
        if t is not None:
            t.join(timeout_s)
        return not self.running

    def stop(self) -> None:
        """Stop the sweep when the studio stops."""
        self.stop_sweep()
        self.wait(30.0)

    # ------------------------------------------------------------------ compare
    def keep_as_baseline(self) -> None:
        """Keep the current result as A; the next sweep is drawn beside it."""
        with self._lock:
            if self.current is None:
                self.message = "no sweep to keep yet"
            else:
                self.baseline, self.current = self.current, None
                self.message = "A kept: change the settings and evaluate again"
            self._refresh()

    def clear_baseline(self) -> None:
        """Forget A."""
        with self._lock:
            self.baseline = None
            self._refresh()

    # ------------------------------------------------------------------ replay
    def shown(self) -> list[tuple[str, SweepResult]]:
        """The results on the map, left to right."""
        out = []
        if self.baseline is not None:
            out.append(("A", self.baseline))
        if self.current is not None:
            out.append(("B" if self.baseline is not None else "this sweep", self.current))
        return out

    def replay(self, index: int, which: SweepResult | None = None) -> bool:
        """Load episode ``index`` of a result into the panels and run it in the Run view."""
        result = which or self.current or self.baseline
        if result is None or not 0 <= index < len(result.tasks):
            self.message = f"no episode #{index} to replay"
            self._refresh()
            return False
        settings = result.tasks[index]
        self._stop_run(5.0)
        self._apply(settings)
        ok = bool(self._replay())
        ob = settings.obstacles.obstacles[0]
        start = settings.robot.start_x_m
        row = result.rows.get(index, {})
        self.message = (
            f"replaying #{index} ({row.get('outcome', 'not run yet')}): {100 * ob.height_m:.1f} cm "
            f"box {ob.distance_m - start:.3f} m ahead, lidar seed {settings.lidar.seed}; the "
            "panels now hold its settings"
            if ok
            else f"could not start the replay of #{index}"
        )
        self._refresh()
        return ok

    def click_cell(self, height_bin: int, distance_bin: int) -> bool:
        """A click on a map cell (0, 0: lowest, nearest): replays its pick."""
        target = self._cell_result()
        index = None if target is None else target.pick((height_bin, distance_bin))
        if index is None:
            self.message = "no episode in that cell yet"
            self._refresh()
            return False
        return self.replay(index, target)

    def _cell_result(self) -> SweepResult | None:
        return self.current or self.baseline

    def _on_cell(self, height_bin: int, option: str) -> None:
        options = self._row_options(self._cell_result(), height_bin)
        if option in options:
            self.click_cell(height_bin, options.index(option))

    def cells(self) -> dict[tuple[int, int], str]:
        """The map's buttons: (height bin, distance bin) → the button's text."""
        target = self._cell_result()
        return {
            (i, j): label
            for i in range(HEIGHT_BINS)
            for j, label in enumerate(self._row_options(target, i))
        }

    def _on_failure(self) -> None:
        value = str(self._failures.value)
        if value.startswith("#"):
            self.replay(int(value[1:].split(" ", 1)[0]), self._cell_result())

    def failures(self) -> tuple[str, ...]:
        """The failed-episode dropdown's options."""
        return tuple(o for o in self._failures.options if o.startswith("#"))

    # ------------------------------------------------------------------ drawing
    @staticmethod
    def _row_options(result: SweepResult | None, height_bin: int) -> tuple[str, ...]:
        """One row of the map's buttons: each distance bin's centre and its count."""
        request = result.request if result else SweepRequest()
        _, d_e = request.edges()
        cleared, total = result.grid() if result else (None, None)
        digits = 1 if d_e[1] - d_e[0] >= 0.2 else 3  # distinct labels for narrow bins
        out = []
        for j in range(DISTANCE_BINS):
            n = 0 if total is None else int(total[height_bin, j])
            ok = 0 if cleared is None else int(cleared[height_bin, j])
            centre = (d_e[j] + d_e[j + 1]) / 2
            out.append(f"{centre:.{digits}f} m " + (f"{ok}/{n}" if n else "·"))
        return tuple(out)

    def _status_html(self) -> str:
        result = self.current
        parts = []
        if result is None:
            parts.append("<b>● READY</b> — evaluate the panels' settings over many courses")
        else:
            n, total = len(result.rows), len(result.tasks)
            if result.error:
                state = f"<b style='color:#cf222e'>● FAILED</b> {html.escape(result.error)}"
            elif not result.finished:
                state = "<b style='color:#0969da'>● RUNNING</b>"
            elif result.stopped:
                state = "<b style='color:#9a6700'>● STOPPED</b>"
            else:
                state = "<b style='color:#1a7f37'>● DONE</b>"
            parts.append(f"{state} {n}/{total} episodes · {result.cleared} cleared")
            errors = [r["error"] for r in result.ordered() if "error" in r]
            if errors:
                parts.append(f"<small style='color:#cf222e'>{html.escape(errors[0])}</small>")
        if self.message:
            parts.append(f"<small>{html.escape(self.message)}</small>")
        return "<div id='cheetah-robustness'>" + "<br>".join(parts) + "</div>"

    def _refresh(self) -> None:
        with self._lock:
            result = self.current
            self._progress.value = (
                100.0 * len(result.rows) / len(result.tasks) if result and result.tasks else 0.0
            )
            self._status.content = self._status_html()
            self._plot.figure = map_figure(self.shown())
            target = self._cell_result()
            h_e, _ = (target.request if target else SweepRequest()).edges()
            for group, i in zip(self._grid, reversed(range(HEIGHT_BINS)), strict=True):
                options = self._row_options(target, i)
                if tuple(group.options) != options:
                    group.options = options
                label = f"{100 * h_e[i]:.0f}–{100 * h_e[i + 1]:.0f} cm"
                if group.label != label:
                    group.label = label
            failed = tuple(
                f"#{r['index']} {r.get('outcome', 'error')}: {100 * r['scenario']['height_m']:.1f} "
                f"cm at {r['scenario']['distance_m']:.2f} m"
                for r in (target.ordered() if target else [])
                if not r.get("cleared") and r["scenario"].get("height_m") is not None
            ) or ("(none yet)",)
            if tuple(self._failures.options) != failed:
                self._failures.options = failed
            self._compare.content = self._compare_text()

    def _compare_text(self) -> str:
        a, b = self.baseline, self.current
        if a is None:
            return "No A kept: the map shows this sweep only."
        if b is None:
            return f"A: {a.cleared}/{len(a.rows)} cleared. Change a panel and evaluate again."
        same = a.request == b.request
        diff = ", ".join(changed_panels(a.base, b.base)) or "nothing"
        return (
            f"A {a.cleared}/{len(a.rows)} → B {b.cleared}/{len(b.rows)} cleared; changed: "
            f"**{diff}**" + ("; the same courses" if same else "; **different courses**")
        )

    @property
    def status_text(self) -> str:
        """The status line's HTML."""
        return self._status.content


def _integer(name: str, value: Any) -> int:
    if isinstance(value, bool) or value is None or float(value) != int(float(value)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(float(value))
