"""The Cheetah Jump Studio: a viser server with the planning workbench.

``StudioApp`` builds the GUI (one panel per parameter set, in tabs), the
scene and the charts, and replans in a background worker whenever a panel
changes: debounced, latest value wins, never a queue of stale solves. The
status line reports feasibility, N*, each solver's status and solve time;
an infeasible setting turns it red with the reason and keeps the last
feasible plan drawn in grey.
"""

from __future__ import annotations

import html
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import viser

from planner.approach import approach_map
from studio.datafiles import DEFAULT_DATA_DIR, DataFolder
from studio.guard import (
    HandshakeGuard,
    InputFilter,
    guarded_server,
    is_loopback,
    new_token,
    public_address,
)
from studio.panels import (
    ApproachPanel,
    ComputePanel,
    JumpPanel,
    LidarPanel,
    ObstaclesPanel,
    PresetsPanel,
    RobotStatePanel,
    ShapesPanel,
)
from studio.panels.lidar import LidarPanelParams
from studio.panels.robustness import RobustnessPanel
from studio.panels.run import LiveSession
from studio.planning import (
    StudioPlan,
    compute_plan,
    jump_planner_ready,
    prepare_jump_planner,
    warm_bounds,
)
from studio.plots import PlotsPanel, map_grids
from studio.replan import Job, LatestValueWorker, describe
from studio.scene import StudioScene, display_trajectory
from studio.settings import ApproachSettings, StudioSettings
from studio.view import DEFAULT_REGION, CameraRig, ViewPanel, frame_region, lidar_step

DEFAULT_HOST = "127.0.0.1"
# Tabs on one row (scrolling sideways when they do not fit) and tighter run controls.
COMPACT_CSS = (
    "<style>[role=tablist]{flex-wrap:nowrap!important;overflow-x:auto;scrollbar-width:thin}"
    "[role=tab]{padding:5px 6px!important;font-size:0.8em!important;flex:0 0 auto!important;"
    "min-width:0!important}[role=tab] svg{display:none}</style>"
)
PANEL_WIDTH_PX = 400
DEFAULT_PORT = 8080


@dataclass(frozen=True)
class PublishedPlan:
    """A plan as it was sent to the browser.

    Attributes:
        seq: Sequence number of the parameter change it answers.
        plan: The plan.
        latency_s: From the parameter change (submit) to the drawing messages queued.
    """

    seq: int
    plan: StudioPlan
    latency_s: float


def _fmt_ms(seconds: float | None) -> str:
    return "–" if seconds is None else f"{1e3 * seconds:.1f} ms"


def status_html(plan: StudioPlan, seq: int, showing_last: bool) -> str:
    """The status line of a plan: feasibility, N*, solver statuses and times."""
    if plan.jump_pending:
        head = "<b style='color:#9a6700'>● PLANNING THE JUMP…</b>"
    elif plan.feasible:
        head = "<b style='color:#1a7f37'>● FEASIBLE</b>"
    else:
        head = "<b style='color:#cf222e'>● INFEASIBLE</b>"
    parts = [head]
    n_star = plan.n_star
    if plan.approach is not None:
        parts.append(f"N* = {n_star}" if n_star is not None else "N* = –")
    if plan.d0_m is not None:
        parts.append(f"d0 = {plan.d0_m:.2f} m ({plan.d0_source})")
    parts.append(f"v0 = {plan.settings.robot.speed_mps:.2f} m/s")
    lines = [" · ".join(parts)]
    if not plan.feasible:
        lines.append(f"<span style='color:#cf222e'>{html.escape(plan.reason)}</span>")
        if showing_last:
            lines.append("<span style='color:#777'>grey: the last feasible plan</span>")
    solver = []
    t = plan.timings_s
    if plan.approach is not None:
        ok = "solved" if plan.approach.feasible else "infeasible"
        solver.append(f"approach PIQP: {ok}, {_fmt_ms(t.get('approach'))}")
    if plan.jump is not None:
        its = getattr(plan.jump, "iterations", None)
        its = f", {its} it" if its is not None else ""
        name = getattr(plan.settings.jump, "solver", "NLP")
        clearance = getattr(plan.jump, "clearance_m", None)
        gap = (
            f", clearance {100 * clearance:.1f} cm"
            if plan.jump.success and clearance is not None and np.isfinite(clearance)
            else ""
        )
        solver.append(
            f"jump {name}: {html.escape(str(plan.jump.status))}, {_fmt_ms(t.get('jump'))}{its}{gap}"
        )
    if plan.scan is not None:
        solver.append(f"perception {_fmt_ms(t.get('perception'))}")
    solver.append(f"total {_fmt_ms(plan.total_time_s)} · plan #{seq}")
    lines.append("<small>" + " · ".join(solver) + "</small>")
    if plan.feasible:
        lines.append(f"<small style='color:#555'>{html.escape(plan.reason)}</small>")
    return "<div id='cheetah-status' style='font-size:0.85em;line-height:1.35'>" + (
        "<br>".join(lines) + "</div>"
    )


