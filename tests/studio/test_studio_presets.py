import dataclasses

import pytest

from planner.model import Obstacle
from planner.params import ApproachParams
from studio.presets import PresetError, from_toml, load_preset, save_preset, to_toml
from studio.settings import (
    ApproachSettings,
    LidarSettings,
    ObstacleSet,
    RobotStart,
    ShapeParams,
    StudioSettings,
)


def edited_settings() -> StudioSettings:
    rise, fall = (0.0, 0.6, 1.0, 1.0), (1.0, 0.9, 0.7, 0.0)
    return StudioSettings(
        obstacles=ObstacleSet((Obstacle(6.0, 0.2, 0.3), Obstacle(3.5, 0.35))),
        robot=RobotStart(2.9, 0.4),
        approach=ApproachSettings(
            ApproachParams(beta=0.25, mu=1.3, goal_distance_m=(0.4, 1.0)), search="exhaustive"
        ),
        shapes=ShapeParams(front_x=(rise, fall), hind_z=(fall[::-1], rise[::-1])),
        lidar=LidarSettings(0.02, 0.1, 0.5, 7),
    )


def test_round_trip(tmp_path):
    settings = edited_settings()
    path = save_preset(settings, tmp_path / "sub" / "p.toml")
    assert load_preset(path) == settings
    assert from_toml(to_toml(StudioSettings())) == StudioSettings()


def test_obstacles_sorted_and_missing_keys_default():
    loaded = from_toml("[robot]\nspeed_mps = 3.0\n")
    assert loaded.robot == RobotStart(3.0, 0.0)
    assert loaded.approach == StudioSettings().approach
    assert [o.distance_m for o in edited_settings().obstacles.obstacles] == [3.5, 6.0]


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[robot\nspeed_mps = 2", "not valid TOML"),
        ("[robot]\nspeed_mps = 99.0", "speed_mps must be in [0.5, 5]"),
        ("[robot]\nsped = 2.0", "unknown key(s) in robot: sped"),
        ("[approach.params]\nbeta = 1.5", "beta must be in (0, 1)"),
        ("[approach.params]\nq_final = [[1.0, 2.0], [2.0, 1.0]]", "positive definite"),
        ("[[obstacles.obstacles]]\ndistance_m = 3.0\nheight_m = -1.0", "height_m"),
        ("[shapes]\nfront_z = [[0, 0, 0, 0], [0, 0, 0, 0]]", "carry the weight"),
        ("[lidar]\nseed = 1.5", "seed must be an integer"),
        ("robot = 3", "robot must be a table"),
        ('[approach]\nsearch = "bogus"', "search must be one of"),
    ],
)
def test_malformed_presets_give_messages(text, needle):
    with pytest.raises(PresetError) as info:
        from_toml(text)
    assert needle in str(info.value)


def test_unreadable_file(tmp_path):
    with pytest.raises(PresetError, match="cannot read"):
        load_preset(tmp_path / "missing.toml")
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(PresetError):
        load_preset(tmp_path / "bin.toml")


def test_every_panel_field_is_written():
    text = to_toml(edited_settings())
    for section in ("obstacles", "robot", "approach", "shapes", "lidar"):
        assert f"[{section}" in text
    for f in dataclasses.fields(ApproachParams):
        assert f"{f.name} = " in text


def test_a_field_whose_default_is_none_is_read_back():
    """An optional field ("auto" by default) set in a preset is read, not left at auto."""
    s = StudioSettings()
    assert s.jump.max_force_n is None and s.jump.landing_foot_offset_m is None
    jump = dataclasses.replace(s.jump, max_force_n=900.0, landing_foot_offset_m=-0.02)
    back = from_toml(to_toml(dataclasses.replace(s, jump=jump)))
    assert back.jump.max_force_n == 900.0
    assert back.jump.landing_foot_offset_m == -0.02
    assert back == dataclasses.replace(s, jump=jump)


def test_paper_defaults_are_table_one_and_robot_defaults_the_tuned_presets():
    from planner.params import JumpParams
    from planner.tuned import ROBOT_APPROACH, ROBOT_JUMP
    from studio.settings import paper_defaults, robot_defaults

    paper, robot = paper_defaults(), robot_defaults()
    assert robot == StudioSettings()
    assert robot.approach.params == ROBOT_APPROACH and robot.jump == ROBOT_JUMP
    # Table I: beta 0.3, goal box 0.5-0.9 m at 1.8-3.2 m/s (the paper's robot).
    assert paper.approach.params.beta == 0.3
    assert paper.approach.params.goal_distance_m == (0.5, 0.9)
    assert paper.approach.params.goal_speed_mps == (1.8, 3.2)
    assert paper.jump == JumpParams()
    # Only the planner parameters differ.
    assert dataclasses.replace(paper, approach=robot.approach, jump=robot.jump) == robot
