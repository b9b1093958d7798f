"""Device profiles modelled on real devices: CiA 402 joint and winch drives, F/T counts.

Codecs against cantools at full resolution, the PDO mappings against the DBCs and the EDS,
the CiA 402 state machine, the SDO/NMT configure step through the canopen package, SDO
aborts on bad writes, cyclic commands rejected before *operation enabled*, bus load per
profile."""

from __future__ import annotations

import itertools
import math

import can
import canopen
import numpy as np
import pytest
from canopen.sdo.exceptions import SdoAbortedError

from hal.busload import classic_frame_bits
from hal.cia402 import (
    PROFILES,
    SDO_ABORT,
    DriveState,
    drive_state,
    eds_path,
    eds_text,
    mapping_entry,
    object_dictionary,
    pdo_mappings,
    transition,
)
from hal.codecs import get_codec
from hal.devices import HardwareInterface, parse_device_config, system_bus_load, system_frames
from hal.devices.cia402 import configure_drives
from hal.emulators import build_emulators
from hal.errors import HalConfigError, HalTimeoutError

_CHANNELS = itertools.count()


def _joint(**kw):
    base = {"type": "motor_driver", "name": "j1", "node_id": 1, "profile": "cia402", "rated_effort": 10.0,
            "encoder_counts_per_rev": 2**17, "effort_limits": [-20.0, 20.0], "time_constant": 0.0}
    return {**base, **kw}


def _winch(**kw):
    base = {"type": "motor_driver", "name": "w1", "node_id": 11, "role": "winch", "profile": "cia402_winch",
            "rated_effort": 5.0, "encoder_counts_per_rev": 2**20, "effort_limits": [0.2, 5.0], "time_constant": 0.0}
    return {**base, **kw}


def _system(devices, fd=False):
    return {"check_bus_load": False, "bus": {"interface": "virtual", "channel": f"cia402-{next(_CHANNELS)}",
                                             "fd": fd}, "devices": devices}


class _Rig:
    """Host and emulators in one process, lockstep."""

    def __init__(self, devices, fd=False, sources=None, activate=True, faults=None):
        self.cfg = _system(devices, fd)
        self.emus = build_emulators(self.cfg, sources or {}, faults=faults)
        self.hw = HardwareInterface(self.cfg).configure()
        self.k = 0
        if activate:
            self.hw.activate(poll=self.emus.poll)

    def cycle(self, commands=None):
        self.hw.sync()
        self.emus.poll()
        state = self.hw.read()
        self.hw.write(commands or {})
        self.emus.poll()
        self.k += 1
        self.emus.advance(self.k * 1e-3)
        return state

    def close(self):
        self.hw.shutdown()
        self.emus.shutdown()


@pytest.fixture
def rig_factory():
    rigs = []

    def make(*args, **kw):
        rig = _Rig(*args, **kw)
        rigs.append(rig)
        return rig

    yield make
    for rig in rigs:
        rig.close()


# ------------------------------------------------------------------------------ codecs
@pytest.mark.parametrize("profile,fd", [(p, fd) for p in PROFILES for fd in (False, True)])
def test_pdo_mappings_are_the_dbc_layouts_and_the_eds_types(profile, fd):
    """What the host maps by SDO is, signal by signal, where the DBC puts it and as wide as the EDS says."""
    layout = parse_device_config(_joint() if PROFILES[profile] == "joint" else _winch(profile=profile), fd=fd).layout
    od = canopen.import_od(str(eds_path(profile)), node_id=1)
    for pdo in pdo_mappings(profile, fd):
        codec = layout[pdo.role].codec
        assert codec.base_id == pdo.base_id
        bit = 0
        for signal, index, sub, bits in pdo.objects:
            spec = codec.signals[codec.index(signal)]
            assert (spec.start, spec.length) == (bit, bits), (profile, signal)
            var = od[index] if sub == 0 else od[index][sub]
            assert len(var) == bits and var.pdo_mappable, (profile, signal)
            assert codec.message.get_signal_by_name(signal).is_signed == (var.data_type in (2, 3, 4)), signal
            bit += bits
        assert bit == 8 * codec.length       # the whole frame, CRC last (the E2E convention)
        assert pdo.objects[-1][0] == "CRC"


