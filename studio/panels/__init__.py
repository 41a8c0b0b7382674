"""GUI panels of the studio: one module per panel.

Each panel owns its viser widgets (private) and hands out one typed, frozen
parameter object through ``.params``; ``set_params`` writes a parameter
object back into the widgets (presets, reset). Panels call the ``on_change``
callback they were given after every valid edit; an invalid edit is shown in
the panel and the last valid parameters are kept.
"""

from studio.panels.approach import ApproachPanel
from studio.panels.compute import ComputePanel
from studio.panels.jump import JumpPanel
from studio.panels.lidar import LidarPanel
from studio.panels.obstacles import ObstaclesPanel
from studio.panels.presets import PresetsPanel
from studio.panels.robot_state import RobotStatePanel
from studio.panels.shapes import ShapesPanel

__all__ = [
    "ApproachPanel",
    "ComputePanel",
    "JumpPanel",
    "LidarPanel",
    "ObstaclesPanel",
    "PresetsPanel",
    "RobotStatePanel",
    "ShapesPanel",
]
