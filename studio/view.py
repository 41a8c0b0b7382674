"""The 3-D view's camera and layers: side view, fit, reset, follow, overlay toggles, legend.

viser's camera (1.1) is a perspective camera only (position, look-at, up, fov,
near, far; no orthographic projection), so the *side view* is a telephoto
one: the camera looks along +y from far away through a narrow field of view,
which leaves depth cues out to within a few per cent (docs/design.md,
"Studio view"). Every framing is computed for each tab from its own canvas
size, so the robot and the next box land in the canvas the panel leaves free.
"""

from __future__ import annotations

import html
import math
import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

SIDE_FOV_RAD = math.radians(5.0)  # telephoto: parallel to within ~4 % over a 1 m deep scene
PERSPECTIVE_FOV_RAD = math.radians(45.0)
# The three-quarter view: from the front-left, a little above (the studio's first view).
PERSPECTIVE_DIR = np.array([0.0, -6.5, 3.2]) / np.linalg.norm([0.0, -6.5, 3.2])
DEFAULT_REGION = (-0.6, 5.6, 0.0, 1.0)  # x0, x1, z0, z1 [m]: the start and a box 4 m ahead
MARGIN = 1.15  # the region fills 1/MARGIN of the free canvas
FOLLOW_BEHIND_M = 0.8  # the followed view keeps this much track behind the robot
FOLLOW_AHEAD_M = 2.2  # … and at least this much ahead
FOLLOW_MAX_M = 6.5  # the next box is framed with the robot when it is this close
FOLLOW_STEP_M = 0.05  # cameras move in steps, not 40 times a second
DEFAULT_CANVAS = (1500, 950)  # pixels, until a tab reports its own

LIDAR_MODES = ("hits only", "every 8th beam", "every beam")
LAYERS = ("plan", "trace", "lidar", "segments", "forces")
LAYER_LABELS = {
    "plan": "plan (CoM, feet, strides)",
    "trace": "run trace (CoM)",
    "lidar": "lidar beams and hits",
    "segments": "detection (points, IEPF segments)",
    "forces": "ground forces",
}
# (layer, colour, what) rows of the legend; colours as drawn by studio/scene.py and live.py.
LEGEND = (
    ("plan", (30, 30, 30), "planned CoM path"),
    ("plan", (0, 90, 255), "planned CoM in a run; dot: where the plan puts it now"),
    ("plan", (214, 39, 40), "front foot path"),
    ("plan", (255, 127, 14), "hind foot path"),
    ("plan", (120, 60, 200), "front shoulder"),
    ("plan", (200, 60, 160), "hind shoulder"),
    ("plan", (230, 180, 0), "clearance curve h_obs (eq. 34)"),
    ("plan", (31, 119, 180), "approach strides d_i (labels: v_i)"),
    ("plan", (170, 170, 170), "grey: the last feasible plan"),
    ("trace", (20, 20, 20), "CoM trace of the run"),
    ("lidar", (230, 0, 0), "lidar hits (beams pale red)"),
    ("segments", (0, 160, 255), "pre-processed points"),
    ("segments", (0, 190, 80), "IEPF segments (dark: the box face)"),
    ("forces", (200, 0, 200), "measured ground force"),
    ("forces", (255, 170, 0), "planned force profile"),
)


def on_group_click(group: Any, handler: Callable[[Any, str], None]) -> None:
    """Call ``handler(event, option)`` on every click of a button group.

    studio/guard.py's input filter takes a group for a plain button and drops the
    option text it sends, so the group is turned into an input whose value is
    cleared after each click (a second click on the same option is a change again).
    """
    group._impl.is_button = False
    group._impl.value = ""

    def fire(event: Any) -> None:
        option = str(event.target.value)
        if option:
            group.value = ""
            handler(event, option)

    group.on_click(fire)


def lidar_step(mode: str) -> int:
    """Beams drawn per beam of the scan: 0 for hits only, else every k-th beam.

    Raises:
        ValueError: If ``mode`` is not one of :data:`LIDAR_MODES`.
    """
    if mode not in LIDAR_MODES:
        raise ValueError(f"lidar fan must be one of {LIDAR_MODES}, got {mode!r}")
    return {"hits only": 0, "every 8th beam": 8, "every beam": 1}[mode]


@dataclass(frozen=True)
class CameraPose:
    """Where a tab's camera goes.

    Attributes:
        position: Camera position, world m.
        look_at: The point looked at (the centre of the canvas), world m.
        fov_rad: Vertical field of view.
        near: Near clipping distance, m.
        far: Far clipping distance, m.
    """

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    fov_rad: float
    near: float
    far: float


