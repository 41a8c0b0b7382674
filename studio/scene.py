"""The 3-D scene: ground with distance marks, the robot, the plans and the lidar.

Draws :class:`~studio.planning.StudioPlan` objects with viser scene nodes;
nothing here plans. The sagittal plane is world y = 0; the model is planar,
so each leg pair is drawn as two legs at ±y.
"""

from __future__ import annotations

import numpy as np
import viser

from planner.jump import clearance_profile
from planner.model import FRONT, HIND, shoulder_position
from planner.params import RobotParams
from planner.perception import Detection, ScanAnalysis
from studio.planning import ScanResult, StudioPlan
from studio.robot_model import MjcfRobot
from studio.robot_pose import RobotPose, pose_at
from studio.view import LAYERS, LIDAR_MODES, lidar_step

TRACK_LENGTH_M = 16.0
LEG_Y_M = 0.16  # lateral offset of each drawn leg (estimate: Cheetah 2 body width)
BODY_WIDTH_M = 0.28  # estimate
COLORS = {
    "com": (30, 30, 30),
    "shoulder_front": (120, 60, 200),
    "shoulder_hind": (200, 60, 160),
    "foot_front": (214, 39, 40),
    "foot_hind": (255, 127, 14),
    "h_obs": (230, 180, 0),
    "stride": (31, 119, 180),
    "grey": (170, 170, 170),
    "ray": (255, 80, 80),
    "hit": (255, 0, 0),
    "points": (0, 160, 255),
    "segment": (0, 200, 80),
    "detected": (0, 120, 0),
}


def polyline(xz: np.ndarray, y: float = 0.0) -> np.ndarray:
    """Line segments (N−1, 2, 3) joining consecutive (x, z) points in the plane y."""
    xz = np.asarray(xz, dtype=float)
    pts = np.column_stack([xz[:, 0], np.full(len(xz), y), xz[:, 1]])
    return np.stack([pts[:-1], pts[1:]], axis=1)


def pitch_quaternion(pitch_rad: float) -> tuple[float, float, float, float]:
    """Quaternion (wxyz) of a nose-up pitch: a rotation by −θ about the world y axis."""
    return (float(np.cos(-pitch_rad / 2)), 0.0, float(np.sin(-pitch_rad / 2)), 0.0)


