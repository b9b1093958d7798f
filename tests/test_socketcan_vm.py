"""SocketCAN on a real Linux CAN stack: the HIL over vcan0 inside a small virtual machine.

The VM (scripts/vm/build.sh) is Debian's kernel with a busybox initramfs that loads can,
can-raw, vcan and the virtio/9p modules, mounts this machine's root read-only over 9p,
creates vcan0 and runs tests/vm/inside.py there.  It boots once per test session, in the
background as soon as these tests are collected (tests/_vm.py, tests/conftest.py), and
these tests run last and wait for its results: the VM works while the rest of the suite
runs.  Run them alone with ``pytest -m socketcan_vm``.  They skip, with the reason, where
qemu, candump or the VM image cannot be had, or the VM does not boot or finish in time.
Environment: ``HFCOSIM_VM_DIR`` (image folder, default ~/.cache/hfcosim/vm),
``HFCOSIM_VM_TIMEOUT`` (seconds for the whole VM run from collection, default 480; checks
that did not run by then skip), ``HFCOSIM_VM_BOOT_TIMEOUT``, ``HFCOSIM_VM_KVM=0`` (no KVM).
"""

from __future__ import annotations

import json
from pathlib import Path

import _vm
import can
import numpy as np
import pytest

pytestmark = pytest.mark.socketcan_vm
SENTINEL_ID = 0x7FF          # tests/vm/inside.py marks candump's window with it


@pytest.fixture(scope="session")
def vm_run(request, tmp_path_factory):
    """The VM's shared folder, the results of tests/vm/inside.py, and why the VM stopped early (or None)."""
    vm = request.config.stash.get(_vm.STASH_KEY, None)
    if vm is None:          # not started at collection (tests/conftest.py not in use)
        vm = request.config.stash[_vm.STASH_KEY] = _vm.VMRun(tmp_path_factory.mktemp("vm")).start()
    share, results, reason = vm.wait()
    if not results:
        pytest.skip(reason or "the VM wrote no results")
    return share, results, reason


def _ok(vm_run, name):
    _, results, reason = vm_run
    r = results.get(name)
    if r is None:
        if reason is not None:
            pytest.skip(f"{name} did not run in the VM: {reason}")
        pytest.fail(f"{name} did not run in the VM although the VM finished")
    assert r["ok"], r.get("error")
    return r


def _results_csv(folder: Path) -> np.ndarray:
    return np.loadtxt(folder / "results.csv", delimiter=",", skiprows=1)


def _candump(path: Path) -> list[tuple[int, bool, bytes]]:
    """candump -L lines ``(time) vcan0 ID#DATA`` or ``ID##<flags>DATA`` (CAN FD): (id, fd, data)."""
    frames = []
    for line in path.read_text().splitlines():
        _, _, frame = line.split()
        ident, _, rest = frame.partition("#")
        fd = rest.startswith("#")
        frames.append((int(ident, 16), fd, bytes.fromhex(rest[2:] if fd else rest)))
    return frames


def _window(dumped):
    """The frames between candump's start and end sentinels; checks that the window is whole."""
    sentinel = [k for k, f in enumerate(dumped) if f[0] == SENTINEL_ID]
    assert dumped and dumped[0] == (SENTINEL_ID, False, b"\xaa"), "candump started after the run's first frame"
    assert dumped[-1] == (SENTINEL_ID, False, b"\x55"), "candump stopped before the run's last frame"
    inside = dumped[sentinel[-2] + 1:-1] if len(sentinel) >= 2 else []
    assert not any(f[0] == SENTINEL_ID and f[2] != b"\xaa" for f in dumped[:-1])
    return [f for f in inside if f[0] != SENTINEL_ID]


def _logged(asc: Path) -> list[tuple[int, bool, bytes]]:
    return [(f.arbitration_id, f.is_fd, bytes(f.data)) for f in can.ASCReader(str(asc))]


def test_pric_lockstep_over_vcan0_equals_the_in_process_bus(vm_run):
    share = vm_run[0]
    assert _ok(vm_run, "pric_socketcan")["status"] == "complete"
    assert _ok(vm_run, "pric_loopback")["status"] == "complete"
    a, b = _results_csv(share / "pric_socketcan"), _results_csv(share / "pric_loopback")
    assert a.shape == b.shape and a.shape[0] == 51
    np.testing.assert_array_equal(a, b)      # lockstep: the bus does not change the run


@pytest.mark.parametrize("run, log, fd", [("pric_socketcan", "candump_pric.log", False),
                                          ("cable_fd_socketcan", "candump_cable.log", True)])
def test_candump_reads_the_same_frames_as_the_can_log(vm_run, run, log, fd):
    """can-utils' candump on vcan0, an independent reader, against the project's log, frame for frame."""
    share = vm_run[0]
    _ok(vm_run, run)
    folder = {"pric_socketcan": "pric_socketcan", "cable_fd_socketcan": "cable_socketcan"}[run]
    logged = _logged(share / folder / "can.asc")
    dumped = _window(_candump(share / log))
    assert len(logged) > 5 * 20
    # one process, all endpoints: the run logs what it sent and what it received, which is
    # every frame on vcan0; candump saw the same frames in the same order
    assert dumped == logged
    assert any(f[1] and len(f[2]) > 8 for f in logged) == fd


def test_emulate_and_control_over_vcan0(vm_run):
    share = vm_run[0]
    r = _ok(vm_run, "two_processes")
    assert r["control_rc"] == 0 and r["emulate_rc"] == 0, (r["control_output"], r["emulate_output"])
    assert len({r["control_pid"], r["emulate_pid"], r["checker_pid"]}) == 3
    ctl = json.loads((share / "control" / "metrics.json").read_text())
    assert ctl["status"] == "complete" and ctl["hil_cycles"] == 21
    assert ctl["faults_detected"] == 0 and not ctl["safe_state_entered"]
    # the two sides met only on vcan0: every frame the device side sent reached the host
    emu = json.loads((share / "emulate" / "metrics.json").read_text())
    assert emu["status"] == "complete" and emu["hil_cycles"] == 21
    assert ctl["frames_received"] == emu["frames_sent"] >= 21 * 4
