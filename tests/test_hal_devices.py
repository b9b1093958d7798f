"""Host-side drivers and HardwareInterface: lifecycle, range checks, states, detection, logging."""

from __future__ import annotations

import math
import uuid

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.devices import FTSensor, HardwareInterface, MotorDriver, parse_system_config
from hal.emulators import FTSensorEmulator, MotorDriverEmulator, build_emulators
from hal.errors import HalConfigError, HalError, HalRangeError, HalStateError, HalTimeoutError
from hal.protocol import FaultBits

H = 1e-3


def _config(fd: bool = False, **device_overrides) -> dict:
    joint = {"type": "motor_driver", "name": "joint", "node_id": 1, "role": "joint", "effort_limits": [-20, 20]}
    winch = {"type": "motor_driver", "name": "winch", "node_id": 2, "role": "winch", "effort_limits": [5, 150]}
    ft = {"type": "ft_sensor", "name": "ft", "node_id": 16}
    for dev in (joint, winch, ft):
        dev.update(device_overrides.get(dev["name"], {}))
    return {"rate_hz": 1000.0, "check_bus_load": False,
            "bus": {"interface": "virtual", "channel": f"dev-{uuid.uuid4().hex}", "fd": fd},
            "devices": [ft, joint, winch]}


class Recorder(can.Listener):
    def __init__(self):
        self.messages = []

    def on_message_received(self, msg):
        self.messages.append(msg)


def _cycle(hw, emus, k, commands=None):
    hw.sync()
    emus.poll()
    state = hw.read()
    hw.write(commands)
    emus.poll()
    emus.advance((k + 1) * H)
    return state


def test_lifecycle_order_is_enforced():
    hw = HardwareInterface(_config())
    assert hw.lifecycle_state == "unconfigured"
    for call in (hw.read, hw.write, hw.sync, hw.activate, hw.deactivate):
        with pytest.raises(HalStateError, match="lifecycle state 'unconfigured'"):
            call()
    hw.configure()
    assert hw.lifecycle_state == "inactive"
    with pytest.raises(HalStateError, match="cannot read\\(\\) in lifecycle state 'inactive' "
                                            "\\(call activate\\(\\) first\\); allowed: from active"):
        hw.read()
    with pytest.raises(HalStateError):
        hw.write({"joint": 1.0})
    with pytest.raises(HalStateError):
        hw.configure()
    hw.activate()
    assert hw.lifecycle_state == "active"
    hw.read()
    hw.deactivate()
    assert hw.lifecycle_state == "inactive"
    hw.cleanup()
    assert hw.lifecycle_state == "unconfigured" and hw.bus is None
    hw.configure().activate()
    hw.shutdown()
    hw.shutdown()  # idempotent
    assert hw.lifecycle_state == "finalized"
    with pytest.raises(HalStateError):
        hw.read()


def test_out_of_range_command_raises_and_nothing_is_sent():
    cfg = _config()
    spy = can.Bus(interface="virtual", channel=cfg["bus"]["channel"])
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        while spy.recv(timeout=0) is not None:  # NMT start frames
            pass
        cases = [({"joint": 20.5}, "[-20, 20] N m"), ({"joint": 1.0, "winch": 4.9}, "[5, 150] N"),
                 ({"winch": math.nan}, "[5, 150] N"), ({"joint": math.inf}, "[-20, 20]"),
                 ({"joint": "3"}, "not a number")]
        for commands, text in cases:
            with pytest.raises(HalRangeError) as exc:
                hw.write(commands)
            assert text in str(exc.value)
            assert exc.value.signal == "Setpoint" and exc.value.device in commands
            assert spy.recv(timeout=0) is None  # nothing at all reached the bus
        with pytest.raises(HalRangeError) as exc:
            hw.write({"joint": 1.0, "winch": 151.0})
        assert exc.value.can_id == 0x202
        assert spy.recv(timeout=0) is None
        # the previous (safe) commands are untouched: joint 0 N m, winch 5 N
        assert hw.actuators["joint"].command == 0.0 and hw.actuators["winch"].command == 5.0
        with pytest.raises(HalConfigError, match="unknown actuator 'elbow'"):
            hw.write({"elbow": 1.0})
        assert spy.recv(timeout=0) is None
        hw.write({"joint": -20.0, "winch": 150.0})  # the limits themselves are allowed
        sent = [spy.recv(timeout=0), spy.recv(timeout=0)]
        assert [m.arbitration_id for m in sent] == [0x201, 0x202]
    spy.shutdown()


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_states_in_physical_units(fd):
    cfg = _config(fd, ft={"sigma_force": 0.0, "sigma_moment": 0.0, "stuck_cycles": 0})
    wrench = ((12.34, -5.67, 100.0), (0.5, -0.25, 1.125))
    plant = {"q": 0.7, "dq": -1.2}
    sources = {"ft": lambda: wrench, "joint": lambda: (plant["q"], plant["dq"]), "winch": lambda: (3.0, 0.5)}
    emus = build_emulators(cfg, sources)
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        for k in range(30):
            state = _cycle(hw, emus, k, {"joint": 2.5, "winch": 60.0})
        ft, joint, winch = state["ft"], state["joint"], state["winch"]
        # quantised to counts: classic 0.02 N / 0.001 N m, FD 0.001 N / 1e-5 N m
        res_f, res_m = (0.001, 1e-5) if fd else (0.02, 0.001)
        assert np.allclose(ft.force, wrench[0], atol=res_f / 2 + 1e-12)
        assert np.allclose(ft.moment, wrench[1], atol=res_m / 2 + 1e-12)
        assert ft.valid and not ft.saturated and ft.age_cycles == 0
        res_q = 1e-6 if fd else 1e-3
        assert joint.position == pytest.approx(0.7, abs=res_q / 2) and joint.velocity == pytest.approx(-1.2, abs=1e-3)
        # after 30 ms with tau = 1 ms the torque loop has settled: measured effort = command
        assert joint.torque == pytest.approx(2.5, abs=0.01) and winch.tension == pytest.approx(60.0, abs=0.01)
        assert joint.enabled and not joint.fault and joint.valid and joint.role == "joint"
        flat = state.as_dict()
        assert flat["joint/position"] == joint.position and flat["ft/force_z"] == pytest.approx(100.0)
        assert hw.events == []
    emus.shutdown()


