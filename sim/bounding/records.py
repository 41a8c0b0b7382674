"""What the bounding controller records and reports: strides, telemetry, the measured state.

:class:`StrideRecord` is the log of one stride (front touchdown to the next);
:class:`ControllerTelemetry` is a snapshot of the controller after a tick, for
displays; :func:`robot_state` is the planner model's state measured in MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco

from planner.model import BodyState

STANCE, SWING = "stance", "swing"  # a leg pair's phase


@dataclass
class StrideRecord:
    """What happened in one stride (front touchdown to the next).

    Attributes:
        index: Stride number, from 0.
        t_start_s: Time of the front touchdown that began it.
        state: Torso state at that touchdown.
        speed_command_mps: Desired speed during the stride.
        overridden: Whether a :class:`StrideOverride` drove it.
        scalings: The α's actually used, as planned at each stance start
            (feedback inside the stance comes on top).
        front_liftoff_s: End of the front stance.
        hind_touchdown_s: Start of the hind stance (None if it never came).
        hind_liftoff_s: End of the hind stance.
        t_end_s: Time of the next front touchdown.
        duration_s: Stride period.
        mean_speed_mps: Mean forward speed over the stride (Δx / Δt).
        impulse_front_ns: Commanded ground impulse (x, z) of the front stance.
        impulse_hind_ns: Commanded ground impulse (x, z) of the hind stance.
        measured_impulse_front_ns: Ground impulse (x, z) measured on the front feet in
            this stride (from the robot's momentum; only when the impulse servo runs).
        measured_impulse_hind_ns: The same for the hind feet.
        peak_force_n: Largest commanded vertical force of the stride.
        torque_saturated: Whether any motor command hit its limit.
        hind_liftoff_state: Robot state at hind lift-off (start of aerial II).
        front_foot_offset_m: Front foot x minus front shoulder x at the front touchdown
            (the model's placement rule puts it at the swing curve's touchdown x).
        hind_foot_offset_m: The same for the hind pair at its touchdown.
        apex_height_m: Highest torso height in aerial II.
    """

    index: int
    t_start_s: float
    state: BodyState
    speed_command_mps: float
    overridden: bool
    scalings: dict[str, float] = field(default_factory=dict)
    front_liftoff_s: float | None = None
    hind_touchdown_s: float | None = None
    hind_liftoff_s: float | None = None
    t_end_s: float | None = None
    duration_s: float | None = None
    mean_speed_mps: float | None = None
    impulse_front_ns: tuple[float, float] = (0.0, 0.0)
    impulse_hind_ns: tuple[float, float] = (0.0, 0.0)
    measured_impulse_front_ns: tuple[float, float] = (0.0, 0.0)
    measured_impulse_hind_ns: tuple[float, float] = (0.0, 0.0)
    peak_force_n: float = 0.0
    torque_saturated: bool = False
    hind_liftoff_state: BodyState | None = None
    front_foot_offset_m: float | None = None
    hind_foot_offset_m: float | None = None
    apex_height_m: float | None = None


def robot_state(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[float, ...]:
    """(x, z, θ, ẋ, ż, θ̇): whole-robot CoM position and velocity, torso pitch and rate.

    The planner's rigid body is the whole robot with massless legs, so its CoM
    and momentum are the robot's; the pitch is the torso's (the MJCF puts the
    standing robot's CoM at the torso origin, between the shoulders).
    """
    mujoco.mj_subtreeVel(model, data)
    torso = 1  # the first body after the world (checked by the tests)
    com = data.subtree_com[torso]
    vel = data.subtree_linvel[torso]
    return (
        float(com[0]),
        float(com[2]),
        float(data.qpos[2]),
        float(vel[0]),
        float(vel[2]),
        float(data.qvel[2]),
    )


@dataclass(frozen=True)
class LegTelemetry:
    """One leg pair's controller state after the last control tick (for display and logs).

    Attributes:
        name: "front" or "hind".
        phase: "stance" or "swing" (:data:`STANCE`, :data:`SWING`).
        contact: Whether the foot's touch sensor reads above the controller's 1 N
            touchdown threshold, in the data as it is now (after the physics steps).
        foot_site_id: MuJoCo id of the foot site (the point the controller drives).
        measured_force_n: Ground force (x, z) on the feet over the last tick, from the
            robot's momentum change split by contact force (only while the impulse
            servo runs, i.e. in and before overridden strides; else zero or stale).
        profile_force_n: Force (x, z) of the stance profile at the last tick, as fed to
            the impulse servo (zero when it is off or the leg swings).
    """

    name: str
    phase: str
    contact: bool
    foot_site_id: int
    measured_force_n: tuple[float, float]
    profile_force_n: tuple[float, float]

    @property
    def in_stance(self) -> bool:
        """Whether the leg is in stance."""
        return self.phase == STANCE


@dataclass(frozen=True)
class ControllerTelemetry:
    """Snapshot of :class:`BoundingController` (see :meth:`BoundingController.telemetry`).

    Attributes:
        time_s: Simulation time of the data the snapshot was taken from.
        stride_index: Current stride, −1 before the first front touchdown.
        speed_command_mps: Desired speed of the current stride.
        speed_weight: Speed weight of the stance plans (None: ``BoundingParams.weight_speed``).
        overridden: Whether a :class:`StrideOverride` drives the current stride.
        legs: Per leg pair, in the order of ``sim.constants.LEGS`` (front, hind).
    """

    time_s: float
    stride_index: int
    speed_command_mps: float
    speed_weight: float | None
    overridden: bool
    legs: tuple[LegTelemetry, ...]

    def leg(self, name: str) -> LegTelemetry:
        """The telemetry of leg pair ``name`` ("front" or "hind")."""
        for leg in self.legs:
            if leg.name == name:
                return leg
        raise ValueError(f"leg must be one of {[leg.name for leg in self.legs]}, got {name!r}")