@pytest.mark.parametrize("profile", list(PROFILES))
def test_shipped_eds_is_the_object_dictionary(profile):
    assert eds_path(profile).read_text() == eds_text(profile)
    od = canopen.import_od(str(eds_path(profile)), node_id=5)
    ours = {(e.index, e.subindex) for _, _, entries in object_dictionary(profile) for e in entries}
    theirs = set()
    for index in od:
        obj = od[index]
        if isinstance(obj, canopen.objectdictionary.ODVariable):
            theirs.add((index, 0))
        else:
            theirs |= {(index, sub) for sub in obj}
    assert ours == theirs
    assert od[0x1400][1].default == 0x205 and od[0x1800][1].default == 0x185   # $NODEID resolved


@pytest.mark.parametrize("cpr", [2**17, 2**20])
@pytest.mark.parametrize("fd", [False, True])
def test_cia402_position_velocity_torque_round_trip_at_full_resolution(rig_factory, cpr, fd):
    """Every count of the encoder and every per-mille step survives drive -> frame -> host exactly."""
    rng = np.random.default_rng(cpr + fd)
    plant = [0.0, 0.0]
    rig = rig_factory([_joint(encoder_counts_per_rev=cpr)], fd=fd, sources={"j1": lambda: tuple(plant)})
    step = 2 * math.pi / cpr
    counts = list(rng.integers(-2**31, 2**31, size=30)) + [-2**31, 2**31 - 1, 0, 1, -1]
    vel_counts = list(rng.integers(-2**31, 2**31, size=35))
    per_mille = list(rng.integers(-2000, 2001, size=35))
    for pc, vc, tm in zip(counts, vel_counts, per_mille):
        plant[0], plant[1] = int(pc) * step, int(vc) * step
        rig.cycle({"j1": int(tm) * 0.01})      # 0.01 N m per mille of the 10 N m rated torque
        st = rig.cycle({"j1": int(tm) * 0.01})["j1"]
        assert st.position / step == pytest.approx(int(pc), abs=1e-6)
        assert round(st.position / step) == int(pc)
        assert round(st.velocity / step) == int(vc)
        assert round(st.effort / 0.01) == int(tm)           # torque actual = applied = target (ideal loop)
        assert rig.emus["j1"].applied_effort == pytest.approx(int(tm) * 0.01, abs=1e-12)


def test_cia402_codec_matches_cantools_on_a_drive_frame():
    """One frame by hand: 0x6064 = -3 counts, torque 250 per mille, counter 7 (cantools as reference)."""
    codec = get_codec("cia402", "CiA402_TxPDO1")
    data = codec.encode((-3, 250, 7), 0x181)
    ref = codec.message.decode(data)
    assert (ref["PositionActual"], ref["TorqueActual"], ref["Counter"]) == (-3, 250, 7)
    assert data[:6] == (-3).to_bytes(4, "little", signed=True) + (250).to_bytes(2, "little", signed=True)


@pytest.mark.parametrize("fd", [False, True])
def test_ft_counts_profile_round_trips_every_count(rig_factory, fd):
    rng = np.random.default_rng(3 + fd)
    wrench = [[0.0] * 3, [0.0] * 3]
    ft = {"type": "ft_sensor", "name": "ft", "node_id": 16, "profile": "counts", "force_range": 100.0,
          "moment_range": 10.0, "sigma_force": 0.0, "sigma_moment": 0.0, "stuck_cycles": 0}
    rig = rig_factory([ft], fd=fd, sources={"ft": lambda: (wrench[0], wrench[1])})
    cfg = rig.hw.devices["ft"].config
    if fd:
        assert (cfg.counts_per_force, cfg.counts_per_torque) == (1e6, 1e6)
    else:   # the most whole counts per unit for which the rated range fits int16
        assert (cfg.counts_per_force, cfg.counts_per_torque) == (327.0, 3276.0)
        assert 100.0 * 327 <= 32767 < 100.0 * 328
    limit_f, limit_t = int(100.0 * cfg.counts_per_force), int(10.0 * cfg.counts_per_torque)
    for _ in range(40):
        cf = rng.integers(-limit_f, limit_f + 1, size=3)
        ct = rng.integers(-limit_t, limit_t + 1, size=3)
        wrench[0] = list(cf / cfg.counts_per_force)
        wrench[1] = list(ct / cfg.counts_per_torque)
        st = rig.cycle()["ft"]
        assert np.array_equal(np.round(st.force * cfg.counts_per_force), cf)
        assert np.array_equal(np.round(st.moment * cfg.counts_per_torque), ct)
        assert st.valid


