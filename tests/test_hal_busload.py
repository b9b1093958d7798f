"""Bus-load figures against hand-computed values."""

from __future__ import annotations

import warnings

import pytest

from hal.busload import (
    FrameSpec,
    classic_frame_bits,
    compute_bus_load,
    fd_frame_bits,
)
from hal.devices import HardwareInterface, system_bus_load, system_frames
from hal.errors import BusLoadError, BusLoadWarning, HalConfigError


def test_classic_frame_bits_by_hand():
    # bits = 8n + g + 13 + floor((g + 8n - 1)/4), g = 34 (11-bit id)
    # n = 8: 64 + 34 + 13 + floor(97/4) = 111 + 24 = 135
    assert classic_frame_bits(8) == 135
    # n = 0 (SYNC): 0 + 34 + 13 + floor(33/4) = 47 + 8 = 55
    assert classic_frame_bits(0) == 55
    # n = 1 (heartbeat): 8 + 34 + 13 + floor(41/4) = 55 + 10 = 65
    assert classic_frame_bits(1) == 65
    # 29-bit id, n = 8: g = 54: 64 + 54 + 13 + floor(117/4) = 131 + 29 = 160
    assert classic_frame_bits(8, extended=True) == 160
    with pytest.raises(HalConfigError):
        classic_frame_bits(9)


def test_fd_frame_bits_by_hand():
    # arbitration A = 17 bits (SOF, 11-bit id, RRS, IDE, FDF, res, BRS), stuff floor(16/4) = 4,
    # tail 13 (CRC delimiter, ACK, ACK delimiter, EOF 7, IFS 3): nominal = 17 + 4 + 13 = 34
    # data = 5 (ESI+DLC) + 8n + [floor((A + 4 + 8n)/4) - 4] + 4 (stuff count) + CRC + fixed stuff bits
    # n = 8:  5 + 64  + (floor(85/4)=21 - 4)  + 4 + 17 + 6 = 113
    # n = 16: 5 + 128 + (floor(149/4)=37 - 4) + 4 + 17 + 6 = 193
    # n = 32: 5 + 256 + (floor(277/4)=69 - 4) + 4 + 21 + 7 = 358
    # n = 64: 5 + 512 + (floor(533/4)=133 - 4) + 4 + 21 + 7 = 678
    assert fd_frame_bits(8) == (34, 113)
    assert fd_frame_bits(16) == (34, 193)
    assert fd_frame_bits(32) == (34, 358)
    assert fd_frame_bits(64) == (34, 678)
    with pytest.raises(HalConfigError):
        fd_frame_bits(10)  # not a CAN FD length


def _classic_six_drivers():
    frames = [FrameSpec("SYNC", 0x080, 0, 1000.0)]
    frames += [FrameSpec("FT_Force", 0x190, 8, 1000.0), FrameSpec("FT_Moment", 0x290, 8, 1000.0)]
    for n in range(1, 7):
        frames += [FrameSpec(f"cmd{n}", 0x200 + n, 8, 1000.0), FrameSpec(f"fb{n}", 0x180 + n, 8, 1000.0)]
    return frames


def _fd_six_drivers():
    frames = [FrameSpec("SYNC", 0x080, 0, 1000.0)]
    frames += [FrameSpec("FT_WrenchFD", 0x190, 32, 1000.0, fd=True)]
    for n in range(1, 7):
        frames += [FrameSpec(f"cmd{n}", 0x200 + n, 8, 1000.0, fd=True),
                   FrameSpec(f"fb{n}", 0x180 + n, 16, 1000.0, fd=True)]
    return frames


def test_six_drivers_and_ft_sensor_do_not_fit_classic_can():
    # per ms: SYNC 55 bits + 2 F/T frames x 135 + 12 driver frames x 135 = 55 + 14 x 135 = 1945 bits
    # at 1 Mbit/s: 1945 us per 1000 us -> 194.5 %
    report = compute_bus_load(_classic_six_drivers(), bitrate=1_000_000)
    assert report.total_percent == pytest.approx(194.5, abs=1e-9)
    assert not report.fits
    with pytest.raises(BusLoadError, match="194.5 %"):
        report.check()


