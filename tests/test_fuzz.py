"""Fuzz the public API: any input either works or raises ValueError, and nothing NaN comes out.

Inputs mix plausible values with junk (NaN, ±inf, huge integers, bools,
numeric strings, None, lists). Accepted inputs must give finite results.

CI runs a derandomized, small number of examples per test (a few seconds in
all). The full campaign, ≥ 1000 inputs per test::

    CHEETAH_FUZZ=full python -m pytest -q tests/test_fuzz.py

(random, not derandomized: each full run explores new inputs).
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.approach import plan_approach
from planner.model import BodyState, Obstacle
from planner.params import (
    ApproachParams,
    GaitParams,
    JumpParams,
    PerceptionParams,
    RobotParams,
)
from planner.perception import detect_obstacle
from sim.episode import Scenario

FULL = os.environ.get("CHEETAH_FUZZ") == "full"


def fuzz(ci_examples: int):
    """Hypothesis settings: ``ci_examples`` derandomized in CI, 1000 random with FULL."""
    return settings(
        max_examples=1000 if FULL else ci_examples,
        derandomize=not FULL,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )


junk = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.booleans(),
    st.sampled_from(["0.3", "", "nan", "1e400"]),
    st.none(),
    st.lists(st.floats(allow_nan=True), max_size=3),
    st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
)


def plausible(value):
    """Values near a field's default: the accepted inputs the outputs are checked on."""
    if isinstance(value, bool):
        return st.booleans()
    if isinstance(value, int):
        return st.integers(value - 3, value + 3)
    if isinstance(value, float):
        scale = abs(value) or 1.0
        return st.floats(value - scale, value + scale, allow_nan=False)
    if isinstance(value, tuple) and value and all(isinstance(v, float) for v in value):
        return st.tuples(*(plausible(v) for v in value))
    return st.just(value)


def kwargs_for(cls):
    """A few fields of ``cls`` set to plausible or junk values."""
    default = cls()
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    return st.dictionaries(
        st.sampled_from(names),
        st.deferred(lambda: st.one_of(junk, *(plausible(getattr(default, n)) for n in names))),
        max_size=4,
    )


def all_finite(value, depth: int = 0) -> bool:
    """No NaN or ±inf anywhere in a result (dataclasses, sequences, arrays, numbers)."""
    if depth > 6:
        return True
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return True
    if isinstance(value, int | float | np.floating | np.integer):
        return math.isfinite(float(value))
    if isinstance(value, np.ndarray):
        return value.dtype.kind not in "fc" or bool(np.all(np.isfinite(value)))
    if isinstance(value, dict):
        return all(all_finite(v, depth + 1) for v in value.values())
    if isinstance(value, tuple | list):
        return all(all_finite(v, depth + 1) for v in value)
    if dataclasses.is_dataclass(value):
        return all(all_finite(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value))
    return True


PARAMS = [RobotParams, GaitParams, ApproachParams, PerceptionParams, JumpParams]


@pytest.mark.parametrize("cls", PARAMS, ids=lambda c: c.__name__)
@fuzz(60)
@given(data=st.data())
def test_params_accept_or_raise_value_error(cls, data):
    kwargs = data.draw(kwargs_for(cls))
    try:
        params = cls(**kwargs)
    except ValueError:
        return
    assert all_finite(params), params


@fuzz(150)
@given(values=st.lists(st.one_of(junk, st.floats(-3, 3)), min_size=6, max_size=6))
def test_body_state(values):
    try:
        state = BodyState(*values)
    except ValueError:
        return
    assert not any(isinstance(v, bool | str) for v in values), "a bool or string was a number"
    assert all_finite(state) and all(isinstance(v, float) for v in dataclasses.astuple(state))


@fuzz(150)
@given(values=st.lists(st.one_of(junk, st.floats(0, 10)), min_size=3, max_size=3))
def test_obstacle(values):
    try:
        ob = Obstacle(*values)
    except ValueError:
        return
    assert not any(isinstance(v, bool | str) for v in values), "a bool or string was a number"
    assert all_finite(ob) and ob.height_m > 0 and ob.depth_m > 0


