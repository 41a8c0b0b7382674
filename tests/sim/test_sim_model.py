"""The MJCF: generated from RobotParams, compiles, steps cleanly, and matches the planner."""

import math

import mujoco
import numpy as np
import pytest

from assets import asset_path
from planner.kinematics import leg_ik
from planner.params import PerceptionParams, RobotParams
from sim import constants as C
from sim.bounding import BoundingController
from sim.model import ModelParams, load_model, robot_xml, scene_xml
from sim.simulator import Simulator

SCENES = sorted(asset_path("cheetah2").glob("*.xml"))


def _warnings(data: mujoco.MjData) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: w.number for i, w in enumerate(data.warning) if w.number}


def test_asset_files_are_the_generator_output():
    # The committed MJCF is what sim.model writes for the default RobotParams.
    assert asset_path("cheetah2", C.ROBOT_XML).read_text() == robot_xml()
    assert asset_path("cheetah2", C.SCENE_XML).read_text() == scene_xml()


@pytest.mark.parametrize("path", SCENES, ids=[p.name for p in SCENES])
def test_every_scene_compiles_and_steps_one_second_without_warnings(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    if model.ngeom and C.FLOOR_GEOM in [model.geom(i).name for i in range(model.ngeom)]:
        # A scene with a floor: run the bounding controller on it.
        controller = BoundingController(model)
        controller.launch_from_standing(0.0, 2.4)
        for _ in range(1000):
            controller.compute(data)
            mujoco.mj_step(model, data, nstep=2)
    else:
        for _ in range(2000):
            mujoco.mj_step(model, data)
    assert _warnings(data) == {}
    assert np.all(np.isfinite(data.qpos))


def test_simulator_steps_one_second_without_warnings():
    sim = Simulator()
    sim.reset(2.4, standing=True)
    sim.run(1.0)
    assert sim.warnings() == {}


def test_mass_inertia_and_geometry_match_robot_params():
    robot = RobotParams()
    model = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    torso = model.body(C.TORSO_BODY).id
    assert torso == 1  # robot_state() relies on it
    assert model.body_subtreemass[torso] == pytest.approx(robot.mass_kg, rel=1e-9)
    legs = sum(
        model.body_mass[model.body(name).id]
        for leg in C.LEGS
        for name in (C.thigh_body(leg), C.shank_body(leg))
    )
    assert legs == pytest.approx(4 * robot.leg_mass_kg, rel=1e-9)
    # Standing, the whole robot's CoM is at the torso origin (the planner's CoM) ...
    assert data.subtree_com[torso, 2] == pytest.approx(data.xpos[torso, 2], abs=1e-6)
    # ... and its pitch inertia about it is RobotParams'.
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    dof = model.jnt_dofadr[model.joint(C.ROOT_PITCH_JOINT).id]
    assert full[dof, dof] == pytest.approx(robot.pitch_inertia_kgm2, rel=1e-4)
    # Shoulders at ±spacing/2 on the body axis, links of the planner's lengths.
    for leg, dx in (
        (C.FRONT, robot.front_shoulder_in_body_m),
        (C.HIND, robot.hind_shoulder_in_body_m),
    ):
        sh = data.site_xpos[model.site(C.shoulder_site(leg)).id] - data.xpos[torso]
        assert sh == pytest.approx([dx, 0.0, 0.0], abs=1e-12)
        foot = data.site_xpos[model.site(C.foot_site(leg)).id]
        knee = data.xpos[model.body(C.shank_body(leg)).id]
        hip = data.xpos[model.body(C.thigh_body(leg)).id]
        assert np.linalg.norm(knee - hip) == pytest.approx(robot.thigh_length_m)
        assert np.linalg.norm(foot - knee) == pytest.approx(robot.shank_length_m)
        # Standing: the foot sphere rests on the floor under the hip.
        assert foot[2] == pytest.approx(ModelParams().foot_radius_m, abs=1e-5)  # 6-digit MJCF
    lidar = data.site_xpos[model.site(C.LIDAR_SITE).id] - data.xpos[torso]
    assert lidar == pytest.approx([robot.body_length_m / 2, 0.0, 0.0])
    # The detector converts lidar distances to the CoM with the same mounting pose.
    perception = PerceptionParams()
    assert lidar == pytest.approx(
        [perception.sensor_x_in_body_m, 0.0, perception.sensor_z_in_body_m], abs=1e-9
    )


def test_pitch_hinge_axis_makes_qpos_the_nose_up_angle():
    model = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    data.qpos[2] = 0.2
    mujoco.mj_forward(model, data)
    front = data.site_xpos[model.site(C.shoulder_site(C.FRONT)).id]
    hind = data.site_xpos[model.site(C.shoulder_site(C.HIND)).id]
    assert front[2] > hind[2]  # nose up
    assert math.atan2(front[2] - hind[2], front[0] - hind[0]) == pytest.approx(0.2)


def test_torque_limits_allow_max_leg_force_over_the_stance_workspace():
    # 1000 N vertical (the jump NLP's F_max) with ±300 N horizontal, for foot offsets
    # ±0.16 m from the hip and shoulder heights 0.32-0.46 m: τ = Jᵀ F within the limits.
    robot, mp = RobotParams(), ModelParams()
    model = load_model()
    data = mujoco.MjData(model)
    jac = np.zeros((3, model.nv))
    site = model.site(C.foot_site(C.FRONT)).id
    hip_dof = model.jnt_dofadr[model.joint(C.hip_joint(C.FRONT)).id]
    knee_dof = model.jnt_dofadr[model.joint(C.knee_joint(C.FRONT)).id]
    worst = 0.0
    for dx in np.linspace(-0.16, 0.16, 9):
        for h in np.linspace(0.32, 0.46, 8):
            q1, q2 = leg_ik((dx, -(h - mp.foot_radius_m)), robot)
            data.qpos[:] = 0.0
            data.qpos[1] = h
            data.qpos[3:5] = q1, q2
            mujoco.mj_forward(model, data)
            mujoco.mj_jacSite(model, data, jac, None, site)
            for fx in (-300.0, 0.0, 300.0):
                f = np.array([fx, robot.max_leg_force_n])
                tau = jac[[0, 2]][:, [hip_dof, knee_dof]].T @ f
                worst = max(worst, abs(tau[0]) / mp.hip_torque_limit_nm)
                worst = max(worst, abs(tau[1]) / mp.knee_torque_limit_nm)
    assert worst <= 1.0
    assert worst > 0.8  # and the limits are not absurdly generous


def test_every_constant_name_exists_in_the_model():
    model = load_model()
    for name in (C.TORSO_BODY, *(f(leg) for leg in C.LEGS for f in (C.thigh_body, C.shank_body))):
        model.body(name)
    for name in (*C.ROOT_JOINTS, *(f(leg) for leg in C.LEGS for f in (C.hip_joint, C.knee_joint))):
        model.joint(name)
    for leg in C.LEGS:
        model.actuator(C.hip_motor(leg))
        model.actuator(C.knee_motor(leg))
        model.site(C.foot_site(leg))
        model.site(C.shoulder_site(leg))
        model.sensor(C.foot_touch_sensor(leg))
        for f in (C.foot_geom, C.thigh_geom, C.shank_geom):
            model.geom(f(leg))
    model.site(C.LIDAR_SITE)
    model.geom(C.TORSO_GEOM)
    model.geom(C.FLOOR_GEOM)
    for i in range(ModelParams().n_obstacles):
        model.body(C.obstacle_body(i))
        model.geom(C.obstacle_geom(i))


def test_forward_knees_compile_and_stand():
    mp = ModelParams(front_knee_backward=False)
    model = load_model(mp=mp)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    knee = model.jnt_qposadr[model.joint(C.knee_joint(C.FRONT)).id]
    assert data.qpos[knee] < 0.0
    foot = data.site_xpos[model.site(C.foot_site(C.FRONT)).id]
    assert foot[[0, 2]] == pytest.approx([0.3, mp.foot_radius_m], abs=1e-5)


def test_controller_kinematics_equal_mj_jac_site():
    model = load_model()
    data = mujoco.MjData(model)
    controller = BoundingController(model)
    jac = np.zeros((3, model.nv))
    rng = np.random.default_rng(2)
    for _ in range(20):
        data.qpos[:] = rng.uniform(-0.6, 0.6, model.nq)
        data.qpos[1] += 0.5
        data.qpos[[4, 6]] = rng.uniform(0.2, 2.4, 2)
        data.qvel[:] = rng.normal(0.0, 2.0, model.nv)
        mujoco.mj_forward(model, data)
        for leg in controller.legs.values():
            px, pz, vx, vz, jxh, jzh, jxk, jzk = controller.foot_kinematics(
                leg, data.qpos.tolist(), data.qvel.tolist()
            )
            mujoco.mj_jacSite(model, data, jac, None, leg.site_id)
            site = data.site_xpos[leg.site_id]
            v = jac @ data.qvel
            np.testing.assert_allclose([px, pz], site[[0, 2]], atol=1e-12)
            np.testing.assert_allclose([vx, vz], v[[0, 2]], atol=1e-12)
            np.testing.assert_allclose(
                [jxh, jzh, jxk, jzk],
                [
                    jac[0, leg.hip_dof],
                    jac[2, leg.hip_dof],
                    jac[0, leg.knee_dof],
                    jac[2, leg.knee_dof],
                ],
                atol=1e-12,
            )


def test_model_params_validation():
    with pytest.raises(ValueError, match="timestep_s"):
        ModelParams(timestep_s=0.01)
    with pytest.raises(ValueError, match="n_obstacles"):
        ModelParams(n_obstacles=2.5)
    with pytest.raises(ValueError, match="foot_radius_m"):
        ModelParams(foot_radius_m=-1.0)
