"""Headless MuJoCo simulation of the bounding quadruped: physics, controller, lidar, events.

:class:`Simulator` owns one compiled scene, one :class:`~sim.bounding.BoundingController`
and one :class:`~sim.lidar.Lidar`. ``step`` advances the physics at the model's
time step (2 kHz) and runs the controller at its own period (1 kHz).
Everything random (lidar noise) comes from the seed, and MuJoCo itself is
deterministic, so the same seed gives the same trajectory bit for bit.

Obstacles live in a pool of mocap boxes compiled into the scene (see
:func:`sim.model.scene_xml`): :meth:`Simulator.place_obstacles` moves and
resizes them in place, without recompiling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from planner.kinematics import leg_ik
from planner.model import (
    BodyState,
    Obstacle,
    build_stride,
    shoulder_position,
)
from planner.params import GaitParams, RobotParams, check_range
from sim import constants as C
from sim.bounding import (
    BoundingController,
    BoundingParams,
    StrideOverride,
    StrideRecord,
    periodic_orbit,
    robot_state,
)
from sim.lidar import Lidar, LidarParams, LidarScan
from sim.model import PARKED_OBSTACLE_POS, ModelParams, knee_sign, load_model

OBSTACLE_WIDTH_M = 1.0  # lateral extent of the boxes (the model is planar)


@dataclass(frozen=True)
class ContactEvent:
    """A robot geom starting to touch the floor or an obstacle.

    Attributes:
        time_s: Simulation time of the first step with the contact.
        robot_geom: Name of the robot's geom.
        other_geom: Name of the floor or obstacle geom.
        kind: "foot_ground", "body_ground" (any non-foot robot geom on the floor), or "obstacle".
        position_m: Contact position in the world (x, y, z).
    """

    time_s: float
    robot_geom: str
    other_geom: str
    kind: str
    position_m: tuple[float, float, float]


def orbit_touchdown_state(speed_mps: float, robot: RobotParams, gait: GaitParams) -> BodyState:
    """:func:`planner.model.nominal_touchdown_state`, from the cached :func:`periodic_orbit`.

    The cached object is the one the solver returned (a frozen BodyState), so
    results are the same bit for bit. Every episode of a sweep starts at the same speed.
    """
    return periodic_orbit(speed_mps, robot, gait).state


@lru_cache(maxsize=64)
def _orbit_feet(speed_mps: float, robot: RobotParams, gait: GaitParams) -> np.ndarray:
    """Feet (x, z front, x, z hind) at the orbit's front touchdown; cached, read-only."""
    pb = periodic_orbit(speed_mps, robot, gait)
    traj = build_stride(pb.state, pb.scalings, gait.aerial_duration_s, robot, gait)
    feet = np.array(traj.feet(0.0)[0])
    feet.setflags(write=False)
    return feet


_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