class StudioApp:
    """The running studio: server, panels, scene, charts and the replanning workers.

    Args:
        host: Interface to bind (127.0.0.1: this machine only).
        port: Port to ask for; viser takes the next free one when it is busy.
        debounce_s: Quiet time after a change before replanning.
        settings: Initial parameters (the robot's defaults when None).
        data_dir: The folder every preset and run is read from and written to.
        token: Required of every connection (None: none on loopback, a new random one
            on any other interface).
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        debounce_s: float = 0.01,
        settings: StudioSettings | None = None,
        data_dir: str | Path = DEFAULT_DATA_DIR,
        token: str | None = None,
    ):
        self.requested_port = port
        self.data = DataFolder(data_dir)
        if token is None and not is_loopback(host):
            token = new_token()
        self.guard = HandshakeGuard(host, token=token)
        self.server = guarded_server(
            self.guard, host=host, port=port, label="Cheetah Jump Studio", verbose=False
        )
        self.inputs = InputFilter()
        self.inputs.install(self.server)
        self._lock = threading.RLock()
        self._submit_lock = threading.Lock()
        # Latencies only: keeping every published plan grew the memory by ~15 MB a minute
        # under a storm of edits (bench/soak_studio.py).
        self._latencies_s: list[float] = []
        self._first_response_s: list[float] = []
        self._last: PublishedPlan | None = None
        self._last_feasible: StudioPlan | None = None
        self._map_params: object = None
        settings = settings or StudioSettings()
        self._build_panel(settings)
        self._set_first_view()
        self._start_workers(settings, debounce_s)

    def _build_panel(self, settings: StudioSettings) -> None:
        """The side panel: status, run controls and the tabs of every panel."""
        gui = self.server.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        # Docked beside the canvas, the panel covers none of the 3-D view; tabs on one row.
        gui.main_panel.dock_right()
        gui.main_panel.set_width(PANEL_WIDTH_PX)
        gui.add_html(COMPACT_CSS)
        self._status = gui.add_html("<div id='cheetah-status'>planning…</div>")
        self.scene = StudioScene(self.server.scene)
        self.plots = PlotsPanel()
        # Live MuJoCo run (issue 9): controls above the tabs, replay and charts in "Run".
        self.live = LiveSession(
            self.server, gui, lambda: self.settings, self.scene, folder=self.data
        )
        self._build_tabs(gui, settings)
        self._follow_if_robot_box(settings)
        self._time.on_update(lambda _e: self._on_plan_time())

    def _build_tabs(self, gui: viser.GuiApi, settings: StudioSettings) -> None:
        """One tab per panel, each showing ``settings``."""
        tabs = gui.add_tab_group()
        with tabs.add_tab("Scene", viser.Icon.ROAD):
            self.obstacles = ObstaclesPanel(
                gui, self.server.scene, self._on_change, settings.obstacles
            )
            self.robot = RobotStatePanel(gui, self._on_speed_change, settings.robot)
            with gui.add_folder("View"):
                self._time = gui.add_slider(
                    "plan time [s]",
                    min=0.0,
                    max=0.33,
                    step=0.005,
                    initial_value=0.0,
                    hint="Scrub the planned robot pose along the jump (or the nominal stride).",
                )
                # Camera buttons, overlay toggles and the legend (docs/design.md, "Studio view").
                self.camera = CameraRig(self.server, self._course)
                self.view = ViewPanel(gui, self.camera, self._on_layers)
                self.live.streamer.frame_camera = self.camera.follow
        with tabs.add_tab("Approach", viser.Icon.ROUTE):
            self.approach = ApproachPanel(gui, self._on_change, settings.approach)
            self.plots.build_approach(gui)
        with tabs.add_tab("Jump", viser.Icon.JUMP_ROPE):
            self.jump = JumpPanel(gui, self._on_change, settings.jump)
            self.plots.build_forces(gui, on_scrub=self.set_plan_time)
        with tabs.add_tab("Shapes", viser.Icon.WAVE_SINE):
            self.shapes = ShapesPanel(gui, self._on_change, settings.shapes)
        with tabs.add_tab("Lidar", viser.Icon.RADAR):
            self.lidar = LidarPanel(
                gui, self._on_change, LidarPanelParams(settings.lidar, settings.perception)
            )
        with tabs.add_tab("Presets", viser.Icon.DEVICE_FLOPPY):
            self.presets = PresetsPanel(gui, lambda: self.settings, self.apply_settings, self.data)
        with tabs.add_tab("Run", viser.Icon.PLAYER_PLAY):
            self.compute = ComputePanel(gui, self._on_change, settings.compute)
            self.live.build_tab(gui)
        with tabs.add_tab("Robustness", viser.Icon.CHART_DOTS):
            self.robustness = RobustnessPanel(
                gui, lambda: self.settings, self.apply_settings, self.live.panel.run,
                self.live.runner.stop,
            )  # fmt: skip

    def _set_first_view(self) -> None:
        """Z up, and the camera a new tab starts with."""
        self.server.scene.set_up_direction("+z")
        # The first view: the start and a box 4 m ahead (CameraRig.reset's framing).
        first = frame_region(DEFAULT_REGION, side=False)
        self.server.initial_camera.fov = first.fov_rad
        self.server.initial_camera.position = first.position
        self.server.initial_camera.look_at = first.look_at

    def _start_workers(self, settings: StudioSettings, debounce_s: float) -> None:
        """The replanning and N* map workers, the first plan and the bounds' warm-up."""
        self.worker: LatestValueWorker[StudioSettings, StudioPlan] = LatestValueWorker(
            self._compute, self._publish, self._on_error, debounce_s, name="replan"
        )
        self.map_worker: LatestValueWorker[ApproachSettings, np.ndarray] = LatestValueWorker(
            self._compute_map, self._publish_map, self._on_map_error, 0.3, name="n-star-map"
        )
        self.live.panel.planning = self.planning
        self.server.on_client_disconnect(self._forget_client)
        self._on_change()
        # The approach ends in its goal box, so the jump starts at a speed in v_F: find
        # the orbits the jump start is interpolated from now, not during the first edits.
        threading.Thread(
            target=warm_bounds,
            args=(settings.shapes, *settings.approach.params.goal_speed_mps),
            name="warm-bounds",
            daemon=True,
        ).start()

    # ------------------------------------------------------------------ settings
    @property
    def settings(self) -> StudioSettings:
        """The whole parameter set as the panels hold it now."""
        lidar = self.lidar.params
        return StudioSettings(
            obstacles=self.obstacles.params,
            robot=self.robot.params,
            approach=self.approach.params,
            jump=self.jump.params,
            shapes=self.shapes.params,
            lidar=lidar.lidar,
            perception=lidar.perception,
            compute=self.compute.params,
        )

    def apply_settings(self, settings: StudioSettings) -> None:
        """Show a parameter set in every panel, then replan once."""
        self.obstacles.set_params(settings.obstacles)
        self.robot.set_params(settings.robot)
        self.approach.set_params(settings.approach)
        self.jump.set_params(settings.jump)
        self.shapes.set_params(settings.shapes)
        self.lidar.set_params(LidarPanelParams(settings.lidar, settings.perception))
        self.compute.set_params(settings.compute)
        self._follow_if_robot_box(settings)
        self._on_change()

    def _follow_if_robot_box(self, settings: StudioSettings) -> None:
        """A shown goal box is kept as it is; it follows v0 only if it is the robot's there."""
        speed = settings.robot.speed_mps
        self.approach.set_follow(ApproachPanel.is_robot_box(settings.approach.params, speed))

    def _on_speed_change(self) -> None:
        """v0 changed: the approach's goal box follows it (unless set by hand), then replan."""
        self.approach.follow_speed(self.robot.params.speed_mps)
        self._on_change()

    def _forget_client(self, client: viser.ClientHandle) -> None:
        """A tab left: drop its enlarged charts and its camera framing."""
        for chart in (self.plots.forces, self.plots.approach, *self.live.panel.charts):
            chart.close(client.client_id)
        self.camera.applied.pop(client.client_id, None)

    def planning(self) -> bool:
        """The newest parameter change is not planned and shown yet."""
        last = self._last
        return last is None or last.seq < self.worker.latest_seq

    def _course(self) -> tuple[float, list[tuple[float, float, float]]]:
        """The start x and the (near, far, height) of each box, for the camera."""
        settings = self.settings
        boxes = [(o.distance_m, o.far_face_m, o.height_m) for o in settings.obstacles.obstacles]
        return settings.robot.start_x_m, boxes

    def _on_layers(self, layers: dict[str, bool], lidar_mode: str) -> None:
        """Apply the View panel's overlay toggles to the workbench and the run view."""
        with self._lock:
            self.scene.set_layers(layers, lidar_mode)
            last = self._last
            if last is not None:  # the fan is drawn from the plan: redraw it
                self.scene.draw_plan(last.plan, "/plan", paths=last.plan.feasible)
                self.scene.apply_layers()
        self.live.set_layers(layers, lidar_step(lidar_mode))

    def _on_change(self) -> None:
        if self.live.panel.scene_edited():
            self.camera.fit_course()  # back from where the run's camera followed the robot
        # Read and submit as one step: two panels' callbacks racing here must not
        # submit their snapshots out of order (the worker keeps the last one submitted).
        with self._submit_lock:
            settings = self.settings
            self.worker.submit(settings)
            if settings.approach != self._map_params:
                self._map_params = settings.approach
                self.map_worker.submit(settings.approach)

    # ------------------------------------------------------------------ results
    @property
    def url(self) -> str:
        """The address actually served, with the token when one is required.

        Bound to all interfaces, it names this machine's address on its default
        route (the one other machines reach it by).
        """
        host = self.server.get_host()
        if host in ("0.0.0.0", "::", ""):
            host = public_address()
        if ":" in host:
            host = f"[{host}]"  # an IPv6 literal
        query = f"/?token={self.guard.token}" if self.guard.token else ""
        return f"http://{host}:{self.server.get_port()}{query}"

    @property
    def port(self) -> int:
        """The port actually served (may differ from the requested one)."""
        return self.server.get_port()

    @property
    def last(self) -> PublishedPlan | None:
        """The last plan sent to the browser."""
        return self._last

    @property
    def last_feasible(self) -> StudioPlan | None:
        """The last feasible plan (drawn grey while the current setting is infeasible)."""
        return self._last_feasible

    @property
    def latencies_s(self) -> list[float]:
        """Change → plan-sent latency of every published plan."""
        return list(self._latencies_s)

    @property
    def status_text(self) -> str:
        """The status line's HTML."""
        return self._status.content

    def set_plan_time(self, t_s: float) -> None:
        """Move the plan-time slider (the robot pose along the shown plan), as a user would."""
        self._time.value = float(np.clip(t_s, 0.0, self._time.max))

    def wait_idle(self, timeout_s: float = 30.0) -> bool:
        """Block until the newest parameter change has been planned and sent."""
        return self.worker.wait_idle(timeout_s)

    def _compute(self, settings: StudioSettings) -> StudioPlan:
        if not jump_planner_ready(settings.jump):
            # Building the CasADi NLP takes seconds: say so instead of looking frozen.
            self._status.content = (
                "<div id='cheetah-status'><b style='color:#9a6700'>● BUILDING</b> the jump NLP "
                "for these jump parameters (a few seconds, once per parameter set)…<br>"
                "<small style='color:#777'>the previous plan stays drawn meanwhile</small></div>"
            )
        job = self.worker.current_job
        return compute_plan(settings, on_stage=lambda plan: self._publish_stage(job, plan))

    def _publish_stage(self, job: Job[StudioSettings] | None, plan: StudioPlan) -> None:
        """Show the fast stages (perception, approach) while the jump NLP is solved."""
        with self._lock:
            self._status.content = status_html(plan, job.seq if job else 0, showing_last=False)
            self.plots.show_plan(plan, forces=False)
            if job is not None:
                self._first_response_s.append(time.perf_counter() - job.submitted_s)

    @property
    def first_response_s(self) -> list[float]:
        """Change → first status update (approach shown, jump still solving), per change."""
        return list(self._first_response_s)

    def _publish(self, job: Job[StudioSettings], plan: StudioPlan) -> None:
        with self._lock:
            if plan.feasible:
                self._last_feasible = plan
                self.scene.clear("/plan_last")
                self.scene.draw_plan(plan, "/plan")
            else:
                # Only the sensing of an infeasible plan is drawn; its paths are not a plan.
                self.scene.draw_plan(plan, "/plan", paths=False)
                if self._last_feasible is not None:
                    self.scene.draw_plan(self._last_feasible, "/plan_last", grey=True)
            self._status.content = status_html(
                plan, job.seq, showing_last=not plan.feasible and self._last_feasible is not None
            )
            self.plots.show_plan(plan)
            shown = plan if plan.feasible or self._last_feasible is None else self._last_feasible
            traj, _ = display_trajectory(shown)
            if traj is not None:
                self._time.max = round(float(traj.duration_s), 3)
                if self._time.value > self._time.max:
                    self._time.value = self._time.max
            published = PublishedPlan(job.seq, plan, time.perf_counter() - job.submitted_s)
            self._latencies_s.append(published.latency_s)
            self._last = published
            self._redraw_pose()

    def _on_plan_time(self) -> None:
        """One time cursor for the plan: the 3-D pose and the force chart's marker."""
        self.plots.set_plan_time(float(self._time.value))
        self._redraw_pose()

    def _redraw_pose(self) -> None:
        with self._lock:
            last = self._last
            if last is None:
                return
            plan = last.plan
            grey = False
            if not plan.feasible and self._last_feasible is not None:
                plan, grey = self._last_feasible, True
            self.scene.draw_time(plan, self._time.value, grey=grey)

    def _on_error(self, job: Job[StudioSettings], err: BaseException) -> None:
        # A planner bug must not take the studio down: report it like an infeasible plan.
        self._status.content = (
            "<div id='cheetah-status'><b style='color:#cf222e'>● PLANNER ERROR</b><br>"
            f"<span style='color:#cf222e'>{html.escape(describe(err))}</span><br>"
            f"<small>plan #{job.seq}</small></div>"
        )

    # ------------------------------------------------------------------ N* map
    def _compute_map(self, approach: ApproachSettings) -> np.ndarray:
        d0, v0 = map_grids()
        n_star, _ = approach_map(d0, v0, approach.params, search=approach.search)
        return np.asarray(n_star, dtype=float)

    def _publish_map(self, job: Job[ApproachSettings], n_star: np.ndarray) -> None:
        with self._lock:
            plan = self._last.plan if self._last is not None else None
            self.plots.show_map(n_star, "N* for the current approach parameters.", plan)

    def _on_map_error(self, job: Job[ApproachSettings], err: BaseException) -> None:
        self.plots.show_map(None, f"N* map failed: {describe(err)}", None)

    # ------------------------------------------------------------------ lifetime
    def stop(self) -> None:
        """Stop the workers, the live run and the server."""
        self.robustness.stop()
        self.live.stop()
        self.worker.stop()
        self.map_worker.stop()
        self.server.stop()


