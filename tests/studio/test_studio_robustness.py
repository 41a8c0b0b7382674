"""The Robustness tab without a browser: its form, its sampling, the A/B comparison."""

import dataclasses

import pytest
from studio_testing import free_port

from studio.panels.robustness import RobustnessPanel
from studio.settings import StudioSettings
from studio.sweep import SweepRequest, SweepResult, changed_panels, map_figure, sweep_settings


@pytest.fixture(scope="module")
def server():
    import viser

    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield srv
    srv.stop()


def fake_result(base, request, cleared):
    """A finished result whose rows say what ``cleared`` says (no episode is run)."""
    tasks = sweep_settings(base, request)
    result = SweepResult(request, base, tasks, finished=True)
    for k, (t, ok) in enumerate(zip(tasks, cleared, strict=True)):
        ob = t.obstacles.obstacles[0]
        result.rows[k] = {
            "index": k,
            "scenario": {"height_m": ob.height_m, "distance_m": ob.distance_m - t.robot.start_x_m},
            "cleared": ok,
            "outcome": "cleared" if ok else "collided",
        }
    return result


@pytest.mark.parametrize(
    ("fields", "needle"),
    [({"episodes": 0}, "episodes"), ({"episodes": 2.5}, "episodes"), ({"workers": 99}, "workers"),
     ({"height_range_m": (0.5, 0.3)}, "height max"), ({"distance_range_m": (0.2, 3.0)},
     "distance min"), ({"seed": -1}, "seed")],
)  # fmt: skip
def test_a_bad_request_names_its_field(fields, needle):
    with pytest.raises(ValueError, match=needle):
        SweepRequest(**fields)


def test_the_sampled_courses_are_the_panels_with_one_box_and_a_seed_each():
    base = dataclasses.replace(StudioSettings(), robot=dataclasses.replace(
        StudioSettings().robot, start_x_m=0.5))  # fmt: skip
    request = SweepRequest(episodes=5, height_range_m=(0.3, 0.4), distance_range_m=(3, 4), seed=9)
    tasks = sweep_settings(base, request)
    assert tasks == sweep_settings(base, request)  # deterministic in the seed
    assert [t.lidar.seed for t in tasks] == [9, 10, 11, 12, 13]
    for t in tasks:
        (ob,) = t.obstacles.obstacles
        assert 0.3 <= ob.height_m <= 0.4 and 3.0 <= ob.distance_m - 0.5 <= 4.0 + 1e-9
        assert ob.height_m == round(ob.height_m, 3) and ob.distance_m == round(ob.distance_m, 3)
        assert ob.depth_m == base.obstacles.obstacles[0].depth_m
        # Nothing else of the panels changes.
        assert dataclasses.replace(t, obstacles=base.obstacles, lidar=base.lidar) == base


def test_a_cell_replays_its_first_failure_else_its_first_episode():
    base = StudioSettings()
    request = SweepRequest(episodes=30, seed=4)
    result = fake_result(base, request, [k % 3 != 0 for k in range(30)])
    for cell in {result.cell_of(r) for r in result.rows.values()}:
        inside = [r for r in result.ordered() if result.cell_of(r) == cell]
        failed = [r["index"] for r in inside if not r["cleared"]]
        assert result.pick(cell) == (failed or [inside[0]["index"]])[0]
    cleared, total = result.grid()
    assert total.sum() == 30 and cleared.sum() == 20


def test_a_and_b_are_drawn_side_by_side_with_what_changed(server):
    base = StudioSettings()
    shapes = dataclasses.replace(base.shapes, front_z=((0.0, 0.9, 1.0, 1.0), (1.0, 1.0, 0.6, 0.0)))
    after = dataclasses.replace(base, shapes=shapes)
    assert changed_panels(base, after) == ["shapes"]
    request = SweepRequest(episodes=6, seed=2)
    panel = RobustnessPanel(server.gui, lambda: base, lambda s: None, lambda: True)
    panel.current = fake_result(base, request, [True, False, True, True, False, True])
    panel.keep_as_baseline()
    panel.current = fake_result(after, request, [True] * 6)
    panel._refresh()
    fig = map_figure(panel.shown())
    assert [t.type for t in fig.data].count("heatmap") == 2
    assert [a.text for a in fig.layout.annotations][:2] == ["A: 4/6 cleared", "B: 6/6 cleared"]
    text = panel._compare.content
    assert "A 4/6 → B 6/6" in text and "**shapes**" in text and "the same courses" in text
    assert len(panel.failures()) == 0  # B's failures: none
    panel.current = None
    panel._refresh()
    assert len(panel.failures()) == 2  # A's


def test_a_bad_form_is_refused_with_a_message_and_no_sweep(server):
    panel = RobustnessPanel(server.gui, StudioSettings, lambda s: None, lambda: True)
    panel._h.value = (45.0, 30.0)  # max below min
    assert not panel.start()
    assert "height max" in panel.status_text and not panel.running
    assert panel.current is None