def test_out_of_range_measurements_are_detected():
    cfg = _config(joint={"velocity_limit": 5.0, "position_limits": [-1.0, 1.0]}, ft={"force_range": 200.0})
    force = {"z": 10.0}
    plant = {"dq": 0.0}
    sources = {"ft": lambda: ((0.0, 0.0, force["z"]), (0.0, 0.0, 0.0)), "joint": lambda: (0.2, plant["dq"])}
    emus = build_emulators(cfg, sources)
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        for k in range(20):
            if k == 10:
                force["z"] = 250.0  # beyond the rated 200 N, still inside the frame range
            if k == 15:
                plant["dq"] = 6.0  # beyond 5 rad/s
            _cycle(hw, emus, k, {"joint": 1.0, "winch": 20.0})
        ranges = [(e.cycle, e.device, e.kind) for e in hw.events]
        assert (10, "ft", "out_of_range") in ranges and (15, "joint", "out_of_range") in ranges
        assert hw.safe_state and hw.safe_state_reason.cycle == 10
        assert hw.sensors["ft"].state.saturated  # the emulator flags it too
    emus.shutdown()


def test_winch_safe_state_is_minimum_tension_and_joint_zero_torque():
    cfg = _config()
    emus = build_emulators(cfg)
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        for k in range(10):
            _cycle(hw, emus, k, {"joint": 7.0, "winch": 80.0})
        hw.enter_safe_state("test")
        for k in range(10, 30):
            _cycle(hw, emus, k, {"joint": 7.0, "winch": 80.0})
        assert emus["joint"].applied_effort == pytest.approx(0.0, abs=1e-6)
        assert emus["winch"].applied_effort == pytest.approx(5.0, abs=1e-6)
        assert emus["joint"].enabled and emus["winch"].enabled  # zero torque, still enabled
    emus.shutdown()


def test_deactivate_turns_outputs_off_and_stops_the_nodes():
    cfg = _config()
    emus = build_emulators(cfg)
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        for k in range(10):
            _cycle(hw, emus, k, {"joint": 3.0, "winch": 30.0})
        hw.deactivate()
        emus.poll()
        emus.advance(0.1)
        assert all(not e.operational for e in emus)
        assert emus["joint"].applied_effort == pytest.approx(0.0, abs=1e-9)
        assert emus["winch"].applied_effort == pytest.approx(0.0, abs=1e-9)  # output off, not min tension
    emus.shutdown()