def frame_region(
    region: Sequence[float],
    canvas: tuple[int, int] = DEFAULT_CANVAS,
    side: bool = True,
    covered_px: float = 0.0,
) -> CameraPose:
    """The camera that shows a sagittal region (x0, x1, z0, z1) in a tab's free canvas.

    Args:
        region: x0, x1 (along the track) and z0, z1 (height), world m; x1 > x0, z1 > z0.
        canvas: The tab's canvas (width, height) in pixels.
        side: The side view (telephoto along +y); False: the three-quarter perspective.
        covered_px: Pixels on the canvas's right that a floating panel covers.

    Returns:
        The camera pose; the region's centre lands in the middle of the free part.

    Raises:
        ValueError: On an empty region or canvas.
    """
    x0, x1, z0, z1 = (float(v) for v in region)
    width, height = (float(v) for v in canvas)
    if not (x1 > x0 and z1 > z0 and width > 0 and height > 0):
        raise ValueError(f"need x1 > x0, z1 > z0 and a canvas, got {region}, {canvas}")
    free = max(width - max(covered_px, 0.0), 0.3 * width)
    fov = SIDE_FOV_RAD if side else PERSPECTIVE_FOV_RAD
    tan = math.tan(fov / 2)
    # The visible half-height at distance D is D·tan, its half-width D·tan·width/height.
    need = max(MARGIN * (z1 - z0) / 2, MARGIN * (x1 - x0) / 2 * height / free)
    dist = need / tan
    # The free canvas is the left `free` pixels: shift the centre right by the rest.
    shift = (width - free) / 2 / height * 2 * dist * tan
    xc, zc = (x0 + x1) / 2 + shift, (z0 + z1) / 2
    look = np.array([xc, 0.0, zc])
    if side:
        pos = look + np.array([0.0, -dist, 0.0])
        near, far = max(0.05, dist - 30.0), dist + 30.0
    else:
        pos = look + PERSPECTIVE_DIR * dist * 1.05
        near, far = 0.05, dist + 100.0
    return CameraPose(tuple(float(v) for v in pos), tuple(float(v) for v in look), fov, near, far)


def follow_region(
    x_robot: float, boxes: Iterable[tuple[float, float, float]]
) -> tuple[float, float, float, float]:
    """The region a followed view shows: the robot, and the next box when it is near.

    Args:
        x_robot: The robot's CoM x, world m.
        boxes: (near face x, far face x, height) of each box, world m.

    Returns:
        (x0, x1, z0, z1).
    """
    x0 = x_robot - FOLLOW_BEHIND_M
    x1 = x_robot + FOLLOW_AHEAD_M
    top = 0.9
    ahead = sorted(b for b in boxes if b[1] > x_robot - 0.3)
    if ahead and ahead[0][0] - x_robot <= FOLLOW_MAX_M:
        x1 = max(x1, ahead[0][1] + 0.6)
        top = max(top, ahead[0][2] + 0.5)
    return (x0, x1, 0.0, top)


def course_region(
    start_x: float, boxes: Iterable[tuple[float, float, float]]
) -> tuple[float, float, float, float]:
    """The region that holds the start and every box (fit to course)."""
    boxes = list(boxes)
    x0 = min([start_x, *(b[0] for b in boxes)]) - 0.6
    x1 = max([start_x + 2.0, *(b[1] for b in boxes)]) + 1.2
    top = max([1.0, *(b[2] + 0.5 for b in boxes)])
    return (x0, x1, 0.0, top)


class CameraRig:
    """Moves every tab's camera: side view or perspective, fit, reset, follow.

    Args:
        server: The viser server (its clients' cameras).
        course: Returns (start x, [(near, far, height) of each box]) of the shown course.
        covered_px: Returns the pixels of a tab's canvas a floating panel covers (0
            when the control panel is docked beside the canvas).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        course: Callable[[], tuple[float, list[tuple[float, float, float]]]],
        covered_px: float = 0.0,
    ):
        self.server = server
        self.course = course
        self.covered_px = covered_px
        self.side = False
        self.region: tuple[float, float, float, float] = DEFAULT_REGION
        self.applied: dict[int, CameraPose] = {}  # client id → the last pose sent
        self._followed_x: float | None = None
        self._lock = threading.RLock()
        server.on_client_connect(lambda client: self._apply_client(client))

    def pose_for(self, client: viser.ClientHandle | None) -> CameraPose:
        """The pose of the current region and projection for a tab's canvas."""
        canvas = DEFAULT_CANVAS
        if client is not None:
            w, h = int(client.camera.image_width), int(client.camera.image_height)
            if w > 0 and h > 0:
                canvas = (w, h)
        return frame_region(self.region, canvas, self.side, self.covered_px)

    def _apply_client(self, client: viser.ClientHandle) -> None:
        # Under the lock: a tab that connects while a button is pressed gets the newer
        # framing, not one computed before it (reading its canvas may wait for the tab).
        with self._lock:
            pose = self.pose_for(client)
            try:
                with client.atomic():
                    client.camera.fov = pose.fov_rad
                    client.camera.near = pose.near
                    client.camera.far = pose.far
                    client.camera.position = pose.position
                    client.camera.look_at = pose.look_at
            except Exception:  # a tab that is leaving: the others go on
                return
            self.applied[client.client_id] = pose

    def apply(self) -> None:
        """Send the current framing to every tab (each framed for its own canvas)."""
        with self._lock:
            for client in list(self.server.get_clients().values()):
                self._apply_client(client)

    def set_side(self, side: bool) -> None:
        """Switch between the side view and the three-quarter perspective (same region)."""
        self.side = bool(side)
        self.apply()

    def fit_course(self) -> None:
        """Frame the start and every box."""
        start, boxes = self.course()
        self.region = course_region(start, boxes)
        self._followed_x = None
        self.apply()

    def reset(self) -> None:
        """The first view: three-quarter perspective of the start and a box 4 m ahead."""
        self.side = False
        self.region = DEFAULT_REGION
        self._followed_x = None
        self.apply()

    def follow(self, x_robot: float, boxes: Iterable[tuple[float, float, float]]) -> None:
        """Keep the robot, and the next box when near, in the free canvas."""
        if self._followed_x is not None and abs(x_robot - self._followed_x) < FOLLOW_STEP_M:
            return
        self._followed_x = x_robot
        self.region = follow_region(x_robot, boxes)
        self.apply()


