"""The simulation stack's fast paths against straightforward reference implementations.

Every optimisation of the per-step path must leave the simulation the same bit
for bit, so each is compared with the code it replaced (kept here as the
reference) at tolerance 0:

- the periodic orbit cached at the simulator's call sites vs a fresh solve;
- both legs' kinematics in one pass vs the per-leg ``foot_kinematics``;
- ``Simulator.step`` (cached views, contact test reordered) vs the original step,
  on a run into a box (contacts with the box and the ground, a fall);
- the touchdown bias folded in when read vs updated eagerly every stride;
- ``run_episode``'s loop (CoM x without a BodyState, finish line and clearance
  windows per course) vs the original loop, on a short course with a jump.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from planner.model import BodyState, Obstacle, build_stride, nominal_touchdown_state
from planner.model import periodic_bound as fresh_periodic_bound
from planner.params import GaitParams, RobotParams
from planner.pipeline import build_jump_planner
from sim.autonomy import Autonomy, AutonomyParams, Mode
from sim.bounding import FRONT, HIND
from sim.episode import (
    CLEAR_PAST_M,
    TIPPED_OVER_RAD,
    ClearanceMonitor,
    Scenario,
    run_episode,
)
from sim.lidar import LidarParams
from sim.simulator import Simulator, _orbit_feet, orbit_touchdown_state

ROBOT, GAIT = RobotParams(), GaitParams()


# --------------------------------------------------------------------------- orbit cache


@pytest.mark.parametrize("speed", [0.5, 1.8, 2.4, 2.4000000000000004, 3.1])
def test_cached_orbit_is_the_fresh_solve_bit_for_bit(speed):
    fresh = nominal_touchdown_state(speed, ROBOT, GAIT)
    cached = orbit_touchdown_state(speed, ROBOT, GAIT)
    assert cached == fresh  # a frozen dataclass: every field exactly equal
    assert orbit_touchdown_state(speed, ROBOT, GAIT) is cached  # a hit, not a re-solve
    pb = fresh_periodic_bound(speed, ROBOT, GAIT)
    feet = build_stride(pb.state, pb.scalings, GAIT.aerial_duration_s, ROBOT, GAIT).feet(0.0)[0]
    assert np.array_equal(_orbit_feet(speed, ROBOT, GAIT), feet)
    assert not _orbit_feet(speed, ROBOT, GAIT).flags.writeable  # shared: read-only


# --------------------------------------------------------------------------- kinematics


def test_both_legs_kinematics_equal_the_per_leg_method_bit_for_bit():
    sim = Simulator()
    sim.reset(2.4)
    sim.run(0.2)
    ctrl = sim.controller
    rng = np.random.default_rng(3)
    q0, qd0 = sim.data.qpos.copy(), sim.data.qvel.copy()
    for _ in range(500):
        q = (q0 + rng.normal(0.0, 0.5, q0.size)).tolist()
        qd = (qd0 + rng.normal(0.0, 3.0, qd0.size)).tolist()
        ctrl._both_kinematics(q, qd)
        for name in (FRONT, HIND):
            leg = ctrl.legs[name]
            assert leg.kin == ctrl.foot_kinematics(leg, q, qd)


# --------------------------------------------------------------------------- Simulator.step


class ReferenceSimulator(Simulator):
    """Simulator with the step as it was before the speed work."""

    def step(self) -> None:
        self.controller.compute(self.data)
        mujoco.mj_step(self.model, self.data, nstep=self._substeps)
        if self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            self.fell = True
        d = self.data
        sd = d.sensordata
        a0, a1 = self._touch_adr
        feet_down = (sd[a0] > 0.0) + (sd[a1] > 0.0)
        if d.ncon > feet_down or self._active_contacts or self._obstacle_near_reference():
            self._scan_contacts()

    def _obstacle_near_reference(self) -> bool:
        if not self.obstacles:
            return False
        x = float(self.data.qpos[0])
        return any(lo - 1.0 <= x <= hi + 1.0 for lo, hi in self._obstacle_spans)


@pytest.mark.parametrize("course", ["box", "flip"])
def test_step_equals_the_reference_step(course):
    # No autonomy. "box": the robot bounds into a 35 cm box 1.5 m ahead and hits it;
    # "flip": no box, a pitch kick throws the torso onto the ground (a fall far from boxes).
    sims = [cls(seed=4) for cls in (Simulator, ReferenceSimulator)]
    for sim in sims:
        sim.reset(2.4, seed=4)
        if course == "box":
            sim.place_obstacles([Obstacle(1.5, 0.35)], relative_to_x_m=sim.state().x_m)
        else:
            sim.data.qvel[2] = -25.0
    for _ in range(2500):
        for sim in sims:
            sim.step()
        a, b = sims
        assert a.data.qpos.tobytes() == b.data.qpos.tobytes()
        assert a.data.qvel.tobytes() == b.data.qvel.tobytes()
        assert a.fell == b.fell and a._active_contacts == b._active_contacts
    assert a.contact_events == b.contact_events
    kinds = {e.kind for e in a.contact_events}
    assert ("obstacle" if course == "box" else "body_ground") in kinds  # contacts exercised


# --------------------------------------------------------------------------- touchdown bias


def test_deferred_bias_equals_the_eager_update_bit_for_bit():
    loop = Autonomy.__new__(Autonomy)  # only the bias's state: no simulator or planner
    loop.params, loop.robot, loop.gait = AutonomyParams(), ROBOT, GAIT
    loop.touchdown_bias = np.array(loop.params.touchdown_bias, dtype=float)
    loop._bias_pending = []
    eager = np.array(loop.params.touchdown_bias, dtype=float)
    rng = np.random.default_rng(9)
    for k in range(7):
        state = BodyState(
            0.0,
            0.47 + rng.normal(0, 0.01),
            -0.1 + rng.normal(0, 0.02),
            2.4 + rng.normal(0, 0.2),
            -0.3 + rng.normal(0, 0.05),
            -2.9 + rng.normal(0, 0.3),
        )
        loop._learn_touchdown_bias(state)
        # The update as it was, every stride.
        orbit = nominal_touchdown_state(max(state.vx_mps, 0.5), ROBOT, GAIT)
        dev = np.array(
            [
                state.z_m - orbit.z_m,
                state.pitch_rad - orbit.pitch_rad,
                state.vz_mps - orbit.vz_mps,
                state.pitch_rate_radps - orbit.pitch_rate_radps,
            ]
        )
        if np.all(np.isfinite(dev)):
            eager += (dev - eager) / loop.params.bias_window_strides
        if k in (2, 6):  # read twice: folding in two batches equals folding in one
            loop._fold_touchdown_bias()
            assert loop.touchdown_bias.tobytes() == eager.tobytes()
    assert not loop._bias_pending


# --------------------------------------------------------------------------- episode loop


def reference_episode(scenario: Scenario, planner, trace: list) -> Autonomy:
    """run_episode's loop as it was before the speed work (the result assembly aside)."""
    sim = Simulator(
        lidar_params=LidarParams(noise_m=scenario.lidar_noise_m, dropout=scenario.lidar_dropout),
        seed=scenario.seed,
    )
    sim.reset(scenario.speed_mps, seed=scenario.seed)
    sim.place_obstacles(list(scenario.obstacles), relative_to_x_m=sim.state().x_m)
    params = AutonomyParams(nominal_speed_mps=scenario.speed_mps)
    loop = Autonomy(sim, jump_planner=planner, params=params, clock=scenario.clock())
    monitor = ClearanceMonitor(sim)
    limit = scenario.time_limit_s
    while sim.time_s < limit:
        loop.step()
        monitor.update()
        trace.append(np.concatenate([sim.data.qpos, sim.data.qvel]).tobytes())
        if abs(sim.data.qpos[2]) > TIPPED_OVER_RAD:
            sim.fell = True
        if sim.fell or loop.mode == Mode.STOPPED:
            break
        last_far = max((sim.obstacle_x0 + o.far_face_m for o in sim.obstacles), default=-math.inf)
        done = sim.state().x_m > last_far + CLEAR_PAST_M + 5.0 * scenario.speed_mps * 0.33
        if done and loop.mode in (Mode.RUNNING, Mode.RECOVERING):
            break
    loop.monitor_min = monitor.min_distance
    return loop


