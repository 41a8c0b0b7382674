"""The Cheetah 2-like MJCF, generated from :class:`planner.params.RobotParams`.

``RobotParams`` is the single source of the masses, lengths and inertia the
planner uses; :func:`robot_xml` and :func:`scene_xml` write them into the MJCF
so the planner and the simulator cannot disagree. The files in
``assets/cheetah2/`` are the output for the default parameters
(``python -m sim.model`` rewrites them; a test checks they are current).

Simulator-only constants (foot radius, torque limits, contact and timing
settings) live in :class:`ModelParams`; ``assets/cheetah2/README.md`` gives
every value and its source.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from assets import asset_path
from planner import kinematics
from planner.kinematics import leg_ik
from planner.params import RobotParams, check_positive, check_range
from sim import constants as C


@dataclass(frozen=True)
class ModelParams:
    """Constants of the MuJoCo model that the planner does not need.

    Attributes:
        thigh_mass_fraction: Share of one leg's mass in its thigh (the rest in the shank).
        body_width_m: Torso width (visual and collision; the model is planar).
        leg_spacing_y_m: Lateral offset of the drawn legs (±y) from the midplane.
        foot_radius_m: Radius of the foot sphere; the foot site is its centre.
        hip_torque_limit_nm: Hip motor limit per leg pair.
        knee_torque_limit_nm: Knee motor limit per leg pair.
        joint_armature_kgm2: Reflected rotor inertia per joint.
        joint_damping_nms: Viscous joint damping.
        friction: Sliding friction coefficient of floor and feet.
        timestep_s: Physics time step.
        n_obstacles: Size of the scene's obstacle pool (mocap boxes).
        home_height_m: Shoulder height of the standing keyframe.
        front_knee_backward: Front knees point backward (else forward), the polarity of
            ``planner.params.JumpParams.front_knee_backward``, which must match it.
        hind_knee_backward: Hind knees point backward (else forward).
    """

    thigh_mass_fraction: float = 0.7  # estimate: hip and knee motors sit at the hip (Cheetah 2)
    body_width_m: float = 0.26  # estimate
    leg_spacing_y_m: float = 0.16  # estimate: legs drawn just outside the torso
    foot_radius_m: float = 0.02  # estimate: rubber foot
    hip_torque_limit_nm: float = 300.0  # sized for 1000 N per pair, see README
    knee_torque_limit_nm: float = 300.0  # sized for 1000 N per pair, see README
    joint_armature_kgm2: float = 0.01  # estimate: small geared rotor, keeps the legs stiff-stable
    joint_damping_nms: float = 0.1  # estimate
    friction: float = 1.0  # estimate: rubber on treadmill belt
    timestep_s: float = 0.0005  # 2 kHz physics (issue: >= 2 kHz)
    n_obstacles: int = 8  # enough for any studio course; unused slots are parked
    home_height_m: float = 0.40  # the swing curves' touchdown height
    front_knee_backward: bool = True  # estimate: backward keeps the knee above the tuck-back
    hind_knee_backward: bool = True  # estimate: backward keeps the knee above the tuck-back

    def __post_init__(self) -> None:
        check_range(
            "thigh_mass_fraction", self.thigh_mass_fraction, 0.0, 1.0, low_open=True, high_open=True
        )
        for name in (
            "body_width_m",
            "leg_spacing_y_m",
            "foot_radius_m",
            "hip_torque_limit_nm",
            "knee_torque_limit_nm",
            "joint_armature_kgm2",
            "home_height_m",
        ):
            check_positive(name, getattr(self, name))
        check_range("joint_damping_nms", self.joint_damping_nms, 0.0, 100.0)
        check_range("friction", self.friction, 0.0, 5.0, low_open=True)
        check_range("timestep_s", self.timestep_s, 1e-5, 5e-4)
        check_range("n_obstacles", self.n_obstacles, 0, 64)
        if int(self.n_obstacles) != self.n_obstacles:
            raise ValueError(f"n_obstacles must be an integer, got {self.n_obstacles!r}")


PARKED_OBSTACLE_POS = (-1000.0, 0.0, -10.0)  # far behind and under the floor


# --------------------------------------------------------------------------- kinematics
# The two-link leg (leg_ik, leg_fk, the knee's sign) is planner.kinematics'.


def knee_sign(leg: str, mp: ModelParams = ModelParams()) -> float:
    """+1 for a knee that points backward (knee angle > 0), −1 for one that points forward.

    :func:`planner.kinematics.knee_sign` of the model's flag for leg pair ``leg``.
    """
    backward = mp.front_knee_backward if leg == C.FRONT else mp.hind_knee_backward
    return kinematics.knee_sign(backward)


# --------------------------------------------------------------------------- MJCF text


def _f(v: float) -> str:
    return f"{v:.6g}"


def _vec(*v: float) -> str:
    return " ".join(_f(x) for x in v)


def _leg_xml(leg: str, robot: RobotParams, mp: ModelParams) -> str:
    l1, l2 = robot.thigh_length_m, robot.shank_length_m
    pair_mass = 2.0 * robot.leg_mass_kg  # one MJCF chain carries both legs of the pair
    m1 = pair_mass * mp.thigh_mass_fraction
    m2 = pair_mass - m1
    # Slender-rod inertias about the link centre (planar: only iyy matters).
    i1 = max(m1 * l1 * l1 / 12.0, 1e-6)
    i2 = max(m2 * l2 * l2 / 12.0, 1e-6)
    x_hip = robot.front_shoulder_in_body_m if leg == C.FRONT else robot.hind_shoulder_in_body_m
    y = mp.leg_spacing_y_m
    r = mp.foot_radius_m
    hip_range = "-2.7 2.7"  # the swing tucks fold the thigh up to ~135°
    knee_range = "0.05 2.8" if knee_sign(leg, mp) > 0 else "-2.8 -0.05"
    visual = f'group="{C.ROBOT_VISUAL_GROUP}" contype="0" conaffinity="0"'
    coll = (
        f'group="{C.ROBOT_COLLISION_GROUP}" contype="{C.ROBOT_CONTYPE}" '
        f'conaffinity="{C.ROBOT_CONAFFINITY}"'
    )
    return f"""
      <body name="{C.thigh_body(leg)}" pos="{_vec(x_hip, 0, 0)}">
        <joint name="{C.hip_joint(leg)}" type="hinge" axis="0 -1 0" range="{hip_range}"/>
        <inertial pos="{_vec(0, 0, -l1 / 2)}" mass="{_f(m1)}" diaginertia="{_vec(i1, i1, 1e-4)}"/>
        <site name="{C.shoulder_site(leg)}" pos="0 0 0" size="0.01"/>
        <geom name="{C.thigh_geom(leg)}" type="capsule" fromto="{_vec(0, 0, 0, 0, 0, -l1)}"
              size="0.02" {coll} mass="0"/>
        <geom type="capsule" fromto="{_vec(0, y, 0, 0, y, -l1)}" size="0.025" material="leg"
              {visual} mass="0"/>
        <geom type="capsule" fromto="{_vec(0, -y, 0, 0, -y, -l1)}" size="0.025" material="leg"
              {visual} mass="0"/>
        <body name="{C.shank_body(leg)}" pos="{_vec(0, 0, -l1)}">
          <joint name="{C.knee_joint(leg)}" type="hinge" axis="0 -1 0" range="{knee_range}"/>
          <inertial pos="{_vec(0, 0, -l2 / 2)}" mass="{_f(m2)}" diaginertia="{_vec(i2, i2, 1e-4)}"/>
          <geom name="{C.shank_geom(leg)}" type="capsule"
                fromto="{_vec(0, 0, 0, 0, 0, -(l2 - r))}" size="0.012" {coll} mass="0"/>
          <geom type="capsule" fromto="{_vec(0, y, 0, 0, y, -l2)}" size="0.016" material="leg"
                {visual} mass="0"/>
          <geom type="capsule" fromto="{_vec(0, -y, 0, 0, -y, -l2)}" size="0.016" material="leg"
                {visual} mass="0"/>
          <geom name="{C.foot_geom(leg)}" type="sphere" pos="{_vec(0, 0, -l2)}" size="{_f(r)}"
                {coll} mass="0" priority="1" friction="{_f(mp.friction)} 0.005 0.0001"
                solref="0.004 1"/>
          <geom type="sphere" pos="{_vec(0, y, -l2)}" size="{_f(r)}" material="foot" {visual}
                mass="0"/>
          <geom type="sphere" pos="{_vec(0, -y, -l2)}" size="{_f(r)}" material="foot" {visual}
                mass="0"/>
          <site name="{C.foot_site(leg)}" pos="{_vec(0, 0, -l2)}" size="{_f(r + 0.005)}"/>
        </body>
      </body>"""


def _robot_body_xml(
    robot: RobotParams, mp: ModelParams, torso_iyy: float, torso_com_z: float
) -> str:
    m_torso = robot.mass_kg - 4.0 * robot.leg_mass_kg
    hl, hw, hh = robot.body_length_m / 2, mp.body_width_m / 2, robot.body_height_m / 2
    # Roll/yaw inertias of a uniform box (irrelevant for the planar model, kept physical).
    ixx = m_torso * (4 * hw * hw + 4 * hh * hh) / 12.0
    izz = m_torso * (4 * hl * hl + 4 * hw * hw) / 12.0
    izz = min(max(izz, abs(torso_iyy - ixx)), ixx + torso_iyy)  # triangle inequality
    coll = f'contype="{C.ROBOT_CONTYPE}" conaffinity="{C.ROBOT_CONAFFINITY}"'
    legs = "".join(_leg_xml(leg, robot, mp) for leg in C.LEGS)
    return f"""
    <body name="{C.TORSO_BODY}" pos="0 0 0">
      <joint name="{C.ROOT_X_JOINT}" type="slide" axis="1 0 0" damping="0" armature="0"
             limited="false"/>
      <joint name="{C.ROOT_Z_JOINT}" type="slide" axis="0 0 1" damping="0" armature="0"
             limited="false"/>
      <joint name="{C.ROOT_PITCH_JOINT}" type="hinge" axis="0 -1 0" damping="0" armature="0"
             limited="false"/>
      <inertial pos="{_vec(0, 0, torso_com_z)}" mass="{_f(m_torso)}"
                diaginertia="{_vec(ixx, torso_iyy, izz)}"/>
      <geom name="{C.TORSO_GEOM}" type="box" size="{_vec(hl, hw, hh)}" material="body"
            group="{C.ROBOT_VISUAL_GROUP}" {coll} mass="0"/>
      <site name="{C.LIDAR_SITE}" pos="{_vec(hl, 0, 0)}" size="0.02" rgba="1 0.3 0.1 1"/>{legs}
    </body>"""


def _actuators_xml(mp: ModelParams) -> str:
    lines = []
    for leg in C.LEGS:
        for motor, joint, lim in (
            (C.hip_motor(leg), C.hip_joint(leg), mp.hip_torque_limit_nm),
            (C.knee_motor(leg), C.knee_joint(leg), mp.knee_torque_limit_nm),
        ):
            lines.append(
                f'    <motor name="{motor}" joint="{joint}" gear="1" '
                f'ctrlrange="{_vec(-lim, lim)}" ctrllimited="true"/>'
            )
    return "\n".join(lines)


def _home_qpos(robot: RobotParams, mp: ModelParams) -> list[float]:
    """Standing keyframe: shoulders at home height, feet under the hips, resting on the floor."""
    z = mp.home_height_m
    foot = (0.0, -(z - mp.foot_radius_m))  # the foot site is the sphere centre
    front = leg_ik(foot, robot, knee_sign(C.FRONT, mp))
    hind = leg_ik(foot, robot, knee_sign(C.HIND, mp))
    return [0.0, z, 0.0, *front, *hind]


def _robot_xml(
    robot: RobotParams, mp: ModelParams, torso_iyy: float, torso_com_z: float = 0.0
) -> str:
    return f"""<!-- Cheetah 2-like planar quadruped. GENERATED by sim/model.py from RobotParams and
     ModelParams: edit those, then run `python -m sim.model`. Constants: README.md. -->
