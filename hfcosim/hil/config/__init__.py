"""HIL configs: a direct scenario, the hal system and the mapping between them.

A HIL config references a direct co-simulation config and says how the plant meets the
CAN devices and how the controller meets the host::

    scenario = "../ch4/case4_pric_errors.toml"   # the direct scenario, relative to this file
    # extends = "other_hil.toml"                  # optional: start from another HIL config

    [hil]                        # runner settings (HIL_SCHEMA)
    mode = "lockstep"            # default of `hfcosim hil`; --mode overrides
    log = "can.asc"              # CAN log in the run folder (.asc or .blf)

    [hal]                        # the hal system table (docs/hal.md), for host and emulators
    rate_hz = 1000.0             # must be 1 / scenario.step: one control cycle per macro step
    [hal.bus]
    interface = "virtual"
    [hal.devices.joint1]
    type = "motor_driver"
    node_id = 1
    effort_limits = [-50.0, 50.0]

    [devices.joint1]             # what each emulated device samples from the plant / drives
    position = "arm.q1"          # plant output, or a number
    velocity = "arm.qd1"
    effort = "arm.tau1"          # plant input driven by the driver's applied effort
    [devices.ft]
    force = ["wall.fx", "wall.fy", 0.0]
    moment = [0.0, 0.0, 0.0]

    [controller]                 # controller ports <- device states, -> device commands
    connections = ["joint1.position -> ctrl.q1", "ft.force_x -> ctrl.fx",
                   "ctrl.tau1 -> joint1.command"]

    [faults]                     # optional fault injection (hal.faults), for rehearsal
    enabled = true
    seed = 7
    [[faults.inject]]
    kind = "drop"
    device = "ft"
    rate = 0.5
    start_cycle = 100
    duration = 20

Device quantities a controller can read are the state interfaces its driver declares
(:mod:`hal.registry`): motor drivers ``position`` (rad), ``velocity`` (rad/s), ``effort``
(measured, N m or N), ``valid`` and ``fault`` (0/1); F/T sensors ``force_x`` ... ``force_z``
(N), ``moment_x`` ... ``moment_z`` (N m) and ``valid``, all in the sensor frame; both
``sample_cycle`` (host cycle of the latest sample: it changes with every new sample and
jumps over lost ones).  A driver takes its command interface ``command`` (N m for a joint,
N for a winch).  What ``[devices.NAME]`` may map is what the device's emulator samples
(its ``source_signals``) plus ``effort`` for an emulator that drives the plant.

``[hil] replace`` names components of the direct scenario that *model* a device (a
simulated F/T sensor): the HIL run leaves them out and their consumers must read the
device instead.  ``[hil] direct_signals`` lists plant outputs the controller side may read
without a device (a known, constant configuration); anything else the controller reads
from the plant must come over the bus.

:func:`load_hil_config` (:mod:`.files`) reads the file and ``extends``;
:func:`parse_hil_config` (:mod:`.parse`, one parser per table) checks keys, the hal table,
the fault table and names; :func:`check_against_system` (:mod:`.check`) checks the mapping
against the ports of the built direct system, before t = 0.  Every error is a
:class:`~hfcosim.hil.errors.HILConfigError` naming the file and the key.  The package
imports hal, hfcosim.config, hfcosim.cosim (builder, master) and hfcosim.hil.errors.
"""

from .check import check_against_system
from .files import load_hil_config, merge_tables, read_toml_file, resolve_extends
from .model import BRIDGE_NAMES, DeviceMap, HILConfig, Read, Sample, Write
from .parse import parse_hil_config, parse_sample, parse_signal
from .schema import FAULTS_SCHEMA, HIL_SCHEMA, TOP_KEYS

__all__ = ["HIL_SCHEMA", "FAULTS_SCHEMA", "TOP_KEYS", "BRIDGE_NAMES", "HILConfig", "DeviceMap", "Sample",
           "Read", "Write", "load_hil_config", "read_toml_file", "merge_tables", "resolve_extends",
           "parse_hil_config", "parse_signal", "parse_sample", "check_against_system"]