def test_profile_keys_are_checked():
    with pytest.raises(HalConfigError, match="no profile 'ethercat'") as exc:
        parse_device_config(_joint(profile="ethercat"))
    assert exc.value.key == "devices.j1.profile" and "cia402" in exc.value.allowed
    with pytest.raises(HalConfigError, match="needs rated_effort"):
        parse_device_config({k: v for k, v in _joint().items() if k != "rated_effort"})
    with pytest.raises(HalConfigError, match="needs encoder_counts_per_rev"):
        parse_device_config({k: v for k, v in _joint().items() if k != "encoder_counts_per_rev"})
    with pytest.raises(HalConfigError, match="winch drive") as exc:
        parse_device_config(_joint(profile="cia402_winch"))
    assert exc.value.key == "devices.j1.role"
    with pytest.raises(HalConfigError, match="exceed the frame range"):   # 40 N m = 4000 per mille of 0.01 N m
        parse_device_config(_joint(rated_effort=0.001))
    with pytest.raises(HalConfigError, match="key of the cia402 profiles"):
        parse_device_config(_joint(profile="coarse"))
    with pytest.raises(HalConfigError, match="exceeds the frame's 32767 counts") as exc:   # 400 N * 100/N
        parse_device_config({"type": "ft_sensor", "name": "ft", "node_id": 16, "profile": "counts",
                             "force_range": 400.0, "counts_per_force": 100.0})
    assert exc.value.key == "devices.ft.counts_per_force"
    with pytest.raises(HalConfigError, match="key of the counts profile"):
        parse_device_config({"type": "ft_sensor", "name": "ft", "node_id": 16, "counts_per_force": 10.0})
    coarse = {k: v for k, v in _joint().items() if k not in ("profile", "rated_effort")}
    assert parse_device_config(coarse).profile == "coarse"   # the default is the original layout
    assert parse_device_config(coarse).layout.database == "motor_driver"


# ------------------------------------------------------------------------ state machine
#: CiA 402 transitions (state, command) -> new state, written out from the standard's table.
_TRANSITIONS = {
    (DriveState.SWITCH_ON_DISABLED, 0x06): DriveState.READY_TO_SWITCH_ON,       # 2
    (DriveState.READY_TO_SWITCH_ON, 0x07): DriveState.SWITCHED_ON,              # 3
    (DriveState.READY_TO_SWITCH_ON, 0x0F): DriveState.OPERATION_ENABLED,        # 3 + 4
    (DriveState.SWITCHED_ON, 0x0F): DriveState.OPERATION_ENABLED,               # 4
    (DriveState.OPERATION_ENABLED, 0x07): DriveState.SWITCHED_ON,               # 5
    (DriveState.SWITCHED_ON, 0x06): DriveState.READY_TO_SWITCH_ON,              # 6
    (DriveState.READY_TO_SWITCH_ON, 0x00): DriveState.SWITCH_ON_DISABLED,       # 7 (disable voltage)
    (DriveState.READY_TO_SWITCH_ON, 0x02): DriveState.SWITCH_ON_DISABLED,       # 7 (quick stop)
    (DriveState.OPERATION_ENABLED, 0x06): DriveState.READY_TO_SWITCH_ON,        # 8
    (DriveState.OPERATION_ENABLED, 0x00): DriveState.SWITCH_ON_DISABLED,        # 9
    (DriveState.SWITCHED_ON, 0x00): DriveState.SWITCH_ON_DISABLED,              # 10 (disable voltage)
    (DriveState.SWITCHED_ON, 0x02): DriveState.SWITCH_ON_DISABLED,              # 10 (quick stop)
    (DriveState.OPERATION_ENABLED, 0x02): DriveState.QUICK_STOP_ACTIVE,         # 11
    (DriveState.QUICK_STOP_ACTIVE, 0x00): DriveState.SWITCH_ON_DISABLED,        # 12
    (DriveState.FAULT, 0x80): DriveState.SWITCH_ON_DISABLED,                    # 15
    (DriveState.QUICK_STOP_ACTIVE, 0x0F): DriveState.OPERATION_ENABLED,         # 16
}


