"""Streams a run's frames to viser: robot poses, lidar, detection, forces, CoM trace, plan.

:class:`LiveView` owns the scene nodes under ``/live``. The robot's meshes are
sent once, as children of one frame per MuJoCo body; a frame then only moves
those body frames (MuJoCo's ``xpos``/``xquat``), so a pose update is a few
hundred bytes, never a mesh. Lidar beams, hits, the pre-processed points and
IEPF segments are re-sent only when a new scan arrives (40 Hz of sim time).

:class:`LiveStreamer` is the thread that pushes the runner's newest frame to
the view at a fixed wall-clock rate (default 40 Hz). The simulation thread
never waits for it, and the scene is broadcast: every connected tab gets the
same messages, a tab that joins late receives the current state, and one
that leaves changes nothing for the others.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import viser

from planner.params import RobotParams
from sim import constants as C
from sim.model import load_model
from studio.robot_model import geom_mesh
from studio.runner import Frame, LiveRunner, PlannedJump, RunRecord, phase_label

FORCE_SCALE_M_PER_N = 0.0005  # 1000 N draws as a 0.5 m arrow
TRACE_EVERY = 2  # frames between CoM trace points (50 Hz of sim time)
COLORS = {
    "beam": (255, 120, 120),
    "miss": (220, 200, 200),
    "hit": (230, 0, 0),
    "points": (0, 160, 255),
    "segment": (0, 190, 80),
    "face": (0, 100, 0),
    "applied": (200, 0, 200),
    "profile": (255, 170, 0),
    "trace": (20, 20, 20),
    "plan_com": (0, 90, 255),
    "plan_foot_front": (214, 39, 40),
    "plan_foot_hind": (255, 127, 14),
    "plan_now": (0, 90, 255),
    "course": (90, 90, 90),
}
FOLLOW_LEAD_M = 1.2  # the followed view looks this far ahead of the robot
FOLLOW_OFFSET_M = np.array([0.0, -4.5, 1.2])  # camera from its look-at point: a side view
MISS_DRAW_M = 0.25  # beams without a return (sky) are drawn this short, faint


def _ok(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def _xyz(xz: np.ndarray, y: float = 0.0) -> np.ndarray:
    xz = np.asarray(xz, dtype=float).reshape(-1, 2)
    return np.column_stack([xz[:, 0], np.full(len(xz), y), xz[:, 1]])


class LiveView:
    """The scene nodes of a run, posed from :class:`~studio.runner.Frame` objects.

    Args:
        scene: The viser scene (the server's: broadcast to every tab).
        robot: Robot parameters (the MJCF is built from them, as the simulator does).
    """

    def __init__(self, scene: viser.SceneApi, robot: RobotParams = RobotParams()):
        self._scene = scene
        self._root = scene.add_frame("/live", show_axes=False, visible=False)
        self._add_robot(scene, robot)
        self._label = scene.add_label("/live/label", "", position=(0.0, 0.0, 0.9))
        self._add_overlays(scene)
        self._plan_nodes: list[Any] = []
        self._plan_now = scene.add_icosphere(
            "/live/plan/now", radius=0.035, color=COLORS["plan_now"], visible=False
        )
        self._course_nodes: list[Any] = []
        self._shown_course: Any = None
        self._shown_scan: Any = None
        self._shown_detection: Any = "unset"
        self._shown_jump: Any = None
        self._trace_rec: RunRecord | None = None
        self._trace_pts: list[np.ndarray] = []
        self._trace_len = -1
        self.drawn = 0  # frames drawn so far
        self.last_frame: Frame | None = None
        # Overlay toggles and the lidar fan (studio/view.py): set by the View panel.
        self.layers: dict[str, bool] = {
            "plan": True, "trace": True, "lidar": True, "segments": True, "forces": True
        }  # fmt: skip
        self.lidar_beam_step = 0  # 0: hits only; k: every k-th beam

    def _add_robot(self, scene: viser.SceneApi, robot: RobotParams) -> None:
        """The robot's bodies with their visual geoms, as MuJoCo builds the model."""
        model = load_model(robot)
        torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.TORSO_BODY)
        self.body_names: list[str] = []
        self._bodies: list[viser.FrameHandle] = []
        for b in range(model.nbody):
            if int(model.body_rootid[b]) != torso:
                continue
            name = model.body(b).name
            frame = scene.add_frame(f"/live/robot/{name}", show_axes=False)
            for g in range(model.ngeom):
                if int(model.geom_bodyid[g]) != b or model.geom_group[g] != C.ROBOT_VISUAL_GROUP:
                    continue
                mesh = geom_mesh(int(model.geom_type[g]), model.geom_size[g])
                if mesh is None:
                    continue
                mat = model.geom_matid[g]
                rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
                scene.add_mesh_simple(
                    f"/live/robot/{name}/geom_{g}",
                    vertices=mesh.vertices.astype(np.float32),
                    faces=mesh.faces.astype(np.uint32),
                    color=tuple(int(255 * c + 0.5) for c in rgba[:3]),
                    position=tuple(float(v) for v in model.geom_pos[g]),
                    wxyz=tuple(float(v) for v in model.geom_quat[g]),
                    flat_shading=False,
                )
            self.body_names.append(name)
            self._bodies.append(frame)

    def _add_overlays(self, scene: viser.SceneApi) -> None:
        """The lidar, force and trace nodes (hidden until a frame shows them)."""
        self._beams = scene.add_line_segments(
            "/live/lidar/beams", np.zeros((1, 2, 3), np.float32), colors=COLORS["beam"],
            thickness=0.002,
        )  # fmt: skip
        self._hits = scene.add_point_cloud(
            "/live/lidar/hits", np.zeros((1, 3), np.float32), colors=COLORS["hit"],
            point_size=0.012,
        )  # fmt: skip
        self._points = scene.add_point_cloud(
            "/live/lidar/points", np.zeros((1, 3), np.float32), colors=COLORS["points"],
            point_size=0.03, visible=False,
        )  # fmt: skip
        self._segments = scene.add_line_segments(
            "/live/lidar/segments", np.zeros((1, 2, 3), np.float32), colors=COLORS["segment"],
            thickness=0.02, visible=False,
        )  # fmt: skip
        self._forces = {}
        for leg in C.LEGS:
            for kind in ("applied", "profile"):
                self._forces[leg, kind] = scene.add_arrows(
                    f"/live/forces/{leg}_{kind}",
                    np.array([[[0, 0, 0], [0, 0, 0.1]]], np.float32),
                    colors=COLORS[kind],
                    shaft_radius=0.012 if kind == "applied" else 0.006,
                    head_radius=0.03 if kind == "applied" else 0.02,
                    head_length=0.05,
                    visible=False,
                )
        self._trace = scene.add_line_segments(
            "/live/trace", np.zeros((1, 2, 3), np.float32), colors=COLORS["trace"],
            thickness=0.015, visible=False,
        )  # fmt: skip

    def set_layers(self, layers: dict[str, bool], beam_step: int | None = None) -> None:
        """Show or hide overlays (and redraw the fan) from the next frame drawn."""
        self.layers.update({k: bool(v) for k, v in layers.items() if k in self.layers})
        if beam_step is not None:
            self.lidar_beam_step = int(beam_step)
        self._shown_scan = self._shown_detection = "redraw"
        self._shown_jump = "redraw"
        self._trace_len = -1
        self._trace_rec = None
        if not self.layers["forces"]:
            for handle in self._forces.values():
                handle.visible = False
        if not self.layers["trace"]:
            self._trace.visible = False

    # ------------------------------------------------------------------ drawing
    def set_visible(self, visible: bool) -> None:
        """Show or hide the whole run (the planning workbench's robot is separate)."""
        self._root.visible = visible

    def draw(self, frame: Frame, record: RunRecord) -> None:
        """Pose the scene at one frame of a run (live or replayed)."""
        if len(frame.xpos) != len(self._bodies):
            raise ValueError(
                f"frame has {len(frame.xpos)} bodies, the drawn robot {len(self._bodies)}"
            )
        self._root.position = (float(record.x_offset_m), 0.0, 0.0)
        self._root.visible = True
        for handle, p, q in zip(self._bodies, frame.xpos, frame.xquat, strict=True):
            handle.position = (float(p[0]), float(p[1]), float(p[2]))
            handle.wxyz = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        x, z = float(frame.com[0]), float(frame.com[1])
        self._label.position = (x, 0.0, z + 0.55)
        self._label.text = (
            f"t = {frame.time_s:5.2f} s · {phase_label(frame)} · {frame.com[3]:.2f} m/s"
        )
        self._draw_course(frame)
        self._draw_scan(frame)
        self._draw_detection(frame)
        self._draw_forces(frame)
        self._draw_trace(frame, record)
        self._draw_plan(frame, record)
        self.drawn += 1
        self.last_frame = frame

    def _draw_course(self, frame: Frame) -> None:
        """Outline the boxes where MuJoCo has them (a change moves them at a touchdown)."""
        course = frame.course
        if course is self._shown_course:
            return
        self._shown_course = course
        for node in self._course_nodes:
            node.remove()
        self._course_nodes = [
            self._scene.add_box(
                f"/live/course/box_{k}",
                dimensions=(depth, 1.02, height),  # a hair wider than the panel's box
                color=COLORS["course"],
                wireframe=True,
                position=(near + 0.5 * depth, 0.0, 0.5 * height),
            )
            for k, (near, depth, height) in enumerate(course or ())
        ]

    def _draw_scan(self, frame: Frame) -> None:
        scan = frame.scan
        if scan is self._shown_scan:
            return
        self._shown_scan = scan
        if scan is None or not self.layers["lidar"]:
            self._beams.visible = self._hits.visible = False
            return
        world = scan.angles_rad + scan.pitch_rad
        ok = np.isfinite(scan.ranges_m)
        r = np.where(ok, scan.ranges_m, MISS_DRAW_M)
        ox, oz = scan.origin_m
        ends = np.column_stack([ox + r * np.cos(world), np.zeros_like(r), oz + r * np.sin(world)])
        start = np.tile([ox, 0.0, oz], (len(r), 1))
        colors = np.where(ok[:, None], COLORS["beam"], COLORS["miss"]).astype(np.uint8)
        step = self.lidar_beam_step
        if step:  # every k-th beam: a dense fan hides the robot behind a wall of lines
            self._beams.points = _ok(np.stack([start, ends], axis=1)[::step])
            self._beams.colors = np.repeat(colors[::step, None, :], 2, axis=1)
        self._beams.visible = bool(step)
        hits = ends[ok]
        if len(hits):
            self._hits.points = _ok(hits)
            self._hits.colors = np.tile(np.array(COLORS["hit"], np.uint8), (len(hits), 1))
        self._hits.visible = bool(len(hits))

    def _draw_detection(self, frame: Frame) -> None:
        det, scan = frame.detection, frame.scan
        if det is self._shown_detection:
            return
        self._shown_detection = det
        if det is None or scan is None or not self.layers["segments"]:
            self._points.visible = self._segments.visible = False
            return
        offset = np.asarray(scan.origin_m, dtype=float)
        pts = np.asarray(det.points, dtype=float).reshape(-1, 2) + offset
        if len(pts):
            self._points.points = _ok(_xyz(pts, -0.03))
            self._points.colors = np.tile(np.array(COLORS["points"], np.uint8), (len(pts), 1))
        self._points.visible = bool(len(pts))
        segs = np.asarray(det.segments, dtype=float).reshape(-1, 2, 2) + offset
        if len(segs):
            face = set(int(k) for k in getattr(det, "face_segments", ()))
            colors = np.array(
                [COLORS["face"] if k in face else COLORS["segment"] for k in range(len(segs))],
                np.uint8,
            )
            self._segments.points = _ok(np.stack([_xyz(s, -0.05) for s in segs]))
            self._segments.colors = np.repeat(colors[:, None, :], 2, axis=1)
        self._segments.visible = bool(len(segs))

    def _draw_forces(self, frame: Frame) -> None:
        for j, leg in enumerate(C.LEGS):
            stance = frame.stance[j]
            foot = np.array([frame.feet[j][0], 0.0, frame.feet[j][1]])
            for kind, force in (
                ("applied", frame.force_applied[j]),
                ("profile", frame.force_profile[j]),
            ):
                handle = self._forces[leg, kind]
                length = math.hypot(float(force[0]), float(force[1])) * FORCE_SCALE_M_PER_N
                show = bool(stance and length > 0.01 and self.layers["forces"])
                if show:
                    y = 0.0 if kind == "applied" else 0.06
                    tip = foot + np.array([force[0], 0.0, force[1]]) * FORCE_SCALE_M_PER_N
                    lift = np.array([0.0, y, 0.0])
                    handle.points = _ok([[foot + lift, tip + lift]])
                if handle.visible != show:
                    handle.visible = show

    def _draw_trace(self, frame: Frame, record: RunRecord) -> None:
        if not self.layers["trace"]:
            return
        if record is not self._trace_rec or frame.index < self._trace_len:
            self._trace_rec = record
            self._trace_pts = []
            self._trace_len = 0
        if frame.index - self._trace_len < TRACE_EVERY and self._trace_pts:
            return
        frames = record.frames
        for i in range(self._trace_len, min(frame.index + 1, len(frames)), TRACE_EVERY):
            self._trace_pts.append(frames[i].com[:2])
        self._trace_len = frame.index + 1
        pts = [*self._trace_pts, frame.com[:2]]
        if len(pts) >= 2:
            xyz = _xyz(np.array(pts), 0.0)
            self._trace.points = _ok(np.stack([xyz[:-1], xyz[1:]], axis=1))
            self._trace.colors = np.tile(np.array(COLORS["trace"], np.uint8), (len(pts) - 1, 2, 1))
            self._trace.visible = True

    def _draw_plan(self, frame: Frame, record: RunRecord) -> None:
        jump = frame.jump
        if jump is not self._shown_jump:
            self._shown_jump = jump
            for node in self._plan_nodes:
                node.remove()
            self._plan_nodes = []
            if jump is not None and self.layers["plan"]:
                self._plan_nodes = self._add_plan(jump)
        if jump is None or not self.layers["plan"]:
            self._plan_now.visible = False
            return
        t0 = _stride_start(record, jump.stride_index)
        traj = jump.solution.trajectory
        if t0 is None or not 0.0 <= frame.time_s - t0 <= float(traj.duration_s):
            self._plan_now.visible = False
            return
        s = np.asarray(traj.state(frame.time_s - t0))[0]
        self._plan_now.position = (float(s[0] + jump.x_offset_m), -0.02, float(s[1]))
        self._plan_now.visible = True

    def _add_plan(self, jump: PlannedJump) -> list[Any]:
        traj = jump.solution.trajectory
        t = np.linspace(0.0, float(traj.duration_s), 120)
        states = np.asarray(traj.state(t))
        feet = np.asarray(traj.feet(t)).reshape(len(t), 2, 2)
        off = np.array([jump.x_offset_m, 0.0])
        paths = [
            ("com", states[:, :2] + off, COLORS["plan_com"], 0.012),
            ("foot_front", feet[:, 0] + off, COLORS["plan_foot_front"], 0.006),
            ("foot_hind", feet[:, 1] + off, COLORS["plan_foot_hind"], 0.006),
        ]
        nodes = []
        for name, xz, color, width in paths:
            xyz = _xyz(xz, -0.02)
            nodes.append(
                self._scene.add_line_segments(
                    f"/live/plan/{name}",
                    _ok(np.stack([xyz[:-1], xyz[1:]], axis=1)),
                    colors=color,
                    thickness=width,
                )
            )
        return nodes


