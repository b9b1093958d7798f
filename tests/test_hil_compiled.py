"""The compiled lockstep cycles (hfcosim.hil.session.compiled) against hal's own code.

Whole runs compiled, Python fused and ordinary are compared in tests/test_hil_fused.py.  Here:
the kernel's codec against hal.codecs.MessageCodec on every DBC message (bytes, values and
what each refuses), the values the kernel hands the controller against the devices' states
after it wrote its state back, a log buffer small enough to fill many times per run, and the
fallback when no compiler can build the kernel.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hal.codecs import DBC_FILES, MessageCodec, e2e_crc, get_codec, load_database
from hal.errors import HalError
from hfcosim.hil import run_hil
from hfcosim.hil.session import compiled
from _runs import hil_session, snapshot

pytestmark = pytest.mark.filterwarnings("ignore::hal.errors.BusLoadWarning")

ROOT = Path(__file__).resolve().parents[1]
HIL = ROOT / "configs" / "hil"


@pytest.fixture(scope="module")
def lib():
    lib = compiled.load()
    if lib is None:
        pytest.skip("the lockstep kernel cannot be built here (no C compiler)")
    return lib


def _python_encode(codec, values, can_id):
    try:
        return codec.encode(values, can_id)
    except HalError:
        return None


def _python_decode(codec, data, can_id):
    try:
        return codec.decode(data, can_id)
    except HalError:
        return None


def test_kernel_codec_equals_the_hal_codec_on_every_dbc_message(lib):
    rng = np.random.default_rng(11)
    encoded = refused = decoded = out_of_range = 0
    for database in DBC_FILES:
        for msg in load_database(database).messages:
            codec = get_codec(database, msg.name)
            kernel = compiled.KernelCodec(codec, lib)
            can_id = codec.base_id + int(rng.integers(0, 128))
            n = len(codec.value_names)
            for _ in range(60):
                values = []
                for spec in codec.signals[:n]:
                    lo, hi = spec.minimum, spec.maximum
                    span = hi - lo
                    pick = rng.random()
                    if pick < 0.6:       # a value inside the DBC range, often off the raw grid
                        v = lo + span * rng.random()
                    elif pick < 0.7:     # half way between two raw values (round half to even)
                        raw = math.floor((lo + span * rng.random() - spec.offset) / spec.scale)
                        v = (raw + 0.5) * spec.scale + spec.offset
                    elif pick < 0.85:    # a little outside (the encode tolerance decides)
                        v = (lo if rng.random() < 0.5 else hi) + abs(spec.scale) * rng.normal(0.0, 3e-6)
                    elif pick < 0.95:    # well outside
                        v = hi + span + 1.0
                    else:
                        v = [math.nan, math.inf, -math.inf][int(rng.integers(0, 3))]
                    if spec.kind == "identity" and math.isfinite(v) and pick < 0.6:
                        v = float(round(v))
                    values.append(v)
                want = _python_encode(codec, values, can_id)
                got = kernel.encode(values, can_id)
                assert got == want, (codec.name, values)
                if want is None:
                    refused += 1
                    continue
                encoded += 1
                assert kernel.decode(got) == tuple(codec.decode_own(got, can_id))
            for _ in range(40):   # random payloads with a valid CRC: the decode's DBC ranges
                data = bytearray(rng.integers(0, 256, codec.length, dtype=np.uint8).tobytes())
                if codec.e2e:
                    data[-1] = e2e_crc(can_id, bytes(data[:-1]))
                want = _python_decode(codec, bytes(data), can_id)
                got = kernel.decode(bytes(data))
                assert (got is None) == (want is None), codec.name
                if want is not None:
                    assert got == tuple(want)
                    decoded += 1
                else:
                    out_of_range += 1
    assert encoded > 500 and refused > 100 and decoded > 500 and out_of_range > 10


def test_codecs_the_kernel_does_not_cover_are_named():
    import cantools

    def codec(signal, length):
        dbc = f'VERSION ""\nBU_: A\nBO_ 256 M: {length} A\n SG_ {signal} A\n'
        return MessageCodec(cantools.database.load_string(dbc, "dbc").get_message_by_name("M"))

    assert "linear_int" in compiled._codec(compiled.Codec(), codec('X : 0|16@1- (2,4) [-60000|60000] ""', 2))
    assert "64 bits" in compiled._codec(compiled.Codec(), codec('X : 0|64@1+ (1,0) [0|1000] ""', 8))
    assert compiled._codec(compiled.Codec(), codec('X : 0|32@1- (0.5,0) [-1000|1000] ""', 4)) is None


def test_the_values_the_kernel_hands_over_are_the_device_states(tmp_path, lib):
    from hal.registry import device_type
    session, u = hil_session(HIL / "pric_case4.toml", tmp_path, 0.4)
    engine = session.engine
    assert engine is not None
    drivers = list(session.host.actuators)
    hw = session.host.hw
    checked = 0
    for k in range(session.n_cycles):
        t = session.t0 + k * session.h
        u[:] = 0.1 + 0.2 * np.sin(0.01 * k + np.arange(len(u)))
        session.read_cycle(t)
        if engine.active and k % 7 == 3:
            seen = {}
            for name, dev in hw.devices.items():
                for q in type(dev).state_interfaces:
                    seen[(name, q)] = engine.getter(name, q)()
            session.catch_up()
            assert not engine.active
            for (name, q), value in seen.items():
                dev = hw.devices[name]
                want = device_type(dev.config.type).driver_class.state_getter(q)(dev.state)
                assert value == want, (name, q)
                assert type(dev).value_getter(q)(dev) == want, (name, q)
                checked += 1
        session.write_cycle(t, {d: 0.2 * math.sin(0.03 * k) for d in drivers})
    assert checked > 300 and engine.entries > 10
    session.close()


def test_a_small_log_buffer_written_out_many_times_keeps_the_log(tmp_path, monkeypatch, lib):
    monkeypatch.setattr(compiled, "_TEXT_CAP", 4096)    # (a cycle's lines are about 400 bytes)
    monkeypatch.setattr(compiled, "_FLUSH_AT", 3000)
    logs = {}
    for mode in ("on", "off"):
        monkeypatch.setenv("HFCOSIM_HIL_COMPILED", mode)
        out = tmp_path / mode
        o = run_hil(HIL / "pric_case4.toml", mode="lockstep", outdir=out, plots=False, stop_time=0.3,
                    overrides={"hil": {"compare_direct": False}})
        assert o.status == "complete", o.error
        logs[mode] = ((out / "can.asc").read_bytes().splitlines()[1:], o.metrics)
    (a, ma), (b, mb) = logs["on"], logs["off"]
    assert len(a) > 1500 and a == b
    assert ma["hil_compiled_phases"] > 500 and mb["hil_compiled_phases"] == 0
    assert ma["bus_load_measured_percent"] == mb["bus_load_measured_percent"]


def test_without_a_compiler_the_python_fused_cycles_run_and_say_so_once(tmp_path, monkeypatch, capfd):
    from hfcosim.errors import CompilerNotFoundError
    from hfcosim.fmu import compiler

    def no_compiler(*a, **k):
        raise CompilerNotFoundError("no C compiler (cc, gcc, clang) found")

    monkeypatch.setattr(compiler, "cached_kernel", no_compiler)
    monkeypatch.setattr(compiled, "_LIB", None)
    monkeypatch.setattr(compiled, "_NOTICE", [])
    metrics = []
    for run in range(2):
        o = run_hil(HIL / "pric_case4.toml", mode="lockstep", outdir=tmp_path / str(run), plots=False,
                    stop_time=0.3, overrides={"hil": {"compare_direct": False}})
        assert o.status == "complete", o.error
        metrics.append(o.metrics)
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if "HIL lockstep" in ln]
    assert len(lines) == 1 and "no C compiler" in lines[0] and "Python fused cycles run instead" in lines[0]
    for m in metrics:
        assert m["hil_compiled_phases"] == 0 and "could not be built" in m["hil_compiled_off"]
        assert m["hil_fused_phases"] > 300


def test_frozen_feedback_under_changing_commands_is_reported_stuck_on_every_path(tmp_path, monkeypatch):
    # a drive whose effort barely moves (time constant 1000 s) on a plant at rest: its feedback bytes
    # repeat while the commands alternate; after stuck_cycles the ordinary code reports it stuck
    # (MotorDriver._frozen_suspicious), so the fused paths must leave such a cycle to it
    overrides = {"hal": {"devices": {"joint1": {"time_constant": 1000.0, "stuck_cycles": 20}}}}
    seen = {}
    for mode in ("compiled", "python", "ordinary"):
        monkeypatch.setenv("HFCOSIM_HIL_FUSED", "off" if mode == "ordinary" else "on")
        monkeypatch.setenv("HFCOSIM_HIL_COMPILED", "on" if mode == "compiled" else "off")
        (tmp_path / mode).mkdir()
        session, _ = hil_session(HIL / "pric_case4.toml", tmp_path / mode, 0.3, overrides, u_value=0.2)
        drivers = list(session.host.actuators)
        for k in range(session.n_cycles):
            t = session.t0 + k * session.h
            session.read_cycle(t)
            session.write_cycle(t, {d: (0.3 if k % 2 else -0.3) for d in drivers})
        session.catch_up()
        events = [(e.cycle, e.device, e.kind) for e in session.host.events]
        snap = {n: snapshot(d) for n, d in session.host.hw.devices.items()}
        compiled_phases = session.engine.phases if session.engine is not None else 0
        session.close()
        seen[mode] = (events, snap, compiled_phases)
    events, snap, _ = seen["ordinary"]
    assert any(kind == "stuck" and dev == "joint1" for _, dev, kind in events)
    for mode in ("compiled", "python"):
        assert seen[mode][0] == events and seen[mode][1] == snap, mode
    assert seen["compiled"][2] > 20   # (until the stuck event; a stuck track is not regular)


def test_a_struct_mirror_that_differs_from_the_kernel_is_not_used(monkeypatch, capfd, lib):
    wrong = list(compiled._OFFSETS)
    wrong[10], wrong[11] = wrong[11], wrong[10]          # two MD members swapped
    monkeypatch.setattr(compiled, "_OFFSETS", wrong)
    monkeypatch.setattr(compiled, "_LIB", None)
    monkeypatch.setattr(compiled, "_NOTICE", [])
    assert compiled.load() is None
    assert "struct layout differs from its ctypes mirror" in capfd.readouterr().err


def test_non_finite_plant_values_and_commands_take_the_ordinary_code_on_every_path(tmp_path, monkeypatch):
    # a NaN position sample (the emulator flags it), an infinite force, a NaN and an infinite
    # command (the host enters its safe state and recovers per the config): the same events,
    # device states and emulator states compiled, Python fused and ordinary
    overrides = {"hil": {"recover_after_cycles": 20}}
    seen = {}
    for mode in ("compiled", "python", "ordinary"):
        monkeypatch.setenv("HFCOSIM_HIL_FUSED", "off" if mode == "ordinary" else "on")
        monkeypatch.setenv("HFCOSIM_HIL_COMPILED", "on" if mode == "compiled" else "off")
        (tmp_path / mode).mkdir()
        session, u = hil_session(HIL / "pric_case4.toml", tmp_path / mode, 0.5, overrides)
        drivers = list(session.host.actuators)
        for k in range(session.n_cycles):
            t = session.t0 + k * session.h
            u[:] = 0.1 + 0.2 * np.sin(0.01 * k + np.arange(len(u)))
            if k in (120, 121):
                u[0] = math.nan
            if k == 200:
                u[-1] = math.inf
            session.read_cycle(t)
            command = {250: math.nan, 330: math.inf}.get(k, 0.3 * math.sin(0.02 * k))
            session.write_cycle(t, {d: command for d in drivers})
        session.catch_up()
        events = [(e.cycle, e.device, e.kind) for e in session.host.events]
        snap = {n: snapshot(d) for n, d in session.host.hw.devices.items()}
        snap.update({e.name: snapshot(e) for e in session.device.emus})
        snap["host"] = snapshot(session.host)
        compiled_phases = session.engine.phases if session.engine is not None else 0
        episodes = list(session.host.safe_episodes)
        session.close()
        seen[mode] = (events, snap, episodes, compiled_phases)
    events, snap, episodes, _ = seen["ordinary"]
    assert len(events) >= 2 and len(episodes) == 3   # (the F/T error, the NaN and the inf command)
    for mode in ("compiled", "python"):
        assert seen[mode][0] == events, mode
        assert seen[mode][2] == episodes, mode
        for key in snap:
            assert seen[mode][1][key] == snap[key], (mode, key)
    assert seen["compiled"][3] > 600