def test_state_machine_transitions_follow_cia402():
    states = [s for s in DriveState if s not in (DriveState.NOT_READY_TO_SWITCH_ON, DriveState.FAULT_REACTION_ACTIVE)]
    for state in states:
        for cw in (0x00, 0x02, 0x06, 0x07, 0x0F, 0x80):
            expected = _TRANSITIONS.get((state, cw))
            got = transition(state, cw)
            if got == state and expected is None:     # enable operation while enabled: stays
                assert (state, cw) == (DriveState.OPERATION_ENABLED, 0x0F)
                continue
            assert got == expected, (state, hex(cw))
    # statusword coding (CiA 402 table): the patterns a drive reports
    assert drive_state(0x0250) == DriveState.SWITCH_ON_DISABLED
    assert drive_state(0x0231) == DriveState.READY_TO_SWITCH_ON
    assert drive_state(0x0233) == DriveState.SWITCHED_ON
    assert drive_state(0x0237) == DriveState.OPERATION_ENABLED
    assert drive_state(0x0217) == DriveState.QUICK_STOP_ACTIVE
    assert drive_state(0x0218) == DriveState.FAULT


def _remote(rig, node_id):
    """A canopen RemoteNode on the rig's host bus, answered by the in-process emulators."""
    from hal.devices.cia402 import _PumpedBus

    net = canopen.Network()
    net.bus = _PumpedBus(rig.hw.bus, rig.emus.poll, lambda m: net.notify(m.arbitration_id, m.data, m.timestamp),
                         None)
    profile = rig.hw.devices[[n for n, d in rig.hw.devices.items() if d.node_id == node_id][0]].profile
    node = canopen.RemoteNode(node_id, str(eds_path(profile)))
    net.add_node(node)
    return node


def test_emulated_drive_walks_the_state_machine_by_sdo_and_reports_each_state(rig_factory):
    rig = rig_factory([_joint()], activate=False)
    node = _remote(rig, 1)
    sdo, emu = node.sdo, rig.emus["j1"]
    assert drive_state(sdo[0x6041].raw) == DriveState.SWITCH_ON_DISABLED
    sdo[0x6040].raw = 0x0F                           # enable operation from switch on disabled: no transition
    assert drive_state(sdo[0x6041].raw) == DriveState.SWITCH_ON_DISABLED
    sdo[0x6040].raw = 0x06
    assert sdo[0x6041].raw & 0x6F == 0x21
    sdo[0x6040].raw = 0x07
    assert sdo[0x6041].raw & 0x6F == 0x23
    sdo[0x6040].raw = 0x0F                           # mode of operation still 0: refused
    assert drive_state(sdo[0x6041].raw) == DriveState.SWITCHED_ON and "mode of operation" in emu.last_rejection
    sdo[0x6060].raw = 10
    sdo[0x6040].raw = 0x0F
    assert sdo[0x6041].raw & 0x6F == 0x27 and sdo[0x6061].raw == 10
    emu.inject_fault("OverCurrent")
    assert drive_state(sdo[0x6041].raw) == DriveState.FAULT
    sdo[0x6040].raw = 0x00
    sdo[0x6040].raw = 0x80                           # rising edge of bit 7
    assert drive_state(sdo[0x6041].raw) == DriveState.SWITCH_ON_DISABLED and not emu.latched_faults