class StudioScene:
    """Owns the scene nodes and redraws them from plans."""

    def __init__(self, scene: viser.SceneApi, robot: RobotParams = RobotParams()):
        self._scene = scene
        self._robot = robot
        self._draw_ground()
        self._mjcf = MjcfRobot(scene, robot)  # the simulator's MJCF, posed by MuJoCo
        self._pose_label = scene.add_label("/robot/label", "", position=(0.0, 0.0, 0.8))
        self._plan_nodes: dict[str, object] = {}
        self._used: set[str] = set()  # nodes (re)drawn by the current draw_plan
        self._lidar_scan: object = None  # the scan the lidar nodes show now
        self.layers: dict[str, bool] = dict.fromkeys(LAYERS, True)
        self.lidar_mode = LIDAR_MODES[0]
        self.suppressed = False  # True while a run is shown: the workbench's plan is hidden

    # ------------------------------------------------------------------ layers
    @staticmethod
    def layer_of(name: str) -> str:
        """The overlay a plan node belongs to (its visibility toggle)."""
        if name.startswith(("/plan/lidar/rays", "/plan/lidar/hits")):
            return "lidar"
        if name.startswith("/plan/lidar/"):
            return "segments"
        return "plan"

    def set_layers(self, layers: dict[str, bool], lidar_mode: str | None = None) -> None:
        """Show or hide the overlays; a new lidar fan mode is drawn at the next plan."""
        self.layers.update({k: bool(v) for k, v in layers.items() if k in self.layers})
        if lidar_mode is not None and lidar_mode != self.lidar_mode:
            lidar_step(lidar_mode)
            self.lidar_mode = lidar_mode
            self._lidar_scan = None  # redraw the fan
        self.apply_layers()

    def apply_layers(self) -> None:
        """Set every plan node's visibility from its layer's toggle."""
        for name, node in list(self._plan_nodes.items()):
            self._show(name, node)

    def visible(self, name: str) -> bool:
        """Whether a plan node is shown: its layer is on and no run hides the workbench."""
        return self.layers[self.layer_of(name)] and not self.suppressed

    def _show(self, name: str, node: object) -> None:
        shown = self.visible(name)
        try:
            if node.visible != shown:
                node.visible = shown
        except Exception:  # a node removed meanwhile by a redraw
            return

    # ------------------------------------------------------------------ ground
    def _draw_ground(self) -> None:
        s = self._scene
        s.set_up_direction("+z")
        s.add_grid(
            "/ground/grid",
            width=TRACK_LENGTH_M + 4.0,
            height=10.0,
            plane="xy",
            cell_size=0.5,
            section_size=1.0,
            position=(TRACK_LENGTH_M / 2.0, 0.0, 0.0),
        )
        ticks = []
        for k in range(int(TRACK_LENGTH_M) * 4 + 1):
            x = k * 0.25
            half = 0.25 if k % 4 == 0 else 0.08
            ticks.append([[x, -half, 0.002], [x, half, 0.002]])
            if k % 4 == 0:
                # Below the ground line: stride labels sit above it (no overlap in side view).
                s.add_label(f"/ground/mark_{k // 4}", f"{k // 4} m", position=(x, -0.45, -0.12))
        s.add_line_segments("/ground/ticks", np.array(ticks), colors=(90, 90, 90), thickness=0.01)

    # ------------------------------------------------------------------ robot
    def draw_pose(self, pose: RobotPose, grey: bool = False, label: str = "") -> None:
        """Place the robot at a pose (greyed when it belongs to an outdated plan)."""
        self._pose_label.text = label
        self._pose_label.position = (float(pose.com_xz[0]), 0.0, float(pose.com_xz[1]) + 0.45)
        self._mjcf.set_pose(pose, grey=grey)

    # ------------------------------------------------------------------ plans
    def _line(self, name: str, xz: np.ndarray, color, thickness: float = 0.012, y: float = 0.0):
        if len(xz) < 2:
            return
        segs = polyline(xz, y).astype(np.float32)
        self._used.add(name)
        node = self._plan_nodes.get(name)
        if isinstance(node, viser.LineSegmentsHandle) and node.points.shape == segs.shape:
            # Update in place: re-creating a node costs several times more (viser overhead).
            node.points = segs
            if not np.array_equal(node.colors, np.asarray(color, dtype=np.uint8)):
                node.colors = np.asarray(color, dtype=np.uint8)
            self._show(name, node)
            return
        if node is not None:
            node.remove()
        self._plan_nodes[name] = self._scene.add_line_segments(
            name, segs, colors=color, thickness=thickness,
            visible=self.visible(name),
        )  # fmt: skip

    def clear(self, prefix: str, keep: set[str] | None = None) -> None:
        """Remove every plan node under ``prefix`` (except the names in ``keep``)."""
        keep = keep or set()
        for name in [n for n in self._plan_nodes if n.startswith(prefix + "/")]:
            if name not in keep:
                self._plan_nodes.pop(name).remove()

    def draw_plan(
        self, plan: StudioPlan, prefix: str = "/plan", grey: bool = False, paths: bool = True
    ) -> None:
        """Draw a plan's paths, stride markers and lidar (replacing the previous drawing).

        Args:
            plan: The plan.
            prefix: Scene-tree prefix of its nodes.
            grey: Draw it as an outdated plan (grey, without the lidar).
            paths: Draw the jump paths and h_obs (False: only strides and lidar).
        """
        self._used = set()
        c = (lambda key: COLORS["grey"]) if grey else (lambda key: COLORS[key])
        traj, x0 = display_trajectory(plan)
        if not paths:
            traj = None
        if traj is not None:
            t = np.linspace(0.0, float(traj.duration_s), 90)
            st, ft = traj.state(t), traj.feet(t)
            # Shoulders from the state in closed form (traj.shoulders re-evaluates the state).
            x, z, th = st[:, 0], st[:, 1], st[:, 2]
            front = np.column_stack(shoulder_position(x, z, th, FRONT, traj.robot))
            hind = np.column_stack(shoulder_position(x, z, th, HIND, traj.robot))
            off = np.array([x0, 0.0])
            self._line(f"{prefix}/com", st[:, :2] + off, c("com"), 0.015)
            self._line(f"{prefix}/shoulder_front", front + off, c("shoulder_front"))
            self._line(f"{prefix}/shoulder_hind", hind + off, c("shoulder_hind"))
            self._line(f"{prefix}/foot_front", ft[:, 0:2] + off, c("foot_front"), y=LEG_Y_M)
            self._line(f"{prefix}/foot_hind", ft[:, 2:4] + off, c("foot_hind"), y=LEG_Y_M)
        hobs = clearance_curve(plan)
        if hobs is not None and paths:
            # In front of the (1 m wide) box so that it is not hidden inside it.
            self._line(f"{prefix}/h_obs", hobs, c("h_obs"), 0.015, y=-0.52)
        # The approach is drawn even when the jump after it failed: it is still the plan.
        self._draw_strides(plan, prefix, c("stride"))
        if not grey and plan.start_state is not None and plan.jump_trajectory is not None:
            self._draw_start(plan)
        if not grey:
            self._draw_lidar(plan)
        self.clear(prefix, keep=self._used)

    def _draw_start(self, plan: StudioPlan) -> None:
        """A ghost of the torso where the robot starts (where the lidar scan is taken)."""
        st = plan.start_state
        self._add(
            "/plan/start/ghost",
            "box",
            color=COLORS["grey"],
            dimensions=(self._robot.body_length_m, BODY_WIDTH_M, self._robot.body_height_m),
            opacity=0.35,
            position=(st.x_m, 0.0, st.z_m),
            wxyz=pitch_quaternion(st.pitch_rad),
        )
        self._add(
            "/plan/start/label",
            "label",
            "start (scan taken here)",
            position=(st.x_m, 0.0, st.z_m + 0.3),
        )

    def _draw_strides(self, plan: StudioPlan, prefix: str, color) -> None:
        ap, obs = plan.approach, plan.obstacle
        if ap is None or obs is None or not getattr(ap, "feasible", False):
            return
        xs = obs.distance_m - np.asarray(ap.distances_m, dtype=float)
        speeds = np.asarray(ap.speeds_mps, dtype=float)
        pts = np.column_stack([xs, np.zeros_like(xs), np.full_like(xs, 0.01)]).astype(np.float32)
        self._add(
            f"{prefix}/strides",
            "point_cloud",
            pts,
            colors=color,
            point_size=0.07,
            point_shape="diamond",
        )
        for i, (x, v) in enumerate(zip(xs, speeds, strict=True)):
            name, text, where = f"{prefix}/stride_label_{i}", f"{v:.2f} m/s", (x, -0.35, 0.12)
            node = self._plan_nodes.get(name)
            self._used.add(name)
            if isinstance(node, viser.LabelHandle):
                if node.text != text:
                    node.text = text
                node.position = tuple(float(u) for u in where)
            else:
                self._add(name, "label", text, position=tuple(float(u) for u in where))

    def _draw_lidar(self, plan: StudioPlan) -> None:
        """Rays and hits, the pre-processed points, the IEPF segments and the detection."""
        scan = plan.scan
        if scan is None:
            return
        lidar_nodes = [n for n in self._plan_nodes if n.startswith("/plan/lidar/")]
        if scan is self._lidar_scan and lidar_nodes:
            # The planner reuses an unchanged scan: its nodes stay as they are (re-sending
            # them was a third of the redraw when only a jump parameter changed).
            self._used.update(lidar_nodes)
            return
        self._lidar_scan = scan
        self._draw_beams(scan)
        analysis = scan.analysis
        if analysis is None:
            return
        offset = np.asarray(scan.sensor_xz_m, dtype=float)
        self._draw_analysis(analysis, offset)
        if scan.detection is not None:
            self._draw_detection(scan.detection, offset)

    def _draw_beams(self, scan: ScanResult) -> None:
        """The beams' hits, and every k-th ray of the fan (the View panel's lidar mode)."""
        sx, sz = scan.sensor_xz_m
        world = scan.angles_rad + scan.pitch_rad
        ok = np.isfinite(scan.ranges_m)
        r = np.where(ok, scan.ranges_m, 0.0)
        hits = np.column_stack(
            [sx + r * np.cos(world), np.zeros_like(world), sz + r * np.sin(world)]
        )[ok]
        step = lidar_step(self.lidar_mode)
        if len(hits) and step:
            rays = hits[::step]  # every k-th beam: the robot stays visible through the fan
            origin = np.tile([sx, 0.0, sz], (len(rays), 1))
            self._add(
                "/plan/lidar/rays",
                "line_segments",
                np.stack([origin, rays], axis=1),
                colors=COLORS["ray"],
                thickness=0.003,
            )
        if len(hits):
            self._add(
                "/plan/lidar/hits",
                "point_cloud",
                hits.astype(np.float32),
                colors=COLORS["hit"],
                point_size=0.015,
            )

    def _draw_analysis(self, analysis: ScanAnalysis, offset: np.ndarray) -> None:
        """The pre-processed points and the IEPF segments, the face's in its colour."""
        pts = np.asarray(analysis.points, dtype=float).reshape(-1, 2) + offset
        if len(pts):
            cloud = np.column_stack([pts[:, 0], np.full(len(pts), -0.03), pts[:, 1]])
            self._add(
                "/plan/lidar/points",
                "point_cloud",
                cloud.astype(np.float32),
                colors=COLORS["points"],
                point_size=0.03,
            )
        segs = np.asarray(analysis.segments, dtype=float).reshape(-1, 2, 2) + offset
        if len(segs):
            face = set(analysis.face_segments)
            colors = np.array(
                [
                    COLORS["detected"] if k in face else COLORS["segment"]
                    for k in range(len(segs))
                    for _ in range(2)
                ],
                dtype=np.uint8,
            ).reshape(-1, 2, 3)
            seg3 = np.stack([np.column_stack([s[:, 0], np.full(2, -0.05), s[:, 1]]) for s in segs])
            self._add("/plan/lidar/segments", "line_segments", seg3, colors=colors, thickness=0.02)

    def _draw_detection(self, det: Detection, offset: np.ndarray) -> None:
        """The detected face's top and what perception measured."""
        fx, fz = np.asarray(det.face_top_m, dtype=float) + offset
        self._add(
            "/plan/lidar/detected_mark",
            "point_cloud",
            np.array([[fx, -0.05, fz]], dtype=np.float32),
            colors=COLORS["detected"],
            point_size=0.08,
            point_shape="diamond",
        )
        self._add(
            "/plan/lidar/detected",
            "label",
            f"detected d0 = {det.com_distance_m:.2f} m (CoM), h0 = {det.height_m:.2f} m",
            position=(float(fx), -0.3, float(fz) + 0.12),
        )

    def _add(self, name: str, kind: str, *args, **kwargs) -> None:
        """Draw a node: update the existing one in place when it can be, else (re)create it.

        Creating a viser node costs ~0.5–1 ms (it introspects the props' type hints)
        and re-sends every prop; assigning the changed props of the node already there
        sends only those. Style arguments are the same for a given name here.
        """
        self._used.add(name)
        old = self._plan_nodes.get(name)
        if old is not None and self._update(old, kind, args, kwargs):
            self._show(name, old)
            return
        self._plan_nodes.pop(name, None)
        if old is not None:
            old.remove()
        add = getattr(self._scene, f"add_{kind}")
        self._plan_nodes[name] = add(name, *args, visible=self.visible(name), **kwargs)

    @staticmethod
    def _update(node: object, kind: str, args: tuple, kwargs: dict) -> bool:
        """Assign the content props of ``node`` in place; False when it must be re-created."""
        handle, first = _UPDATABLE.get(kind, (None, ""))
        if handle is None or not isinstance(node, handle) or len(args) > 1:
            return False
        props = dict(kwargs)
        if args:
            props[first] = args[0]
        colors = props.get("colors")
        if colors is not None and np.ndim(colors) > 1:
            # Per-point colours must keep their length in step with the points: the two
            # assignments reach the browser as two messages.
            if np.shape(colors) != np.shape(node.colors):
                return False
        for key, value in props.items():
            if key == "colors":
                value = np.asarray(value, dtype=np.uint8)  # viser casts arrays, not tuples
            if key in _CONTENT_PROPS:
                setattr(node, key, value)
        return True

    def draw_time(self, plan: StudioPlan, t_s: float, grey: bool = False) -> None:
        """Place the robot on the plan's displayed trajectory at ``t_s``."""
        traj, x0 = display_trajectory(plan)
        if traj is None:
            return
        t = float(np.clip(t_s, 0.0, float(traj.duration_s)))
        what = "jump" if plan.jump_trajectory is not None else "nominal stride"
        label = f"{what}, t = {t:.3f} s ({traj.phase_at(t)})"
        if grey:
            label = f"last feasible {label}"
        self.draw_pose(pose_at(traj, t, x0, self._robot), grey=grey, label=label)


