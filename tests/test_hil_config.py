"""HIL config validation: every mistake is a HILConfigError naming the file and the key,
raised before t = 0."""

import copy
from pathlib import Path

import pytest

from hfcosim.errors import ConfigError, HfcosimError
from hfcosim.hil import HILConfigError, load_hil_config, run_hil
from hfcosim.hil.config import parse_hil_config, read_toml_file
from hfcosim.hil.runner import prepare

ROOT = Path(__file__).resolve().parents[1]
HIL_DIR = ROOT / "configs" / "hil"
BASE = read_toml_file(HIL_DIR / "impedance_wall.toml")


def _check(mutate, key, *words, built=False):
    raw = copy.deepcopy(BASE)
    mutate(raw)
    with pytest.raises(ConfigError) as info:
        cfg = parse_hil_config(raw, file=str(HIL_DIR / "impedance_wall.toml"), base_dir=HIL_DIR)
        if built:
            prepare(cfg)
    err = info.value
    assert isinstance(err, HfcosimError)
    assert err.key == key, (err.key, str(err))
    for w in words:
        assert w in str(err), (w, str(err))
    assert str(err).startswith(str(HIL_DIR / "impedance_wall.toml"))


def _set(path, value):
    def mutate(raw):
        node = raw
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return mutate


def _conns(transform):
    def mutate(raw):
        raw["controller"]["connections"] = transform(raw["controller"]["connections"])
    return mutate


def test_the_shipped_hil_configs_load():
    names = set()
    for path in sorted(HIL_DIR.glob("*.toml")):
        cfg = load_hil_config(path)
        assert cfg.step * cfg.system.rate_hz == pytest.approx(1.0)
        prepare(cfg)   # the mapping fits the built direct system
        names.add(path.name)
    assert {"pric_case4.toml", "cable_gamma1_fd.toml", "cog_single.toml"} <= names


def test_unknown_top_level_key():
    _check(_set(["mapping"], {}), "mapping", "allowed")


def test_scenario_missing():
    _check(_set(["scenario"], "../nowhere.toml"), "scenario", "not found")


def test_unknown_hil_key():
    _check(_set(["hil", "mod"], "lockstep"), "hil.mod", "allowed")


def test_rate_must_match_the_step():
    _check(_set(["hal", "rate_hz"], 500.0), "hal.rate_hz", "1 / scenario.step", "1000")


def test_hal_errors_are_keyed_below_hal():
    _check(_set(["hal", "devices", "joint2", "node_id"], 1), "hal.devices.joint2.node_id", "node id 1")


def test_bus_load_over_100_percent_is_refused_before_the_run(tmp_path):
    cfg = load_hil_config(HIL_DIR / "impedance_wall.toml",
                          overrides={"hal": {"bus": {"bitrate": 500000}}})
    with pytest.raises(HILConfigError) as info:
        run_hil(cfg, outdir=tmp_path, plots=False)
    assert info.value.key == "hal" and "does not fit" in str(info.value)
    assert not (tmp_path / "results.csv").exists()


def test_mapping_names_an_unknown_device():
    _check(_set(["devices", "joint3"], {"position": "arm.q1"}), "devices.joint3", "no hal device", "joint1")


def test_mapping_key_not_for_this_device_type():
    _check(_set(["devices", "ft", "position"], "arm.q1"), "devices.ft.position", "allowed: force, moment")


def test_sample_is_neither_signal_nor_number():
    _check(_set(["devices", "joint1", "position"], "q1"), "devices.joint1.position", "component.port")


def test_sample_names_an_unknown_port():
    _check(_set(["devices", "joint1", "position"], "arm.qq1"), "devices.joint1.position",
           "no output 'qq1'", built=True)


def test_effort_must_be_a_plant_input():
    _check(_set(["devices", "joint1", "effort"], "arm.q1"), "devices.joint1.effort", "no input 'q1'", built=True)


def test_unknown_device_quantity():
    _check(_conns(lambda c: c + ["joint1.torque -> ctrl.q1"]), "controller.connections[8]", "position")


def test_controller_input_fed_twice():
    _check(_conns(lambda c: c + ["joint2.position -> ctrl.q1"]), "controller.connections[8]", "twice")