@pytest.mark.parametrize("index,sub,value,code", [
    (0x6060, 0, 8, SDO_ABORT["value_range"]),          # cyclic synchronous position: not this drive's mode
    (0x6041, 0, 0x0F, SDO_ABORT["read_only"]),         # statusword is read only
    (0x6076, 0, 0, SDO_ABORT["value_low"]),            # rated torque 0
    (0x1A00, 1, mapping_entry(0x6064, 0, 32), SDO_ABORT["state"]),   # mapping a PDO that is enabled
    (0x1800, 1, 0x190, SDO_ABORT["value_range"]),      # another node's COB-ID
    (0x1600, 0, 9, SDO_ABORT["value_high"]),           # more than 8 mapped objects
])
def test_bad_sdo_writes_are_aborted_with_their_cia301_code(rig_factory, index, sub, value, code):
    rig = rig_factory([_joint()], activate=False)
    node = _remote(rig, 1)
    var = node.sdo[index] if sub == 0 and not isinstance(node.sdo[index], canopen.sdo.base.SdoRecord) \
        else node.sdo[index][sub]
    with pytest.raises(SdoAbortedError) as exc:
        var.raw = value
    assert exc.value.code == code
    assert rig.emus["j1"].sdo_aborts == 1


def test_a_transmission_type_the_drive_cannot_keep_is_refused(rig_factory):
    rig = rig_factory([_joint()], activate=False)
    sdo = _remote(rig, 1).sdo
    sdo[0x1801][1].raw = 0x80000281                 # disable TPDO2
    with pytest.raises(SdoAbortedError) as exc:
        sdo[0x1801][2].raw = 10                     # every 10th SYNC: this drive answers every SYNC
    assert exc.value.code == SDO_ABORT["value_range"]
    sdo[0x1801][2].raw = 1


def test_a_foreign_pdo_mapping_is_refused_when_enabled(rig_factory):
    rig = rig_factory([_joint()], activate=False)
    sdo = _remote(rig, 1).sdo
    sdo[0x1800][1].raw = 0x80000181                 # disable TPDO1
    sdo[0x1A00][0].raw = 0
    sdo[0x1A00][1].raw = mapping_entry(0x606C, 0, 32)   # velocity where the drive sends position
    sdo[0x1A00][2].raw = mapping_entry(0x6077, 0, 16)
    sdo[0x1A00][3].raw = mapping_entry(0x2010, 1, 8)
    sdo[0x1A00][4].raw = mapping_entry(0x2010, 2, 8)
    sdo[0x1A00][0].raw = 4
    with pytest.raises(SdoAbortedError) as exc:
        sdo[0x1800][1].raw = 0x181
    assert exc.value.code == SDO_ABORT["incompatible"]
    with pytest.raises(SdoAbortedError) as exc:       # the controlword cannot be sent by the drive
        sdo[0x1A00][0].raw = 0
        sdo[0x1A00][1].raw = mapping_entry(0x6072, 0, 16)
        sdo[0x1A00][0].raw = 1
    assert exc.value.code == SDO_ABORT["not_mappable"]


@pytest.mark.parametrize("fd", [False, True])
def test_configure_step_writes_mode_limits_mappings_and_enables(rig_factory, fd):
    frames = []
    rig = rig_factory([_joint(position_limits=[-3.0, 3.0]), _winch()], fd=fd, activate=False)
    rig.hw.add_listener(can.BufferedReader())
    states = configure_drives(rig.hw.bus, [rig.hw.devices["j1"], rig.hw.devices["w1"]], poll=rig.emus.poll,
                              log=frames.append, fd=fd)
    assert states == {"j1": DriveState.OPERATION_ENABLED, "w1": DriveState.OPERATION_ENABLED}
    j, w = rig.emus["j1"], rig.emus["w1"]
    assert (j.mode_of_operation, w.mode_of_operation) == (10, -10)
    assert j.rated == 10.0 and j.limits == [-20.0, 20.0]
    assert w.rated == 5.0 and w.limits == pytest.approx([0.2, 5.0])
    assert j.node.data_store[0x607D][1] == math.floor(-3.0 / (2 * math.pi / 2**17)).to_bytes(4, "little",
                                                                                           signed=True)
    assert all(j._enabled_pdo.values()) and all(w._enabled_pdo.values())
    # real expedited SDO frames on the bus: requests on 0x600 + n, answers on 0x580 + n
    requests = [m for m in frames if m.arbitration_id == 0x601]
    answers = [m for m in frames if m.arbitration_id == 0x581]
    assert requests and len(requests) == len(answers)
    assert all(len(m.data) == 8 for m in requests + answers)
    download_0x6060 = [m for m in requests if m.data[0] == 0x2F and m.data[1:4] == bytes((0x60, 0x60, 0))]
    assert download_0x6060 and download_0x6060[0].data[4] == 10      # expedited, 1 byte: mode 10
    assert any(m.arbitration_id == 0 and bytes(m.data) == bytes((1, 1)) for m in frames)   # NMT start node 1