<mujoco model="cheetah2">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <joint damping="{_f(mp.joint_damping_nms)}" armature="{_f(mp.joint_armature_kgm2)}"
           limited="true"/>
  </default>
  <asset>
    <material name="body" rgba="0.75 0.12 0.12 1"/>
    <material name="leg" rgba="0.25 0.25 0.28 1"/>
    <material name="foot" rgba="0.1 0.1 0.1 1"/>
  </asset>
  <worldbody>{_robot_body_xml(robot, mp, torso_iyy, torso_com_z)}
  </worldbody>
  <actuator>
{_actuators_xml(mp)}
  </actuator>
  <sensor>
    <touch name="{C.foot_touch_sensor(C.FRONT)}" site="{C.foot_site(C.FRONT)}"/>
    <touch name="{C.foot_touch_sensor(C.HIND)}" site="{C.foot_site(C.HIND)}"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="{_vec(*_home_qpos(robot, mp))}"/>
  </keyframe>
</mujoco>
"""


def _torso_inertial(robot: RobotParams, mp: ModelParams) -> tuple[float, float]:
    """Torso iyy and CoM height so the whole standing robot matches RobotParams.

    The planner's rigid body has its CoM on the shoulder line and pitch inertia
    ``pitch_inertia_kgm2``. The torso's own CoM is raised by the amount that
    puts the whole robot's CoM (legs included, standing keyframe) at the torso
    frame origin; its iyy is what remains of the pitch inertia once the legs'
    share about that point (the pitch hinge's diagonal entry of the joint-space
    inertia matrix, minus the torso's) is taken off.

    Returns:
        (torso iyy about its own CoM, torso CoM height in the torso frame).
    """
    model = mujoco.MjModel.from_xml_string(_robot_xml(robot, mp, 1.0, 0.0))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    torso = model.body(C.TORSO_BODY).id
    m_torso = robot.mass_kg - 4.0 * robot.leg_mass_kg
    legs_com_moment = (data.subtree_com[torso, 2] - data.xpos[torso, 2]) * robot.mass_kg
    com_z = -legs_com_moment / m_torso
    dof = model.jnt_dofadr[model.joint(C.ROOT_PITCH_JOINT).id]
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    legs_share = full[dof, dof] - 1.0
    iyy = robot.pitch_inertia_kgm2 - legs_share - m_torso * com_z * com_z
    if iyy <= 0.0:
        raise ValueError(
            f"pitch_inertia_kgm2 = {robot.pitch_inertia_kgm2:g} is smaller than the legs' share "
            f"{legs_share:.3g} kg·m²"
        )
    return float(iyy), float(com_z)


def robot_xml(robot: RobotParams = RobotParams(), mp: ModelParams = ModelParams()) -> str:
    """The robot MJCF (``cheetah2.xml``) for these parameters."""
    return _robot_xml(robot, mp, *_torso_inertial(robot, mp))


def scene_xml(mp: ModelParams = ModelParams()) -> str:
    """The scene MJCF (``scene.xml``): floor, light, obstacle pool; includes ``cheetah2.xml``.

    Obstacles are a pool of ``mp.n_obstacles`` mocap bodies, each holding one
    box geom. :class:`sim.simulator.Simulator` places, resizes, adds and
    removes them at run time by writing ``data.mocap_pos`` and the geom's
    size/bounding data; unused slots are parked far behind and under the floor,
    transparent (the collision masks are compiled in: MuJoCo also keeps them per
    body, so they are not toggled at run time). No recompilation is needed, so the
    simulation state survives.
    """
    obstacles = []
    for i in range(mp.n_obstacles):
        obstacles.append(
            f"""    <body name="{C.obstacle_body(i)}" mocap="true"
          pos="{_vec(*PARKED_OBSTACLE_POS)}">
      <geom name="{C.obstacle_geom(i)}" type="box" size="0.025 0.5 0.15" rgba="0.2 0.5 0.9 0"
            mass="0" group="{C.WORLD_GROUP}" contype="{C.OBSTACLE_CONTYPE}"
            conaffinity="{C.OBSTACLE_CONAFFINITY}"/>
    </body>"""
        )
    obstacle_xml = "\n".join(obstacles)
    return f"""<!-- Scene for the Cheetah 2-like quadruped. GENERATED by sim/model.py. -->
<mujoco model="cheetah2 scene">
  <include file="{C.ROBOT_XML}"/>
  <option timestep="{_f(mp.timestep_s)}" integrator="Euler" cone="pyramidal" iterations="30"
          ls_iterations="10"/>
  <statistic center="1 0 0.4" extent="2"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="-15"/>
  </visual>
  <asset>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.1"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="{C.FLOOR_GEOM}" type="plane" size="0 0 0.05" material="groundplane"
          group="{C.WORLD_GROUP}" contype="{C.FLOOR_CONTYPE}" conaffinity="{C.FLOOR_CONAFFINITY}"
          friction="{_f(mp.friction)} 0.005 0.0001"/>
{obstacle_xml}
  </worldbody>
</mujoco>
"""


def load_model(
    robot: RobotParams = RobotParams(), mp: ModelParams = ModelParams()
) -> mujoco.MjModel:
    """Compile the scene for these parameters (from generated text, no files written)."""
    assets = {C.ROBOT_XML: robot_xml(robot, mp).encode()}
    return mujoco.MjModel.from_xml_string(scene_xml(mp), assets)


def write_assets(robot: RobotParams = RobotParams(), mp: ModelParams = ModelParams()) -> None:
    """Rewrite ``assets/cheetah2/{cheetah2.xml, scene.xml}`` for these parameters."""
    asset_path("cheetah2", C.ROBOT_XML).write_text(robot_xml(robot, mp))
    asset_path("cheetah2", C.SCENE_XML).write_text(scene_xml(mp))


if __name__ == "__main__":
    write_assets()
    print(f"wrote {asset_path('cheetah2', C.ROBOT_XML)} and {asset_path('cheetah2', C.SCENE_XML)}")