def test_six_drivers_and_ft_sensor_fit_can_fd_1_and_5_mbit():
    # per frame, t = nominal/1e6 + data/5e6:
    #   command  8 B: 34 us + 113/5 = 22.6 us -> 56.6 us;  x6 = 339.6 us
    #   feedback 16 B: 34 us + 193/5 = 38.6 us -> 72.6 us; x6 = 435.6 us
    #   F/T wrench 32 B: 34 us + 358/5 = 71.6 us -> 105.6 us
    #   SYNC (classical frame): 55 us
    # total 339.6 + 435.6 + 105.6 + 55 = 935.8 us per ms -> 93.58 %
    report = compute_bus_load(_fd_six_drivers(), bitrate=1_000_000, data_bitrate=5_000_000)
    assert report.total_percent == pytest.approx(93.58, abs=1e-9)
    assert report.fits and report.warning
    with pytest.warns(BusLoadWarning, match="93.6 %"):
        report.check()
    rows = {r.frame.name: r for r in report.rows}
    assert rows["cmd1"].time_us == pytest.approx(56.6)
    assert rows["fb1"].time_us == pytest.approx(72.6)
    assert rows["FT_WrenchFD"].time_us == pytest.approx(105.6)


def test_warning_threshold_and_quiet_below():
    # 2 drivers + F/T + SYNC classic at 1 kHz: 55 + 6 x 135 = 865 bits/ms = 86.5 % -> warns
    frames = [FrameSpec("SYNC", 0x80, 0, 1000.0), FrameSpec("F", 0x190, 8, 1000.0), FrameSpec("M", 0x290, 8, 1000.0)]
    frames += [FrameSpec(f"c{n}", 0x200 + n, 8, 1000.0) for n in (1, 2)]
    frames += [FrameSpec(f"f{n}", 0x180 + n, 8, 1000.0) for n in (1, 2)]
    report = compute_bus_load(frames, bitrate=1_000_000)
    assert report.total_percent == pytest.approx(86.5)
    with pytest.warns(BusLoadWarning):
        report.check()
    # the same at 500 Hz: 43.25 %, no warning
    half = compute_bus_load([FrameSpec(f.name, f.can_id, f.length, 500.0) for f in frames], bitrate=1_000_000)
    assert half.total_percent == pytest.approx(43.25)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        half.check()


def _system(fd: bool, n_drivers: int = 6, heartbeat_hz: float = 0.0):
    devices = [{"type": "ft_sensor", "name": "ft", "node_id": 16}]
    devices += [{"type": "motor_driver", "name": f"j{n}", "node_id": n, "effort_limits": [-10, 10],
                 "heartbeat_hz": heartbeat_hz} for n in range(1, n_drivers + 1)]
    return {"rate_hz": 1000.0, "bus": {"channel": "busload-test", "fd": fd, "bitrate": 1_000_000,
                                       "data_bitrate": 5_000_000}, "devices": devices}


def test_system_config_figures_come_from_the_dbc():
    classic = system_bus_load(_system(fd=False))
    fd = system_bus_load(_system(fd=True))
    assert classic.total_percent == pytest.approx(194.5)
    assert fd.total_percent == pytest.approx(93.58)
    names = [f.name for f in system_frames(_system(fd=True))]
    assert names[:2] == ["SYNC", "ft.FT_WrenchFD"] and "j6.MD_FeedbackFD" in names
    # with 10 Hz heartbeats (1 byte, 65 bits): + 6 x 10 x 65 bits/s = 3900 bit/s = 0.39 %
    with_hb = system_bus_load(_system(fd=False, heartbeat_hz=10.0))
    assert with_hb.total_percent == pytest.approx(194.5 + 0.39)


def test_configure_refuses_an_overloaded_bus():
    hw = HardwareInterface(_system(fd=False))
    with pytest.raises(BusLoadError):
        hw.configure()
    assert hw.lifecycle_state == "unconfigured"
    hw.shutdown()
    with pytest.warns(BusLoadWarning):
        hw = HardwareInterface(_system(fd=True)).configure()
    assert hw.bus_load.total_percent == pytest.approx(93.58)
    hw.shutdown()


def test_bad_inputs():
    with pytest.raises(HalConfigError):
        compute_bus_load([FrameSpec("x", 1, 8, 1000.0, fd=True)], bitrate=1_000_000)  # FD+BRS without data rate
    with pytest.raises(HalConfigError):
        compute_bus_load([], bitrate=0)
    # FD without bit-rate switch: all 34 + 113 bits at the nominal rate
    r = compute_bus_load([FrameSpec("x", 1, 8, 1000.0, fd=True, brs=False)], bitrate=1_000_000)
    assert r.rows[0].time_us == pytest.approx(147.0)
    assert "total" in r.table() and r.as_dict()["rows"][0]["time_us"] == pytest.approx(147.0)
