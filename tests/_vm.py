"""The VM of the SocketCAN tests, started in the background (tests/test_socketcan_vm.py).

``VMRun.start()`` returns at once; a thread then checks what the VM needs (qemu, the image
of scripts/vm/build.sh, candump), builds the FMUs on this side (the VM sees this machine's
root read-only), and boots the VM, which runs tests/vm/inside.py and writes its results
into a shared folder.  tests/conftest.py starts it as soon as the collected tests include
one marked ``socketcan_vm``, and runs those tests last, so that the VM works while the rest
of the suite runs; ``VMRun.wait()`` gives the results or the reason the VM did not run.

Every boot has two timeouts: the guest must print its ready marker within the boot timeout
(``HFCOSIM_VM_BOOT_TIMEOUT``, default 20 s with KVM, 240 s in software emulation) and the
whole VM run must end within ``HFCOSIM_VM_TIMEOUT`` seconds from collection (default 480).  KVM is tried
first where /dev/kvm can be opened (``HFCOSIM_VM_KVM=0`` never tries it); a KVM boot that
does not reach the marker is remembered in the image folder for the host's current boot,
so later sessions go straight to software emulation.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
READY = "vm: ready"          # printed by the initramfs' init before it runs the command
DEFAULT_TIMEOUT = 480.0      # chosen: the rest of the suite takes about 500 s, so waiting this long costs no time
MARKER = "socketcan_vm"
BOOT_TIMEOUT = {"kvm": 20.0, "tcg": 240.0}   # chosen: KVM boots in seconds; TCG on a busy 2-CPU host in < 1 min


def vm_dir() -> Path:
    """The image folder of scripts/vm/build.sh."""
    return Path(os.environ.get("HFCOSIM_VM_DIR") or Path.home() / ".cache" / "hfcosim" / "vm")


def _host_boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return ""


def _kvm_usable(images: Path) -> bool:
    if os.environ.get("HFCOSIM_VM_KVM", "1") == "0":
        return False
    try:
        os.close(os.open("/dev/kvm", os.O_RDWR))
    except OSError:
        return False
    failed = images / "kvm-failed"
    return not (failed.is_file() and failed.read_text().strip() == _host_boot_id())


def qemu_command(images: Path, share: Path, accel: str) -> list[str]:
    """The qemu command line: no network, this machine's root read-only and ``share`` writable over 9p."""
    cpu = ["-cpu", "host"] if accel == "kvm" else ["-cpu", "max"]
    return ["qemu-system-x86_64", "-machine", f"accel={accel}", *cpu, "-m", "1536", "-smp", "2",
            "-nographic", "-no-reboot", "-nic", "none",
            "-kernel", str(images / "vmlinuz"), "-initrd", str(images / "initrd.img"),
            "-append", "console=ttyS0 quiet panic=-1",
            "-virtfs", "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap",
            "-virtfs", f"local,path={share},mount_tag=out,security_model=none"]