# Node kinds drawn with _add that can be updated in place: (handle, first positional prop).
_UPDATABLE = {
    "point_cloud": (viser.PointCloudHandle, "points"),
    "line_segments": (viser.LineSegmentsHandle, "points"),
    "label": (viser.LabelHandle, "text"),
    "box": (viser.BoxHandle, ""),
}
_CONTENT_PROPS = {"points", "colors", "text", "position", "wxyz"}  # the rest is style


def display_trajectory(plan: StudioPlan):
    """(trajectory, world x of its origin) the studio shows: the jump, else the nominal stride."""
    if plan.jump_trajectory is not None and plan.jump_start_x_m is not None:
        return plan.jump_trajectory, plan.jump_start_x_m
    if plan.nominal is not None:
        return plan.nominal, 0.0
    return None, 0.0


def clearance_curve(plan: StudioPlan) -> np.ndarray | None:
    """The clearance profile h_obs(x) of eq. (34) in world (x, z), when the plan has a jump.

    h_obs = (h0 + margin) σ(x − d1) σ(d2 − x), d1 = near face − w0/2, d2 = far face + w0/2.
    """
    params = plan.settings.jump
    if plan.jump_obstacle is None:
        return None
    obs, x0 = plan.jump_obstacle, plan.jump_start_x_m
    half = 0.5 * params.window_m
    x = np.linspace(obs.distance_m - half - 0.3, obs.far_face_m + half + 0.3, 240)
    z = np.asarray(
        clearance_profile(
            x,
            obs.height_m + params.safety_margin_m,
            obs.distance_m - half,
            obs.far_face_m + half,
            params.sigmoid_sharpness_per_m,
        ),
        dtype=float,
    )
    return np.column_stack([x + x0, z])
