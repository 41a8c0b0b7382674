"""The bounding controller: gait clock, stride records and the 1 kHz control tick.

:class:`BoundingController` runs the laws of :mod:`sim.bounding.stance` and
:mod:`sim.bounding.swing` on the legs' state (:mod:`sim.bounding.legs`): gait events
at touchdown and lift-off (stance plan, swing curve, stride records), then per leg a
force and its torques. See :mod:`sim.bounding` for the control law as a whole.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from planner.model import BodyState, ForceShapes
from planner.params import GaitParams, RobotParams, check_range
from sim import constants as C
from sim.bounding.legs import LegState, both_kinematics, foot_kinematics
from sim.bounding.orbit import nominal_stride
from sim.bounding.params import BoundingParams, StrideOverride
from sim.bounding.records import (
    STANCE,
    SWING,
    ControllerTelemetry,
    LegTelemetry,
    StrideRecord,
    robot_state,
)
from sim.bounding.stance import (
    StanceTargets,
    clip_force,
    impulse_servo,
    measure_impulses,
    plan_stance,
    shape_key,
    shape_mean,
    stance_force,
    stance_pitch,
)
from sim.bounding.swing import absolute_curve, prepare_swing, swing_force
from sim.model import ModelParams

FRONT, HIND = C.FRONT, C.HIND


class BoundingController:
    """Bounding controller for the planar Cheetah 2 model (see the module docstring).

    Args:
        model: The compiled scene.
        robot: Robot parameters (must match the model).
        gait: Gait timing, force shapes and swing curves.
        params: Controller gains.
        model_params: MJCF constants (foot radius, torque limits).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
        params: BoundingParams = BoundingParams(),
        model_params: ModelParams = ModelParams(),
    ):
        self.model = model
        self.robot = robot
        self.gait = gait
        self.params = params
        self.mp = model_params
        self.mass = robot.mass_kg
        self.g = robot.gravity_mps2
        self.foot_r = model_params.foot_radius_m
        self._tau_hip = model_params.hip_torque_limit_nm
        self._tau_knee = model_params.knee_torque_limit_nm
        self._f6 = np.zeros(6)
        self._last_com_v: tuple[float, float] | None = None
        self._foot_geom_leg: dict[int, LegState] = {}
        self.legs: dict[str, LegState] = {}
        for leg in C.LEGS:
            sensor = model.sensor(C.foot_touch_sensor(leg))
            self.legs[leg] = LegState(
                leg,
                model.site(C.foot_site(leg)).id,
                int(model.sensor_adr[sensor.id]),
                int(model.jnt_dofadr[model.joint(C.hip_joint(leg)).id]),
                int(model.jnt_dofadr[model.joint(C.knee_joint(leg)).id]),
                model.actuator(C.hip_motor(leg)).id,
                model.actuator(C.knee_motor(leg)).id,
                int(model.jnt_qposadr[model.joint(C.hip_joint(leg)).id]),
                int(model.jnt_qposadr[model.joint(C.knee_joint(leg)).id]),
                robot.front_shoulder_in_body_m if leg == FRONT else robot.hind_shoulder_in_body_m,
            )
        for leg in C.LEGS:
            self._foot_geom_leg[model.geom(C.foot_geom(leg)).id] = self.legs[leg]
        # Foot site per leg pair: the point the controller drives (public, for displays).
        self.foot_site_ids: dict[str, int] = {leg: self.legs[leg].site_id for leg in C.LEGS}
        self._default_shapes = ForceShapes.from_gait(gait)
        # Constants of the 1 kHz tick, read once (the parameter sets are frozen).
        self._l1, self._l2 = robot.thigh_length_m, robot.shank_length_m
        self._min_foot_z = 0.02 - robot.leg_length_m
        self._max_force = robot.max_leg_force_n
        self._servo_max_force = 1.2 * robot.max_leg_force_n
        self._leg_order = (self.legs[FRONT], self.legs[HIND])
        self._data: mujoco.MjData | None = None  # the MjData whose views are bound below
        self.reset(2.4)

    # ------------------------------------------------------------------ commands
    def reset(self, speed_mps: float, t_s: float = 0.0) -> None:
        """Forget the gait state; the next front touchdown starts stride 0."""
        self.speed_command = check_range("speed_mps", speed_mps, 0.0, 6.0)
        self._pending_speed: float | None = None
        # Speed weight of the stance plans from the next one on; None: params.weight_speed.
        self.speed_weight: float | None = None
        self._speed_ramp: float | None = None
        self._pending_override: StrideOverride | None = None
        self.override: StrideOverride | None = None
        self.nominal = nominal_stride(
            max(self.speed_command, 0.1), self.robot, self.gait, self.params.speed_grid_mps
        )
        self.stride_start_s: float | None = None
        self.hind_scheduled_s: float | None = None
        self.stride_index = -1
        self.current: StrideRecord | None = None
        self.records: list[StrideRecord] = []
        self.speed_bias = 0.0  # integral of the stride speed error (m/s)
        self._last_com_v: tuple[float, float] | None = None
        for leg in self.legs.values():
            leg.placement_correction = 0.0
            leg.phase = SWING
            leg.expected_flight_s = self.gait.aerial_duration_s * 2 + self.gait.stance_duration_s
            # As if the swing had just finished, so a touchdown is accepted at once.
            leg.phase_start_s = t_s - self.gait.swing_fraction * leg.expected_flight_s
            curve = self.gait.swing_front if leg.name == FRONT else self.gait.swing_hind
            curve = absolute_curve(curve, self.gait, self.speed_command)
            leg.curve_x, leg.curve_z = curve.x_m, curve.z_m
            # Start as if the swing had finished: hold the touchdown offset.
            leg.lift_dx, leg.lift_dz = curve.x_m[-1], curve.z_m[-1]
            self._prepare_swing(leg)
        # Before the first front touchdown the hind pair is treated as landing on schedule.

    def start_on_orbit(self, t_s: float, traj=None) -> None:
        """Set the swing clocks as the model has them at a front touchdown at ``t_s``.

        The front pair has just finished its swing; the hind pair lifted off one
        aerial phase earlier at the mirror image of its touchdown offset (the
        planner model's assumption, see ``StrideTrajectory._swing``).
        """
        front, hind = self.legs[FRONT], self.legs[HIND]
        front.phase_start_s = t_s - front.expected_flight_s
        ta, ts = self.gait.aerial_duration_s, self.gait.stance_duration_s
        hind.phase_start_s = t_s - ta
        hind.expected_flight_s = 2 * ta + ts
        hind.lift_dx = -hind.curve_x[-1]
        hind.lift_dz = self.gait.swing_hind.z_m[-1]
        for leg in (front, hind):
            self._prepare_swing(leg)

    def set_speed(self, speed_mps: float, max_change_per_stride_mps: float | None = None) -> None:
        """Desired forward speed, taken up at the next front touchdown (one per stride).

        Args:
            speed_mps: Desired speed in [0, 6] m/s.
            max_change_per_stride_mps: If given, approach the speed by at most this much
                per stride (a ramp, e.g. for the start from standing); None jumps at once
                (the approach planner sends one command per stride itself).
        """
        self._pending_speed = check_range("speed_mps", speed_mps, 0.0, 6.0)
        self._speed_ramp = (
            None
            if max_change_per_stride_mps is None
            else check_range(
                "max_change_per_stride_mps", max_change_per_stride_mps, 0.0, 6.0, low_open=True
            )
        )

    def launch_from_standing(self, t_s: float, speed_mps: float = 2.4) -> None:
        """Start bounding from standing still on all four feet (both pairs in stance).

        Both pairs push once together (a small forward hop, the hind pair a little
        harder so the robot lands front first), then the normal gait takes over at the
        first front touchdown while the speed command ramps up to ``speed_mps`` by
        ``BoundingParams.startup_ramp_mps`` per stride.
        """
        speed = check_range("speed_mps", speed_mps, 0.0, 6.0)
        self.reset(self.params.startup_speed_mps, t_s)
        self.set_speed(speed, self.params.startup_ramp_mps)
        m, g, ts = self.mass, self.g, self.gait.stance_duration_s
        mean = shape_mean(self._default_shapes.front_z)
        # Vertical: weight over the stance plus a take-off velocity; horizontal: a nudge.
        az = m * (g * ts + self.params.startup_hop_mps) / (2.0 * mean * ts)
        ax = m * self.params.startup_speed_mps / (2.0 * mean * ts)
        shapes = self._default_shapes
        for leg, share in ((self.legs[FRONT], 0.9), (self.legs[HIND], 1.1)):
            leg.phase, leg.phase_start_s, leg.force_start_s = STANCE, t_s, t_s
            leg.alpha_x, leg.alpha_z = ax, share * az
            shp_x, shp_z = (shapes.front_x, shapes.front_z)
            leg.shapes = shape_key(shp_x), shape_key(shp_z)
            leg.feedback = False
            leg.expected_flight_s = self.gait.stance_duration_s

    def swing_end_s(self, leg: str) -> float | None:
        """Time the swing curve of ``leg`` ("front" or "hind") reaches its touchdown point.

        The foot then holds that point until it touches down, so a touchdown comes
        at this time at the earliest unless the ground is met on the way down.

        Returns:
            The time in s, or None when the leg is in stance.
        """
        if leg not in self.legs:
            raise ValueError(f"leg must be one of {sorted(self.legs)}, got {leg!r}")
        state = self.legs[leg]
        if state.phase != SWING:
            return None
        return state.phase_start_s + 1.0 / state.swing_rate

    def set_speed_weight(self, weight: float | None) -> None:
        """Weight of the lift-off speed error in the stance plans from the next one on.

        Args:
            weight: In (0, 1000] (the range of ``BoundingParams.weight_speed``, in
                (m/s)⁻²), or None for ``BoundingParams.weight_speed``. :meth:`reset`
                sets it back to None.

        Raises:
            ValueError: Naming the value and the range.
        """
        self.speed_weight = (
            None if weight is None else check_range("speed_weight", weight, 0.0, 1e3, low_open=True)
        )

    def telemetry(self) -> ControllerTelemetry:
        """A snapshot of the gait state and the last tick's forces (see :class:`LegTelemetry`)."""
        data, dt = self._data, self.params.control_period_s
        legs = []
        for name in C.LEGS:
            leg = self.legs[name]
            touch = 0.0 if data is None else float(data.sensordata[leg.touch_adr])
            legs.append(
                LegTelemetry(
                    name,
                    leg.phase,
                    touch > 1.0,
                    leg.site_id,
                    (float(leg.imp_x / dt), float(leg.imp_z / dt)),
                    (float(leg.des_x), float(leg.des_z)),
                )
            )
        return ControllerTelemetry(
            0.0 if data is None else float(data.time),
            self.stride_index,
            self.speed_command,
            self.speed_weight,
            self.override is not None,
            tuple(legs),
        )

    def override_next_stride(self, override: StrideOverride | None) -> None:
        """Drive the next stride (from the next front touchdown) with these force profiles."""
        if override is not None and not isinstance(override, StrideOverride):
            raise ValueError(f"override must be a StrideOverride or None, got {override!r}")
        self._pending_override = override

    # ------------------------------------------------------------------ helpers
    def foot_kinematics(self, leg: LegState, q: list[float], qd: list[float]):
        """:func:`sim.bounding.legs.foot_kinematics` of one leg with this robot's links."""
        return foot_kinematics(leg, q, qd, self._l1, self._l2)

    def _both_kinematics(self, q: list[float], qd: list[float]) -> None:
        """:func:`sim.bounding.legs.both_kinematics` into ``leg.kin``; keeps θ's cos/sin."""
        self._pitch_cos_sin = both_kinematics(self._leg_order, q, qd, self._l1, self._l2)

    def _bind(self, data: mujoco.MjData) -> None:
        """Views into ``data``'s arrays (its buffers never move), made once per MjData."""
        self._data = data
        self._qpos, self._qvel = data.qpos, data.qvel
        self._sensordata, self._qfrc_bias, self._ctrl = data.sensordata, data.qfrc_bias, data.ctrl

    def _shoulder(self, leg: LegState, x, z, th, vx, vz, w):
        """Shoulder position and velocity (x, z, ẋ, ż) in the world for a torso state."""
        c, s = math.cos(th), math.sin(th)
        d = leg.shoulder_x_body
        return x + d * c, z + d * s, vx - d * s * w, vz + d * c * w

    def _flight_time(self) -> float:
        if self.override is not None and self.override.flight_time_s is not None:
            return self.override.flight_time_s
        return self.gait.aerial_duration_s

    # ------------------------------------------------------------------ events
    def _start_stride(self, t: float, state: tuple[float, ...]) -> None:
        if self.current is not None:
            rec = self.current
            rec.t_end_s = t
            rec.duration_s = t - rec.t_start_s
            rec.mean_speed_mps = (state[0] - rec.state.x_m) / max(rec.duration_s, 1e-9)
            self.records.append(rec)
            if not rec.overridden:
                err = rec.speed_command_mps - rec.mean_speed_mps
                lim = self.params.speed_bias_limit_mps
                self.speed_bias = min(
                    max(self.speed_bias + self.params.speed_integral_gain * err, -lim), lim
                )
        if self._pending_speed is not None:
            if self._speed_ramp is None:
                self.speed_command = self._pending_speed
                self._pending_speed = None
            else:
                step = self._pending_speed - self.speed_command
                if abs(step) <= self._speed_ramp:
                    self.speed_command, self._pending_speed = self._pending_speed, None
                else:
                    self.speed_command += math.copysign(self._speed_ramp, step)
        self.override, self._pending_override = self._pending_override, None
        hind = self.legs[HIND]
        if self.override is not None and self.override.hind_reach_m is not None:
            if hind.phase == SWING and hind.curve_z:
                # Mid-swing (about a third through): moving the end point shifts the
                # target by u³ of the change, a few millimetres now.
                reach = min(self.override.hind_reach_m, self.robot.leg_length_m - 0.02)
                hind.curve_z = (*hind.curve_z[:-1], -reach)
                self._prepare_swing(hind)
        self.nominal = nominal_stride(
            max(self.speed_command, 0.1), self.robot, self.gait, self.params.speed_grid_mps
        )
        self.stride_index += 1
        self.stride_start_s = t
        self.hind_scheduled_s = t + self.gait.stance_duration_s + self.gait.aerial_duration_s
        self.current = StrideRecord(
            self.stride_index,
            t,
            BodyState(*state),
            self.speed_command,
            self.override is not None,
        )

    def stance_pitch(self, state, ax: float, az: float, foot_x: float, shp_x, shp_z):
        """:func:`sim.bounding.stance.stance_pitch` at this gait's stance and control period."""
        return stance_pitch(
            state,
            ax,
            az,
            foot_x,
            shp_x,
            shp_z,
            self.robot,
            self.gait.stance_duration_s,
            self.params.control_period_s,
        )

    def _plan_stance(
        self, leg: LegState, state, foot_x: float, shp_x, shp_z
    ) -> tuple[float, float]:
        """:func:`sim.bounding.stance.plan_stance` towards this stride's targets."""
        targets = StanceTargets(
            self.nominal, self.speed_command, self.speed_bias, self.speed_weight
        )
        front = leg.name == FRONT
        return plan_stance(
            front,
            state,
            foot_x,
            leg.foot_vx,
            shp_x,
            shp_z,
            targets,
            self.params,
            self.robot,
            self.gait,
        )

    def _begin_stance(self, leg: LegState, t: float, state, foot_x: float) -> None:
        ov = self.override
        front = leg.name == FRONT
        shapes = ov.shapes if ov is not None and ov.shapes is not None else self._default_shapes
        shp_x, shp_z = (shapes.front_x, shapes.front_z) if front else (shapes.hind_x, shapes.hind_z)
        ax_given = None if ov is None else (ov.alpha_x_front if front else ov.alpha_x_hind)
        az_given = None if ov is None else (ov.alpha_z_front if front else ov.alpha_z_hind)
        if ax_given is None or az_given is None:
            ax, az = self._plan_stance(leg, state, foot_x, shp_x, shp_z)
            ax = ax if ax_given is None else ax_given
            az = az if az_given is None else az_given
            leg_fb = True
        else:
            ax, az, leg_fb = ax_given, az_given, ov.feedback

        # Reference for the in-stance pitch PD: the model's own prediction of this stance.
        leg.pitch_ref, leg.pitch_rate_ref = (
            v.tolist() for v in self.stance_pitch(state, ax, az, foot_x, shp_x, shp_z)
        )
        leg.phase, leg.phase_start_s = STANCE, t
        leg.force_start_s = t
        leg.imp_err_x = leg.imp_err_z = 0.0
        leg.servo_active = True  # the impact of this very tick counts
        leg.des_x = leg.des_z = 0.0
        if ov is not None and not front and self.hind_scheduled_s is not None:
            # Time-switched like the model: an early hind foot waits, limp, for t2.
            leg.force_start_s = max(t, self.hind_scheduled_s)
        leg.foot_x_m = foot_x
        offset = foot_x - self._shoulder(leg, *self._torso_state)[0]
        if leg.curve_x:
            # Learn the landing error of the foot PD (placement rule: the curve's end x).
            err = offset - leg.curve_x[-1]
            gain = self.params.placement_learning_gain
            leg.placement_correction = min(max(leg.placement_correction - gain * err, -0.05), 0.05)
        rec = self.current
        if rec is not None:
            if front and rec.front_foot_offset_m is None:
                rec.front_foot_offset_m = offset
            elif not front and rec.hind_foot_offset_m is None:
                rec.hind_foot_offset_m = offset
        leg.alpha_x, leg.alpha_z = ax, az
        leg.shapes = (tuple(shp_x[0]), tuple(shp_x[1])), (tuple(shp_z[0]), tuple(shp_z[1]))
        leg.feedback = leg_fb
        if self.current is not None:
            self.current.scalings[f"alpha_x_{leg.name}"] = ax
            self.current.scalings[f"alpha_z_{leg.name}"] = az
            if not front and self.current.hind_touchdown_s is None:
                self.current.hind_touchdown_s = t

    def _prepare_swing(self, leg: LegState) -> None:
        prepare_swing(leg, self.gait.swing_fraction)

    def _begin_swing(self, leg: LegState, t: float, state, torso, foot) -> None:
        xs, zs, _, _ = self._shoulder(leg, *torso)
        leg.phase, leg.phase_start_s = SWING, t
        leg.lift_dx, leg.lift_dz = foot[0] - xs, foot[1] - self.foot_r - zs
        ts, ta, t2 = self.gait.stance_duration_s, self.gait.aerial_duration_s, self._flight_time()
        ov = self.override
        # The touchdown offset is the neutral point for the speed at touchdown: the
        # command in normal strides; before an overridden stride, the speed now (the
        # planner's model places that stride's feet with the touchdown ẋ).
        speed = state[3] if self._pending_override is not None else self.speed_command
        if leg.name == FRONT:
            leg.expected_flight_s = ta + ts + t2
            curve = ov.swing_front if ov is not None and ov.swing_front else self.gait.swing_front
        else:
            leg.expected_flight_s = t2 + ts + ta
            curve = ov.swing_hind if ov is not None and ov.swing_hind else self.gait.swing_hind
        curve = absolute_curve(curve, self.gait, speed)
        leg.curve_x, leg.curve_z = curve.x_m, curve.z_m
        self._prepare_swing(leg)
        rec = self.current
        if rec is not None:
            if leg.name == FRONT and rec.front_liftoff_s is None:
                rec.front_liftoff_s = t
            elif (
                leg.name == HIND and rec.hind_touchdown_s is not None and rec.hind_liftoff_s is None
            ):
                rec.hind_liftoff_s = t
                rec.hind_liftoff_state = BodyState(*state)

    # ------------------------------------------------------------------ control law
    def _measure_impulses(self, data: mujoco.MjData) -> None:
        """:func:`sim.bounding.stance.measure_impulses` into the legs and the current stride."""
        self._last_com_v = measure_impulses(
            self.model,
            data,
            self._foot_geom_leg,
            self._leg_order,
            self.mass,
            self.g,
            self.params.control_period_s,
            self._last_com_v,
            self.current,
            self._f6,
        )

    def compute(self, data: mujoco.MjData) -> None:
        """Run one control tick: update the gait, write ``data.ctrl``.

        Written for speed (it runs 1000 times per simulated second): small
        arrays are read once as Python lists, the swing curves are
        pre-converted to polynomials at lift-off, both legs' kinematics share one
        sin/cos of the pitch, and clamps are comparisons rather than ``min``/``max``
        calls (the same comparisons those make, so the same result, NaN included).
        """
        if data is not self._data:
            self._bind(data)
        q = self._qpos.tolist()
        qd = self._qvel.tolist()
        state = (q[0], q[1], q[2], qd[0], qd[1], qd[2])
        self._torso_state = state
        self._pitch_cos_sin = both_kinematics(self._leg_order, q, qd, self._l1, self._l2)
        servo = self.params.impulse_servo_time_s > 0.0 and (
            self.override is not None or self._pending_override is not None
        )
        if servo:
            self._measure_impulses(data)
        else:
            self._last_com_v = None
        t = data.time
        self._gait_events(data, t, state)
        saturated = self._write_torques(t, state, qd, servo)
        if self.current is not None:
            self._record_tick(data, saturated)

    def _gait_events(self, data: mujoco.MjData, t: float, state: tuple[float, ...]) -> None:
        """Lift-offs at the end of a stance's force profile, touchdowns from the touch sensors."""
        p, ts = self.params, self.gait.stance_duration_s
        sensors = self._sensordata.tolist()
        com_state = None  # whole-robot CoM state, computed only when an event needs it
        for leg in self._leg_order:
            if leg.phase == STANCE:
                if t - leg.force_start_s >= ts - 1e-9:
                    com_state = com_state or robot_state(self.model, data)
                    self._begin_swing(leg, t, com_state, state, leg.kin[:2])
                continue
            if sensors[leg.touch_adr] <= 1.0:
                continue
            if t - leg.phase_start_s < p.min_swing_fraction * leg.expected_flight_s:
                continue
            # A touchdown starts the stance whenever it comes (early or late): a swing
            # foot held against the moving ground would only brake the robot.
            com_state = com_state or robot_state(self.model, data)
            if leg.name == FRONT:
                self._start_stride(t, com_state)
            self._begin_stance(leg, t, com_state, leg.kin[0])

    def _write_torques(
        self, t: float, state: tuple[float, ...], qd: list[float], servo: bool
    ) -> bool:
        """Each leg's force through −Jᵀ (stance) or Jᵀ (swing), into ``data.ctrl``.

        Returns:
            Whether any motor command hit its limit.
        """
        p = self.params
        bias = self._qfrc_bias.tolist()  # gravity + Coriolis (from the last physics step)
        ctrl = self._ctrl
        sat = False
        for leg in self._leg_order:
            hd, kd = leg.hip_dof, leg.knee_dof
            jx_h, jz_h, jx_k, jz_k = leg.kin[4:]
            if leg.phase == STANCE:
                fx, fz = self._stance_force(leg, t, state, servo)
                # The leg pushes the ground with −F: τ = −Jᵀ F; the bias terms cancel the
                # legs' own gravity and velocity forces, as if they were massless (the model).
                th_h = -(jx_h * fx + jz_h * fz) - p.stance_damping_nms * qd[hd] + bias[hd]
                th_k = -(jx_k * fx + jz_k * fz) - p.stance_damping_nms * qd[kd] + bias[kd]
            else:
                fx, fz = swing_force(
                    leg, t, state, self._pitch_cos_sin, p, self._min_foot_z, self.foot_r
                )
                th_h = jx_h * fx + jz_h * fz + bias[hd]
                th_k = jx_k * fx + jz_k * fz + bias[kd]
            lh, lk = self._tau_hip, self._tau_knee
            if th_h > lh or th_h < -lh or th_k > lk or th_k < -lk:
                sat = True
            if -lh > th_h:
                th_h = -lh
            if lh < th_h:
                th_h = lh
            if -lk > th_k:
                th_k = -lk
            if lk < th_k:
                th_k = lk
            ctrl[leg.hip_act] = th_h
            ctrl[leg.knee_act] = th_k
        return sat

    def _stance_force(
        self, leg: LegState, t: float, state: tuple[float, ...], servo: bool
    ) -> tuple[float, float]:
        """The stance leg's force: profile and pitch PD, clipped, impulse-servoed, recorded."""
        p = self.params
        waiting = t < leg.force_start_s
        s = 0.0 if waiting else (t - leg.force_start_s) / self.gait.stance_duration_s
        fx, fz = stance_force(
            leg, s, waiting, state[1], state[2], state[5], p, self.robot.pitch_inertia_kgm2
        )
        fx, fz = clip_force(fx, fz, p.friction_coefficient, self._max_force)
        if servo and not leg.feedback:
            fx, fz = impulse_servo(leg, fx, fz, waiting, p, self._servo_max_force)
        rec = self.current
        if rec is not None:
            dt = p.control_period_s
            if leg.name == FRONT:
                ix, iz = rec.impulse_front_ns
                rec.impulse_front_ns = (ix + fx * dt, iz + fz * dt)
            else:
                ix, iz = rec.impulse_hind_ns
                rec.impulse_hind_ns = (ix + fx * dt, iz + fz * dt)
            if fz > rec.peak_force_n:
                rec.peak_force_n = fz
        return fx, fz

    def _record_tick(self, data: mujoco.MjData, saturated: bool) -> None:
        """The current stride's torque saturation and aerial-II apex."""
        rec = self.current
        if saturated:
            rec.torque_saturated = True
        if rec.hind_liftoff_s is not None and self.legs[FRONT].phase == SWING:
            zc = float(data.subtree_com[1, 2])  # whole-robot CoM height, aerial II
            if rec.apex_height_m is None or zc > rec.apex_height_m:
                rec.apex_height_m = zc
