"""The two sides of a HIL run and the sessions that drive them, one module per side.

* :mod:`.host` -- :class:`HostSide`, the controller's side: a
  :class:`hal.devices.HardwareInterface`, the CAN log, command clamping, safe-state
  bookkeeping (and optional recovery);
* :mod:`.device` -- :class:`DeviceSide`, the plant's side: the hal emulators, fed from the
  plant outputs a bridge samples, and the fault bookkeeping (:class:`FaultTracker`);
* :mod:`.inprocess` -- :class:`InProcessSession`, both in one process (``hfcosim hil``),
  lockstep or real time;
* :mod:`.control` / :mod:`.emulate` -- :class:`ControlSession` / :class:`EmulateSession`, one
  side each, for two processes over a shared bus (``hfcosim control`` / ``hfcosim emulate``);
* :mod:`.outputs` -- events.csv, hil_cycles.csv, hil_latency.png and the fault report;
* :mod:`.base` -- what the sessions share (cycles, clock, scheduling, bus, timer);
* :mod:`.registry` -- sessions by name, for the bridge components.

The package owns the run-time side of HIL; it imports hal, hfcosim.cosim.recorder,
hfcosim.hil (errors, timing, canlog) and, for plots only, hfcosim.plotting.
"""

from ..canlog import LoggedBus
from .base import Session, make_timer, open_session_bus
from .control import ControlSession
from .device import DeviceSide, FaultTracker, device_source
from .emulate import EmulateSession
from .host import HostSide
from .inprocess import InProcessSession, warm_up
from .outputs import (
    DETECTION_KINDS,
    detection_bound,
    fault_report,
    fault_summary,
    plot_latency,
    write_cycles,
    write_events,
)
from .registry import lookup_session, register_session, registered, unregister_session

__all__ = ["HostSide", "DeviceSide", "FaultTracker", "device_source", "Session", "InProcessSession",
           "ControlSession", "EmulateSession", "LoggedBus", "DETECTION_KINDS", "detection_bound",
           "fault_report", "fault_summary", "write_events", "write_cycles", "plot_latency", "warm_up",
           "make_timer", "open_session_bus", "register_session", "unregister_session", "lookup_session",
           "registered"]
