"""The studio's compute-clock choice reaches the runs and the presets."""

import dataclasses

import pytest

from studio.presets import from_toml, to_toml
from studio.runner import scenario_from_settings
from studio.settings import ComputeSettings, StudioSettings


def test_the_runs_use_the_chosen_clock():
    default, _ = scenario_from_settings(StudioSettings())
    assert (default.timing, default.compute_scale) == ("modelled", 1.0)
    slow = dataclasses.replace(StudioSettings(), compute=ComputeSettings("modelled", 3.0))
    scenario, _ = scenario_from_settings(slow)
    assert (scenario.timing, scenario.compute_scale) == ("modelled", 3.0)
    assert scenario.clock().cost_s("jump_start") == 3.0 * default.clock().cost_s("jump_start")
    wall = dataclasses.replace(StudioSettings(), compute=ComputeSettings("wall"))
    assert scenario_from_settings(wall)[0].clock().name == "wall"


def test_the_choice_is_kept_in_presets():
    settings = dataclasses.replace(StudioSettings(), compute=ComputeSettings("modelled", 2.5))
    assert from_toml(to_toml(settings)).compute == ComputeSettings("modelled", 2.5)


@pytest.mark.parametrize(
    ("timing", "scale", "match"),
    [("fast", 1.0, "timing"), ("wall", 2.0, "modelled clock only"), ("modelled", 0.0, "scale")],
)
def test_bad_choices_are_refused(timing, scale, match):
    with pytest.raises(ValueError, match=match):
        ComputeSettings(timing, scale)
