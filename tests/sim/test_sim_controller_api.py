"""The controller's public interface: telemetry, speed weight, the cached periodic orbit."""

import threading

import mujoco
import numpy as np
import pytest

from planner.model import periodic_bound
from planner.params import GaitParams, RobotParams
from sim import constants as C
from sim.bounding import (
    STANCE,
    ControllerTelemetry,
    known_periodic_orbit,
    nominal_stride,
    nominal_stride_on_grid,
    periodic_orbit,
)
from sim.simulator import Simulator


def test_telemetry_follows_the_simulation():
    # Bounding, then an open-loop (overridden) stride, so that the impulse servo measures.
    sim = Simulator(seed=0)
    sim.reset(2.4)
    ctrl = sim.controller
    m, d = sim.model, sim.data
    for leg in C.LEGS:  # the foot site named in the MJCF, independently of the controller
        assert ctrl.foot_site_ids[leg] == m.site(C.foot_site(leg)).id
    sim.run_until_touchdown()
    sim.override_next_stride(ctrl_override(ctrl))
    seen = {STANCE: 0, "swing": 0, "contact": 0, "force": 0}
    mass, g, dt = sim.robot.mass_kg, sim.robot.gravity_mps2, ctrl.params.control_period_s
    v_last = None
    for _ in range(600):
        mujoco.mj_subtreeVel(m, d)
        v_now = d.subtree_linvel[1, [0, 2]].copy()  # CoM velocity the tick starts from
        sim.step()
        tel = ctrl.telemetry()
        assert isinstance(tel, ControllerTelemetry)
        assert tel.time_s == d.time and tel.stride_index == ctrl.stride_index
        assert [leg.name for leg in tel.legs] == list(C.LEGS)
        for leg in tel.legs:
            touch = d.sensordata[m.sensor_adr[m.sensor(C.foot_touch_sensor(leg.name)).id]]
            assert leg.contact == (touch > 1.0)
            assert leg.in_stance == (leg.phase == STANCE)
            seen[leg.phase] += 1
            seen["contact"] += leg.contact
            if leg.contact:  # a foot on the ground: its site sits one foot radius up
                z = d.site_xpos[leg.foot_site_id][2]
                assert z == pytest.approx(sim.mp.foot_radius_m, abs=0.01)
        total = np.sum([leg.measured_force_n for leg in tel.legs], axis=0)
        if total[1] != 0.0 and v_last is not None:
            # The feet's forces add up to the momentum change over the previous tick.
            seen["force"] += 1
            expected = mass * (v_now - v_last) / dt + (0.0, mass * g)
            assert total == pytest.approx(expected, rel=1e-9, abs=1e-6)
        v_last = v_now
        assert tel.leg("hind") is tel.legs[1]
    assert min(seen.values()) > 0, seen  # every branch exercised
    with pytest.raises(ValueError, match="middle"):
        tel.leg("middle")


def ctrl_override(ctrl):
    """The nominal α's as an open-loop override (so the impulse servo measures)."""
    from sim.bounding import StrideOverride

    nom = ctrl.nominal
    return StrideOverride(nom.alpha_x_front, nom.alpha_z, nom.alpha_x_hind, nom.alpha_z, 0.1)


def test_set_speed_weight_validates_and_resets():
    ctrl = Simulator().controller
    ctrl.set_speed_weight(2.5)
    assert ctrl.speed_weight == 2.5 and ctrl.telemetry().speed_weight == 2.5
    ctrl.set_speed_weight(None)
    assert ctrl.speed_weight is None
    for bad in (0.0, -1.0, 1001.0):
        with pytest.raises(ValueError, match=r"speed_weight.*\(0, 1000\]"):
            ctrl.set_speed_weight(bad)
    with pytest.raises(ValueError, match="speed_weight"):
        ctrl.set_speed_weight(float("nan"))
    ctrl.set_speed_weight(1.0)
    ctrl.reset(2.4)
    assert ctrl.speed_weight is None


def test_periodic_orbit_is_the_solve_cached():
    robot, gait = RobotParams(), GaitParams()
    speed = 2.3456
    assert known_periodic_orbit(speed, robot, gait) is None
    orbit = periodic_orbit(speed, robot, gait)
    assert orbit == periodic_bound(speed, robot, gait)  # frozen: every field exactly equal
    assert periodic_orbit(speed, robot, gait) is orbit
    assert known_periodic_orbit(speed, robot, gait) is orbit
    # Another gait is another orbit.
    other = GaitParams(aerial_duration_s=0.1)
    assert known_periodic_orbit(speed, robot, other) is None
    # Many threads asking at once all get a valid orbit, the same one once cached.
    got = []
    threads = [
        threading.Thread(target=lambda: got.append(periodic_orbit(1.75, robot, gait)))
        for _ in range(4)
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(got) == 4 and all(g == got[0] for g in got)


def test_nominal_stride_interpolates_the_grid_orbits():
    robot, gait = RobotParams(), GaitParams()
    a, b = nominal_stride_on_grid(2.4, robot, gait), nominal_stride_on_grid(2.5, robot, gait)
    assert a.alpha_x_front == float(periodic_orbit(2.4, robot, gait).scalings.alpha_x_front)
    mid = nominal_stride(2.425, robot, gait)
    w = (2.425 - 2.4) / 0.1
    assert mid.alpha_x_hind == pytest.approx((1 - w) * a.alpha_x_hind + w * b.alpha_x_hind)
    assert nominal_stride(2.4, robot, gait) is a
