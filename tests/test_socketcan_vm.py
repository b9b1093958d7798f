"""SocketCAN on a real Linux CAN stack: the HIL over vcan0 inside a small virtual machine.

The VM (scripts/vm/build.sh) is Debian's kernel with a busybox initramfs that loads can,
can-raw, vcan and the virtio/9p modules, mounts this machine's root read-only over 9p,
creates vcan0 and runs tests/vm/inside.py there; it boots once per test session (software
emulation where KVM does not work).  Run with ``pytest -m vm`` (or the whole suite); the
tests skip, with the reason, where qemu or the VM image cannot be had.  Environment:
``HFCOSIM_VM_DIR`` (image folder, default ~/.cache/hfcosim/vm), ``HFCOSIM_VM_TIMEOUT``
(seconds for the whole VM run, default 900; the checks that ran by then are reported),
``HFCOSIM_VM_KVM=1`` (try KVM first).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.vm


def _vm_dir() -> Path:
    return Path(os.environ.get("HFCOSIM_VM_DIR") or Path.home() / ".cache" / "hfcosim" / "vm")


def _qemu_command(vm: Path, share: Path, accel: str) -> list[str]:
    cpu = ["-cpu", "host"] if accel == "kvm" else ["-cpu", "max"]
    return ["qemu-system-x86_64", "-machine", f"accel={accel}", *cpu, "-m", "1536", "-smp", "2",
            "-nographic", "-no-reboot", "-nic", "none",
            "-kernel", str(vm / "vmlinuz"), "-initrd", str(vm / "initrd.img"),
            "-append", "console=ttyS0 quiet panic=-1",
            "-virtfs", "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap",
            "-virtfs", f"local,path={share},mount_tag=out,security_model=none"]


def _boot(vm: Path, share: Path, accel: str, timeout: float) -> tuple[bool, str]:
    try:
        proc = subprocess.run(_qemu_command(vm, share, accel), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, f"the VM ({accel}) did not finish within {timeout:.0f} s"
    return (share / "rc").exists(), proc.stdout[-3000:] + proc.stderr[-1000:]


@pytest.fixture(scope="session")
def vm_run(tmp_path_factory):
    """Boot the VM once, run tests/vm/inside.py in it; the folder it wrote."""
    if shutil.which("qemu-system-x86_64") is None:
        pytest.skip("qemu-system-x86_64 not found (Debian: apt-get install qemu-system-x86, or run "
                    "bash scripts/vm/build.sh --install)")
    vm = _vm_dir()
    if not ((vm / "vmlinuz").exists() and (vm / "initrd.img").exists()):
        build = subprocess.run(["bash", str(ROOT / "scripts" / "vm" / "build.sh")], capture_output=True,
                               text=True, timeout=600)
        if build.returncode != 0:
            pytest.skip(f"the VM image cannot be built: {build.stderr.strip()[-300:]}")
    if shutil.which("candump") is None:
        pytest.skip("candump not found (Debian: apt-get install can-utils)")
    # the FMUs are compiled on this side (the VM sees the host's root read-only)
    subprocess.run([sys.executable, "-m", "hfcosim", "fmus", "build"], check=True, capture_output=True,
                   cwd=ROOT, timeout=600)
    share = tmp_path_factory.mktemp("vm")
    # writable copies of the FMU and matplotlib caches (the VM's view of this root is read-only)
    from hfcosim.fmu.build import cache_dir  # noqa: PLC0415
    if cache_dir().is_dir():
        shutil.copytree(cache_dir(), share / "fmus")
    mpl = Path.home() / ".cache" / "matplotlib"
    if mpl.is_dir():
        shutil.copytree(mpl, share / "mpl")
    env = (f"HOME={Path.home()} PATH={os.environ.get('PATH', '/usr/bin:/bin')} PYTHONPATH={ROOT} "
           f"PYTHONDONTWRITEBYTECODE=1 MPLBACKEND=Agg MPLCONFIGDIR=/tmp/vm/mpl HFCOSIM_FMU_CACHE=/tmp/vm/fmus")
    if os.environ.get("CC"):
        env += f" CC={os.environ['CC']}"
    (share / "run.sh").write_text(f"cd {ROOT} && env {env} {sys.executable} tests/vm/inside.py /tmp/vm\n")
    timeout = float(os.environ.get("HFCOSIM_VM_TIMEOUT", "900"))
    accels = (["kvm"] if os.environ.get("HFCOSIM_VM_KVM") == "1" and os.access("/dev/kvm", os.W_OK) else [])
    accels.append("tcg")
    t0 = time.monotonic()
    reasons = []
    for accel in accels:
        ok, log = _boot(vm, share, accel, 120 if accel == "kvm" else timeout)
        if ok or (share / "results.json").exists():   # a timeout after some checks ran: keep them
            break
        reasons.append(f"{accel}: {log.strip()[-300:]}")
    else:
        pytest.skip("the VM did not run: " + " | ".join(reasons))
    results = json.loads((share / "results.json").read_text()) if (share / "results.json").exists() else {}
    results["_vm_seconds"] = time.monotonic() - t0
    results["_accel"] = accel
    print(f"VM ({accel}) ran in {results['_vm_seconds']:.1f} s", file=sys.stderr)
    return share, results


def _ok(results, name):
    r = results.get(name)
    assert r is not None, f"{name} did not run in the VM"
    assert r["ok"], r.get("error")
    return r


def _results_csv(folder: Path) -> np.ndarray:
    return np.loadtxt(folder / "results.csv", delimiter=",", skiprows=1)


def test_pric_lockstep_over_vcan0_equals_the_in_process_bus(vm_run):
    share, results = vm_run
    assert _ok(results, "pric_socketcan")["status"] == "complete"
    assert _ok(results, "pric_loopback")["status"] == "complete"
    a, b = _results_csv(share / "pric_socketcan"), _results_csv(share / "pric_loopback")
    assert a.shape == b.shape and a.shape[0] == 51
    np.testing.assert_array_equal(a, b)      # lockstep: the bus does not change the run


def test_candump_reads_the_same_frames_as_the_can_log(vm_run):
    """can-utils' candump on vcan0, an independent reader, against the project's log."""
    share, results = vm_run
    _ok(results, "pric_socketcan")
    dumped = []
    for line in (share / "candump.log").read_text().splitlines():
        _, _, frame = line.split()
        ident, _, data = frame.partition("#")
        dumped.append((int(ident, 16), bytes.fromhex(data)))
    logged = [(f.arbitration_id, bytes(f.data)) for f in can.ASCReader(str(share / "pric_socketcan" / "can.asc"))]
    assert len(logged) > 5 * 50
    # one process, two endpoints: the host logs what it sent and what it received, which is
    # every frame on vcan0; frame for frame, in the bus order within each cycle
    assert sorted(dumped) == sorted(logged)
    assert len(dumped) == len(logged)


def test_cable_arm_over_vcan0_with_can_fd_frames(vm_run):
    share, results = vm_run
    assert _ok(results, "cable_fd_socketcan")["status"] == "complete"
    frames = list(can.ASCReader(str(share / "cable_socketcan" / "can.asc")))
    assert any(f.is_fd and len(f.data) > 8 for f in frames)


def test_emulate_and_control_over_vcan0(vm_run):
    share, results = vm_run
    r = _ok(results, "two_processes")
    assert r["control_rc"] == 0 and r["emulate_rc"] == 0, (r["control_output"], r["emulate_output"])
    ctl = json.loads((share / "control" / "metrics.json").read_text())
    assert ctl["status"] == "complete" and ctl["hil_cycles"] == 21
    assert ctl["faults_detected"] == 0 and not ctl["safe_state_entered"]
