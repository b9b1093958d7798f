"""Speed of the hal hot path on the python-can virtual bus.

1. Lockstep cycles per second: SYNC + one F/T sensor + two joint motor drivers
   (command + feedback each), host ``HardwareInterface`` and device emulators
   in one process, no plant (trivial callbacks)::

       hw.sync(); emus.poll(); hw.read(); hw.write(u); emus.poll(); emus.advance(t)

   for the classical CAN and the CAN FD layouts.
2. Encode and decode time per frame: hal's precompiled struct codecs against
   cantools ``Message.encode`` / ``Message.decode`` for the same frames.
3. The bus-load figures of the reference system (6 drivers + F/T + SYNC at 1 kHz).

Usage::

    python benchmarks/bench_hal.py            # tables
    python benchmarks/bench_hal.py --json     # one JSON document
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
import timeit
import uuid
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import can  # noqa: E402
import cantools  # noqa: E402

from hal.codecs import get_codec  # noqa: E402
from hal.devices import HardwareInterface, system_bus_load  # noqa: E402
from hal.emulators import build_emulators  # noqa: E402

H = 1e-3


def _system(fd: bool, n_drivers: int = 2) -> dict:
    devices = [{"type": "ft_sensor", "name": "ft", "node_id": 16}]
    devices += [{"type": "motor_driver", "name": f"joint{n}", "node_id": n, "role": "joint",
                 "effort_limits": [-20.0, 20.0], "heartbeat_hz": 0.0} for n in range(1, n_drivers + 1)]
    return {"rate_hz": 1000.0, "check_bus_load": False,
            "bus": {"interface": "virtual", "channel": f"bench-{uuid.uuid4().hex}", "fd": fd,
                    "bitrate": 1_000_000, "data_bitrate": 5_000_000},
            "devices": devices}


def lockstep_rate(fd: bool, cycles: int, repeats: int) -> dict:
    """Cycles per second of the lockstep loop (best and median of ``repeats`` runs)."""
    rates = []
    for _ in range(repeats):
        cfg = _system(fd)
        wrench = ((1.0, 2.0, 3.0), (0.1, 0.2, 0.3))
        emus = build_emulators(cfg, {"ft": lambda: wrench, "joint1": lambda: (0.0, 0.0),
                                     "joint2": lambda: (0.0, 0.0)})
        hw = HardwareInterface(cfg).configure().activate()
        commands = {"joint1": 1.0, "joint2": -1.0}
        try:
            for k in range(50):  # warm-up
                hw.sync()
                emus.poll()
                hw.read()
                hw.write(commands)
                emus.poll()
                emus.advance((k + 1) * H)
            start = time.perf_counter()
            for k in range(50, 50 + cycles):
                hw.sync()
                emus.poll()
                hw.read()
                hw.write(commands)
                emus.poll()
                emus.advance((k + 1) * H)
            elapsed = time.perf_counter() - start
            assert not hw.events, hw.events[:3]
            frames = hw.frames_sent + hw.frames_received
        finally:
            hw.shutdown()
            emus.shutdown()
        rates.append(cycles / elapsed)
    return {"layout": "fd" if fd else "classic", "cycles": cycles, "best_cycles_per_s": max(rates),
            "median_cycles_per_s": statistics.median(rates), "us_per_cycle": 1e6 / statistics.median(rates),
            "frames_per_cycle": frames / (cycles + 50) if cycles else 0}


def _time(fn, number: int) -> float:
    """Best of 5 timings, microseconds per call."""
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def codec_times(number: int) -> list[dict]:
    """Encode/decode microseconds per frame, hal codec vs cantools."""
    cases = [
        ("ft_sensor", "FT_Force", (1.25, -3.5, 20.02, 7, 0, 0, 0)),
        ("ft_sensor", "FT_Moment", (0.125, -0.35, 0.002, 7, 0, 0, 0)),
        ("motor_driver", "MD_Command", (2.5, 10, 1, 0, 42)),
        ("motor_driver", "MD_Feedback", (0.5, -1.25, 2.5, 9, 1, 0, 0, 0)),
        ("ft_sensor_fd", "FT_WrenchFD", (1.25, -3.5, 20.02, 0.125, -0.35, 0.002, 7, 0, 0, 0)),
        ("motor_driver_fd", "MD_FeedbackFD", (0.5, -1.25, 2.5, 9, 1, 0, 0, 0, 0)),
    ]
    rows = []
    for db, name, values in cases:
        codec = get_codec(db, name)
        msg: cantools.database.can.Message = codec.message
        can_id = codec.base_id + 1
        data = codec.encode(values, can_id)
        signals = dict(zip(codec.signal_names, codec.unpack(data)))
        assert msg.encode(signals) == data  # the same bytes
        rows.append({
            "message": name, "bytes": codec.length,
            "hal_encode_us": _time(lambda: codec.encode(values, can_id), number),
            "hal_decode_us": _time(lambda: codec.decode(data, can_id), number),
            "hal_pack_us": _time(lambda: codec.pack(tuple(signals.values())), number),
            "hal_unpack_us": _time(lambda: codec.unpack(data), number),
            "cantools_encode_us": _time(lambda: msg.encode(signals), number),
            "cantools_decode_us": _time(lambda: msg.decode(data, decode_choices=False), number),
        })
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=5000, help="lockstep cycles per run")
    parser.add_argument("--repeats", type=int, default=3, help="lockstep runs per layout")
    parser.add_argument("--number", type=int, default=20000, help="codec calls per timing")
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of tables")
    args = parser.parse_args(argv)

    lockstep = [lockstep_rate(fd, args.cycles, args.repeats) for fd in (False, True)]
    codecs = codec_times(args.number)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loads = {layout: system_bus_load({**_system(fd, 6), "check_bus_load": False}).as_dict()
                 for layout, fd in (("classic", False), ("fd", True))}
    result = {
        "python": platform.python_version(), "python_can": can.__version__, "cantools": cantools.__version__,
        "machine": platform.machine(), "lockstep": lockstep, "codecs": codecs,
        "bus_load_6_drivers_ft_sync_1kHz": {k: {"total_percent": v["total_percent"], "fits": v["fits"],
                                                "warning": v["warning"]} for k, v in loads.items()},
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"hal benchmark (Python {result['python']}, python-can {result['python_can']}, "
          f"cantools {result['cantools']})\n")
    print("lockstep on the virtual bus: SYNC + F/T sensor + 2 joint drivers (command + feedback)")
    print(f"{'layout':<8} {'best cycles/s':>14} {'median cycles/s':>16} {'us/cycle':>9} {'frames/cycle':>13}")
    for r in lockstep:
        print(f"{r['layout']:<8} {r['best_cycles_per_s']:>14.0f} {r['median_cycles_per_s']:>16.0f} "
              f"{r['us_per_cycle']:>9.1f} {r['frames_per_cycle']:>13.1f}")
    print("\nper frame, microseconds (hal encode/decode include the E2E CRC; pack/unpack do not)")
    print(f"{'message':<14} {'bytes':>5} {'hal enc':>8} {'hal dec':>8} {'pack':>6} {'unpack':>7} "
          f"{'cantools enc':>13} {'cantools dec':>13} {'speed-up enc/dec':>17}")
    for r in codecs:
        print(f"{r['message']:<14} {r['bytes']:>5} {r['hal_encode_us']:>8.2f} {r['hal_decode_us']:>8.2f} "
              f"{r['hal_pack_us']:>6.2f} {r['hal_unpack_us']:>7.2f} {r['cantools_encode_us']:>13.2f} "
              f"{r['cantools_decode_us']:>13.2f} "
              f"{r['cantools_encode_us'] / r['hal_pack_us']:>8.1f}x/"
              f"{r['cantools_decode_us'] / r['hal_unpack_us']:.1f}x")
    print("\nworst-case bus load, 6 joint drivers + F/T sensor + SYNC at 1 kHz, 1 Mbit/s (FD data 5 Mbit/s)")
    for layout, v in result["bus_load_6_drivers_ft_sync_1kHz"].items():
        verdict = "does not fit" if not v["fits"] else ("fits, above 70 %" if v["warning"] else "fits")
        print(f"  {layout:<8} {v['total_percent']:7.2f} %  {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
