"""Run panel: run / pause / step / reset, playback rate, camera follow, outcome, replay, files.

The panel only sends requests to the :class:`~studio.runner.LiveRunner`; none
of its callbacks waits for the simulation. The outcome banner, the stride
timeline (the paper's Fig. 9) and the applied-vs-planned jump forces are
refreshed from the streaming thread a few times a second.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import viser

from studio.datafiles import DataFolder
from studio.live import LiveStreamer
from studio.panels.presets import literal
from studio.panels.run_summary import banner_html, jump_forces, jump_start_time, timeline
from studio.plots import Chart
from studio.runner import (
    RATES,
    RUN_SUFFIX,
    Frame,
    LiveRunner,
    RunRecord,
)
from studio.settings import StudioSettings
from studio.view import on_group_click

FAST = "as fast as possible"
RUN_BUTTONS = ("Run", "Pause", "Step", "Reset")
RATE_LABELS = (*(f"{r:g}×" for r in RATES), FAST)
DEFAULT_SAVE = "last-run"
NONE_SAVED = "(no runs saved yet)"
REFRESH_S = 0.2  # banner and charts refresh period while a run streams


@dataclass(frozen=True)
class RunControls:
    """The run panel's settings.

    Attributes:
        rate: Playback rate × real time; None: as fast as possible.
        follow: Cameras follow the robot.
    """

    rate: float | None = 1.0
    follow: bool = True


def rate_from_label(label: str) -> float | None:
    """The playback rate of a dropdown label ("1×" → 1.0, "as fast as possible" → None)."""
    if label == FAST:
        return None
    if label not in RATE_LABELS:
        raise ValueError(f"rate must be one of {RATE_LABELS}, got {label!r}")
    return float(label.rstrip("×"))


class RunPanel:
    """The Run tab: controls, outcome banner, replay slider, save/load and the live charts.

    Args:
        gui: Where to add the widgets (inside the Run tab).
        runner: The simulation runner.
        streamer: The thread that draws the runner's frames.
        on_show: Called with True when a run starts being shown, False on reset.
        folder: The data folder runs are saved to and loaded from.
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        runner: LiveRunner,
        streamer: LiveStreamer,
        on_show: Callable[[bool], None] | None = None,
        folder: DataFolder | None = None,
    ):
        self.runner, self.streamer = runner, streamer
        self.folder = folder or DataFolder()
        self._on_show = on_show or (lambda _shown: None)
        self.controls = RunControls()
        self._banner = gui.add_html(banner_html(None, runner, None))
        # One row of buttons under the status line (docs/design.md, "Studio view").
        self._buttons = gui.add_button_group(
            "run", RUN_BUTTONS,
            hint="Run the course in MuJoCo · Pause/Resume · Step one stride · Reset (stop).",
        )  # fmt: skip
        on_group_click(self._buttons, lambda _e, option: self.press(option))
        self._rate = gui.add_dropdown(
            "playback rate", RATE_LABELS, initial_value="1×",
            hint="Simulated time per wall second; 'as fast as possible' does not wait.",
        )  # fmt: skip
        self._follow = gui.add_checkbox(
            "camera follows", initial_value=True,
            hint="Keep the robot and the next box in the view while a run streams.",
        )  # fmt: skip
        self._rate.on_update(lambda _e: self._apply_rate())
        self._follow.on_update(lambda _e: self._apply_follow())
        self.planning: Callable[[], bool] = lambda: False  # the workbench is planning
        self._stale: str | None = None  # the edited-away run's outcome
        streamer.follow = lambda: self.controls.follow
        streamer.on_frame = self._on_frame
        streamer.on_idle = self._on_idle
        self._last_refresh = 0.0
        self._charted: tuple[int, int] = (-1, -1)
        self._finished_shown: RunRecord | None = None
        self._lock = threading.Lock()
        self._pending = False  # a refresh was asked for while the lock was held
        self._tab_built = False

    def build_tab(self, gui: viser.GuiApi) -> None:
        """Add the replay, file and chart widgets (call inside the tab that should hold them)."""
        with gui.add_folder("Replay"):
            self._slider = gui.add_slider(
                "replay time [s]", min=0.0, max=1.0, step=0.01, initial_value=0.0,
                disabled=True, hint="Scrub the last run (after it ended).",
            )  # fmt: skip
            self._path = gui.add_text(
                "run name", initial_value=DEFAULT_SAVE,
                hint=f"A file name in the data folder ({RUN_SUFFIX} added).",
            )  # fmt: skip
            self._files = gui.add_dropdown(
                "saved runs", options=(NONE_SAVED,), hint="Pick one to fill in the name."
            )
            self._save = gui.add_button("Save run (.npz)", icon=viser.Icon.DEVICE_FLOPPY)
            self._load = gui.add_button("Load run", icon=viser.Icon.FOLDER_OPEN)
            self._file_msg = gui.add_markdown("")
        self._build_timeline(gui)
        self._build_jump_forces(gui)
        self._slider.on_update(lambda _e: self._scrub())
        self._save.on_click(lambda _e: self.save(self._path.value))
        self._load.on_click(lambda _e: self.load(self._path.value))
        self._files.on_update(self._on_pick)
        self._tab_built = True
        self.refresh_files()

    def _build_timeline(self, gui: viser.GuiApi) -> None:
        """The stride timeline's charts (the paper's Fig. 9), scrubbing the replay."""
        scrub = self.replay_at
        with gui.add_folder("Stride timeline (Fig. 9)"):
            gui.add_markdown(
                "<small>Per stride at its front touchdown; the grey line is the replay "
                "time (one cursor for the 3-D view and every chart).</small>"
            )
            self.chart_perception = Chart(
                gui, "run-detection", "detection",
                series=(
                    {"label": "t [s]"},
                    {"label": "distance d [m]", "stroke": "#1f77b4", "width": 2},
                    {"label": "height h [m]", "stroke": "#d62728", "width": 2, "scale": "h"},
                ),
                axes=(
                    {"label": "time [s]"},
                    {"label": "distance d [m]"},
                    {"label": "height h [m]", "scale": "h", "side": 1,
                     "grid": {"show": False}},
                ),
                spans={"y": 1.0, "h": 0.1}, floors={"y": 0.0, "h": 0.0},
                on_scrub=scrub, empty="No run yet.",
            )  # fmt: skip
            self.chart_speed = Chart(
                gui, "run-speed", "speed",
                series=(
                    {"label": "t [s]"},
                    {"label": "speed [m/s]", "stroke": "#333333", "width": 2},
                    {"label": "command [m/s]", "stroke": "#2ca02c", "width": 2},
                ),
                axes=({"label": "time [s]"}, {"label": "speed [m/s]"}),
                spans={"y": 0.5}, floors={"y": 0.0}, on_scrub=scrub, empty="No run yet.",
            )  # fmt: skip
            self.chart_horizon = Chart(
                gui, "run-approach", "approach decisions",
                series=(
                    {"label": "t [s]"},
                    {"label": "N* [strides] (0: no plan)", "stroke": "#ff7f0e", "width": 2},
                    {"label": "Δv* [m/s]", "stroke": "#9467bd", "width": 2, "scale": "dv"},
                ),
                axes=(
                    {"label": "time [s]"},
                    {"label": "N* [strides]"},
                    {"label": "Δv* [m/s]", "scale": "dv", "side": 1,
                     "grid": {"show": False}},
                ),
                spans={"y": 4.0, "dv": 0.2}, floors={"y": 0.0},
                on_scrub=scrub, empty="No run yet.",
            )  # fmt: skip
            self.chart_solve = Chart(
                gui, "run-solve-times", "solve times",
                series=(
                    {"label": "t [s]"},
                    {"label": "jump NLP [ms]", "stroke": "#d62728", "width": 2},
                    {"label": "approach MPC [ms]", "stroke": "#1f77b4", "width": 2},
                ),
                axes=({"label": "time [s]"}, {"label": "solve time [ms]"}),
                spans={"y": 5.0}, floors={"y": 0.0}, on_scrub=scrub, empty="No run yet.",
            )  # fmt: skip

    def _build_jump_forces(self, gui: viser.GuiApi) -> None:
        """The chart of the forces applied in MuJoCo against the planned ones."""
        with gui.add_folder("Jump forces: applied vs planned"):
            self._force_note = gui.add_markdown("No jump executed yet.")
            self.chart_forces = Chart(
                gui, "run-jump-forces", "jump forces",
                series=(
                    {"label": "t [s]"},
                    {"label": "Fx front [N]", "stroke": "#1f77b480", "width": 3},
                    {"label": "Fz front [N]", "stroke": "#d6272880", "width": 3},
                    {"label": "Fx hind [N]", "stroke": "#2ca02c80", "width": 3},
                    {"label": "Fz hind [N]", "stroke": "#ff7f0e80", "width": 3},
                    {"label": "plan Fx front [N]", "stroke": "#1f77b4", "width": 2, "dash": [3, 5]},
                    {"label": "plan Fz front [N]", "stroke": "#d62728", "width": 2, "dash": [3, 5]},
                    {"label": "plan Fx hind [N]", "stroke": "#2ca02c", "width": 2, "dash": [3, 5]},
                    {"label": "plan Fz hind [N]", "stroke": "#ff7f0e", "width": 2, "dash": [3, 5]},
                ),
                axes=(
                    {"label": "time in the jump stride [s]"},
                    {"label": "force [N]"},
                ),
                spans={"y": 100.0}, aspect=1.6, empty="No jump executed yet.",
                on_scrub=lambda t: self.replay_at(t + self._jump_t0),
            )  # fmt: skip
        self._jump_t0 = 0.0  # run time of the shown jump stride's start

    # ------------------------------------------------------------------ actions
    def press(self, button: str) -> None:
        """Act on a run button, as a click does ("Run", "Pause"/"Resume", "Step", "Reset")."""
        if button == "Run":
            self.run()
        elif button in ("Pause", "Resume"):
            self.toggle_pause()
        elif button == "Step":
            self.step()
        elif button == "Reset":
            self.reset()
        else:
            raise ValueError(f"run button must be one of {RUN_BUTTONS} or 'Resume', got {button!r}")

    def _set_pause_label(self, label: str) -> None:
        options = ("Run", label, "Step", "Reset")
        if tuple(self._buttons.options) != options:
            self._buttons.options = options

    @property
    def pause_label(self) -> str:
        """What the pause button says now ("Pause" or "Resume")."""
        return str(self._buttons.options[1])

    def scene_edited(self) -> bool:
        """A panel changed: a finished run shown no longer matches the scene; clear it.

        A running run takes the change from its next stride, so it stays.

        Returns:
            Whether a shown run was cleared.
        """
        rec = self.runner.record
        if rec is None or self.runner.running or self._stale is not None:
            return False
        summary = rec.summary or {}
        self._stale = str(summary.get("outcome") or ("stopped" if rec.stopped else "ended"))
        self._on_show(False)
        self.refresh(force=True)
        return True

    @property
    def stale(self) -> bool:
        """The shown run was cleared by an edit of the scene."""
        return self._stale is not None

    def run(self) -> bool:
        """Start a run with the current panels (refused with a message while one runs)."""
        ok = self.runner.start()
        if ok:
            self._stale = None
            self.streamer.live = True
            self._disable_replay()
            self._set_pause_label("Pause")
            self._finished_shown = None
            self._on_show(True)
        self.refresh(force=True)
        return ok

    def toggle_pause(self) -> None:
        """Pause a running simulation, or resume a paused one."""
        if not self.runner.running:
            return
        if self.runner.paused:
            self.runner.resume()
            self._set_pause_label("Pause")
        else:
            self.runner.pause()
            self._set_pause_label("Resume")
        self.refresh(force=True)

    def step(self) -> None:
        """Run one stride, then pause (starts a paused run when none is going)."""
        started = not self.runner.running
        self.runner.step_stride()
        if started and self.runner.running:
            self._stale = None
            self.streamer.live = True
            self._disable_replay()
            self._finished_shown = None
            self._on_show(True)
        self._set_pause_label("Resume")
        self.refresh(force=True)

    def reset(self) -> None:
        """Stop the run (without waiting for it) and hide it."""
        self.runner.stop()
        self.runner.message = ""
        self._set_pause_label("Pause")
        self._disable_replay()
        self.streamer.live = True
        self._on_show(False)
        self.refresh(force=True)

    def _disable_replay(self) -> None:
        if self._tab_built:
            self._slider.disabled = True

    def _apply_rate(self) -> None:
        rate = rate_from_label(self._rate.value)
        self.controls = RunControls(rate, self.controls.follow)
        self.runner.set_rate(rate)

    def _apply_follow(self) -> None:
        self.controls = RunControls(self.controls.rate, bool(self._follow.value))

    def set_rate(self, label: str) -> None:
        """Choose a playback rate by its label, as the dropdown does."""
        rate_from_label(label)
        self._rate.value = label
        self._apply_rate()

    def _scrub(self) -> None:
        rec = self.runner.record
        if self.runner.running or rec is None or not rec.frames:
            return
        frame = rec.frame_at(float(self._slider.value))
        if frame is not None:
            if self._stale is not None:  # scrubbing an edited-away run shows it again
                self._stale = None
                self._on_show(True)
            self.set_cursor(frame.time_s)
            self.streamer.live = False
            self.streamer.show(frame, rec)
            self.refresh(force=True)

    @property
    def charts(self) -> tuple[Chart, ...]:
        """The Run tab's charts (each with the time cursor's marker)."""
        if not self._tab_built:
            return ()
        return (
            self.chart_perception, self.chart_speed, self.chart_horizon, self.chart_solve,
            self.chart_forces,
        )  # fmt: skip

    def set_cursor(self, t_s: float) -> None:
        """Put every chart's time marker at a run time (the jump chart: in its stride)."""
        for chart in self.charts[:4]:
            chart.set_cursor(t_s)
        if self._tab_built:
            self.chart_forces.set_cursor(t_s - self._jump_t0)

    @property
    def replay_ready(self) -> bool:
        """The last run has ended and its replay is set up (the slider can scrub it)."""
        rec = self.runner.record
        return rec is not None and not self.runner.running and self._finished_shown is rec

    @property
    def replay_time(self) -> float:
        """The replay slider's time [s]."""
        return float(self._slider.value)

    def replay_at(self, t_s: float) -> None:
        """Move the replay slider, as a user would."""
        if not self._tab_built:
            raise ValueError("the replay slider is not built (build_tab)")
        self._slider.value = float(np.clip(t_s, self._slider.min, self._slider.max))
        self._scrub()

    @property
    def file_message(self) -> str:
        """The last save/load message."""
        return self._file_msg.content if self._tab_built else ""

    @property
    def listed(self) -> tuple[str, ...]:
        """The saved runs the dropdown offers."""
        return tuple(o for o in self._files.options if o != NONE_SAVED)

    def refresh_files(self) -> None:
        """Re-read the data folder's runs into the dropdown."""
        try:
            names = self.folder.names(RUN_SUFFIX)
        except ValueError:
            names = []
        options = tuple(names) or (NONE_SAVED,)
        if tuple(self._files.options) != options:
            self._files.options = options

    def _on_pick(self, _event: object) -> None:
        if self._files.value != NONE_SAVED:
            self._path.value = self._files.value.removesuffix(RUN_SUFFIX)

    def save(self, name: str) -> Path | None:
        """Save the last run as ``name`` in the data folder; reports in the panel."""
        try:
            out = self.runner.save_to(self.folder, name)
        except ValueError as err:  # DataFileError too
            self._file_msg.content = f"**⚠ not saved:** {literal(str(err))}"
            return None
        self._file_msg.content = f"saved {literal(out.name)} in the data folder"
        self.refresh_files()
        return out

    def load(self, name: str) -> RunRecord | None:
        """Load a saved run of the data folder and show its end (scrub it with the slider).

        Any failure says why in the panel and leaves the shown run as it was.
        """
        try:
            rec = self.runner.load_from(self.folder, name)
        except ValueError as err:  # DataFileError and RunFileError too
            self._file_msg.content = f"**⚠ not loaded:** {literal(str(err))}"
            self.refresh_files()
            return None
        self._file_msg.content = f"loaded {literal(name)}: {len(rec.frames)} frames"
        self._on_show(True)
        self._finish(rec)
        self.refresh_files()
        return rec

    # ------------------------------------------------------------------ refresh
    def _on_frame(self, frame: Frame) -> None:
        self.refresh()

    def _on_idle(self) -> None:
        rec = self.runner.record
        if rec is not None and not self.runner.running and self._finished_shown is not rec:
            self.refresh(force=True)
        else:
            self.refresh()  # paused, or building the NLP: the banner still says so

    def refresh(self, force: bool = False) -> None:
        """Update the banner and charts (throttled unless forced).

        A refresh asked for while another thread is refreshing is not lost: that thread
        renders once more when it is done (a forced one carries a change, such as "a run
        is already going", that the next frame might not bring).
        """
        now = time.perf_counter()
        if not force and now - self._last_refresh < REFRESH_S:
            return
        self._pending = True
        while self._pending:
            if not self._lock.acquire(blocking=False):
                return  # the thread refreshing now sees _pending and renders again
            try:
                self._pending = False
                self._last_refresh = now
                self._render()
            finally:
                self._lock.release()

    def _render(self) -> None:
        rec = self.runner.record
        frame = self.streamer.view.last_frame if rec is not None else None
        content = banner_html(rec, self.runner, frame, self.planning(), self._stale)
        if content != self._banner.content:
            self._banner.content = content
        if rec is not None:
            self._update_charts(rec)
            if frame is not None and self.runner.running:
                self.set_cursor(frame.time_s)
            ended = not self.runner.running and self._finished_shown is not rec
            if ended and rec.frames and not rec.stopped:
                self._finish(rec)
            elif ended:
                self._finished_shown = rec

    def _finish(self, rec: RunRecord) -> None:
        """A run ended (or was loaded): enable the replay at its last frame."""
        self._finished_shown = rec
        self._set_pause_label("Pause")
        if self._tab_built:
            end = round(rec.frames[-1].time_s, 2)
            self._slider.max = max(end, 0.01)
            self._slider.value = self._slider.max
            self._slider.disabled = False
        self.streamer.live = False
        self.streamer.show(rec.frames[-1], rec)
        self._stale = None
        self._banner.content = banner_html(rec, self.runner, rec.frames[-1])
        self._update_charts(rec, force=True)
        self.set_cursor(rec.frames[-1].time_s)

    def _update_charts(self, rec: RunRecord, force: bool = False) -> None:
        if not self._tab_built:
            return
        key = (id(rec), len(rec.strides))
        if key == self._charted and not force:
            return
        self._charted = key
        if not rec.strides:
            return
        s = timeline(rec)
        if len(s["t_det"]) >= 2:
            self.chart_perception.set_data((s["t_det"], s["d"], s["h"]))
        self.chart_speed.set_data((s["t"], s["v"], s["cmd"]))
        self.chart_horizon.set_data((s["t"], s["n"], s["dv"]))
        self.chart_solve.set_data((s["t"], s["jump_ms"], s["approach_ms"]))
        forces = jump_forces(rec)
        if forces is not None:
            self._jump_t0 = jump_start_time(rec) or 0.0
            self.chart_forces.set_data(forces)
            self._force_note.content = (
                "Solid (pale): ground forces measured in MuJoCo per leg pair (the robot's "
                "momentum change; touchdown impacts included); dashed: the jump plan."
            )

    @property
    def banner_text(self) -> str:
        """The banner's HTML."""
        return self._banner.content


