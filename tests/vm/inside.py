"""The checks that run inside the test VM (tests/_vm.py boots it, tests/test_socketcan_vm.py judges).

``python tests/vm/inside.py OUTDIR``: on the VM's vcan0 (a real Linux CAN stack), runs

* the lockstep HIL of the PRIC case over SocketCAN (classic frames) and over the in-process
  bus,
* the lockstep HIL of the cable arm over SocketCAN with CAN FD frames,
* ``hfcosim emulate`` and ``hfcosim control`` as two processes over vcan0,

with candump (can-utils) recording vcan0 as an independent reader during both one-process
SocketCAN runs, and writes what the host-side tests compare into OUTDIR (results.json,
written after each check, and the run folders).

The work is cut to what an emulated CPU does in minutes: one Python interpreter imports the
package once (most of the VM's time: a fresh interpreter takes minutes there), runs of 51
and 21 cycles, and the two processes are forked from this one after its imports, each
running the command's entry point ``hfcosim.cli.main`` (the ``python -m hfcosim`` start of
the same pair is tested on the host, tests/test_hil_processes.py).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

PRIC_STOP = 0.05     # s of simulated time: 51 cycles (chosen: a few seconds in an emulated CPU)
CABLE_STOP = 0.02    # 21 cycles
SENTINEL_ID = 0x7FF  # no CANopen service or project frame uses it; marks candump's window
START, END = b"\xaa", b"\x55"
WAIT = 300.0         # s: the longest wait for anything inside (candump, the two processes)


def socketcan() -> dict:
    return {"hal": {"bus": {"interface": "socketcan", "channel": "vcan0"}}, "hil": {"compare_direct": False}}


def _seen(log: Path, data: bytes) -> bool:
    want = f"{SENTINEL_ID:03X}#{data.hex().upper()}"
    return log.is_file() and any(line.endswith(want) for line in log.read_text().splitlines())


@contextlib.contextmanager
def candump(log: Path):
    """candump -L on vcan0 into ``log``, from before the block's first frame to after its last.

    The window is marked by sentinel frames the block does not send: a start frame sent
    (again) until candump has written it, an end frame after the block, and candump is
    stopped only once it has written that one; no sleeps that an emulated CPU could outrun.
    """
    import can  # noqa: PLC0415

    stdbuf = ["stdbuf", "-oL"] if shutil.which("stdbuf") else []   # line-buffered: the file shows each frame
    with open(log, "w") as stream:
        dump = subprocess.Popen([*stdbuf, "candump", "-L", "vcan0"], stdout=stream)
    bus = can.Bus(interface="socketcan", channel="vcan0", fd=True)
    try:
        deadline = time.monotonic() + WAIT
        while not _seen(log, START):
            if time.monotonic() > deadline or dump.poll() is not None:
                raise RuntimeError(f"candump did not start recording vcan0 (rc {dump.poll()})")
            bus.send(can.Message(arbitration_id=SENTINEL_ID, data=START, is_extended_id=False))
            time.sleep(1.0)
        yield
        bus.send(can.Message(arbitration_id=SENTINEL_ID, data=END, is_extended_id=False))
        deadline = time.monotonic() + WAIT
        while not _seen(log, END):
            if time.monotonic() > deadline:
                raise RuntimeError("candump did not record the end frame")
            time.sleep(0.2)
    finally:
        bus.shutdown()
        dump.send_signal(signal.SIGINT)
        try:
            dump.wait(WAIT)
        except subprocess.TimeoutExpired:
            dump.kill()


def _pin(cpu: int) -> None:
    """Run on one virtual CPU: vcan0 queues a frame on its sender's CPU, so one sender's frames
    reach candump in the order sent; the two processes get one CPU each."""
    os.sched_setaffinity(0, {cpu % os.cpu_count()})


def _fork_cli(argv: list[str], log: Path, cpu: int) -> int:
    """Run ``hfcosim.cli.main(argv)`` in a forked child on ``cpu``, its output into ``log``; the child's pid."""
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        rc = 1
        try:
            _pin(cpu)
            fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            from hfcosim.cli import main as cli_main  # noqa: PLC0415
            rc = cli_main(argv)
        except BaseException:  # noqa: BLE001 - the child reports and exits
            traceback.print_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(rc if isinstance(rc, int) else 1)
    return pid


def _wait_pid(pid: int, deadline: float) -> int:
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return -9
        time.sleep(0.2)