def test_configure_step_refuses_a_drive_with_another_encoder(rig_factory):
    rig = rig_factory([_joint()], activate=False)
    drv = rig.hw.devices["j1"]
    rig.emus["j1"]._cpr = 2**20                     # the drive's encoder differs from the config
    with pytest.raises(HalConfigError, match="1048576 increments") as exc:
        configure_drives(rig.hw.bus, [drv], poll=rig.emus.poll)
    assert exc.value.key == "devices.j1.encoder_counts_per_rev"


def test_configure_step_reports_an_abort_and_a_silent_drive(rig_factory):
    rig = rig_factory([_joint()], activate=False)
    rig.emus["j1"].mode_expected = -10               # a drive without torque mode 10
    with pytest.raises(HalConfigError, match="0x6060 modes of operation: SDO abort Code 0x06090030") as exc:
        rig.hw.activate(poll=rig.emus.poll)
    assert exc.value.device == "j1" and exc.value.can_id == 0x601
    rig2 = rig_factory([_joint()], activate=False)
    with pytest.raises(HalTimeoutError, match="no SDO answer from node 1"):
        configure_drives(rig2.hw.bus, [rig2.hw.devices["j1"]], poll=lambda: None, timeout=0.05)


# --------------------------------------------------------------------- cyclic commands
def test_emulator_rejects_cyclic_commands_before_operation_enabled(rig_factory):
    """An RPDO with a torque before the configure step: output stays off, warning bit, counted, said why."""
    rig = rig_factory([_joint()], activate=False)
    emu, drv = rig.emus["j1"], rig.hw.devices["j1"]
    bus = rig.hw.bus
    bus.send(drv.command_message(5.0))               # NMT pre-operational: no PDO at all
    rig.emus.poll()
    assert emu.rejected_commands == 1 and "NMT state PRE_OPERATIONAL" in emu.last_rejection
    emu.start()                                      # NMT start, but the drive is 'switch on disabled'
    drv.drive_state = DriveState.OPERATION_ENABLED   # a host that believes it is enabled sends 0x0F + 5 N m
    bus.send(drv.command_message(5.0))
    rig.emus.poll()
    emu.advance(0.01)
    assert emu.rejected_commands == 2 and "not 'operation enabled'" in emu.last_rejection
    assert emu.applied_effort == 0.0 and emu.drive_state == DriveState.SWITCH_ON_DISABLED
    assert emu.statusword() & 0x80                   # warning bit


def test_host_reports_a_disabled_drive_and_re_enables_it_by_the_rpdo_controlword(rig_factory):
    rig = rig_factory([_joint(), _winch()])
    for _ in range(5):
        st = rig.cycle({"j1": 1.0, "w1": 2.0})
    assert not st.events and st["j1"].valid and rig.emus["w1"].applied_effort == 2.0
    rig.emus["w1"].drive_state = DriveState.SWITCH_ON_DISABLED   # the drive disables itself
    rig.emus["w1"].enabled = False
    first = rig.hw.cycle                                     # the next read: the first TPDO after the change
    events = []
    for _ in range(2):
        st = rig.cycle({"j1": 1.0, "w1": 2.0})
        events += st.events
    assert [(e.cycle, e.device) for e in events if e.kind == "drive_state"] == [(first, "w1")]
    assert st.safe_state and not st["w1"].valid
    assert rig.emus["w1"].rejected_commands >= 1            # the winch's safe tension 0.2 N while disabled
    for _ in range(5):                                       # shutdown, switch on, enable operation by RPDO
        st = rig.cycle({"j1": 1.0, "w1": 2.0})
    assert rig.emus["w1"].drive_state == DriveState.OPERATION_ENABLED and st["w1"].valid
    rig.hw.clear_safe_state()
    rig.cycle({"j1": 1.0, "w1": 2.0})
    assert rig.emus["w1"].applied_effort == 2.0