def legend_html(layers: dict[str, bool]) -> str:
    """The legend of the drawn colours, shown layers first, hidden ones greyed."""
    rows = []
    for layer, rgb, what in LEGEND:
        on = layers.get(layer, True)
        style = "" if on else "opacity:0.35;text-decoration:line-through"
        rows.append(
            f"<div style='{style}'><span style='display:inline-block;width:14px;height:4px;"
            f"vertical-align:middle;margin-right:5px;background:rgb{rgb}'></span>"
            f"{html.escape(what)}</div>"
        )
    return (
        "<div id='cheetah-legend' style='font-size:0.78em;line-height:1.3;"
        "columns:2;column-gap:10px'>" + "".join(rows) + "</div>"
    )


class ViewPanel:
    """The View folder: camera buttons in one row, layer toggles, the lidar fan, the legend.

    Args:
        gui: Where to add the widgets (inside the folder that should hold them).
        rig: The camera rig the buttons drive.
        on_layers: Called with ({layer: shown}, lidar fan mode) after every change.
    """

    CAMERA_BUTTONS = ("Side view", "3-D view", "Fit course", "Reset camera")

    def __init__(
        self,
        gui: viser.GuiApi,
        rig: CameraRig,
        on_layers: Callable[[dict[str, bool], str], None],
    ):
        self.rig = rig
        self._on_layers = on_layers
        self._camera = gui.add_button_group(
            "camera",
            self.CAMERA_BUTTONS,
            hint="Side view: the sagittal plane, near-orthographic (telephoto); 3-D view: "
            "perspective; Fit course: the start and every box; Reset: the first view.",
        )
        on_group_click(self._camera, lambda _e, option: self.press(option))
        self._toggles: dict[str, viser.GuiCheckboxHandle] = {}
        for layer in LAYERS:
            box = gui.add_checkbox(LAYER_LABELS[layer], initial_value=True)
            box.on_update(lambda _e: self._changed())
            self._toggles[layer] = box
        self._lidar = gui.add_dropdown(
            "lidar fan",
            LIDAR_MODES,
            initial_value=LIDAR_MODES[0],
            hint="How many of the scan's 541 beams to draw: the hits alone keep the robot "
            "visible; every 8th beam or every beam shows the fan.",
        )
        self._lidar.on_update(lambda _e: self._changed())
        self._legend = gui.add_html(legend_html(self.layers))

    def press(self, button: str) -> None:
        """Act on a camera button, as a click does."""
        if button == "Side view":
            self.rig.set_side(True)
        elif button == "3-D view":
            self.rig.set_side(False)
        elif button == "Fit course":
            self.rig.fit_course()
        elif button == "Reset camera":
            self.rig.reset()
        else:
            raise ValueError(f"camera button must be one of {self.CAMERA_BUTTONS}, got {button!r}")

    @property
    def layers(self) -> dict[str, bool]:
        """Which overlays are shown."""
        return {name: bool(box.value) for name, box in self._toggles.items()}

    @property
    def lidar_mode(self) -> str:
        """How the lidar fan is drawn (one of :data:`LIDAR_MODES`)."""
        return str(self._lidar.value)

    def set_layer(self, layer: str, shown: bool) -> None:
        """Show or hide one overlay, as its checkbox does."""
        if layer not in self._toggles:
            raise ValueError(f"layer must be one of {LAYERS}, got {layer!r}")
        self._toggles[layer].value = bool(shown)
        self._changed()

    def set_lidar_mode(self, mode: str) -> None:
        """Choose how the lidar fan is drawn, as the dropdown does."""
        lidar_step(mode)
        self._lidar.value = mode
        self._changed()

    def _changed(self) -> None:
        layers = self.layers
        self._legend.content = legend_html(layers)
        self._on_layers(layers, self.lidar_mode)
