"""The two sides of a HIL run and the sessions that drive them.

* :class:`HostSide` -- the controller's side: a :class:`hal.devices.HardwareInterface`,
  the CAN log, command clamping, safe-state bookkeeping (and optional recovery);
* :class:`DeviceSide` -- the plant's side: the hal emulators, fed from the plant outputs
  the bridge samples, and the fault-injection bookkeeping (:class:`FaultTracker`);
* :class:`InProcessSession` -- both in one process (``hfcosim hil``), lockstep or real time;
* :class:`ControlSession` / :class:`EmulateSession` -- one side each, for two processes
  over a shared bus (``hfcosim control`` / ``hfcosim emulate``).

A session is created by the runner before the System is built, reached by the bridge
components (:mod:`hfcosim.hil.bridges`) during the run, and asked for its metrics and
extra files at the end.  The cycle of an in-process run, ``k`` with ``t = t0 + k h``::

    hil_in.output(t):  release k; SYNC; emulators answer (sampling the plant at t); read
    ctrl.output(t):    the controller, from the device states only
    hil_out.output(t): write (command frames); emulators take the commands; advance to t + h
    master:            plant FMUs advance over [t, t + h) with the drivers' applied efforts
"""

import math
import time
import uuid
import warnings

import can
import numpy as np
from hal.errors import HalError, HalStateError, HalTimeoutError
from hal.protocol import NMT_ID, SYNC_ID

from .errors import HILError, HostStoppedError, from_hal_error
from .timing import CycleTimer, RealtimeScheduling

__all__ = ["HostSide", "DeviceSide", "FaultTracker", "InProcessSession", "ControlSession",
           "EmulateSession", "LoggedBus", "DETECTION_KINDS", "bus_time"]

#: Host event kinds that count as the detection of an injected fault of each kind.
DETECTION_KINDS = {
    "drop": ("counter_gap", "timeout"),
    "delay": ("late", "counter_gap", "timeout"),
    "corrupt": ("decode_error",),
    "stuck": ("stuck",),
    "fault_bit": ("fault_bits",),
    "silent": ("timeout",),
}


def detection_bound(spec, device_cfg):
    """Cycles within which the host must detect ``spec`` (hal's documented bounds).

    corrupt and fault_bit: in the cycle of the frame (0); drop, delay and silent: the
    device's ``timeout_cycles`` (a lost or held-back frame shows as a counter gap or a
    late sample with the next frame, at the latest as a timeout); stuck: ``stuck_cycles``.
    """
    if spec.kind in ("corrupt", "fault_bit"):
        return 0
    if spec.kind == "stuck":
        return device_cfg.stuck_cycles if device_cfg.stuck_cycles else None
    return device_cfg.timeout_cycles


def bus_time(counts, bitrate, data_bitrate):
    """Worst-case bus time (s) of frames counted by (length, FD, BRS, extended id) (hal.busload)."""
    from hal.busload import classic_frame_bits, fd_frame_bits
    total = 0.0
    for (length, fd, brs, ext), n in counts.items():
        if fd:
            fd_len = min(x for x in (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64) if x >= length)
            nominal, data = fd_frame_bits(fd_len, ext)
            total += n * (nominal / bitrate + data / (data_bitrate if brs else bitrate))
        else:
            total += n * classic_frame_bits(min(length, 8), ext) / bitrate
    return total


class _Counted(can.Listener):
    """A log writer that does not count its frames (.blf), with a count by (length, FD, BRS, ext).

    :class:`~hfcosim.hil.canlog.FastASCWriter` counts the frames it writes itself.
    """

    def __init__(self, writer):
        self.writer = writer
        self.counts = {}

    @property
    def frame_counts(self):
        return self.counts

    def on_message_received(self, msg):
        key = (len(msg.data), bool(msg.is_fd), bool(msg.bitrate_switch), bool(msg.is_extended_id))
        self.counts[key] = self.counts.get(key, 0) + 1
        self.writer.on_message_received(msg)

    def stop(self):
        self.writer.stop()


class LoggedBus(can.BusABC):
    """A bus wrapper that passes every frame sent and received to listeners and counts them.

    The emulator side of a two-process run logs through it (the host side logs through
    :meth:`hal.devices.HardwareInterface.add_listener`).
    """

    def __init__(self, bus, listeners=(), clock=None):
        self.bus = bus
        self.listeners = list(listeners)
        self.clock = clock
        self.sent = 0
        self.received = 0
        self.channel_info = f"logged {getattr(bus, 'channel_info', bus)}"
        self._can_protocol = getattr(bus, "protocol", can.CanProtocol.CAN_20)
        super().__init__(getattr(bus, "channel", None))

    def send(self, msg, timeout=None):
        self.bus.send(msg, timeout)
        self.sent += 1
        msg.is_rx = False
        msg.timestamp = self.clock() if self.clock is not None else time.time()
        for listener in self.listeners:
            listener.on_message_received(msg)

    def recv(self, timeout=None):
        msg = self.bus.recv(timeout)
        if msg is not None:
            self.received += 1
            if self.clock is not None:
                msg.timestamp = self.clock()
            for listener in self.listeners:
                listener.on_message_received(msg)
        return msg

    def _recv_internal(self, timeout):
        return self.recv(timeout), True

    def shutdown(self):
        if self._is_shutdown:
            return
        self.bus.shutdown()
        super().shutdown()