def test_a_drive_fault_is_reset_and_the_drive_re_enabled(rig_factory):
    rig = rig_factory([_joint()])
    rig.cycle({"j1": 1.0})
    rig.emus["j1"].inject_fault("OverTemperature")
    st = rig.cycle({"j1": 1.0})
    st = rig.cycle({"j1": 1.0})
    assert st["j1"].fault and "fault_bits" in {e.kind for e in rig.hw.events}
    assert rig.emus["j1"].applied_effort == 0.0
    rig.hw.reset_faults()
    for _ in range(6):
        st = rig.cycle({"j1": 1.0})
    assert rig.emus["j1"].drive_state == DriveState.OPERATION_ENABLED and st["j1"].valid
    rig.hw.clear_safe_state()
    rig.cycle({"j1": 1.0})
    assert rig.emus["j1"].applied_effort == 1.0


# --------------------------------------------------------------------------- bus load
def _bits(n):   # Davis et al. 2007, 11-bit id: 8n + 34 + 13 + floor((34 + 8n - 1) / 4)
    return 8 * n + 47 + (33 + 8 * n) // 4


def _pric(profile_joint, profile_ft, fd):
    joint = {"coarse": {}, "cia402": {"profile": "cia402", "rated_effort": 10.0, "encoder_counts_per_rev": 2**17}}
    devs = [{"type": "motor_driver", "name": f"j{i}", "node_id": i, "effort_limits": [-20.0, 20.0],
             **joint[profile_joint]} for i in (1, 2)]
    devs.append({"type": "ft_sensor", "name": "ft", "node_id": 16, "force_range": 100.0, "moment_range": 10.0,
                 **({"profile": "counts"} if profile_ft == "counts" else {})})
    return {"bus": {"fd": fd, "bitrate": 1_000_000, "data_bitrate": 5_000_000}, "devices": devs}


@pytest.mark.parametrize("joint,ft", [("coarse", "coarse"), ("cia402", "coarse"), ("cia402", "counts"),
                                      ("coarse", "counts")])
def test_bus_load_of_every_profile_classic(joint, ft):
    """The classical PRIC system per profile: frames and worst-case bits counted by hand."""
    report = system_bus_load(_pric(joint, ft, False))
    lengths = sorted(f.length for f in system_frames(_pric(joint, ft, False)) if f.rate_hz == 1000.0)
    drive = [8, 8] if joint == "coarse" else [6, 8, 8]        # command + feedback / RPDO + 2 TPDOs
    assert lengths == sorted([0] + 2 * drive + [8, 8])
    expected = (sum(_bits(n) for n in lengths) + 2 * 10 * _bits(1) / 1000) / 1000 * 100
    assert report.total_percent == pytest.approx(expected, abs=0.01)
    assert classic_frame_bits(6) == _bits(6) == 115


@pytest.mark.parametrize("joint,ft", [("coarse", "coarse"), ("cia402", "coarse"), ("cia402", "counts")])
def test_bus_load_of_every_profile_fd(joint, ft):
    """CAN FD: one TPDO per drive; the cia402 RPDO is 6 bytes, its TPDO 16, the F/T wrench 32."""
    frames = [f for f in system_frames(_pric(joint, ft, True)) if f.rate_hz == 1000.0]
    lengths = sorted(f.length for f in frames)
    drive = [8, 16] if joint == "coarse" else [6, 16]
    assert lengths == sorted([0] + 2 * drive + [32])
    assert system_bus_load(_pric(joint, ft, True)).total_percent < 70.0


def test_configure_step_in_real_time_with_the_drive_answering_on_its_own(rig_factory):
    """No poll: a python-can Notifier feeds canopen while the drives answer from another thread
    (as another process or a real drive would)."""
    import threading

    rig = rig_factory([_joint(), _winch()], activate=False)
    stop = threading.Event()

    def device_loop():
        while not stop.is_set():
            rig.emus.poll()
            stop.wait(0.0005)

    thread = threading.Thread(target=device_loop, daemon=True)
    thread.start()
    try:
        rig.hw.activate()
    finally:
        stop.set()
        thread.join(timeout=2.0)
    assert rig.emus["j1"].drive_state == DriveState.OPERATION_ENABLED
    assert rig.emus["w1"].drive_state == DriveState.OPERATION_ENABLED
    assert rig.hw.lifecycle_state == "active"