def test_fault_reset_clears_a_latched_driver_fault():
    cfg = _config()
    emus = build_emulators(cfg)
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        for k in range(5):
            _cycle(hw, emus, k, {"joint": 3.0, "winch": 30.0})
        emus["joint"].inject_fault("OverTemperature")
        state = _cycle(hw, emus, 5, {"joint": 3.0, "winch": 30.0})
        assert state["joint"].fault and state["joint"].fault_bits == FaultBits.OVER_TEMPERATURE
        assert state["joint"].error_code == 0x4310 and hw.safe_state
        with pytest.raises(HalStateError, match="joint not valid"):
            hw.clear_safe_state()  # the driver still reports the fault
        hw.reset_faults()
        for k in range(6, 10):
            state = _cycle(hw, emus, k, {"joint": 3.0, "winch": 30.0})
        assert not state["joint"].fault and hw.safe_state
        # safe state: the driver is re-enabled with a zero torque target and decays towards it (tau = 1 ms)
        assert emus["joint"].target_effort == 0.0 and emus["joint"].applied_effort < 3.0 * math.exp(-3)
        hw.clear_safe_state()
        for k in range(10, 25):
            state = _cycle(hw, emus, k, {"joint": 3.0, "winch": 30.0})
        assert not state["joint"].fault and not hw.safe_state
        assert emus["joint"].applied_effort == pytest.approx(3.0, abs=1e-5)
        # EMCY with error code 0 (error reset) was received
        assert state["joint"].error_code == 0
    emus.shutdown()


def test_heartbeat_and_nmt_state():
    cfg = _config(joint={"heartbeat_hz": 100.0})
    emus = build_emulators(cfg)
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        for k in range(30):
            state = _cycle(hw, emus, k)
        assert state["joint"].nmt_state == 5  # operational
        emus["joint"].stop()  # the node drops to pre-operational on its own
        for k in range(30, 50):
            _cycle(hw, emus, k)
        kinds = {(e.device, e.kind) for e in hw.events}
        assert ("joint", "nmt_state") in kinds and ("joint", "timeout") in kinds
    emus.shutdown()


def test_logging_hook_sees_every_frame(tmp_path):
    cfg = _config()
    emus = build_emulators(cfg)
    rec = Recorder()
    clock = {"t": 0.0}
    path = tmp_path / "run.asc"
    writer = can.ASCWriter(str(path))
    with HardwareInterface(cfg, clock=lambda: clock["t"]) as hw:
        hw.add_listener(rec)
        hw.add_listener(writer)
        hw.configure().activate()
        for k in range(5):
            clock["t"] = k * H
            _cycle(hw, emus, k, {"joint": 1.0, "winch": 10.0})
        hw.remove_listener(writer)
    writer.stop()
    emus.shutdown()
    sent = [m for m in rec.messages if not m.is_rx]
    received = [m for m in rec.messages if m.is_rx]
    # 3 NMT start + per cycle SYNC + 2 commands; deactivate: 2 disable commands + 3 NMT pre-operational
    assert len(sent) == 3 + 5 * 3 + 2 + 3
    # per cycle: FT_Force, FT_Moment and two feedback frames
    assert len(received) == 5 * 4
    assert {m.arbitration_id for m in received} == {0x190, 0x290, 0x181, 0x182}
    syncs = [m.timestamp for m in rec.messages if m.arbitration_id == 0x080]
    assert syncs == pytest.approx([0, 1e-3, 2e-3, 3e-3, 4e-3])
    logged = list(can.ASCReader(str(path)))
    assert len(logged) == 3 + 5 * 3 + 5 * 4


def test_bus_failure_enters_the_error_state_without_raising():
    cfg = _config()
    emus = build_emulators(cfg)
    hw = HardwareInterface(cfg).configure().activate()
    _cycle(hw, emus, 0, {"joint": 1.0})
    hw.bus.shutdown()  # the bus goes away under the interface
    hw.write({"joint": 1.0})  # does not raise
    assert hw.lifecycle_state == "error"
    assert any(e.kind == "bus_error" for e in hw.events)
    with pytest.raises(HalStateError):
        hw.read()
    hw.cleanup()
    assert hw.lifecycle_state == "unconfigured"
    hw.shutdown()
    emus.shutdown()


def test_wait_for_devices():
    cfg = _config()
    emus = build_emulators(cfg)
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        hw.wait_for_devices(timeout=0.5, poll=emus.poll)
        emus["winch"].stop()
        with pytest.raises(HalTimeoutError, match="winch"):
            hw.wait_for_devices(timeout=0.05, poll=emus.poll)
    emus.shutdown()


def test_configuration_errors_name_the_key():
    with pytest.raises(HalConfigError, match="node id 1 used by 'joint' and 'winch'"):
        parse_system_config(_config(winch={"node_id": 1}))
    with pytest.raises(HalConfigError, match="a cable cannot push"):
        parse_system_config(_config(winch={"effort_limits": [-1, 10]}))
    with pytest.raises(HalConfigError, match="exclude zero torque"):
        parse_system_config(_config(joint={"effort_limits": [1, 10]}))
    with pytest.raises(HalConfigError, match="exceed the frame range") as exc:
        parse_system_config(_config(joint={"effort_limits": [-500, 500]}))
    assert exc.value.key == "devices[1].effort_limits" or "effort_limits" in str(exc.value)
    with pytest.raises(HalConfigError, match="unknown keys \\['sigma'\\]"):
        parse_system_config(_config(ft={"sigma": 1.0}))
    with pytest.raises(HalConfigError, match="timeout_cycles 2 is shorter"):
        parse_system_config(_config(ft={"transmission": "periodic", "rate_hz": 500.0, "timeout_cycles": 2}))
    with pytest.raises(HalConfigError, match="unknown device type"):
        parse_system_config({"devices": [{"type": "lidar", "name": "x", "node_id": 3}]})
    cfg = parse_system_config({"devices": {"j": {"type": "motor_driver", "node_id": 4, "effort_limits": [-1, 1]}}})
    assert cfg.devices[0].name == "j"