def test_episode_loop_equals_the_reference_loop_on_a_jump():
    planner = build_jump_planner()
    scenario = Scenario((Obstacle(3.5, 0.3),), speed_mps=2.4, seed=2)
    ref_trace: list = []
    ref = reference_episode(scenario, planner, ref_trace)
    new_trace: list = []

    def on_step(loop):
        d = loop.sim.data
        new_trace.append(np.concatenate([d.qpos, d.qvel]).tobytes())

    result = run_episode(scenario, on_step, jump_planner=planner)
    assert new_trace == ref_trace  # every step's state, bit for bit, and the same last step
    assert result.min_clearance_m == ref.monitor_min
    assert [e.mode for e in result.strides] == [e.mode for e in ref.log]
    assert any(o.jumped for o in result.obstacles)  # the course exercised a jump


def test_inline_shoulder_equals_the_method_bit_for_bit():
    # compute() inlines _shoulder for swing legs with the kinematics' cos/sin of θ.
    sim = Simulator()
    ctrl = sim.controller
    rng = np.random.default_rng(4)
    for _ in range(300):
        q = (sim.data.qpos + rng.normal(0.0, 0.5, sim.model.nq)).tolist()
        qd = (sim.data.qvel + rng.normal(0.0, 3.0, sim.model.nv)).tolist()
        ctrl._both_kinematics(q, qd)
        c, sn = ctrl._pitch_cos_sin
        for leg in ctrl.legs.values():
            d = leg.shoulder_x_body
            inline = (q[0] + d * c, q[1] + d * sn, qd[0] - d * sn * qd[2], qd[1] + d * c * qd[2])
            assert inline == ctrl._shoulder(leg, q[0], q[1], q[2], qd[0], qd[1], qd[2])