@pytest.mark.parametrize("fd", [False, True])
def test_injected_faults_on_the_cia402_frames_are_detected(rig_factory, fd):
    """A TPDO dropped (classic: the second one) is a counter gap, a latched fault bit a fault with the
    EMCY and the drive in 'fault'; both put the actuators in the safe state."""
    role = "feedback" if fd else "feedback2"
    faults = {"seed": 1, "faults": [{"kind": "drop", "device": "j1", "frames": [role], "rate": 1.0,
                                     "start_cycle": 5, "duration": 1},
                                    {"kind": "fault_bit", "device": "j1", "bits": "OverCurrent", "start_cycle": 20,
                                     "duration": 1}]}
    rig = rig_factory([_joint()], fd=fd, faults=faults)
    events = []
    for _ in range(30):
        events += rig.cycle({"j1": 1.0}).events
    kinds = [(e.cycle, e.kind) for e in events]
    assert (6, "counter_gap") in kinds
    assert any(k == "fault_bits" and c in (20, 21) for c, k in kinds)
    assert rig.emus["j1"].drive_state == DriveState.FAULT and rig.emus["j1"].applied_effort == 0.0
    assert rig.hw.safe_state and rig.hw.safe_state_reason.kind == "counter_gap"


def test_without_the_configure_step_the_drive_rejects_commands_and_the_host_says_why(rig_factory, monkeypatch):
    """A host that skips the SDO configure step: the RPDO controlword alone gets the drive to 'switched
    on', but without mode 10 (0x6060) it refuses to enable; every torque is rejected and the host
    reports drive_state once its grace (timeout_cycles) is over."""
    from hal.devices.cia402 import Cia402Drive

    monkeypatch.setattr(Cia402Drive, "configure_step", None)
    rig = rig_factory([_joint()])
    events = []
    for _ in range(10):
        events += rig.cycle({"j1": 2.0}).events
    emu = rig.emus["j1"]
    assert emu.drive_state == DriveState.SWITCHED_ON and emu.mode_of_operation == 0
    # the 2 N m of cycles 0..2 are rejected; from cycle 3 on the host holds the safe 0 N m
    assert emu.rejected_commands == 3 and emu.applied_effort == 0.0
    assert "mode of operation" in emu.last_rejection or "not 'operation enabled'" in emu.last_rejection
    drive = [e for e in events if e.kind == "drive_state"]
    assert len(drive) == 1 and drive[0].cycle == 3 and "switched on" in drive[0].detail
    assert rig.hw.safe_state


def test_configure_step_of_a_periodic_drive_sets_the_event_timer(rig_factory):
    rig = rig_factory([_joint(transmission="periodic", rate_hz=500.0, timeout_cycles=4)])
    store = rig.emus["j1"].node.data_store
    for comm in (0x1800, 0x1801):
        assert store[comm][2] == bytes((254,))                    # event driven (manufacturer timer)
        assert int.from_bytes(store[comm][5], "little") == 2      # 2 ms at 500 Hz
    assert store[0x1400][2] == bytes((1,))                        # the RPDO stays synchronous
    states = [rig.cycle({"j1": 0.5}) for _ in range(10)]
    assert not [e for st in states for e in st.events] and states[-1]["j1"].valid


def test_a_second_command_in_a_cycle_is_refused_unless_it_turns_the_output_off(rig_factory):
    rig = rig_factory([_winch()])
    rig.cycle({"w1": 3.0})
    drv, emu = rig.hw.devices["w1"], rig.emus["w1"]
    rig.hw.sync()
    rig.emus.poll()
    rig.hw.read()
    rig.hw.write({"w1": 3.0})
    rig.hw.bus.send(drv.command_message(4.0))          # a second, forged or doubled command
    rig.emus.poll()
    assert emu.conflict_cycles == 1 and emu.target_effort == pytest.approx(0.2)   # the safe minimum tension
    rig.hw.deactivate()                                 # output off in the same cycle: no conflict, disabled
    rig.emus.poll()
    assert emu.conflict_cycles == 1 and emu.drive_state == DriveState.SWITCHED_ON