def _open_log(path):
    from .canlog import open_can_log
    try:
        return open_can_log(path)
    except (HalError, OSError, ValueError) as exc:
        raise HILError(f"cannot open the CAN log {path}: {exc}") from None


def _open_bus(cfg, in_process_peer=False, channel_suffix=None):
    """A bus endpoint for the system of ``cfg`` (loopback / python-can virtual / any interface)."""
    from hal.bus import open_bus
    from .loopback import LoopbackBus

    bus_cfg = dict(cfg.system.bus)
    interface = bus_cfg.get("interface") or "virtual"
    fd = cfg.system.fd
    if interface == "virtual" and channel_suffix is not None:
        bus_cfg["channel"] = f"{bus_cfg.get('channel') or 'hil'}-{channel_suffix}"
    if interface == "virtual" and in_process_peer and cfg.run["virtual_bus"] == "loopback":
        return LoopbackBus(bus_cfg.get("channel") or "hil", fd=fd, copy=False)
    try:
        return open_bus(bus_cfg)
    except HalError as exc:
        raise from_hal_error(exc, cfg.file, "hal") from None


# -- the host side ---------------------------------------------------------------------------

class HostSide:
    """The controller's side of the bus: HardwareInterface, CAN log, commands, safe state.

    Parameters
    ----------
    cfg : HILConfig
    bus : can.BusABC
        The host's bus endpoint (not closed here; the session closes it).
    log_path : Path
        CAN log (.asc / .blf).
    clock : callable, optional
        Timestamps of the logged frames (simulation time in lockstep).
    """

    def __init__(self, cfg, bus, log_path, clock=None, defer_log=False):
        from hal.busload import BusLoadWarning
        from hal.devices import HardwareInterface

        self.cfg = cfg
        self._clock = clock
        self.hw = HardwareInterface(cfg.system, bus=bus, clock=clock, max_events=1_000_000)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", BusLoadWarning)
            try:
                self.hw.configure()
            except HalError as exc:
                raise from_hal_error(exc, cfg.file, "hal") from None
        self.bus_load_warnings = [str(w.message) for w in caught if issubclass(w.category, BusLoadWarning)]
        for text in self.bus_load_warnings:
            warnings.warn(f"{cfg.file}: hal: {text}", BusLoadWarning, stacklevel=3)
        for w in caught:
            if not issubclass(w.category, BusLoadWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        self.log_path = log_path
        self.log = _open_log(log_path)
        if not hasattr(self.log, "frame_counts"):
            self.log = _Counted(self.log)
        if defer_log:
            from .canlog import CycleLog
            self.log = CycleLog(self.log)
        self.frames = self.log
        self.hw.add_listener(self.log)
        self.flush_log = getattr(self.log, "flush", None)
        self.actuators = self.hw.actuators
        self._limits = {n: d.config.effort_limits for n, d in self.actuators.items()}
        self._drivers = list(self.actuators.values())
        self.events = []
        self.safe_episodes = []
        self.clamped = 0
        self.clamped_first_cycle = None
        self.write_errors = 0
        self.bus_errors = []
        self.drained = 0
        self.cycles_read = 0
        self._recover = int(cfg.run["recover_after_cycles"])
        self._range_policy = cfg.run["on_command_out_of_range"]
        self._valid_run = 0
        self._since_reset = 0
        self._finished = False
        self._last_state = None
        self.run_event_start = 0

    @property
    def safe(self):
        return self.hw.safe_state

    def activate(self):
        try:
            self.hw.activate()
        except HalError as exc:
            raise HILError(f"cannot activate the hardware interface: {exc}") from None

    def sync(self):
        try:
            self.hw.sync()
        except HalError as exc:
            self._fail(exc)

    def read(self, timeout=0.0):
        """One host cycle: collect, check, safe-state bookkeeping; the HardwareState (or the last)."""
        hw = self.hw
        was_safe = hw.safe_state
        try:
            state = hw.read(timeout)
        except HalError as exc:
            self._fail(exc)
            return self._last_state
        self.cycles_read += 1
        if state.events:
            self.events.extend(state.events)
        if state.safe_state and not was_safe:
            reason = hw.safe_state_reason
            self.safe_episodes.append({"enter_cycle": state.cycle, "reason": str(reason) if reason else "",
                                       "reason_kind": reason.kind if reason else "", "exit_cycle": None})
            self._valid_run = 0
            self._since_reset = 0
        elif state.safe_state and self._recover:
            self._try_recover(state)
        self._last_state = state
        return state

    def _try_recover(self, state):
        if all(s.valid for s in state.devices.values()):
            self._valid_run += 1
        else:
            self._valid_run = 0
            self._since_reset += 1
            if self._since_reset >= self._recover:
                self.hw.reset_faults()
                self._since_reset = 0
        if self._valid_run >= self._recover:
            try:
                self.hw.clear_safe_state()
            except HalStateError:
                self._valid_run = 0
                return
            self.safe_episodes[-1]["exit_cycle"] = state.cycle

    def write(self, values, cycle):
        """Send the controller's commands (``{driver: N m or N}``), clamped or refused per policy."""
        commands = {}
        limits = self._limits
        for name, value in values.items():
            lo, hi = limits[name]
            v = float(value)
            if not math.isfinite(v):
                if not self.hw.safe_state:
                    self.hw.enter_safe_state(f"non-finite command {v} for {name}")
                    self._note_forced(cycle, "command_not_finite")
                continue
            if v < lo or v > hi:
                self.clamped += 1
                if self.clamped_first_cycle is None:
                    self.clamped_first_cycle = cycle
                if self._range_policy == "safe_state" and not self.hw.safe_state:
                    self.hw.enter_safe_state(f"command {v:g} for {name} outside [{lo:g}, {hi:g}]")
                    self._note_forced(cycle, "command_out_of_range")
                v = min(max(v, lo), hi)
            commands[name] = v
        try:
            self.hw.write(commands)
        except HalError as exc:
            self.write_errors += 1
            self._fail(exc)

    def _note_forced(self, cycle, kind):
        reason = self.hw.safe_state_reason
        self.safe_episodes.append({"enter_cycle": cycle, "reason": str(reason) if reason else kind,
                                   "reason_kind": kind, "exit_cycle": None})

    def sent_efforts(self):
        """The setpoints the host sends now, by driver (safe setpoints in the safe state)."""
        if self.hw.safe_state:
            return tuple(d.safe_effort for d in self._drivers)
        return tuple(d.command for d in self._drivers)

    def _fail(self, exc):
        if len(self.bus_errors) < 20:
            self.bus_errors.append(str(exc))

    def finish(self):
        """Deactivate (output off, NMT pre-operational), log what is still queued, close the log."""
        if self._finished:
            return
        self._finished = True
        hw = self.hw
        try:
            if hw.lifecycle_state == "active":
                hw.deactivate()
        except Exception as exc:  # noqa: BLE001 - finishing must not lose the log
            self._fail(exc)
        bus = hw.bus
        if bus is not None:
            try:
                while True:
                    msg = bus.recv(timeout=0.0)
                    if msg is None:
                        break
                    self.drained += 1
                    msg.is_rx = True
                    if self._clock is not None:
                        msg.timestamp = self._clock()
                    self.log.on_message_received(msg)
            except can.CanError:
                pass
        try:
            self.log.stop()
        except Exception as exc:  # noqa: BLE001
            self._fail(exc)

    def shutdown(self):
        self.finish()
        self.hw.shutdown()

    def metrics(self, duration_s):
        """frames_sent, frames_received, bus load (worst case and measured), safe state, events."""
        from hal.devices import FAULT_EVENT_KINDS
        hw, system = self.hw, self.cfg.system
        counts = {}
        for ev in self.events[self.run_event_start:]:
            counts[ev.kind] = counts.get(ev.kind, 0) + 1
        measured = (100.0 * bus_time(self.frames.frame_counts, system.bitrate, system.data_bitrate) / duration_s
                    if duration_s > 0 else math.nan)
        out = {
            "frames_sent": int(hw.frames_sent),
            "frames_received": int(hw.frames_received + self.drained),
            "bus_load_percent": float(hw.bus_load.total_percent) if hw.bus_load is not None else math.nan,
            "bus_load_measured_percent": measured,
            "bus_load_warning": bool(self.bus_load_warnings),
            "can_log": self.log_path.name,
            "host_events": counts,
            "faults_detected_events": sum(n for k, n in counts.items() if k in FAULT_EVENT_KINDS),
            "safe_state_entered": bool(self.safe_episodes),
            "safe_state_episodes": self.safe_episodes[:100],
            "safe_state_at_end": bool(hw.safe_state),
            "commands_clamped": self.clamped,
        }
        if self.clamped_first_cycle is not None:
            out["commands_clamped_first_cycle"] = self.clamped_first_cycle
        if self.bus_errors:
            out["hil_errors"] = self.bus_errors
        return out


# -- the device (plant) side -----------------------------------------------------------------

def _reader(sample, u, index):
    if sample.component is None:
        value = float(sample.value)
        return lambda: value
    i = index[(sample.component, sample.port)]
    return lambda: u[i]


def _driver_source(rp, rv):
    return lambda: (rp(), rv())


def _wrench_source(readers):
    fx, fy, fz, mx, my, mz = readers
    return lambda: ((fx(), fy(), fz()), (mx(), my(), mz()))


class FaultTracker:
    """First and last cycle in which each configured fault actually injected something."""

    def __init__(self, injector):
        self.injector = injector
        self.specs = list(injector.specs) if injector is not None else []
        self.first = [None] * len(self.specs)
        self.last = [None] * len(self.specs)
        self._devices = {}
        if injector is not None:
            for dev in injector.devices:
                self._devices[dev] = (injector.for_device(dev), {})

    def update(self, cycle):
        """Attribute count increases since the last call to the specs active in ``cycle``."""
        for dev, (df, prev) in self._devices.items():
            counts = df.counts
            if counts == prev:
                continue
            for kind, n in counts.items():
                if n != prev.get(kind, 0):
                    for i, s in enumerate(self.specs):
                        if s.device == dev and s.kind == kind and (s.active(cycle) or s.active(cycle - 1)):
                            if self.first[i] is None:
                                self.first[i] = cycle
                            self.last[i] = cycle
            self._devices[dev] = (df, dict(counts))

    @property
    def counts(self):
        return self.injector.counts if self.injector is not None else {}

    def total(self):
        return self.injector.total() if self.injector is not None else 0


class DeviceSide:
    """The hal emulators of the system, sampling the plant through a bridge's input array.

    Parameters
    ----------
    cfg : HILConfig
    bus : can.BusABC
        The emulators' bus endpoint (not closed here).
    u : ndarray
        The bridge's inputs: the sampled plant outputs, in ``sample_ports`` order.
    sample_index : dict
        ``(component, port) -> index into u``.
    faults : dict or None
        Fault configuration for :class:`hal.FaultInjector`.
    """

    def __init__(self, cfg, bus, u, sample_index, faults=None):
        from hal.emulators import build_emulators
        from hal.faults import FaultInjector

        self.cfg = cfg
        sources = {}
        for d in cfg.drivers.values():
            sources[d.name] = _driver_source(_reader(d.position, u, sample_index),
                                             _reader(d.velocity, u, sample_index))
        for s in cfg.sensors.values():
            sources[s.name] = _wrench_source([_reader(a, u, sample_index) for a in s.force + s.moment])
        try:
            self.injector = FaultInjector(faults) if faults else None
            self.emus = build_emulators(cfg.system, sources, bus=bus, faults=self.injector,
                                        seed=cfg.run.get("seed"))
        except HalError as exc:
            raise from_hal_error(exc, cfg.file, "hal") from None
        self.tracker = FaultTracker(self.injector)
        self.effort_emulators = [self.emus[d.name] for d in cfg.drivers.values() if d.effort is not None]
        self.drivers = [self.emus[d.name] for d in cfg.drivers.values()]
        self._by_id = {cid: e for e in self.emus for cid in e.rx_ids}
        self._all = list(self.emus)
        self._sync_id, self._nmt_id = SYNC_ID, NMT_ID
        self.tracking = self.injector is not None
        self.command_ids = {cid: e.name for e in self.drivers for cid in e.rx_ids}

    def poll(self):
        return self.emus.poll()

    def handle(self, msg):
        """Dispatch one frame (SYNC and NMT to every emulator)."""
        cid = msg.arbitration_id
        if cid == self._sync_id or cid == self._nmt_id:
            for emu in self._all:
                emu.handle_message(msg)
        else:
            emu = self._by_id.get(cid)
            if emu is not None:
                emu.handle_message(msg)

    @property
    def any_operational(self):
        return any(e.operational for e in self._all)

    @property
    def all_operational(self):
        return all(e.operational for e in self._all)

    def advance(self, t):
        self.emus.advance(t)

    def applied(self):
        """Applied effort of every driver that drives a plant input (N m or N)."""
        return [e.applied_effort for e in self.effort_emulators]

    def driver_efforts(self):
        return tuple(e.applied_effort for e in self.drivers)

    def shutdown(self):
        self.emus.shutdown()


def fault_report(tracker, events, cfg, safe_flags=None, cycles=None):
    """Per configured fault: injected, detected (cycle, event kind, latency), bound, safe state.

    Parameters
    ----------
    tracker : FaultTracker or None
        Injection cycles (None: use ``start_cycle`` as the injection cycle, as on the
        host side of a two-process run, which cannot see the injector).
    events : list of HalEvent
        Host events of the run.
    safe_flags : ndarray, optional
        Host safe-state flag per cycle.
    cycles : int, optional
        Cycles run (without a tracker, faults starting later count as not injected).
    """
    from hal.devices import FAULT_EVENT_KINDS
    from hal.faults import FaultInjector

    specs = tracker.specs if tracker is not None else (
        list(FaultInjector(cfg.faults).specs) if cfg.faults else [])
    rows = []
    for i, spec in enumerate(specs):
        if tracker is not None:
            first = tracker.first[i]
        else:
            first = spec.start_cycle if cycles is None or spec.start_cycle < cycles else None
        row = {"kind": spec.kind, "device": spec.device, "start_cycle": spec.start_cycle,
               "end_cycle": spec.end_cycle, "injected": first is not None, "first_injection_cycle": first,
               "last_injection_cycle": tracker.last[i] if tracker is not None else None}
        dev_cfg = cfg.system.device(spec.device)
        bound = detection_bound(spec, dev_cfg)
        row["detection_bound_cycles"] = bound
        if first is not None:
            expected = DETECTION_KINDS[spec.kind]
            found = None
            for ev in events:
                if ev.device == spec.device and ev.cycle >= first and ev.kind in expected:
                    found = ev
                    break
            if found is None:
                for ev in events:
                    if ev.device == spec.device and ev.cycle >= first and ev.kind in FAULT_EVENT_KINDS:
                        found = ev
                        break
            row["detected"] = found is not None
            if found is not None:
                row["detected_cycle"] = found.cycle
                row["detected_as"] = found.kind
                row["detection_latency_cycles"] = found.cycle - first
                row["detected_within_bound"] = bound is None or found.cycle - first <= bound
                if safe_flags is not None and 0 <= found.cycle < len(safe_flags):
                    row["safe_state_at_detection"] = bool(safe_flags[found.cycle])
        rows.append(row)
    return rows


# -- sessions -----------------------------------------------------------------------------

class _Session:
    """What the in-process, control and emulate sessions share: cycles, records, metrics."""

    role = "session"

    def __init__(self, cfg, mode, outdir):
        self.cfg = cfg
        self.mode = mode
        self.outdir = outdir
        sc = cfg.scenario["scenario"]
        self.t0 = float(sc["start_time"])
        self.h = float(sc["step"])
        self.n_cycles = int(round((float(sc["stop_time"]) - self.t0) / self.h)) + 1
        self.k = 0
        self.t = self.t0
        self._closed = False
        self._finished = False
        self._metrics = None
        self.wall_start = None
        self.wall_end = None
        cpus = cfg.run.get("cpus")
        self.scheduling = RealtimeScheduling(cfg.run["realtime_priority"] if mode == "realtime" else 0,
                                             [int(c) for c in cpus] if cpus and mode == "realtime" else None)

    def _start_clock(self):
        """Cycle 0: every component is set up; apply real-time scheduling, start the clock."""
        self.scheduling.apply()
        self.wall_start = time.perf_counter()
        self.timer.start(delay=0.0)

    def _scheduling_metrics(self):
        out = {}
        if self.scheduling.applied:
            out["realtime_scheduling"] = self.scheduling.applied
        if self.scheduling.note:
            out["realtime_scheduling_note"] = self.scheduling.note
        return out

    def clock(self):
        """Simulation time of the current cycle (log timestamps in lockstep)."""
        return self.t

    def close(self):
        if self._closed:
            return
        self._closed = True
        try:
            self.finish()
        finally:
            self._close_resources()

    def _close_resources(self):
        pass

    def finish(self):
        pass

    def extra_files(self, outdir, plots=True):
        return []


def warm_up(cfg, u, sample_index, cycles=64):
    """Run the hal cycle on a private bus with throwaway devices before a real-time run.

    The first cycles of a process run cold code (Python specialises bytecode on first
    executions; caches are cold): the first real-time cycle took 0.6-1.2 ms.  This runs
    ``cycles`` lockstep cycles of the same code on separate host and emulator objects on a
    private loopback channel, sampling a copy of the plant outputs and commanding the safe
    setpoints: nothing of it reaches the run's bus, devices, counters or log.
    """
    import dataclasses

    from hal.devices import HardwareInterface

    from .loopback import LoopbackBus

    system = dataclasses.replace(cfg.system, check_bus_load=False)
    channel = f"warm-up-{uuid.uuid4().hex[:12]}"
    host_bus = LoopbackBus(channel, fd=system.fd, copy=False)
    dev_bus = LoopbackBus(channel, fd=system.fd, copy=False)
    hw = HardwareInterface(system, bus=host_bus)
    device = None
    try:
        hw.configure()
        device = DeviceSide(dataclasses.replace(cfg, system=system), dev_bus, np.array(u, dtype=float),
                            sample_index, None)
        device.advance(0.0)
        hw.activate()
        safe = {n: d.safe_effort for n, d in hw.actuators.items()}
        h = 1.0 / system.rate_hz
        for k in range(cycles):
            hw.sync()
            device.poll()
            hw.read()
            hw.write(safe)
            device.poll()
            device.advance((k + 1) * h)
    except HalError:
        pass
    finally:
        if device is not None:
            device.shutdown()
        hw.shutdown()
        host_bus.shutdown()
        dev_bus.shutdown()


def _timer(cfg, h, n, mode):
    deadline = cfg.run.get("deadline_us")
    spin = cfg.run.get("spin_us")
    if spin is None and mode == "realtime" and cfg.run["realtime_priority"] > 0:
        spin = 0.5 * h * 1e6   # SCHED_FIFO must sleep: a FIFO loop that never does is RT-throttled
    return CycleTimer(h, n, realtime=(mode == "realtime"), deadline=None if deadline is None else deadline * 1e-6,
                      spin=None if spin is None else spin * 1e-6, freeze_gc=cfg.run["freeze_gc"])


class InProcessSession(_Session):
    """Host and emulators in one process (``hfcosim hil``): lockstep or real time.

    Parameters
    ----------
    cfg : HILConfig
    mode : {"lockstep", "realtime"}
    outdir : Path
        Run folder (the CAN log goes there).
    """

    role = "hil"

    def __init__(self, cfg, mode, outdir):
        super().__init__(cfg, mode, outdir)
        suffix = uuid.uuid4().hex[:12]
        self.host_bus = _open_bus(cfg, in_process_peer=True, channel_suffix=suffix)
        self.device_bus = None
        self.host = None
        self.device = None
        try:
            self.device_bus = _open_bus(cfg, in_process_peer=True, channel_suffix=suffix)
            clock = self.clock if mode == "lockstep" else None
            self.host = HostSide(cfg, self.host_bus, outdir / cfg.run["log"], clock=clock,
                                 defer_log=(mode == "realtime"))
        except BaseException:
            self._close_resources()
            raise
        self.timer = _timer(cfg, self.h, self.n_cycles, mode)
        self.safe_flags = np.zeros(self.n_cycles, dtype=bool)
        self._sent_rows = []
        self._applied_rows = []
        self.driver_names = list(self.host.actuators)

    def start(self, t0, h, u, sample_index):
        """Create the emulators (sampling ``u``), activate the host, start the clock."""
        if abs(h - self.h) > 1e-12 or abs(t0 - self.t0) > 1e-12:
            raise HILError(f"the master runs t0 = {t0}, h = {h}, the session expected {self.t0}, {self.h}")
        if self.mode == "realtime":
            warm_up(self.cfg, u, sample_index)
        self.device = DeviceSide(self.cfg, self.device_bus, u, sample_index, self.cfg.faults)
        self.device.advance(t0)
        self.host.activate()

    def read_cycle(self, t):
        """SYNC, the emulators answer, the host reads: the HardwareState of cycle k."""
        k = self.k
        self.t = t
        if k == 0:   # the other components' setup is done: start the clock here
            self._start_clock()
        self.timer.release(k)
        host = self.host
        host.sync()
        device = self.device
        device.poll()
        if device.tracking:
            device.tracker.update(k)
        state = host.read(0.0)
        if k < self.n_cycles:
            self.safe_flags[k] = host.safe
        return state

    def write_cycle(self, t, values):
        """Command frames, the drivers take them, the emulators advance to t + h: applied efforts."""
        k = self.k
        host, device = self.host, self.device
        host.write(values, k)
        self.timer.commands_sent(k)
        if host.flush_log is not None:
            host.flush_log()
        device.poll()
        device.advance(t + self.h)
        if device.tracking:
            device.tracker.update(k)
        if k < self.n_cycles:
            self._sent_rows.append(host.sent_efforts())
            self._applied_rows.append(device.driver_efforts())
        self.k = k + 1
        return device.applied()

    @property
    def sent(self):
        """Setpoints sent per cycle and driver (N m or N), shape (cycles, drivers)."""
        return _rows(self._sent_rows, len(self.driver_names))

    @property
    def applied_log(self):
        """Efforts applied by the emulated drivers per cycle, shape (cycles, drivers)."""
        return _rows(self._applied_rows, len(self.driver_names))

    def finish(self):
        if self._finished:
            return
        self._finished = True
        self.wall_end = time.perf_counter()
        self.timer.stop()
        self.scheduling.restore()
        if self.host is not None:
            self.host.finish()

    def _close_resources(self):
        if self.device is not None:
            self.device.shutdown()
        if self.host is not None:
            self.host.hw.shutdown()
        for bus in (self.host_bus, self.device_bus):
            if bus is not None:
                bus.shutdown()

    def metrics(self):
        """The HIL figures for metrics.json (see docs/hil.md)."""
        if self._metrics is not None:
            return self._metrics
        self.finish()
        cycles = self.k
        duration = cycles * self.h
        out = {"hil_mode": self.mode, "hil_cycles": cycles}
        out.update(self.host.metrics(duration))
        out.update(self.timer.stats())
        out.update(self._scheduling_metrics())
        if self.wall_start is not None and self.wall_end is not None and cycles:
            out["hil_cycles_per_s"] = cycles / max(self.wall_end - self.wall_start, 1e-12)
        tracker = self.device.tracker if self.device is not None else None
        report = fault_report(tracker, self.host.events, self.cfg, self.safe_flags)
        out.update(_fault_summary(report, tracker))
        self._metrics = out
        return out

    def extra_files(self, outdir, plots=True):
        written = [write_events(outdir / "events.csv", self.host.events)]
        written.append(write_cycles(outdir / "hil_cycles.csv", self.t0, self.h, self.k, self.timer.latency,
                                    self.safe_flags, self.driver_names, self.sent, self.applied_log))
        if plots and self.k:
            written.append(plot_latency(outdir / "hil_latency.png", self.timer, self.k, self.mode))
        return written


def _rows(rows, width):
    return np.array(rows, dtype=float).reshape(len(rows), width) if rows else np.empty((0, width))


def _fault_summary(report, tracker):
    injected = [r for r in report if r["injected"]]
    detected = [r for r in injected if r.get("detected")]
    return {
        "faults_injected": len(injected),
        "faults_detected": len(detected),
        "faults_detected_within_bound": sum(1 for r in detected if r.get("detected_within_bound")),
        "faults_configured": len(report),
        "fault_injections": tracker.counts if tracker is not None else {},
        "fault_injections_total": tracker.total() if tracker is not None else 0,
        "faults": report,
    }


class ControlSession(_Session):
    """The host side alone (``hfcosim control``), on a bus shared with another process.

    Start-up: activate and wait until every device answers (re-sending NMT start while
    they do not, up to ``startup_timeout_s``), then deactivate and activate again so that
    the emulators restart at cycle 0 (the emulate side rebuilds them on the NMT
    pre-operational that ends the probe), then run.
    """

    role = "control"

    def __init__(self, cfg, mode, outdir):
        super().__init__(cfg, mode, outdir)
        self.bus = _open_bus(cfg)
        try:
            clock = self.clock if mode == "lockstep" else None
            self.host = HostSide(cfg, self.bus, outdir / cfg.run["log"], clock=clock,
                                 defer_log=(mode == "realtime"))
        except BaseException:
            self.bus.shutdown()
            raise
        self.timer = _timer(cfg, self.h, self.n_cycles, mode)
        rt = cfg.run.get("read_timeout_s")
        self.read_timeout = rt if rt is not None else (0.5 * self.h if mode == "realtime" else 0.05)
        self.safe_flags = np.zeros(self.n_cycles, dtype=bool)
        self._sent_rows = []
        self.driver_names = list(self.host.actuators)
        self.startup_s = math.nan

    def start(self, t0, h):
        hw = self.host.hw
        begin = time.monotonic()
        deadline = begin + self.cfg.run["startup_timeout_s"]
        while True:
            self.host.activate()
            try:
                hw.wait_for_devices(timeout=0.5)
                break
            except HalTimeoutError as exc:
                hw.deactivate()
                if time.monotonic() >= deadline:
                    raise HILError(f"{exc}; no answer within startup_timeout_s = "
                                   f"{self.cfg.run['startup_timeout_s']:g} s: is `hfcosim emulate` "
                                   f"running on the same bus?") from None
        hw.deactivate()
        time.sleep(0.2)   # let the probe's last frames arrive; activate() discards them
        self.host.run_event_start = len(self.host.events)
        self.host.activate()
        self.startup_s = time.monotonic() - begin

    def read_cycle(self, t):
        k = self.k
        self.t = t
        if k == 0:
            self._start_clock()
        self.timer.release(k)
        self.host.sync()
        state = self.host.read(self.read_timeout)
        if k < self.n_cycles:
            self.safe_flags[k] = self.host.safe
        return state

    def write_cycle(self, t, values):
        k = self.k
        self.host.write(values, k)
        self.timer.commands_sent(k)
        if self.host.flush_log is not None:
            self.host.flush_log()
        if k < self.n_cycles:
            self._sent_rows.append(self.host.sent_efforts())
        self.k = k + 1
        return []

    @property
    def sent(self):
        return _rows(self._sent_rows, len(self.driver_names))

    def finish(self):
        if self._finished:
            return
        self._finished = True
        self.wall_end = time.perf_counter()
        self.timer.stop()
        self.scheduling.restore()
        self.host.finish()

    def _close_resources(self):
        self.host.hw.shutdown()
        self.bus.shutdown()

    def metrics(self):
        if self._metrics is not None:
            return self._metrics
        self.finish()
        cycles = self.k
        out = {"hil_mode": self.mode, "hil_role": "control", "hil_cycles": cycles,
               "startup_s": self.startup_s}
        out.update(self.host.metrics(cycles * self.h))
        out.update(self.timer.stats())
        out.update(self._scheduling_metrics())
        if self.wall_start is not None and cycles:
            out["hil_cycles_per_s"] = cycles / max(self.wall_end - self.wall_start, 1e-12)
        events = self.host.events[self.host.run_event_start:]
        report = fault_report(None, events, self.cfg, self.safe_flags, cycles)
        summary = _fault_summary(report, None)
        summary["fault_injections_note"] = ("the injector runs in the emulate process (its metrics.json); "
                                            "here a fault counts as injected from its start_cycle")
        out.update(summary)
        self._metrics = out
        return out

    def extra_files(self, outdir, plots=True):
        events = self.host.events[self.host.run_event_start:]
        written = [write_events(outdir / "events.csv", events)]
        written.append(write_cycles(outdir / "hil_cycles.csv", self.t0, self.h, self.k, self.timer.latency,
                                    self.safe_flags, self.driver_names, self.sent, None))
        if plots and self.k:
            written.append(plot_latency(outdir / "hil_latency.png", self.timer, self.k, self.mode))
        return written


class EmulateSession(_Session):
    """The plant side alone (``hfcosim emulate``): the plant steps once per SYNC of the host.

    Each cycle: wait for the SYNC (``sync_timeout_s``), let the emulators answer with
    samples of the plant, wait for the command frames of every driver (until the next
    SYNC or ``command_timeout_s``), take them, advance the emulators, and give the
    applied efforts to the plant for its step.  Every frame sent and received is logged.
    """

    role = "emulate"

    def __init__(self, cfg, mode, outdir):
        super().__init__(cfg, mode, outdir)
        self.log = _open_log(outdir / cfg.run["log"])
        if not hasattr(self.log, "frame_counts"):
            self.log = _Counted(self.log)
        self.frames = self.log
        try:
            self.bus = LoggedBus(_open_bus(cfg), [self.log], clock=self.clock)
        except BaseException:
            self.log.stop()
            raise
        self.device = None
        self._probe = None
        self._pending_sync = None
        self.missing_commands = 0
        self.probe_cycles = 0
        self._applied_rows = []
        self.driver_names = [d.name for d in cfg.drivers.values()]

    def start(self, t0, h, u, sample_index):
        cfg = self.cfg
        bus = self.bus
        wait = cfg.run["startup_timeout_s"]
        # 1. answer the host's probe with emulators without faults, until it ends the probe
        probe = DeviceSide(cfg, bus, u, sample_index, None)
        self._probe = probe
        deadline = time.monotonic() + wait
        was_operational = False
        while True:
            msg = bus.recv(timeout=0.1)
            if msg is None:
                if time.monotonic() >= deadline:
                    raise HILError(f"no host on the bus within startup_timeout_s = {wait:g} s "
                                   f"(start `hfcosim control` with the same config)")
                continue
            probe.handle(msg)
            if msg.arbitration_id == SYNC_ID:
                self.probe_cycles += 1
            if probe.any_operational:
                was_operational = True
            elif was_operational and msg.arbitration_id == NMT_ID:
                break
        probe.shutdown()
        self._probe = None
        # 2. the run's emulators (with the faults), operational on the host's NMT start
        self.device = DeviceSide(cfg, bus, u, sample_index, cfg.faults)
        self.device.advance(t0)
        deadline = time.monotonic() + wait
        while not self.device.all_operational:
            msg = bus.recv(timeout=0.1)
            if msg is None:
                if time.monotonic() >= deadline:
                    raise HILError(f"the host did not start the devices within {wait:g} s after its probe")
                continue
            self.device.handle(msg)
        self._applied_rows = []
        self.wall_start = time.perf_counter()

    def plant_cycle(self, t):
        """One SYNC-driven cycle; the applied efforts for the plant's step from t."""
        k = self.k
        self.t = t
        bus, device = self.bus, self.device
        timeout = self.cfg.run["sync_timeout_s"]
        msg = self._pending_sync
        self._pending_sync = None
        while msg is None:
            m = bus.recv(timeout=timeout)
            if m is None:
                raise HILError(f"no SYNC from the host for {timeout:g} s (cycle {k}, t = {t:g} s)")
            if m.arbitration_id == SYNC_ID:
                msg = m
                break
            device.handle(m)
            if m.arbitration_id == NMT_ID and not device.all_operational:
                raise HostStoppedError(f"the host stopped the devices (NMT) at cycle {k}, t = {t:g} s")
        device.handle(msg)
        if device.tracking:
            device.tracker.update(k)
        need = set(device.command_ids.values())
        got = set()
        deadline = time.monotonic() + self.cfg.run["command_timeout_s"]
        while got != need:
            m = bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            if m is None:
                self.missing_commands += 1
                break
            cid = m.arbitration_id
            if cid == SYNC_ID:
                self._pending_sync = m
                self.missing_commands += 1
                break
            device.handle(m)
            name = device.command_ids.get(cid)
            if name is not None:
                got.add(name)
            elif cid == NMT_ID and not device.all_operational:
                raise HostStoppedError(f"the host stopped the devices (NMT) at cycle {k}, t = {t:g} s")
        device.advance(t + self.h)
        if device.tracking:
            device.tracker.update(k)
        if k < self.n_cycles:
            self._applied_rows.append(device.driver_efforts())
        self.k = k + 1
        return device.applied()

    def finish(self):
        if self._finished:
            return
        self._finished = True
        self.wall_end = time.perf_counter()
        try:
            self.log.stop()
        except Exception:  # noqa: BLE001
            pass

    def _close_resources(self):
        for side in (self._probe, self.device):
            if side is not None:
                side.shutdown()
        self.bus.shutdown()

    def metrics(self):
        if self._metrics is not None:
            return self._metrics
        self.finish()
        sysc = self.cfg.system
        duration = self.k * self.h
        tracker = self.device.tracker if self.device is not None else None
        out = {"hil_mode": "emulate", "hil_role": "emulate", "hil_cycles": self.k,
               "frames_sent": self.bus.sent, "frames_received": self.bus.received,
               "bus_load_measured_percent": (100.0 * bus_time(self.frames.frame_counts, sysc.bitrate,
                                                              sysc.data_bitrate)
                                             / duration) if duration > 0 else math.nan,
               "can_log": self.cfg.run["log"], "missing_command_cycles": self.missing_commands,
               "probe_cycles": self.probe_cycles}
        from hal.busload import system_bus_load
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out["bus_load_percent"] = float(system_bus_load(sysc).total_percent)
        if tracker is not None:
            out["fault_injections"] = tracker.counts
            out["fault_injections_total"] = tracker.total()
            out["faults_injected"] = sum(1 for f in tracker.first if f is not None)
            out["faults"] = [{"kind": s.kind, "device": s.device, "injected": tracker.first[i] is not None,
                              "first_injection_cycle": tracker.first[i], "last_injection_cycle": tracker.last[i]}
                             for i, s in enumerate(tracker.specs)]
        self._metrics = out
        return out

    def extra_files(self, outdir, plots=True):
        if self.device is None:
            return []
        applied = _rows(self._applied_rows, len(self.driver_names))
        return [write_cycles(outdir / "hil_cycles.csv", self.t0, self.h, len(applied), None, None,
                             self.driver_names, None, applied)]


# -- extra files --------------------------------------------------------------------------------

def write_events(path, events):
    """events.csv: cycle, device, can_id (hex), kind, detail of every host event."""
    import csv
    import io
    from ..cosim.recorder import write_text_atomic
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["cycle", "device", "can_id", "kind", "detail"])
    for ev in events:
        w.writerow([ev.cycle, ev.device, "" if ev.can_id is None else f"0x{ev.can_id:03X}", ev.kind, ev.detail])
    write_text_atomic(path, buf.getvalue())
    return path


