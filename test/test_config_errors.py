"""Bad input fails before any work, with a message naming the key, the value and what is allowed."""

import pytest

from trainbridge_ros import api
from trainbridge_ros.model.errors import ConfigError
from trainbridge_ros.model.system import build_system


def fails(overrides, key, *fragments):
    with pytest.raises(ConfigError) as exc:
        build_system(api.load("single_span", overrides))
    msg = str(exc.value)
    assert exc.value.key == key and key in msg, msg
    for f in fragments:
        assert f in msg, msg
    return msg


def test_unknown_key_suggests_the_right_one():
    fails({"train.sped_kmh": 300.0}, "train.sped_kmh", "not a known key", "did you mean train.speed_kmh")


def test_unknown_key_lists_its_section():
    """No close match for 'dt': the message lists the keys of solver, so time_step_s can be found."""
    msg = fails({"solver.dt": 1e-4}, "solver.dt", "not a known key", "keys of solver:", "time_step_s",
                "record_every")
    assert "(+overrides)" in msg


def test_missing_key(tmp_path):
    text = api.load("single_span").source
    lines = [ln for ln in open(text).read().splitlines() if "wheelset_mass_kg" not in ln]
    p = tmp_path / "broken.yaml"
    p.write_text("\n".join(lines))
    with pytest.raises(ConfigError) as exc:
        api.load(p)
    assert exc.value.key == "car.wheelset_mass_kg" and "missing" in str(exc.value)
    assert str(p) in str(exc.value)


@pytest.mark.parametrize("key,value", [
    ("car.body_mass_kg", 0.0), ("car.body_mass_kg", -5.0), ("bridge.second_moment_m4", 0.0),
    ("track.segment_length_m", -1.25), ("solver.time_step_s", 0.0), ("rail.mass_per_length_kg_per_m", "heavy"),
])
def test_non_positive_or_wrong_type(key, value):
    fails({key: value}, key, "a number")


@pytest.mark.parametrize("speed", [0.0, -10.0, 500.1, 900.0])
def test_speed_outside_range(speed):
    fails({"train.speed_kmh": speed}, "train.speed_kmh", "> 0", "<= 500")


def test_time_step_too_coarse_for_contact():
    fails({"solver.time_step_s": 1e-3}, "solver.time_step_s", "steps per period", "contact")


def test_train_does_not_fit_the_track():
    fails({"track.approach_length_m": 40.0, "track.fit_train": False}, "train.initial_gap_m", "approach")
    fails({"track.exit_length_m": 30.0, "track.fit_train": False}, "train.run_out_m", "exit")


def test_support_list_length_and_kind():
    fails({"bridge.support_kinds": ["rigid"]}, "bridge.support_kinds", "2 entries")
    fails({"bridge.support_kinds": ["rigid", "soft"]}, "bridge.support_kinds", "rigid or spring")
    fails({"bridge.support_kinds": ["rigid", "spring"]}, "bridge.support_stiffness_n_per_m", "> 0")


def test_choice_and_segment_multiple():
    fails({"contact.model": "kalker"}, "contact.model", "hertz, linear")
    fails({"track.approach_length_m": 61.0}, "track.approach_length_m", "whole multiple")


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.yaml"):
        api.load(tmp_path / "nope.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("/**:\n  ros__parameters: [1, 2\n")
    with pytest.raises(ConfigError, match="valid YAML"):
        api.load(p)