def test_periodic_sensor_at_half_rate():
    cfg = _config(ft={"transmission": "periodic", "rate_hz": 500.0, "timeout_cycles": 3})
    emus = build_emulators(cfg)
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        for k in range(40):
            _cycle(hw, emus, k)
        assert hw.events == []
        # 40 ms at 500 Hz: samples at t = 0, 2, ..., 40 ms
        assert emus["ft"].cycle == 21
    emus.shutdown()


def _host_devices(fd):
    cfg = parse_system_config(_config(fd))
    return [FTSensor(d) if d.type == "ft_sensor" else MotorDriver(d) for d in cfg.devices]


@settings(max_examples=300, deadline=None)
@given(fd=st.booleans(), which=st.integers(0, 2), role_index=st.integers(0, 3), data=st.binary(max_size=64),
       cycle=st.integers(0, 10))
def test_host_devices_survive_random_frames(fd, which, role_index, data, cycle):
    dev = _host_devices(fd)[which]
    ids = dev.rx_ids
    cid = ids[role_index % len(ids)]
    msg = can.Message(arbitration_id=cid, data=data, is_extended_id=False, is_fd=len(data) > 8, check=False)
    try:
        dev.handle_frame(msg, cycle)  # must never raise
        events = dev.end_cycle(cycle)
    except HalError:  # pragma: no cover - documented as allowed, but it does not happen
        return
    assert all(e.kind in ("decode_error", "timeout", "out_of_range", "fault_bits", "nmt_state") for e in events)
    state = dev.state
    for value in state.as_dict().values():
        assert isinstance(value, float)


def test_emulator_classes_accept_plain_tables():
    bus = can.Bus(interface="virtual", channel=f"plain-{uuid.uuid4().hex}")
    ft = FTSensorEmulator(bus, {"type": "ft_sensor", "name": "ft", "node_id": 3}, autostart=True)
    md = MotorDriverEmulator(bus, {"type": "motor_driver", "name": "m", "node_id": 4, "effort_limits": [-1, 1]},
                             autostart=True)
    assert ft.operational and md.operational and ft.layout.fd is False
    with pytest.raises(HalConfigError):
        FTSensorEmulator(bus, {"type": "motor_driver", "name": "m", "node_id": 4, "effort_limits": [-1, 1]})
    ft.shutdown()
    md.shutdown()
    bus.shutdown()


class _ClockedBus(can.BusABC):
    """A test double: recv(timeout) with nothing received advances a fake clock by the timeout."""

    def __init__(self, bus, clock):
        self.bus, self.clock = bus, clock
        super().__init__(bus.channel_info)

    def send(self, msg, timeout=None):
        self.bus.send(msg)

    def recv(self, timeout=None):
        msg = self.bus.recv(0)
        if msg is None and timeout:
            self.clock[0] += timeout
        return msg

    def shutdown(self):
        self.bus.shutdown()
        super().shutdown()


def test_read_with_timeout_returns_when_the_cycle_is_complete_and_waits_otherwise(monkeypatch):
    import hal.devices.hardware_interface as hwi
    from hal.bus import open_bus

    clock = [50.0]
    monkeypatch.setattr(hwi.time, "monotonic", lambda: clock[0])
    cfg = _config()
    emus = build_emulators(cfg)
    bus = _ClockedBus(open_bus(cfg["bus"]), clock)
    with HardwareInterface(cfg, bus=bus) as hw:
        hw.configure().activate()
        hw.sync()
        emus.poll()
        start = clock[0]
        state = hw.read(timeout=0.5)  # every frame of the cycle is there: no waiting
        assert clock[0] - start == 0.0 and state["ft"].sample_cycle == 0
        emus["winch"].stop()
        hw.sync()
        emus.poll()
        start = clock[0]
        state = hw.read(timeout=0.05)  # the winch stays silent: waits the full timeout
        waited = clock[0] - start
        assert waited == pytest.approx(0.05)
        assert state["joint"].sample_cycle == 1 and state["winch"].sample_cycle == 0
    bus.shutdown()
    emus.shutdown()