def _wait_listening(pid: int, deadline: float) -> float:
    """Wait until the forked ``hfcosim emulate`` has a socket open and sits idle (in its receive loop).

    The host's start-up probe sends NMT start and SYNCs and, when a device has not answered
    within 0.5 s, NMT pre-operational and again start; an emulator that reads that backlog
    late takes the first pre-operational for the end of the probe and the two sides fall
    out of step (seen in this VM when both sides started at once).  So the emulator gets
    to its receive loop first, as a powered device would be: a socket among its files and
    less than 0.05 s of CPU time used in the last second.  Returns the seconds waited.
    """
    begin = time.monotonic()

    def cpu() -> float:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def has_socket() -> bool:
        # A descriptor listed by iterdir can be closed before readlink reads it (the
        # emulator opens and closes files while it imports): such a one is not a socket.
        for f in Path(f"/proc/{pid}/fd").iterdir():
            try:
                if os.readlink(f).startswith("socket:"):
                    return True
            except FileNotFoundError:
                continue
        return False

    last = cpu()
    while time.monotonic() < deadline:
        time.sleep(1.0)
        if os.waitpid(pid, os.WNOHANG)[0]:
            raise RuntimeError("hfcosim emulate ended before the control side started")
        now = cpu()
        if has_socket() and now - last < 0.05:
            return time.monotonic() - begin
        last = now
    raise RuntimeError("hfcosim emulate did not reach its receive loop")


def main(out: Path) -> int:
    results: dict = {"started_s": time.monotonic(), "cpus": os.cpu_count()}
    _pin(0)
    from hfcosim.cli import main as _cli  # noqa: F401, PLC0415 - imported here, before the forks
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
        with candump(out / "candump_pric.log"):
            o = run_hil(pric, mode="lockstep", outdir=out / "pric_socketcan", plots=False, stop_time=PRIC_STOP,
                        overrides=socketcan())
        return {"status": o.status, "error": str(o.error) if o.error else None}

    def pric_loopback():
        o = run_hil(pric, mode="lockstep", outdir=out / "pric_loopback", plots=False, stop_time=PRIC_STOP,
                    overrides={"hil": {"compare_direct": False}})
        return {"status": o.status}

    def cable_fd():
        with candump(out / "candump_cable.log"):
            o = run_hil(cable, mode="lockstep", outdir=out / "cable_socketcan", plots=False, stop_time=CABLE_STOP,
                        overrides=socketcan())
        return {"status": o.status, "error": str(o.error) if o.error else None}

    def two_processes():
        # each side waits for the other's frames as long as an emulated CPU, where the two
        # share one virtual CPU, may need (lockstep: the waits do not change the run)
        slow = out / "pric_two_processes.toml"
        slow.write_text(f'extends = "{pric}"\n[hil]\nstartup_timeout_s = {WAIT}\nsync_timeout_s = {WAIT}\n'
                        f'read_timeout_s = {WAIT / 10}\ncommand_timeout_s = {WAIT / 5}\n')
        common = [str(slow), "--interface", "socketcan", "--stop-time", "0.02", "--no-plots", "-q"]
        emu = _fork_cli(["emulate", *common, "-o", str(out / "emulate")], out / "emulate.txt", cpu=1)
        try:
            waited = _wait_listening(emu, time.monotonic() + WAIT)
        except RuntimeError as exc:
            raise RuntimeError(f"{exc}; its output: {(out / 'emulate.txt').read_text()[-2000:]}") from None
        ctl = _fork_cli(["control", *common, "--mode", "lockstep", "-o", str(out / "control")], out / "control.txt",
                        cpu=0)
        deadline = time.monotonic() + 2 * WAIT
        ctl_rc = _wait_pid(ctl, deadline)
        emu_rc = _wait_pid(emu, deadline)
        return {"control_rc": ctl_rc, "emulate_rc": emu_rc, "control_pid": ctl, "emulate_pid": emu,
                "checker_pid": os.getpid(), "emulate_listening_after_s": waited,
                "control_output": (out / "control.txt").read_text()[-3000:],
                "emulate_output": (out / "emulate.txt").read_text()[-3000:]}

    step("pric_socketcan", pric_socketcan)
    step("pric_loopback", pric_loopback)
    step("cable_fd_socketcan", cable_fd)
    step("two_processes", two_processes)
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