class LiveSession:
    """The live simulation wired into a studio: runner, scene stream and the Run panel.

    Args:
        server: The studio's viser server.
        gui: Where the run controls go (above the tabs, so they are always at hand).
        settings: Returns the panels' current parameters.
        workbench_scene: The planning workbench's scene (its posed robot is hidden
            while a run is shown).
        fps: Frames per second of wall time streamed at most.
        folder: The data folder runs are saved to and loaded from.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        gui: viser.GuiApi,
        settings: Callable[[], StudioSettings],
        workbench_scene: Any = None,
        fps: float = 40.0,
        folder: DataFolder | None = None,
    ):
        from studio.live import LiveView, hide_plan_robot

        self.runner = LiveRunner(settings)
        self.view = LiveView(server.scene)
        self.streamer = LiveStreamer(server, self.runner, self.view, fps=fps)

        def show(shown: bool) -> None:
            if workbench_scene is not None:
                workbench_scene.suppressed = shown
                hide_plan_robot(workbench_scene, shown)
                if not shown:  # back to the workbench: its layer toggles hold again
                    workbench_scene.apply_layers()
            self.view.set_visible(shown)

        self.panel = RunPanel(gui, self.runner, self.streamer, on_show=show, folder=folder)

    def set_layers(self, layers: dict[str, bool], beam_step: int) -> None:
        """Apply the View panel's toggles to the run view (and redraw a replayed frame)."""
        self.view.set_layers(layers, beam_step)
        rec, frame = self.runner.record, self.view.last_frame
        if rec is not None and frame is not None and not self.runner.running:
            if not self.panel.stale:
                self.streamer.show(frame, rec)

    def build_tab(self, gui: viser.GuiApi) -> None:
        """Add the replay and the charts (inside the Run tab)."""
        self.panel.build_tab(gui)

    def stop(self) -> None:
        """Stop the run and the stream."""
        self.runner.stop(timeout_s=5.0)
        self.streamer.stop()