class VMRun:
    """One VM run in the background; ``wait()`` for its results."""

    def __init__(self, share: Path) -> None:
        self.share = Path(share)
        self.images = vm_dir()
        self.timeout = float(os.environ.get("HFCOSIM_VM_TIMEOUT", DEFAULT_TIMEOUT))
        self.reason: str | None = None      # why the VM did not run (the tests skip with it)
        self.accel: str | None = None
        self.console = ""
        self.timeline: dict[str, float] = {}   # seconds since start(): ready, done
        self._proc: subprocess.Popen | None = None
        self._done = threading.Event()
        self._stop = False
        self._t0 = 0.0

    # -- the background thread ---------------------------------------------------------
    def start(self) -> VMRun:
        self._t0 = time.monotonic()
        threading.Thread(target=self._main, name="socketcan-vm", daemon=True).start()
        return self

    def _main(self) -> None:
        try:
            self.reason = self._prepare() or self._boot_all()
        except Exception as exc:  # noqa: BLE001 - reported as the tests' skip reason
            self.reason = f"the VM harness failed: {type(exc).__name__}: {exc}"
        finally:
            self.timeline["done"] = time.monotonic() - self._t0
            self._done.set()

    def _prepare(self) -> str | None:
        if shutil.which("qemu-system-x86_64") is None:
            return ("qemu-system-x86_64 not found (Debian: apt-get install qemu-system-x86, or "
                    "bash scripts/vm/build.sh --install)")
        # builds nothing when the image is up to date with the packages (scripts/vm/build.sh)
        try:
            build = subprocess.run(["bash", str(ROOT / "scripts" / "vm" / "build.sh")], capture_output=True,
                                   text=True, timeout=600)
        except subprocess.TimeoutExpired:
            return "the VM image was not built within 600 s (bash scripts/vm/build.sh)"
        if build.returncode != 0:
            return f"the VM image cannot be built (bash scripts/vm/build.sh): {build.stderr.strip()[-300:]}"
        self.timeline["image"] = time.monotonic() - self._t0
        if shutil.which("candump") is None:
            return "candump not found (Debian: apt-get install can-utils)"
        # the FMUs are compiled on this side (the VM sees this machine's root read-only)
        build = subprocess.run([sys.executable, "-m", "hfcosim", "fmus", "build"], capture_output=True,
                               text=True, cwd=ROOT, timeout=600)
        if build.returncode != 0:
            return f"hfcosim fmus build failed: {build.stderr.strip()[-300:]}"
        self.timeline["fmus"] = time.monotonic() - self._t0
        self.share.mkdir(parents=True, exist_ok=True)
        # writable copies of the FMU and matplotlib caches
        from hfcosim.fmu.build import cache_dir  # noqa: PLC0415
        if cache_dir().is_dir():
            shutil.copytree(cache_dir(), self.share / "fmus", dirs_exist_ok=True)
        mpl = Path.home() / ".cache" / "matplotlib"
        if mpl.is_dir():
            shutil.copytree(mpl, self.share / "mpl", dirs_exist_ok=True)
        env = (f"HOME={Path.home()} PATH={os.environ.get('PATH', '/usr/bin:/bin')} PYTHONPATH={ROOT} "
               f"PYTHONDONTWRITEBYTECODE=1 MPLBACKEND=Agg MPLCONFIGDIR=/tmp/vm/mpl HFCOSIM_FMU_CACHE=/tmp/vm/fmus")
        if os.environ.get("CC"):
            env += f" CC={os.environ['CC']}"
        (self.share / "run.sh").write_text(f"cd {ROOT} && env {env} {sys.executable} tests/vm/inside.py /tmp/vm\n")
        # the guest covers /tmp with its own tmpfs: a checkout or interpreter under the host's
        # /tmp is shown again at its own path (scripts/vm/build.sh)
        under_tmp = [p for p in (ROOT, Path(sys.prefix)) if p.parts[:2] == ("/", "tmp")]
        binds = sorted({str(p) for p in under_tmp if not any(q != p and q in p.parents for q in under_tmp)})
        (self.share / "binds").write_text("".join(f"{b}\n" for b in binds))
        return None

    def _boot_all(self) -> str | None:
        accels = (["kvm"] if _kvm_usable(self.images) else []) + ["tcg"]
        reasons = []
        for accel in accels:
            if self._stop:
                return "the test session ended before the VM ran"
            self.accel = accel
            reason = self._boot(accel)
            if reason is None:
                return None
            reasons.append(f"{accel}: {reason}")
            if accel == "kvm" and READY not in self.console:
                (self.images / "kvm-failed").write_text(_host_boot_id() + "\n")
            if READY in self.console:       # booted, then failed or timed out: no second boot
                break
        return " | ".join(reasons)

    def _boot(self, accel: str) -> str | None:
        boot_timeout = float(os.environ.get("HFCOSIM_VM_BOOT_TIMEOUT", BOOT_TIMEOUT[accel]))
        for stale in ("rc", "output.txt", "results.json"):
            (self.share / stale).unlink(missing_ok=True)
        self.console = ""
        started = time.monotonic()
        proc = self._proc = subprocess.Popen(qemu_command(self.images, self.share, accel), stdin=subprocess.DEVNULL,
                                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        ready = threading.Event()

        def read_console() -> None:
            for raw in iter(proc.stdout.readline, b""):
                self.console = (self.console + raw.decode(errors="replace"))[-20000:]
                if READY in self.console:
                    ready.set()

        reader = threading.Thread(target=read_console, daemon=True)
        reader.start()
        try:
            if not ready.wait(boot_timeout):
                return (f"the VM ({accel}) did not boot within {boot_timeout:.0f} s "
                        f"(no '{READY}' on its console; last output: {self._tail()!r})")
            self.timeline[f"ready_{accel}"] = time.monotonic() - self._t0
            left = self.timeout - (time.monotonic() - self._t0)
            try:
                proc.wait(max(left, 1.0))
            except subprocess.TimeoutExpired:
                return (f"the VM ({accel}) did not finish within HFCOSIM_VM_TIMEOUT={self.timeout:.0f} s "
                        f"(booted after {self.timeline[f'ready_{accel}']:.0f} s)")
            if not (self.share / "rc").is_file():
                return f"the VM ({accel}) stopped before its command ended: {self._tail()!r}"
            if not (self.share / "results.json").is_file():
                output = self.share / "output.txt"
                text = " ".join(output.read_text(errors="replace").split())[-300:] if output.is_file() else ""
                return f"the VM's command wrote no results (exit {(self.share / 'rc').read_text().strip()}): {text!r}"
            return None
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            reader.join(5)
            self.timeline[f"qemu_{accel}_s"] = time.monotonic() - started

    def _tail(self) -> str:
        return " ".join(self.console.split())[-300:]

    # -- the tests' side ---------------------------------------------------------------
    def wait(self) -> tuple[Path, dict, str | None]:
        """Wait for the VM; ``(share, results of inside.py, reason the VM did not run or None)``.

        When the VM booted but ran out of time, the checks that ended by then are in the
        results (inside.py writes results.json after each).
        """
        self._done.wait()
        path = self.share / "results.json"
        results = json.loads(path.read_text()) if path.is_file() else {}
        return self.share, results, self.reason

    def stop(self) -> None:
        """Kill the VM if it still runs (end of the test session)."""
        self._stop = True
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()

    def summary(self) -> str:
        """One line: where the time went, for the test session's summary."""
        parts = [f"{k} {v:.0f} s" for k, v in self.timeline.items()]
        state = "ran" if self.reason is None else f"did not run ({self.reason[:200]})"
        return f"socketcan_vm: accel {self.accel}, {state}; since collection: " + ", ".join(parts)


STASH_KEY = pytest.StashKey[VMRun]()