class Simulator:
    """Headless simulation of the scene with the bounding controller.

    Args:
        robot: Robot parameters (the MJCF is generated from them).
        gait: Gait parameters for the controller.
        controller_params: Controller gains.
        lidar_params: Lidar configuration (noise, drop-out).
        model_params: MJCF constants.
        seed: Seed of every random process (lidar noise and drop-outs).
    """

    def __init__(
        self,
        robot: RobotParams = RobotParams(),
        gait: GaitParams = GaitParams(),
        controller_params: BoundingParams = BoundingParams(),
        lidar_params: LidarParams = LidarParams(),
        model_params: ModelParams = ModelParams(),
        seed: int = 0,
    ):
        self.robot, self.gait, self.mp = robot, gait, model_params
        self.model = load_model(robot, model_params)
        self.data = mujoco.MjData(self.model)
        self.controller = BoundingController(
            self.model, robot, gait, controller_params, model_params
        )
        self.lidar = Lidar(self.model, lidar_params)
        self.control_period_s = controller_params.control_period_s
        ratio = self.control_period_s / self.model.opt.timestep
        self._substeps = max(1, round(ratio))
        if abs(ratio - self._substeps) > 1e-6:
            raise ValueError(
                f"control_period_s = {self.control_period_s:g} must be a multiple of the physics "
                f"time step {self.model.opt.timestep:g}"
            )
        m = self.model
        self._obstacle_geoms = [
            m.geom(C.obstacle_geom(i)).id for i in range(model_params.n_obstacles)
        ]
        self._obstacle_mocap = [
            int(m.body_mocapid[m.body(C.obstacle_body(i)).id])
            for i in range(model_params.n_obstacles)
        ]
        self._floor = m.geom(C.FLOOR_GEOM).id
        robot_body_ids = set()
        torso = m.body(C.TORSO_BODY).id
        for b in range(m.nbody):
            root = b
            while root != 0 and root != torso:
                root = m.body_parentid[root]
            if root == torso:
                robot_body_ids.add(b)
        self._robot_geom = np.array([m.geom_bodyid[g] in robot_body_ids for g in range(m.ngeom)])
        self._foot_geoms = {m.geom(C.foot_geom(leg)).id for leg in C.LEGS}
        self._robot_collision_geoms = [
            g for g in range(m.ngeom) if self._robot_geom[g] and m.geom_contype[g]
        ]
        self._names = [m.geom(g).name for g in range(m.ngeom)]
        self._touch_adr = [
            int(m.sensor_adr[m.sensor(C.foot_touch_sensor(leg)).id]) for leg in C.LEGS
        ]
        # Views into MjData (its buffers never move), read every step without a lookup.
        self._warnings = self.data.warning.number
        self._sensordata = self.data.sensordata
        self._qpos = self.data.qpos
        self.obstacles: list[Obstacle] = []
        self.reset(seed=seed)

    # ------------------------------------------------------------------ setup
    def reset(
        self,
        speed_mps: float = 2.4,
        seed: int | None = None,
        standing: bool = False,
        x_m: float = 0.0,
    ) -> None:
        """Reset time, state, controller and event logs.

        Args:
            speed_mps: Initial speed command. Unless ``standing``, the robot starts on the
                periodic bound at this speed, just before a front touchdown.
            seed: New seed (keeps the previous one when None).
            standing: Start standing still on all four feet instead: the controller hops
                into the bound and ramps the speed command up to ``speed_mps``.
            x_m: Initial torso x.
        """
        if seed is not None:
            self.seed = int(seed)
        self.lidar.seed(self.seed)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        d.qpos[0] = x_m
        self.controller.reset(max(speed_mps, 0.1))
        if not standing:
            s = orbit_touchdown_state(max(speed_mps, 0.1), self.robot, self.gait)
            d.qpos[0:3] = (x_m, s.z_m + 0.001, s.pitch_rad)
            d.qvel[0:3] = (speed_mps, s.vz_mps, s.pitch_rate_radps)
            # Feet where the model has them at front touchdown (hind pair still in flight).
            feet = _orbit_feet(max(speed_mps, 0.1), self.robot, self.gait)
            c, sn = math.cos(s.pitch_rad), math.sin(s.pitch_rad)
            for leg, (fx, fz) in ((C.FRONT, feet[0:2]), (C.HIND, feet[2:4])):
                xs, zs = shoulder_position(s.x_m, s.z_m, s.pitch_rad, leg, self.robot)
                # World-aligned offset → body frame; the foot site is the sphere centre.
                ox, oz = fx - xs, fz - zs + self.mp.foot_radius_m
                hip, knee = leg_ik(
                    (c * ox + sn * oz, -sn * ox + c * oz), self.robot, knee_sign(leg, self.mp)
                )
                d.qpos[m.jnt_qposadr[m.joint(C.hip_joint(leg)).id]] = hip
                d.qpos[m.jnt_qposadr[m.joint(C.knee_joint(leg)).id]] = knee
            self.controller.start_on_orbit(0.0)
        if standing:
            self.controller.launch_from_standing(float(d.time), speed_mps)
        mujoco.mj_forward(m, d)
        self.contact_events: list[ContactEvent] = []
        self._active_contacts: set[tuple[int, int]] = set()
        self.fell = False
        self.place_obstacles(self.obstacles, relative_to_x_m=None)

    def place_obstacles(
        self, obstacles: list[Obstacle], relative_to_x_m: float | None = 0.0
    ) -> None:
        """Put boxes on the track, replacing the current ones (no recompilation).

        Args:
            obstacles: Boxes; ``distance_m`` is measured from ``relative_to_x_m`` to the near face.
            relative_to_x_m: Reference x; None keeps ``self.obstacle_x0`` from the last call.

        Raises:
            ValueError: If there are more obstacles than pool slots.
        """
        if len(obstacles) > len(self._obstacle_geoms):
            raise ValueError(
                f"at most {len(self._obstacle_geoms)} obstacles (ModelParams.n_obstacles), "
                f"got {len(obstacles)}"
            )
        if relative_to_x_m is not None:
            self.obstacle_x0 = float(relative_to_x_m)
        elif not hasattr(self, "obstacle_x0"):
            self.obstacle_x0 = 0.0
        m, d = self.model, self.data
        self.obstacles = list(obstacles)
        self._obstacle_spans = [
            (self.obstacle_x0 + ob.distance_m, self.obstacle_x0 + ob.far_face_m) for ob in obstacles
        ]
        # Where a contact with a box is possible (1 m around it), for step's per-tick test.
        self._near_spans = [(lo - 1.0, hi + 1.0) for lo, hi in self._obstacle_spans]
        for i, (g, mocap) in enumerate(
            zip(self._obstacle_geoms, self._obstacle_mocap, strict=True)
        ):
            if i < len(obstacles):
                ob = obstacles[i]
                half = np.array([ob.depth_m / 2, OBSTACLE_WIDTH_M / 2, ob.height_m / 2])
                d.mocap_pos[mocap] = (self.obstacle_x0 + ob.distance_m + half[0], 0.0, half[2])
                m.geom_rgba[g, 3] = 1.0
            else:
                half = np.array([0.025, 0.5, 0.15])
                d.mocap_pos[mocap] = PARKED_OBSTACLE_POS
                m.geom_rgba[g, 3] = 0.0
            m.geom_size[g] = half
            # Broad- and mid-phase bounds must follow the new size.
            m.geom_rbound[g] = float(np.linalg.norm(half))
            m.geom_aabb[g] = (0.0, 0.0, 0.0, *half)
        mujoco.mj_forward(m, d)

    # ------------------------------------------------------------------ commands
    def set_speed(self, speed_mps: float) -> None:
        """Desired speed from the next stride on."""
        self.controller.set_speed(speed_mps)

    def override_next_stride(self, override: StrideOverride | None) -> None:
        """Force profiles for the next stride (jump or landing)."""
        self.controller.override_next_stride(override)

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """One control period: controller tick, then the physics sub-steps."""
        d = self.data
        self.controller.compute(d)
        mujoco.mj_step(self.model, d, nstep=self._substeps)
        if self._warnings[_BADQACC]:
            # MuJoCo reset the state after a divergence: count it as a fall, never NaN.
            self.fell = True
        # Scan contacts only when something besides the feet on the floor may touch:
        # more contacts than touching feet, or an obstacle within reach. Touching feet
        # count as 0 or 1, not 2: the test this replaced added two NumPy bools, which
        # is a logical or, so any contact beyond one foot's is scanned. Counting both
        # feet would change behaviour: it skips the scan when two contacts meet two
        # touching sensors, but a touch sensor also counts the shank capsule's contacts
        # inside its site's sphere, so two touching sensors need not be two foot
        # contacts (a body_ground contact could go unseen); and the active-contact set
        # would no longer hold the feet. Kept as it is, for bit-identical results.
        if self._active_contacts:
            self._scan_contacts()
            return
        ncon = d.ncon
        if ncon > 1 or (ncon == 1 and not self._feet_touching()) or self._near_obstacle():
            self._scan_contacts()

    def _feet_touching(self) -> bool:
        sd = self._sensordata
        a0, a1 = self._touch_adr
        return sd[a0] > 0.0 or sd[a1] > 0.0

    def run(self, duration_s: float, stop_on_fall: bool = True) -> None:
        """Step for a duration (stops early when the robot falls, if asked)."""
        check_range("duration_s", duration_s, 0.0, 1e5)
        n = round(duration_s / self.control_period_s)
        for _ in range(n):
            self.step()
            if stop_on_fall and self.fell:
                break

    def run_until_touchdown(self, timeout_s: float = 2.0) -> StrideRecord | None:
        """Step until the next front touchdown (a new stride starts); return the stride just done.

        This is the once-per-stride hook of the planner: at its return,
        ``controller.current.state`` is the touchdown state of the new stride and a
        speed command or an override set now applies from the *next* touchdown.

        Returns:
            The completed stride's record, or None on a fall or after ``timeout_s``.
        """
        check_range("timeout_s", timeout_s, 0.0, 60.0, low_open=True)
        n0 = len(self.strides)
        for _ in range(round(timeout_s / self.control_period_s)):
            self.step()
            if self.fell:
                return None
            if len(self.strides) > n0:
                return self.strides[-1]
        return None

    def _near_obstacle(self) -> bool:
        if not self.obstacles:
            return False
        x = float(self._qpos[0])
        for lo, hi in self._near_spans:
            if lo <= x <= hi:
                return True
        return False

    def _scan_contacts(self) -> None:
        d = self.data
        active: set[tuple[int, int]] = set()
        if d.ncon:
            geoms = d.contact.geom
            for k in range(d.ncon):
                g1, g2 = int(geoms[k, 0]), int(geoms[k, 1])
                if self._robot_geom[g2]:
                    g1, g2 = g2, g1
                if not self._robot_geom[g1] or self._robot_geom[g2]:
                    continue
                key = (g1, g2)
                active.add(key)
                if key in self._active_contacts:
                    continue
                if g2 == self._floor:
                    kind = "foot_ground" if g1 in self._foot_geoms else "body_ground"
                else:
                    kind = "obstacle"
                if kind != "foot_ground":
                    self.contact_events.append(
                        ContactEvent(
                            float(d.time),
                            self._names[g1],
                            self._names[g2],
                            kind,
                            tuple(float(v) for v in d.contact.pos[k]),
                        )
                    )
                    if kind == "body_ground":
                        self.fell = True
        self._active_contacts = active

    # ------------------------------------------------------------------ queries
    @property
    def time_s(self) -> float:
        """Simulation time."""
        return float(self.data.time)

    def state(self) -> BodyState:
        """Robot state (x, z, θ, ẋ, ż, θ̇) as the planner's :class:`BodyState`.

        Position and velocity are the whole robot's CoM (legs included), which is what
        the planner's massless-leg rigid body moves like; pitch and pitch rate are
        the torso's. Standing, the CoM is at the torso origin between the shoulders.
        """
        return BodyState(*robot_state(self.model, self.data))

    def scan(self) -> LidarScan:
        """One lidar scan from the current state."""
        return self.lidar.scan(self.data)

    @property
    def strides(self) -> list[StrideRecord]:
        """Completed strides, oldest first."""
        return self.controller.records

    def obstacle_clearance_m(self, max_distance_m: float = 2.0) -> list[float]:
        """Smallest signed distance from any robot collision geom to each placed obstacle.

        Uses ``mujoco.mj_geomDistance`` on the current poses (negative = penetration;
        ``max_distance_m`` when farther than that). One value per obstacle, in the
        order of :meth:`place_obstacles`.
        """
        check_range("max_distance_m", max_distance_m, 0.0, 100.0, low_open=True)
        m, d = self.model, self.data
        out = []
        for g in self._obstacle_geoms[: len(self.obstacles)]:
            best = max_distance_m
            for r in self._robot_collision_geoms:
                best = min(best, mujoco.mj_geomDistance(m, d, r, g, max_distance_m, None))
            out.append(float(best))
        return out

    def obstacle_contacts(self) -> list[ContactEvent]:
        """Robot–obstacle contact events so far."""
        return [e for e in self.contact_events if e.kind == "obstacle"]

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name (empty when clean)."""
        out = {}
        for i, w in enumerate(self.data.warning):
            if w.number:
                out[mujoco.mjtWarning(i).name] = int(w.number)
        return out
