"""DBC round trips and byte identity of the precompiled struct codecs with cantools."""

from __future__ import annotations

import math

import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.codecs import DBC_FILES, MessageCodec, crc8_sae_j1850, e2e_crc, get_codec, load_database
from hal.errors import HalConfigError, HalDecodeError, HalError, HalRangeError

ALL_MESSAGES = [(db, m.name) for db in DBC_FILES for m in load_database(db).messages]


def _random_physical(codec: MessageCodec, rng: np.random.Generator) -> tuple:
    """Random in-range physical values: exact counts, and values between counts (rounding)."""
    values = []
    for spec in codec.signals:
        lo = max(spec.raw_min, math.ceil((spec.minimum - spec.offset) / spec.scale - 1e-9))
        hi = min(spec.raw_max, math.floor((spec.maximum - spec.offset) / spec.scale + 1e-9))
        raw = int(rng.integers(lo, hi, endpoint=True))
        value = raw * spec.scale + spec.offset if spec.kind != "identity" else raw
        if spec.kind == "linear" and rng.random() < 0.7:
            # somewhere between two counts, including exact half counts (round half to even)
            frac = rng.choice([0.5, -0.5, rng.uniform(-0.5, 0.5)])
            value = (raw + frac) * spec.scale + spec.offset
            value = min(max(value, spec.minimum), spec.maximum)
        values.append(value)
    return tuple(values)


def test_every_dbc_message_is_compiled():
    # coarse: 2 canopen (+ 2 SDO) + 2 F/T classic + 1 F/T FD + 4 motor classic + 4 motor FD;
    # F/T counts: 2 classic + 1 FD; cia402 and cia402_winch: 5 classic + 4 FD each
    assert len(ALL_MESSAGES) == 13 + 2 + 3 + 2 * (5 + 4)
    for db, name in ALL_MESSAGES:
        codec = get_codec(db, name)
        assert codec.length == codec.message.length
        assert codec._struct.size == codec.length


@pytest.mark.parametrize("db,name", ALL_MESSAGES)
def test_pack_is_byte_identical_to_cantools_encode(db, name):
    codec = get_codec(db, name)
    msg = codec.message
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    for _ in range(400):
        values = _random_physical(codec, rng)
        expected = msg.encode(dict(zip(codec.signal_names, values)), strict=True, scaling=True)
        assert codec.pack(values) == expected, (name, values)


@pytest.mark.parametrize("db,name", ALL_MESSAGES)
def test_unpack_equals_cantools_decode_for_any_payload(db, name):
    codec = get_codec(db, name)
    msg = codec.message
    rng = np.random.default_rng(7)
    for _ in range(400):
        data = rng.integers(0, 256, size=codec.length, dtype=np.uint8).tobytes()
        ours = codec.unpack(data)
        ref = msg.decode(data, decode_choices=False, scaling=True)
        for sig, value in zip(codec.signal_names, ours):
            assert value == ref[sig] and type(value) is type(ref[sig]), (name, sig, value, ref[sig])
        raw = msg.decode(data, decode_choices=False, scaling=False)
        assert codec.unpack_raw(data) == tuple(raw[s] for s in codec.signal_names)


@pytest.mark.parametrize("db,name", ALL_MESSAGES)
def test_dbc_round_trip(db, name):
    """encode -> decode gives every value back to within half a count (exactly for counts)."""
    codec = get_codec(db, name)
    msg = codec.message
    rng = np.random.default_rng(11)
    for _ in range(200):
        values = _random_physical(codec, rng)
        data = msg.encode(dict(zip(codec.signal_names, values)), strict=True)
        back = msg.decode(data, decode_choices=False)
        for spec, value in zip(codec.signals, values):
            tol = 0.5 * abs(spec.scale) * (1 + 1e-9) + 8 * math.ulp(abs(value))  # float error of big values
            assert abs(back[spec.name] - value) <= tol, (name, spec.name)
        assert msg.encode(back, strict=True) == data


def test_scaling_signedness_and_rounding_by_hand():
    force = get_codec("ft_sensor", "FT_Force")
    # 50 counts per N: 1 N -> 50 = 0x0032; -655.36 N -> -32768 = 0x8000 (two's complement, little endian)
    data = force.pack((1.0, -655.36, 655.34, 15, 1, 0, 1, 0xAB))
    assert data[0:2] == bytes([0x32, 0x00])
    assert data[2:4] == bytes([0x00, 0x80])
    assert data[4:6] == (32767).to_bytes(2, "little")
    assert data[6] == 0x0F | 0x10 | 0x40  # counter low nibble, Saturated bit 4, Error bit 6
    assert data[7] == 0xAB
    # round half to even, as cantools: 0.01 N = 0.5 count -> 0 ; 0.03 N = 1.5 counts -> 2
    assert force.pack((0.01, 0.03, -0.03, 0, 0, 0, 0, 0))[0:6] == bytes([0, 0, 2, 0, 0xFE, 0xFF])
    cmd = get_codec("motor_driver", "MD_Command")
    # -1.5 N m at 1000 counts per N m = -1500 = 0xFFFFFA24; mode -10 = 0xF6
    data = cmd.pack((-1.5, -10, 1, 1, 200, 0))
    assert data[:4] == (-1500).to_bytes(4, "little", signed=True)
    assert data[4] == 0xF6 and data[5] == 0x03 and data[6] == 200
    fb = get_codec("motor_driver_fd", "MD_FeedbackFD")
    values = fb.unpack(fb.pack((1.234567, -2.5, 3.25, 9, 1, 0, 1, 1, 0x11, 0)))
    assert values[:3] == (1234567 * 1e-06, -250000 * 1e-05, 32500 * 0.0001)


