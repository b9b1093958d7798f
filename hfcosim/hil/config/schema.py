"""The keys of a HIL config's own tables: ``[hil]`` (:data:`HIL_SCHEMA`) and ``[faults]``."""

from ...config import Field

__all__ = ["TOP_KEYS", "HIL_SCHEMA", "FAULTS_SCHEMA"]

#: Top-level keys of a HIL config.
TOP_KEYS = ("scenario", "extends", "hil", "hal", "devices", "controller", "faults", "scenario_parameters")

HIL_SCHEMA = {
    "name": Field(str, None, doc="run name (run folder, metrics); default 'hil_<scenario name>'"),
    "mode": Field(str, "lockstep", choices=("lockstep", "realtime"),
                  doc="default mode of `hfcosim hil` and `hfcosim control`"),
    "log": Field(str, "can.asc", doc="CAN log file in the run folder, .asc or .blf"),
    "stop_time": Field(float, None, doc="replaces the scenario's stop time, s"),
    "deadline_us": Field(float, None, gt=0.0, doc="cycle deadline from the cycle's release to "
                         "the command frames, us; default the control period"),
    "virtual_bus": Field(str, "loopback", choices=("loopback", "python-can"),
                         doc="bus used for interface 'virtual' in one process"),
    "on_command_out_of_range": Field(str, "clamp", choices=("clamp", "safe_state"),
                                     doc="a controller command outside effort_limits is clamped "
                                         "(and counted) or puts the actuators in the safe state"),
    "recover_after_cycles": Field(int, 0, ge=0, doc="leave the safe state after this many "
                                  "cycles with every device valid (fault reset sent); 0: stay"),
    "spin_us": Field(float, None, ge=0.0, doc="realtime: sleep until this long before each release, "
                     "then busy-wait, us; default: busy-wait the whole time between cycles (no sleep)"),
    "realtime_priority": Field(int, 0, ge=0, le=99, doc="realtime: SCHED_FIFO priority of the "
                               "run (Linux, needs CAP_SYS_NICE); 0: normal scheduling"),
    "cpus": Field("vector", None, doc="realtime: CPU affinity of the run, e.g. [1]"),
    "freeze_gc": Field(bool, True, doc="realtime: freeze and disable Python's cyclic garbage "
                       "collector during the run"),
    "read_timeout_s": Field(float, None, gt=0.0, doc="separate processes: how long the host "
                            "waits for a cycle's frames; default half the period in realtime, "
                            "1 s in lockstep (a loaded machine may deschedule the other process "
                            "for tens of ms; only a lost frame costs the wait)"),
    "startup_timeout_s": Field(float, 10.0, gt=0.0, doc="separate processes: how long the host "
                               "waits for every device to answer, s"),
    "sync_timeout_s": Field(float, 10.0, gt=0.0, doc="emulate: the run stops when no SYNC "
                            "arrives for this long, s"),
    "command_timeout_s": Field(float, 5.0, gt=0.0, doc="emulate: how long the plant waits for "
                               "a cycle's command frames before stepping with the held ones, s (the "
                               "next SYNC ends the wait earlier; keep it above the control side's "
                               "read_timeout_s, which a lost feedback frame makes it wait)"),
    "seed": Field(int, None, ge=0, doc="noise seed of emulated devices without their own seed"),
    "compare_direct": Field(bool, True, doc="hfcosim hil: also run the direct co-simulation of the "
                            "scenario (run folder direct/) and report the effort ratios HIL/direct "
                            "and the HIL claims"),
    "measurement_delay_cycles": Field(int, 0, ge=0, le=100, doc="the controller reads the device "
                                      "states of this many cycles before (the first state held "
                                      "until then); 0: the cycle's own"),
    "replace": Field("strings", [], doc="components of the direct scenario that model a device (a "
                     "simulated sensor); they are left out and their consumers read the device"),
    "direct_signals": Field("strings", [], doc="plant outputs 'component.port' the controller side "
                            "may read without a device (known configuration not carried on the bus); "
                            "one-process runs only"),
}

FAULTS_SCHEMA = {
    "enabled": Field(bool, True, doc="inject the faults listed in [[faults.inject]]"),
    "seed": Field(int, 0, ge=0, doc="seed of the fault injector"),
    "inject": Field("list", [], doc="fault tables (hal.faults: kind, device, start_cycle, ...)"),
}
