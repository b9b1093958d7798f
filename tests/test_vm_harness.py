"""The VM harness of the SocketCAN tests (tests/_vm.py) says why the VM did not run.

A fake ``qemu-system-x86_64`` on PATH stands for a VM that does not boot or stops early;
no VM is started here.
"""

from __future__ import annotations

import os
import stat

import _vm


def _fake_qemu(folder, script):
    exe = folder / "qemu-system-x86_64"
    exe.write_text("#!/bin/sh\n" + script)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return folder


def test_no_qemu_is_the_reason(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))          # no qemu-system-x86_64 there
    reason = _vm.VMRun(tmp_path / "share")._prepare()
    assert reason is not None and reason.startswith("qemu-system-x86_64 not found")


def test_a_vm_that_does_not_boot_is_killed_at_the_boot_timeout(tmp_path, monkeypatch):
    bin_dir = _fake_qemu(tmp_path, "echo SeaBIOS; exec sleep 60\n")
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("HFCOSIM_VM_BOOT_TIMEOUT", "1")
    monkeypatch.setenv("HFCOSIM_VM_DIR", str(tmp_path / "images"))
    (tmp_path / "images").mkdir()
    (tmp_path / "share").mkdir()
    vm = _vm.VMRun(tmp_path / "share")
    reason = vm._boot("tcg")
    assert reason is not None and "did not boot within 1 s" in reason and "SeaBIOS" in reason
    assert vm._proc.poll() is not None                  # killed, not left running


def test_a_kvm_boot_that_hangs_is_remembered_until_the_host_reboots(tmp_path, monkeypatch):
    bin_dir = _fake_qemu(tmp_path, "exec sleep 60\n")
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("HFCOSIM_VM_BOOT_TIMEOUT", "1")
    monkeypatch.setenv("HFCOSIM_VM_DIR", str(tmp_path / "images"))
    (tmp_path / "images").mkdir()
    (tmp_path / "share").mkdir()
    monkeypatch.setattr(_vm, "_kvm_usable", lambda images: True)
    vm = _vm.VMRun(tmp_path / "share")
    reason = vm._boot_all()
    assert reason.startswith("kvm: the VM (kvm) did not boot") and " | tcg: the VM (tcg) did not boot" in reason
    assert (tmp_path / "images" / "kvm-failed").read_text().strip() == _vm._host_boot_id()


def test_a_vm_that_boots_but_does_not_finish_its_command_says_so(tmp_path, monkeypatch):
    bin_dir = _fake_qemu(tmp_path, "echo 'vm: ready 4.1 s'; exit 0\n")
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("HFCOSIM_VM_DIR", str(tmp_path / "images"))
    (tmp_path / "share").mkdir()
    reason = _vm.VMRun(tmp_path / "share")._boot("tcg")
    assert reason is not None and "stopped before its command ended" in reason