def _stride_start(record: RunRecord, index: int) -> float | None:
    from studio.runner import stride_value

    for entry in record.strides:
        if stride_value(entry, "index") == index:
            return float(stride_value(entry, "time_s"))
    return None


def hide_plan_robot(studio_scene: Any, hidden: bool) -> None:
    """Hide the planning workbench's robot and plan while a run is shown (two robots confuse).

    The workbench draws again at its next replan (a parameter change), as it should.
    """
    for handle in list(getattr(studio_scene, "_plan_nodes", {}).values()):
        try:
            handle.visible = not hidden
        except Exception:  # a node the workbench has just removed
            continue
    mjcf = getattr(studio_scene, "_mjcf", None)
    for _g, handle, _c in getattr(mjcf, "_geoms", ()):
        handle.visible = not hidden
    label = getattr(studio_scene, "_pose_label", None)
    if label is not None:
        label.visible = not hidden


SENT_KEPT = 20_000  # ~8 min of frames at 40 per second; fps() looks at the last 2 s


class LiveStreamer:
    """Pushes the runner's newest frame to a :class:`LiveView` at a fixed wall-clock rate.

    Args:
        server: The viser server (updates of one frame are sent as one batch).
        runner: The simulation runner.
        view: The scene nodes.
        fps: Frames per second of wall time to send at most.
        on_frame: Called after each drawn frame (from this thread), e.g. for the status line.
        follow: Returns whether the cameras should follow the robot.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        runner: LiveRunner,
        view: LiveView,
        fps: float = 40.0,
        on_frame: Callable[[Frame], None] | None = None,
        follow: Callable[[], bool] | None = None,
    ):
        self.server, self.runner, self.view = server, runner, view
        self.period_s = 1.0 / fps
        self.on_frame = on_frame
        self.on_idle: Callable[[], None] | None = None  # called on ticks with nothing new
        self.follow = follow or (lambda: False)
        self.live = True  # False while the user scrubs a replay
        # (wall time, frame index) of the sent frames, the last SENT_KEPT (at 40 frames a
        # second a list of every one grew the memory without end: bench/soak_studio.py).
        self.sent: list[tuple[float, int]] = []
        self._last: Frame | None = None
        self._follow_x: float | None = None
        # Set by the studio (studio/view.py CameraRig.follow): frames the robot and the
        # next box in the canvas the panel leaves free; None: the fixed side view below.
        self.frame_camera: Callable[[float, list[tuple[float, float, float]]], None] | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, name="live-stream", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        next_t = time.perf_counter()
        while not self._stop.is_set():
            try:
                self.tick()
            except Exception as err:  # a drawing bug must not end the stream
                print(f"live stream: {type(err).__name__}: {err}", flush=True)
            next_t += self.period_s
            delay = next_t - time.perf_counter()
            if delay < 0:
                next_t = time.perf_counter()
                delay = 0.0
            self._stop.wait(delay)

    def tick(self) -> bool:
        """Send the newest frame if it is new; returns whether one was sent."""
        if not self.live:
            if self.on_idle is not None:
                self.on_idle()
            return False
        rec = self.runner.record
        frame = self.runner.latest()
        if rec is None or frame is None or frame is self._last:
            if self.on_idle is not None:
                self.on_idle()
            return False
        self.show(frame, rec)
        return True

    def show(self, frame: Frame, record: RunRecord) -> None:
        """Draw one frame now (live, or a replay position chosen by the user)."""
        with self._lock:
            with self.server.atomic():
                self.view.draw(frame, record)
            self._last = frame
            self.sent.append((time.perf_counter(), frame.index))
            if len(self.sent) > SENT_KEPT:
                del self.sent[: len(self.sent) - SENT_KEPT // 2]
            if self.follow() and self.frame_camera is not None:
                off = float(record.x_offset_m)
                boxes = [(n + off, n + d + off, h) for n, d, h in (frame.course or ())]
                self.frame_camera(float(frame.com[0]) + off, boxes)
            elif self.follow():
                self._follow(float(frame.com[0] + record.x_offset_m))
            else:
                self._follow_x = None
        if self.on_frame is not None:
            self.on_frame(frame)

    def _follow(self, x: float) -> None:
        """A side view that tracks the robot, with the course ahead of it in view.

        Absolute, not relative to each tab's camera: the server only learns a tab's
        camera when the user moves it, so shifting a stale pose would drift.
        """
        if self._follow_x is not None and abs(x - self._follow_x) < 0.05:
            return  # move the cameras in steps, not 40 times a second
        self._follow_x = x
        look = np.array([x + FOLLOW_LEAD_M, 0.0, 0.3])
        for client in list(self.server.get_clients().values()):
            try:
                with client.atomic():
                    client.camera.look_at = look
                    client.camera.position = look + FOLLOW_OFFSET_M
            except Exception:  # a tab that is leaving: its camera is gone, the others go on
                continue

    def fps(self, window_s: float = 2.0) -> float:
        """Frames sent per second over the last ``window_s`` of wall time."""
        now = time.perf_counter()
        recent = [t for t, _ in self.sent if now - t <= window_s]
        if len(recent) < 2:
            return 0.0
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-9)

    def stop(self) -> None:
        """End the streaming thread."""
        self._stop.set()
        self._thread.join(2.0)