def test_controller_equals_the_baseline_revision_bit_for_bit(tmp_path):
    # BoundingController.compute as of the last revision before the speed work, loaded
    # from git, drives a second simulator; both must stay identical through a run
    # into a box (stance, swing, contact with the box; the impulse servo is off).
    import importlib.util
    import subprocess
    import sys
    from pathlib import Path

    try:
        src = subprocess.run(
            ["git", "show", "dbd7a6e:sim/bounding.py"],
            cwd=Path(__file__).resolve().parents[2],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError) as err:
        pytest.skip(f"baseline revision not available from git: {err}")
    path = tmp_path / "baseline_bounding.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("baseline_bounding", path)
    old = importlib.util.module_from_spec(spec)
    sys.modules["baseline_bounding"] = old
    spec.loader.exec_module(old)

    class OldController(old.BoundingController):
        def start_on_orbit(self, t_s, traj=None):  # its traj was never used
            super().start_on_orbit(t_s, traj)

    new_sim, old_sim = Simulator(seed=1), Simulator(seed=1)
    old_sim.controller = OldController(old_sim.model)
    for sim in (new_sim, old_sim):
        sim.reset(2.6, seed=1)
        sim.place_obstacles([Obstacle(2.0, 0.3)], relative_to_x_m=sim.state().x_m)
    for _ in range(2500):
        for sim in (new_sim, old_sim):
            sim.step()
        assert new_sim.data.ctrl.tobytes() == old_sim.data.ctrl.tobytes()
        assert new_sim.data.qpos.tobytes() == old_sim.data.qpos.tobytes()
    assert len(new_sim.strides) >= 5 and len(new_sim.strides) == len(old_sim.strides)
    for a, b in zip(new_sim.strides, old_sim.strides, strict=True):
        assert a.scalings == b.scalings and a.impulse_front_ns == b.impulse_front_ns
