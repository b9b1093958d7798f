"""Config loading: every bad input gives one ConfigError naming the file and key path."""

import copy
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:
    import tomli as tomllib

from hfcosim.config import dump_toml
from hfcosim.cosim.builder import load_config
from hfcosim.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
BASE = tomllib.loads((ROOT / "configs" / "impedance_wall.toml").read_text())


def write(tmp_path, data, name="case.toml"):
    path = tmp_path / name
    path.write_text(dump_toml(data))
    return path


def mutated(**changes):
    data = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        keys = dotted.split("__")
        node = data
        for k in keys[:-1]:
            node = node[k]
        if value is DELETE:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return data


DELETE = object()


def test_shipped_config_loads_and_round_trips_through_dump_toml(tmp_path):
    resolved = load_config(ROOT / "configs" / "impedance_wall.toml")
    saved = {k: v for k, v in resolved.items() if not k.startswith("_")}
    again = load_config(write(tmp_path, saved))
    assert {k: v for k, v in again.items() if not k.startswith("_")} == saved
    # defaults are filled in the resolved config
    assert resolved["components"]["contact"]["settle_window"] == 0.5


CASES = [
    # (change, key path in the message, words in the message)
    ({"scenario__stepsize": 0.1}, "scenario.stepsize", "unknown key"),
    ({"extra": {"a": 1}}, "extra", "unknown top-level key"),
    ({"scenario__step": "fast"}, "scenario.step", "not a number"),
    ({"scenario__step": 0.0}, "scenario.step", "out of range; allowed: a number > 0.0"),
    ({"scenario__step": -1e-3}, "scenario.step", "out of range"),
    ({"scenario__stop_time": -1.0}, "scenario.stop_time", "must be after start_time"),
    ({"scenario__output_interval": 0.0015}, "scenario.output_interval", "multiple"),
    ({"scenario__name": DELETE}, "scenario.name", "missing required key"),
    ({"components__ctrl__type": "pid"}, "components.ctrl.type", "unknown component type"),
    ({"components__ctrl__Dd": DELETE}, "components.ctrl.Dd", "missing required key"),
    ({"components__ctrl__Kd": [100.0, -1.0]}, "components.ctrl.Kd",
     "out of range; allowed: an array of numbers of length 2 > 0.0 (target stiffness Kd, N/m; diagonal, "
     "positive definite)"),
    ({"components__ctrl__Kd": [100.0]}, "components.ctrl.Kd", "has 1 elements"),
    ({"components__ctrl__mass_scale": 0.0}, "components.ctrl.mass_scale", "out of range"),
    ({"components__ctrl__gain": 3}, "components.ctrl.gain", "unknown key"),
    ({"components__centre__duration": 0.0}, "components.centre.duration", "out of range"),
    ({"components__centre__start": [1.0, "a"]}, "components.centre.start", "not a number"),
    ({"components__contact__settle_window": True}, "components.contact.settle_window",
     "not a number"),
    ({"wiring__connections": ["arm.x => wall.x"]}, "wiring.connections[0]", "must be written"),
    ({"wiring__links": []}, "wiring.links", "unknown key"),
]


@pytest.mark.parametrize("change, key, words", CASES, ids=[c[1] for c in CASES])
def test_bad_config_names_file_key_and_allowed(tmp_path, change, key, words):
    path = write(tmp_path, mutated(**change))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert message.startswith(str(path)), message
    assert f": {key}: " in message, message
    assert words in message, message
    assert info.value.key == key


def test_negative_mass_in_controller_model_names_the_nested_key(tmp_path):
    data = mutated()
    data["components"]["ctrl"]["model"]["m1"] = -1.0
    path = write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.key == "components.ctrl.model.m1"
    assert "must be >= 0" in str(info.value)
    # the error is raised while loading: building the system is never reached


def test_unknown_model_parameter_is_rejected(tmp_path):
    data = mutated()
    data["components"]["ctrl"]["model"]["mass"] = 1.0
    with pytest.raises(ConfigError, match=r"components\.ctrl\.model\.mass: unknown model parameter"):
        load_config(write(tmp_path, data))


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[scenario\nname = 1\n")
    with pytest.raises(ConfigError, match=r"broken\.toml: not valid TOML"):
        load_config(path)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "nope.toml")


@pytest.mark.parametrize("given, missing", [({"encoder_counts_per_rev": 131072}, "velocity_noise"),
                                            ({"velocity_noise": 1e-4}, "encoder_counts_per_rev")])
def test_pric_encoder_estimator_needs_both_keys(tmp_path, given, missing):
    data = tomllib.loads((ROOT / "configs" / "ch4" / "case4_pric_errors.toml").read_text())
    data["components"]["ctrl"].update(given)
    path = write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.key == f"components.ctrl.{missing}"
    assert "estimator" in str(info.value)


def test_pric_encoder_estimator_rejects_a_bad_count(tmp_path):
    data = tomllib.loads((ROOT / "configs" / "ch4" / "case4_pric_errors.toml").read_text())
    data["components"]["ctrl"].update({"encoder_counts_per_rev": 0, "velocity_noise": 1e-4})
    with pytest.raises(ConfigError) as info:
        load_config(write(tmp_path, data))
    assert info.value.key == "components.ctrl.encoder_counts_per_rev"
