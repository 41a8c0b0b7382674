"""The robot drawn from the MJCF's visual geoms (trimesh primitives posed by MuJoCo).

The studio places the simulator's own model (``sim.model.load_model``, built
from :class:`~planner.params.RobotParams`) in the planned pose: CoM and
pitch from the plan, hip and knee angles from the MJCF's leg inverse
kinematics (:func:`sim.model.leg_ik`) for the planned feet, and MuJoCo's
forward kinematics for every geom. So what is drawn is exactly the body the
simulation will move, knees and shanks included.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import trimesh
import viser

from planner.kinematics import leg_ik
from planner.params import RobotParams
from sim import constants as C
from sim.model import load_model
from studio.robot_pose import RobotPose

GREY = (170, 170, 170)


def geom_mesh(geom_type: int, size: np.ndarray) -> trimesh.Trimesh | None:
    """A trimesh primitive for a MuJoCo geom in its own frame (None for unsupported types)."""
    if geom_type == mujoco.mjtGeom.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size[:3])
    if geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[12, 12])
    if geom_type == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=16)
    if geom_type == mujoco.mjtGeom.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    return None


class MjcfRobot:
    """The visual geoms of the MJCF robot as viser meshes that follow a planned pose."""

    def __init__(self, scene: viser.SceneApi, robot: RobotParams = RobotParams()):
        self._robot = robot
        self._model = load_model(robot)
        self._data = mujoco.MjData(self._model)
        m = self._model
        torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, C.TORSO_BODY)
        self._qadr = {
            name: int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)])
            for name in (
                *C.ROOT_JOINTS,
                *(f(leg) for leg in C.LEGS for f in (C.hip_joint, C.knee_joint)),
            )
        }
        self._geoms: list[tuple[int, viser.MeshHandle, tuple[int, int, int]]] = []
        for g in range(m.ngeom):
            body = int(m.geom_bodyid[g])
            if m.geom_group[g] != C.ROBOT_VISUAL_GROUP or int(m.body_rootid[body]) != torso:
                continue
            mesh = geom_mesh(int(m.geom_type[g]), m.geom_size[g])
            if mesh is None:
                continue
            rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
            color = tuple(int(255 * c + 0.5) for c in rgba[:3])
            handle = scene.add_mesh_simple(
                f"/robot/mjcf/geom_{g}",
                vertices=mesh.vertices.astype(np.float32),
                faces=mesh.faces.astype(np.uint32),
                color=color,
                flat_shading=False,
            )
            self._geoms.append((g, handle, color))

    def set_pose(self, pose: RobotPose, grey: bool = False) -> None:
        """Pose every geom: root from the CoM and pitch, joints from the feet by leg IK."""
        q = self._data.qpos
        q[:] = self._model.qpos0
        x, z = float(pose.com_xz[0]), float(pose.com_xz[1])
        th = pose.pitch_rad
        q[self._qadr[C.ROOT_X_JOINT]] = x
        q[self._qadr[C.ROOT_Z_JOINT]] = z
        q[self._qadr[C.ROOT_PITCH_JOINT]] = th
        c, s = math.cos(th), math.sin(th)
        for j, leg in enumerate(C.LEGS):
            dx, dz = pose.feet[j] - pose.shoulders[j]
            foot_in_hip = (dx * c + dz * s, -dx * s + dz * c)  # world → body frame
            hip, knee = leg_ik(foot_in_hip, self._robot)
            q[self._qadr[C.hip_joint(leg)]] = hip
            q[self._qadr[C.knee_joint(leg)]] = knee
        mujoco.mj_kinematics(self._model, self._data)
        quat = np.empty(4)
        for g, handle, color in self._geoms:
            mujoco.mju_mat2Quat(quat, self._data.geom_xmat[g])
            handle.position = tuple(float(v) for v in self._data.geom_xpos[g])
            handle.wxyz = tuple(float(v) for v in quat)
            handle.color = GREY if grey else color

    def foot_positions(self) -> np.ndarray:
        """World (x, z) of the front and hind foot sites after the last :meth:`set_pose`."""
        m, d = self._model, self._data
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, C.foot_site(leg)) for leg in C.LEGS]
        return np.array([(d.site_xpos[i][0], d.site_xpos[i][2]) for i in ids])

    def knee_positions(self) -> np.ndarray:
        """World (x, z) of the front and hind knees after the last :meth:`set_pose`."""
        m, d = self._model, self._data
        out = []
        for leg in C.LEGS:
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, C.shank_body(leg))
            out.append((d.xpos[b][0], d.xpos[b][2]))
        return np.array(out)
