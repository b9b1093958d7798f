"""An open device registry: a device type defined here, in the test, joins hal through the
public registry only and runs host <-> emulator over the loopback bus."""

from __future__ import annotations

import uuid
from dataclasses import dataclass

import cantools
import pytest

from hal.codecs import MessageCodec
from hal.devices import Device, DeviceConfig, HardwareInterface, parse_system_config
from hal.emulators import Emulator, build_emulators
from hal.errors import HalConfigError
from hal.protocol import DeviceLayout, FrameDef
from hal.registry import DEVICE_TYPES, DeviceType, device_type, register_device_type, unregister_device_type
from hal.schema import Field

# -- the toy device: a one-channel temperature sensor (TPDO3, 0x380 + node id) --------------

_DBC = """VERSION ""
BU_: Host TempSensor
BO_ 896 TEMP_Sample: 4 TempSensor
 SG_ Temperature : 0|16@1- (0.01,0) [-327.68|327.67] "degC" Host
 SG_ Counter : 16|4@1+ (1,0) [0|15] "" Host
"""
_CODEC = MessageCodec(cantools.database.load_string(_DBC, "dbc").get_message_by_name("TEMP_Sample"))


def temp_layout(fd: bool = False) -> DeviceLayout:
    return DeviceLayout("temp_sensor", fd, "toy", {"sample": FrameDef("sample", _CODEC, ("Temperature",))})


@dataclass(frozen=True)
class TempSensorConfig(DeviceConfig):
    temperature_range: float = 150.0


@dataclass(frozen=True)
class TempState:
    temperature: float
    sample_cycle: int
    valid: bool


class TempSensor(Device):
    device_type = "temp_sensor"
    state_interfaces = ("temperature", "valid", "sample_cycle")

    def __init__(self, config, fd=False):
        super().__init__(self.own_config(config, fd))
        self._reset_state()

    def _reset_state(self):
        self._temperature, self._sample_cycle = 0.0, -1

    def _on_frame(self, role, values, cycle, can_id):
        self._temperature, self._sample_cycle = values[0], cycle

    @property
    def state(self):
        valid = self._sample_cycle >= 0 and not self.timed_out
        return TempState(self._temperature, self._sample_cycle, valid)


class TempSensorEmulator(Emulator):
    device_type = "temp_sensor"
    source_signals = (("temperature", ("temperature",)),)

    def __init__(self, bus, config, source=None, **kwargs):
        super().__init__(bus, config, **kwargs)
        self.source = source or (lambda: (20.0,))

    def _make_frames(self, cycle, silent=False):
        (temperature,) = self.source()
        return [(self.layout["sample"], (temperature, cycle % 16))]


TEMP_SENSOR = DeviceType(name="temp_sensor", config_class=TempSensorConfig, layout=temp_layout,
                         schema={"temperature_range": Field(float, 150.0, gt=0.0, doc="rated range, degC")},
                         driver=TempSensor, emulator=TempSensorEmulator, doc="one-channel temperature sensor")


@pytest.fixture
def temp_type():
    register_device_type(TEMP_SENSOR)
    yield TEMP_SENSOR
    unregister_device_type("temp_sensor")


def _system(channel, **temp):
    return {"bus": {"interface": "loopback", "channel": channel}, "check_bus_load": False, "devices": {
        "t1": {"type": "temp_sensor", "node_id": 5, **temp},
        "joint": {"type": "motor_driver", "node_id": 1, "effort_limits": [-5.0, 5.0]}}}


# -- tests ------------------------------------------------------------------------------------

def test_the_built_in_types_declare_their_interfaces():
    assert device_type("motor_driver").command_interfaces == ("command",)
    assert device_type("ft_sensor").command_interfaces == ()
    assert "force_x" in device_type("ft_sensor").state_interfaces
    assert device_type("motor_driver").emulator_class.drives_plant


def test_an_unregistered_type_is_refused_and_listed(temp_type):
    unregister_device_type("temp_sensor")
    with pytest.raises(HalConfigError, match="unknown device type 'temp_sensor'") as info:
        parse_system_config(_system("reg-unknown"))
    assert "motor_driver" in str(info.value) and info.value.key == "devices.t1.type"


def test_a_registered_type_is_parsed_by_its_schema(temp_type):
    system = parse_system_config(_system("reg-parse", temperature_range=80.0))
    t1 = system.device("t1")
    assert isinstance(t1, TempSensorConfig) and t1.temperature_range == 80.0 and t1.stuck_cycles is None
    with pytest.raises(HalConfigError, match="out of range") as info:
        parse_system_config(_system("reg-parse", temperature_range=-1.0))
    assert info.value.key == "devices.t1.temperature_range" and info.value.device == "t1"
    with pytest.raises(HalConfigError, match="unknown keys \\['sigma'\\] for a temp_sensor"):
        parse_system_config(_system("reg-parse", sigma=0.1))
    with pytest.raises(HalConfigError, match="registered already"):
        register_device_type(TEMP_SENSOR)


def test_host_and_emulator_of_the_toy_device_talk_over_the_loopback_bus(temp_type):
    cfg = _system(f"reg-run-{uuid.uuid4().hex[:8]}")
    temperatures = iter([21.5, 22.25, -3.5])
    current = [0.0]

    def source():
        return (current[0],)

    emus = build_emulators(cfg, {"t1": source})
    assert isinstance(emus["t1"], TempSensorEmulator)
    get = temp_type.driver_class.state_getter("temperature")
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        assert set(hw.sensors) == {"t1"} and set(hw.actuators) == {"joint"}
        assert isinstance(hw.devices["t1"], TempSensor)
        emus.poll()
        seen = []
        for k, value in enumerate(temperatures):
            current[0] = value
            hw.sync()
            emus.poll()
            state = hw.read()
            seen.append(get(state["t1"]))
            assert state["t1"].sample_cycle == k and state["t1"].valid
            hw.write({"joint": 1.0})
            emus.poll()
        assert seen == pytest.approx([21.5, 22.25, -3.5], abs=0.005)
        assert emus["joint"].target_effort == pytest.approx(1.0)
        assert not hw.safe_state
    emus.shutdown()
    assert "temp_sensor" in DEVICE_TYPES


@pytest.mark.filterwarnings("ignore::hal.errors.BusLoadWarning")
def test_the_toy_device_samples_the_plant_in_a_lockstep_hil_run(temp_type, tmp_path):
    import csv
    from pathlib import Path

    import can

    from hfcosim.hil import run_hil

    hil = Path(__file__).resolve().parents[1] / "configs" / "hil" / "impedance_wall.toml"
    overrides = {"hal": {"devices": {"temp": {"type": "temp_sensor", "node_id": 5}}},
                 "devices": {"temp": {"temperature": "arm.x"}}}
    outcome = run_hil(hil, outdir=tmp_path, plots=False, stop_time=0.05, overrides=overrides)
    assert outcome.status == "complete"
    frames = [m for m in can.ASCReader(str(tmp_path / "can.asc")) if m.arbitration_id == 0x385]
    sampled = [_CODEC.decode(bytes(m.data))[0] for m in frames]
    with open(tmp_path / "results.csv", newline="") as fh:
        x = [float(row["arm.x"]) for row in csv.DictReader(fh)]
    assert len(sampled) == outcome.metrics["hil_cycles"] == len(x)
    # each sample is the plant output of its cycle, quantised to 0.01
    assert sampled == pytest.approx(x, abs=0.0051)
    assert min(abs(v) for v in x) > 0.1