def test_crc8_check_value_and_e2e():
    assert crc8_sae_j1850(b"123456789") == 0x4B  # catalogued check value of CRC-8/SAE-J1850
    codec = get_codec("ft_sensor", "FT_Force")
    data = codec.encode((1.0, 2.0, 3.0, 4, 0, 0, 0), can_id=0x190)
    assert data[-1] == e2e_crc(0x190, data[:-1])
    # the data id is part of the CRC: the same payload under another node id fails
    with pytest.raises(HalDecodeError) as exc:
        codec.decode(data, can_id=0x191)
    assert exc.value.reason == "crc"
    assert codec.decode(data, can_id=0x190) == (1.0, 2.0, 3.0, 4, 0, 0, 0)


@pytest.mark.parametrize("db,name", [(d, n) for d, n in ALL_MESSAGES if get_codec(d, n).e2e])
def test_every_single_bit_flip_is_detected(db, name):
    codec = get_codec(db, name)
    rng = np.random.default_rng(3)
    values = _random_physical(codec, rng)[:-1]
    data = codec.encode(values, can_id=codec.base_id + 5)
    for bit in range(8 * len(data)):
        bad = bytearray(data)
        bad[bit // 8] ^= 1 << (bit % 8)
        with pytest.raises(HalDecodeError):
            codec.decode(bytes(bad), can_id=codec.base_id + 5)


@pytest.mark.parametrize("db,name", [(d, n) for d, n in ALL_MESSAGES if get_codec(d, n).e2e])
def test_e2e_decode_is_unpack_without_the_crc_and_accepts_only_the_crc8_of_the_frame(db, name):
    """Against the definition: CRC-8 SAE J1850 over the id (2 bytes LE) and the body, from scratch."""
    codec = get_codec(db, name)
    rng = np.random.default_rng(11)
    for _ in range(20):
        can_id = codec.base_id + int(rng.integers(1, 127))
        data = codec.encode(_random_physical(codec, rng)[:-1], can_id=can_id)
        reference = crc8_sae_j1850(can_id.to_bytes(2, "little") + data[:-1])
        assert data[-1] == reference
        assert codec.decode(data, can_id=can_id) == codec.unpack(data)[:-1]
        assert codec.decode(bytearray(data), can_id=can_id) == codec.unpack(data)[:-1]
        for wrong in rng.choice([c for c in range(256) if c != reference], size=8, replace=False):
            with pytest.raises(HalDecodeError) as exc:
                codec.decode(data[:-1] + bytes((int(wrong),)), can_id=can_id)
            assert exc.value.reason == "crc" and f"does not match 0x{reference:02X}" in str(exc.value)


def test_encode_refuses_out_of_range_and_non_numbers():
    codec = get_codec("motor_driver", "MD_Command")
    for bad in (1000.01, -1e9, math.nan, math.inf):
        with pytest.raises(HalRangeError) as exc:
            codec.encode((bad, 10, 1, 0, 0), can_id=0x201)
        assert exc.value.signal == "Setpoint" and "[-1000, 1000]" in str(exc.value)
    with pytest.raises(HalRangeError):
        codec.encode(("1.0", 10, 1, 0, 0), can_id=0x201)
    with pytest.raises(HalRangeError):
        codec.encode((1.0, 10, 2, 0, 0), can_id=0x201)  # Enable is one bit
    with pytest.raises(HalConfigError):
        codec.encode((1.0, 10, 1), can_id=0x201)  # wrong number of values


def test_decode_refuses_wrong_length():
    codec = get_codec("ft_sensor_fd", "FT_WrenchFD")
    with pytest.raises(HalDecodeError) as exc:
        codec.decode(bytes(8))
    assert exc.value.reason == "length" and "exactly 32" in str(exc.value)


def test_unsupported_layouts_are_refused():
    dbc = """VERSION ""
NS_ :
BS_:
BU_: A
BO_ 100 BigEndian: 8 A
 SG_ X : 7|16@0+ (1,0) [0|65535] "" A
BO_ 101 Crossing: 8 A
 SG_ Y : 4|12@1+ (1,0) [0|4095] "" A
"""
    db = cantools.database.load_string(dbc, "dbc")
    with pytest.raises(HalConfigError, match="little-endian"):
        MessageCodec(db.get_message_by_name("BigEndian"))
    with pytest.raises(HalConfigError, match="byte aligned"):
        MessageCodec(db.get_message_by_name("Crossing"))


@settings(max_examples=300, deadline=None)
@given(index=st.integers(0, len(ALL_MESSAGES) - 1), data=st.binary(min_size=0, max_size=64))
def test_decoders_on_random_bytes_raise_only_hal_errors(index, data):
    db, name = ALL_MESSAGES[index]
    codec = get_codec(db, name)
    try:
        values = codec.decode(data, can_id=codec.base_id + 1)
    except HalError:
        return
    assert len(data) == codec.length
    for spec, value in zip(codec.signals, values):
        assert spec.minimum - abs(spec.scale) <= value <= spec.maximum + abs(spec.scale)