def serve(
    host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, data_dir: str | Path = DEFAULT_DATA_DIR
) -> None:
    """Run the studio until Ctrl-C.

    Args:
        host: Interface to bind; 127.0.0.1 keeps it on this machine, 0.0.0.0 exposes it
            (with a token, printed in the URL).
        port: Port to ask for; when it is busy the next free one is used (and printed).
        data_dir: The folder presets and runs are read from and written to.
    """
    # Build the jump NLP (and warm it up) before serving, so the page's first plan does not
    # wait for it; the runner's planners share the build (planner.jump.solver).
    prepare_jump_planner(StudioSettings().jump)
    app = StudioApp(host=host, port=port, data_dir=data_dir)
    try:
        if app.port != port:
            print(f"port {port} is busy; serving on port {app.port} instead")
        if app.guard.token:
            print(
                f"WARNING: the studio listens on {host}, not only on this machine: anyone "
                "who can reach this port and has the URL below (its token) can drive it "
                "and write to its data folder.",
                file=sys.stderr,
                flush=True,
            )
        print(f"data folder: {app.data.location}", flush=True)
        print(f"Cheetah Jump Studio: {app.url}  (Ctrl-C to stop)", flush=True)
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\nstopping the studio…", flush=True)
    finally:
        app.stop()
    print("stopped.", flush=True)
