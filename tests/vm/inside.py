"""The checks that run inside the test VM (tests/test_socketcan_vm.py boots it once).

``python tests/vm/inside.py OUTDIR``: on the VM's vcan0 (a real Linux CAN stack), runs

* the lockstep HIL of the PRIC case over SocketCAN (classic) and over the in-process bus,
  with candump (can-utils) recording vcan0 as an independent reader,
* the lockstep HIL of the cable arm over SocketCAN with CAN FD frames,
* the two-process ``hfcosim emulate`` / ``hfcosim control`` pair over vcan0,

and writes what the host-side tests compare into OUTDIR (results.json and the run folders).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

STOP = 0.05          # s of simulated time per run (51 cycles): short in an emulated CPU


def socketcan(fd: bool = False) -> dict:
    return {"hal": {"bus": {"interface": "socketcan", "channel": "vcan0"}}, "hil": {"compare_direct": False}}


def main(out: Path) -> int:
    results: dict = {"started_s": time.monotonic()}
    from hfcosim.hil.runner import run_hil  # noqa: PLC0415
    results["imported_s"] = time.monotonic()
    pric = ROOT / "configs" / "hil" / "pric_case4.toml"
    cable = ROOT / "configs" / "hil" / "cable_gamma1_fd.toml"

    def step(name, fn):
        t0 = time.monotonic()
        try:
            results[name] = {"ok": True, **(fn() or {})}
        except Exception:  # noqa: BLE001 - reported to the host-side test
            results[name] = {"ok": False, "error": traceback.format_exc()}
        results[name]["seconds"] = time.monotonic() - t0
        (out / "results.json").write_text(json.dumps(results, indent=1))

    def pric_socketcan():
        dump = subprocess.Popen(["candump", "-L", "vcan0"], stdout=open(out / "candump.log", "w"))
        time.sleep(0.5)
        try:
            o = run_hil(pric, mode="lockstep", outdir=out / "pric_socketcan", plots=False, stop_time=STOP,
                        overrides=socketcan())
        finally:
            time.sleep(0.3)
            dump.send_signal(signal.SIGINT)
            dump.wait(5)
        return {"status": o.status, "error": str(o.error) if o.error else None}

    def pric_loopback():
        o = run_hil(pric, mode="lockstep", outdir=out / "pric_loopback", plots=False, stop_time=STOP,
                    overrides={"hil": {"compare_direct": False}})
        return {"status": o.status}

    def cable_fd():
        o = run_hil(cable, mode="lockstep", outdir=out / "cable_socketcan", plots=False, stop_time=0.02,
                    overrides=socketcan(fd=True))
        return {"status": o.status, "error": str(o.error) if o.error else None}

    def two_processes():
        # an emulated CPU imports for minutes: each side waits that long for the other
        slow = out / "pric_two_processes.toml"
        slow.write_text(f'extends = "{pric}"\n[hil]\nstartup_timeout_s = 600.0\nsync_timeout_s = 600.0\n')
        cmd = [sys.executable, "-m", "hfcosim"]
        common = [str(slow), "--interface", "socketcan", "--stop-time", "0.02", "--no-plots", "-q"]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        emu = subprocess.Popen(cmd + ["emulate", *common, "-o", str(out / "emulate")], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        ctl = subprocess.run(cmd + ["control", *common, "--mode", "lockstep", "-o", str(out / "control")],
                             env=env, capture_output=True, text=True, timeout=420)
        emu_out, _ = emu.communicate(timeout=120)
        return {"control_rc": ctl.returncode, "emulate_rc": emu.returncode,
                "control_output": ctl.stdout[-2000:] + ctl.stderr[-2000:], "emulate_output": emu_out[-2000:]}

    step("pric_socketcan", pric_socketcan)
    step("pric_loopback", pric_loopback)
    step("cable_fd_socketcan", cable_fd)
    step("two_processes", two_processes)
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