def write_cycles(path, t0, h, n, latency, safe, drivers, sent, applied):
    """hil_cycles.csv: per cycle time, latency (us), safe state, sent setpoints, applied efforts."""
    from ..cosim.recorder import write_text_atomic
    cols, names = [t0 + h * np.arange(n), np.arange(n)], ["time", "cycle"]
    if latency is not None:
        cols.append(latency[:n] * 1e6)
        names.append("latency_us")
    if safe is not None:
        cols.append(safe[:n].astype(float))
        names.append("safe_state")
    if sent is not None:
        for j, d in enumerate(drivers):
            cols.append(sent[:n, j])
            names.append(f"{d}_setpoint")
    if applied is not None:
        for j, d in enumerate(drivers):
            cols.append(applied[:n, j])
            names.append(f"{d}_applied")
    table = np.column_stack(cols) if n else np.empty((0, len(names)))
    import io
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    write_text_atomic(path, buf.getvalue())
    return path


def plot_latency(path, timer, n, mode):
    """hil_latency.png: latency per cycle and its distribution, with the deadline."""
    from ..scenarios.plotting import plt, save
    lat = timer.latency[:n] * 1e6
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), gridspec_kw={"width_ratios": [3, 1]})
    axes[0].plot(np.arange(n), lat, lw=0.5)
    axes[0].axhline(timer.deadline * 1e6, color="r", ls="--", lw=1, label="deadline")
    axes[0].set_xlabel("cycle")
    axes[0].set_ylabel("SYNC -> commands (us, log)")
    axes[0].set_yscale("log")
    axes[0].set_title(f"{mode}: cycle latency", fontsize=9)
    axes[0].legend(fontsize=8)
    finite = lat[np.isfinite(lat) & (lat > 0)]
    if len(finite):
        bins = np.geomspace(finite.min(), finite.max() * (1 + 1e-9), 61)   # even on the log axis
        axes[1].hist(finite, bins=bins, orientation="horizontal")
    axes[1].set_xscale("log")
    axes[1].set_yscale("log")
    axes[1].set_xlabel("cycles")
    for a in axes:
        a.grid(alpha=0.3)
    return save(fig, path)