@fuzz(40)
@given(
    d0=st.one_of(junk, st.floats(0.0, 12.0)),
    v0=st.one_of(junk, st.floats(0.0, 6.0)),
    search=st.sampled_from(["estimate", "window", "exhaustive", "bogus"]),
)
def test_plan_approach(d0, v0, search):
    try:
        plan = plan_approach(d0, v0, search=search)
    except ValueError:
        return
    if plan.feasible:
        assert plan.n_steps >= 1 and math.isfinite(plan.cost)
        for a in (plan.speed_changes_mps, plan.distances_m, plan.speeds_mps):
            assert np.all(np.isfinite(a))
    else:
        assert plan.reason


beams = st.integers(1, 600)


@fuzz(40)
@given(
    data=st.data(),
    n=beams,
    pitch=st.one_of(junk, st.floats(-0.5, 0.5)),
)
def test_detect_obstacle(data, n, pitch):
    angles = np.linspace(np.radians(45), np.radians(-90), n)
    ranges = data.draw(
        st.one_of(
            st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=n, max_size=n),
            st.lists(st.floats(0.05, 8.0), min_size=n, max_size=n),
            st.just([1.0] * max(0, n - 1)),  # one beam short
        )
    )
    if data.draw(st.booleans()):
        angles = data.draw(st.lists(st.floats(allow_nan=True), min_size=n, max_size=n))
    try:
        detection = detect_obstacle(ranges, angles, pitch)
    except ValueError:
        return
    assert detection is None or all_finite(detection)


@fuzz(60)
@given(
    kwargs=kwargs_for(Scenario),
    obstacles=st.lists(
        st.builds(Obstacle, st.floats(0.5, 20), st.floats(0.05, 0.6), st.floats(0.02, 1.0)),
        max_size=3,
    ),
)
def test_scenario(kwargs, obstacles):
    kwargs["obstacles"] = obstacles
    try:
        scenario = Scenario(**kwargs)
    except ValueError:
        return
    assert all_finite(scenario) and scenario.time_limit_s > 0


@pytest.mark.parametrize("obstacles", [None, 3.0, "boxes", Obstacle(2.0, 0.3)])
def test_scenario_refuses_obstacles_that_are_not_a_list(obstacles):
    with pytest.raises(ValueError, match="obstacles"):
        Scenario(obstacles=obstacles)


@pytest.mark.parametrize("seed", [None, True, "3", 2.5, math.nan])
def test_scenario_refuses_a_seed_that_is_not_an_integer(seed):
    with pytest.raises(ValueError, match="seed"):
        Scenario(seed=seed)


_PLANNER = None


def _planner():
    global _PLANNER
    if _PLANNER is None:
        from planner.jump import JumpPlanner

        # A short budget: an infeasible start tries every start until it, and the
        # outcome, not the speed, is under test.
        _PLANNER = JumpPlanner(params=JumpParams(max_iterations=15, max_solve_time_s=0.05))
    return _PLANNER


@fuzz(6)
@given(
    z=st.floats(0.2, 0.6),
    vx=st.floats(-1.0, 5.0),
    vz=st.floats(-1.0, 1.0),
    pitch=st.floats(-0.4, 0.4),
    distance=st.floats(0.05, 2.0),
    height=st.floats(0.01, 0.8),
)
def test_jump_planner_solve(z, vx, vz, pitch, distance, height):
    state = BodyState(0.0, z, pitch, vx, vz, 0.0)
    try:
        solution = _planner().solve(state, Obstacle(distance, height))
    except ValueError:  # a start the planner refuses (its ranges), said so
        return
    if solution.success:
        t = np.linspace(0.0, float(solution.trajectory.duration_s), 20)
        assert np.all(np.isfinite(solution.trajectory.state(t)))
        assert math.isfinite(solution.clearance_m)
    else:
        assert solution.reason


@fuzz(30)
@given(state=st.lists(junk, min_size=1, max_size=3), obstacle=junk)
def test_jump_planner_solve_refuses_junk(state, obstacle):
    with pytest.raises(ValueError):
        _planner().solve(state, obstacle)  # not a BodyState / Obstacle