def test_ft_sensors_cannot_be_commanded():
    _check(_conns(lambda c: c + ["ctrl.tau1 -> ft.command"]), "controller.connections[8]", "motor drivers")


def test_driven_plant_input_needs_a_command():
    _check(_conns(lambda c: [x for x in c if x != "ctrl.tau2 -> joint2.command"]), "devices.joint2.effort",
           "no controller output commands it")


def test_mapping_must_be_the_direct_experiment():
    # joint1 samples arm.q1, but ctrl.q2 reads arm.q2 in the direct scenario
    _check(_conns(lambda c: [x.replace("joint2.position -> ctrl.q2", "joint1.position -> ctrl.q2") for x in c]),
           "controller.connections (joint1.position -> ctrl.q2)", "arm.q1", "arm.q2", built=True)


def test_controller_may_not_read_the_plant_directly():
    _check(_conns(lambda c: [x for x in c if x != "ft.force_y -> ctrl.fy"]), "controller.connections",
           "ctrl.fy still reads the plant output wall.fy", built=True)


def test_fault_for_an_unknown_device_is_keyed_in_the_faults_table():
    _check(_set(["faults"], {"inject": [{"kind": "drop", "device": "ft"},
                                        {"kind": "silent", "device": "joint9"}]}),
           "faults.inject[1].device", "joint9")


def test_bad_fault_kind():
    _check(_set(["faults"], {"inject": [{"kind": "melt", "device": "ft"}]}), "faults.inject[0].kind", "drop")


def test_log_must_be_asc_or_blf():
    _check(_set(["hil", "log"], "can.trc"), "hil.log", ".asc or .blf")


def test_read_timeout_must_be_below_the_command_timeout():
    """A host that waits longer for a lost frame than the plant waits for its commands splits the run."""
    def mutate(raw):
        raw.setdefault("hil", {}).update(read_timeout_s=2.0, command_timeout_s=1.0)
    _check(mutate, "hil.read_timeout_s", "command_timeout_s")


def test_bridge_names_are_reserved(tmp_path):
    direct = (ROOT / "configs" / "impedance_wall.toml").read_text().replace("[components.contact]",
                                                                            "[components.hil_in]")
    direct = direct.replace("-> contact.", "-> hil_in.")
    (tmp_path / "direct.toml").write_text(direct)
    raw = copy.deepcopy(BASE)
    raw["scenario"] = str(tmp_path / "direct.toml")
    with pytest.raises(HILConfigError) as info:
        parse_hil_config(raw, file="x.toml", base_dir=HIL_DIR)
    assert info.value.key == "components.hil_in" and "rename" in str(info.value)


def test_extends_merges_tables(tmp_path):
    (tmp_path / "child.toml").write_text(f'extends = "{HIL_DIR / "pric_case4.toml"}"\n'
                                         '[hal.devices.ft]\nsigma_force = 0.1\n')
    cfg = load_hil_config(tmp_path / "child.toml")
    assert cfg.system.device("ft").sigma_force == 0.1
    assert cfg.system.device("joint1").effort_limits == (-20.0, 20.0)
    assert cfg.scenario["scenario"]["name"] == "case4_pric_errors"


def test_bus_load_above_70_percent_warns(tmp_path):
    from hal.errors import BusLoadWarning
    from hfcosim.hil.session import InProcessSession
    cfg = load_hil_config(HIL_DIR / "pric_case4.toml", stop_time=0.01)
    with pytest.warns(BusLoadWarning, match="86.6 %"):
        session = InProcessSession(cfg, "lockstep", tmp_path)
    session.close()


def test_a_hal_error_names_its_key_once_and_is_chained():
    from hal.errors import HalConfigError
    raw = copy.deepcopy(BASE)
    raw["hal"]["devices"]["ft"]["node_id"] = 200
    with pytest.raises(HILConfigError) as info:
        parse_hil_config(raw, file="x.toml", base_dir=HIL_DIR)
    text = str(info.value)
    assert info.value.key == "hal.devices.ft.node_id" and text.count("node_id") == 1
    assert text.startswith("x.toml: hal.devices.ft.node_id: 200 ")
    assert "1..127" in text and "device 'ft'" in text
    cause = info.value.__cause__
    assert isinstance(cause, HalConfigError) and cause.key == "devices.ft.node_id"
