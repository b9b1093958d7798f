"""Bridge components: where the co-simulation master meets the CAN bus.

The runner replaces the direct scenario's plant -> controller and controller -> plant
connections by two components (one would close a component-level loop through the
controller):

``hil_in`` (:class:`HostReadBridge`)
    inputs: the plant outputs the emulators sample (in one process; none on the control
    side of two processes); outputs: ``cycle`` and the device quantities the controller
    reads (``joint1_position``, ``ft_force_x``, ...).  ``output(t)`` releases the cycle,
    sends SYNC, lets the emulators answer and reads the host's HardwareState.
``hil_out`` (:class:`HostWriteBridge`)
    inputs: ``cycle`` (orders it after ``hil_in``) and the controller's commands
    (``joint1_command``, ...); outputs: ``done`` and the efforts the drivers apply
    (``joint1_effort``, in one process), which feed the plant inputs.  ``output(t)`` writes the command
    frames, lets the drivers take them and advances the emulators to ``t + h``.
``hil_plant`` (:class:`PlantBridge`)
    the emulate side of two processes: sampled plant outputs in, ``cycle`` and the
    applied efforts out;
    ``output(t)`` waits for the host's SYNC and commands.

All three are stateless for the master (``advance`` does nothing): the emulators advance
inside ``hil_out`` / ``hil_plant``, so that the plant's zero-order hold over
``[t, t + h)`` is the effort the driver applies after taking the command of cycle ``t``.
They are created by the runner only: their config tables name the session
(``session = "<name>"``, registered in :mod:`hfcosim.hil.session.registry` for the run)
and their ports; the tables are plain data.  A device quantity is read with the getter its
driver class declares (:meth:`hal.devices.Device.state_getter`).  Imports hal (registry)
and hfcosim (cosim.component, config, hil.errors, hil.session.registry).
"""

from __future__ import annotations

import collections

from collections.abc import Callable, Sequence
from typing import Any

from hal.lockstep import FusedState
from hal.registry import device_type

from ..config import Field
from ..cosim.component import Component
from .errors import hal_errors
from .session.compiled import EngineState
from .session.registry import lookup_session

__all__ = ["HostReadBridge", "HostWriteBridge", "PlantBridge", "BRIDGE_SCHEMA"]

#: The config table of a bridge (written by the runner).
BRIDGE_SCHEMA = {
    "session": Field(str, doc="name of the registered HIL session of the run"),
    "samples": Field("list", [], doc="[component, port] of the plant outputs the emulators sample"),
    "reads": Field("list", [], doc="[device, quantity] offered as outputs <device>_<quantity>"),
    "commands": Field("list", [], doc="commanded drivers, inputs <driver>_command"),
    "efforts": Field("list", [], doc="drivers whose applied effort is an output <driver>_effort"),
}


def _getters(reads: Sequence[tuple[str, str]], types: dict[str, str]) -> list[Callable[[Any], float]]:
    return [device_type(types[d]).driver_class.state_getter(q) for d, q in reads]


def _value_getters(reads: Sequence[tuple[str, str]], types: dict[str, str]) -> list[Callable[[Any], float]]:
    return [device_type(types[d]).driver_class.value_getter(q) for d, q in reads]


class _Bridge(Component):
    config_schema = BRIDGE_SCHEMA
    stateful = False
    _ports: tuple[str, ...] = ()

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> "_Bridge":
        session = lookup_session(cfg["session"])
        return cls(name, session, **{k: cfg.get(k, []) for k in cls._ports})


class HostReadBridge(_Bridge):
    """``hil_in``: SYNC, the devices answer, the host reads (see the module doc).

    Parameters
    ----------
    session : InProcessSession or ControlSession
    samples : list of (component, port)
        Plant outputs sampled by the emulators (inputs, in order); empty on the control side.
    reads : list of (device, quantity)
        Device quantities offered as outputs ``<device>_<quantity>``.

    Ports
    -----
    inputs : one per sample, ``<component>_<port>`` (the plant output's unit), the values
        the emulators put on the bus this cycle (in-process side only).
    outputs : cycle (the cycle index k); ``<device>_<quantity>`` for each read, in the
        device's unit (rad, rad/s, N m, N), as the host driver decoded it.
    """

    #: The outputs are measurements that came over the bus (for scenario kinds that tell
    #: ideal from measured signal paths by the feeding component).
    hil_measured = True
    _ports = ("samples", "reads")

    def __init__(self, name: str, session: Any, samples: Sequence[Sequence[str]] = (),
                 reads: Sequence[Sequence[str]] = ()) -> None:
        self.samples = [tuple(s) for s in samples]
        self.reads = [tuple(r) for r in reads]
        inputs = [f"{c}_{p}" for c, p in self.samples]
        outputs = ["cycle"] + [f"{d}_{q}" for d, q in self.reads]
        super().__init__(name, inputs, outputs, feedthrough=bool(inputs))
        self.session = session
        self.sample_index = {s: i for i, s in enumerate(self.samples)}
        types = {d.name: d.type for d in session.cfg.system.devices}
        getters = _getters(self.reads, types)
        pairs = zip(self.reads, getters, strict=True)
        self._plan = [(j + 1, d, get) for j, ((d, _), get) in enumerate(pairs)]
        # a fused cycle's state (hal.lockstep.FusedState): the values read from the devices
        fast = zip(self.reads, _value_getters(self.reads, types), strict=True)
        self._fused_plan = [(j + 1, d, get) for j, ((d, _), get) in enumerate(fast)]
        self._engine_plan: list | tuple | None = None
        self._engine_of: Any = None
        self._errors = hal_errors(session.cfg.file)
        # [hil] measurement_delay_cycles: the controller sees the states of n cycles before
        # (the first state held until then), a rehearsal of a slower measurement path
        self._delay = int(session.cfg.run.get("measurement_delay_cycles") or 0)
        self._current = [0.0] * len(self.reads)
        self._history: collections.deque = collections.deque(maxlen=self._delay + 1)

    def setup(self, t0: float, h: float) -> None:
        with self._errors:
            if self.session.role == "control":
                self.session.start(t0, h)
            else:
                self.session.start(t0, h, self.u, self.sample_index)

    def output(self, t: float) -> None:
        with self._errors:
            state = self.session.read_cycle(t)
        y = self.y
        y[0] = self.session.k
        out = self._current if self._delay else y
        off = 1 if self._delay else 0
        if state is not None:
            kind = type(state)
            if kind is EngineState and not state.devices.materialized and self._engine_values(state.engine):
                for j, get in self._engine_plan:
                    out[j - off] = get()
            else:
                if kind is FusedState and not state.devices.materialized:   # (else a kept state: its own values)
                    devices, plan = state.hw_devices, self._fused_plan
                else:
                    devices, plan = state.devices, self._plan
                for j, name, get in plan:
                    out[j - off] = get(devices[name])
        if self._delay:
            self._history.append(list(out))
            y[1:] = self._history[0]

    def _engine_values(self, engine: Any) -> bool:
        """The plan of reads from a compiled lockstep's values; False (and the engine disabled for
        the run) when it does not hold one of the quantities read."""
        if self._engine_plan is None or self._engine_of is not engine:
            getters = [(j, engine.getter(d, q)) for j, (d, q) in enumerate(self.reads, 1)]
            missing = [f"{d}.{q}" for (j, g), (d, q) in zip(getters, self.reads, strict=True) if g is None]
            if missing:
                engine.disable(f"the controller reads {', '.join(missing)}")
                self._engine_plan, self._engine_of = (), engine
                return False
            self._engine_plan, self._engine_of = getters, engine
        return bool(self._engine_plan) or not self.reads

    def metrics(self) -> dict[str, Any]:
        return self.session.metrics()

    def close(self) -> None:
        self.session.close()


class HostWriteBridge(_Bridge):
    """``hil_out``: command frames, drivers take them, emulators advance (see the module doc).

    Parameters
    ----------
    session : InProcessSession or ControlSession
    commands : list of str
        Commanded drivers (inputs ``<driver>_command``).
    efforts : list of str
        Drivers whose applied effort is an output ``<driver>_effort`` (one process only).

    Ports
    -----
    inputs : cycle (the cycle index from the read bridge); ``<driver>_command`` for each
        commanded driver (N m for a joint, N for a winch).
    outputs : done (the cycle index once the commands went out); ``<driver>_effort`` (N m
        or N) the effort the emulated driver applied.
    """

    _ports = ("commands", "efforts")

    def __init__(self, name: str, session: Any, commands: Sequence[str] = (),
                 efforts: Sequence[str] = ()) -> None:
        self.commands = list(commands)
        self.efforts = list(efforts)
        # "done" (the cycle index after the commands went out) gives the bridge an output
        # with feedthrough even without effort outputs: the master copies the inputs of a
        # component before output() only if some output depends on them.
        super().__init__(name, ["cycle"] + [f"{d}_command" for d in self.commands],
                         ["done"] + [f"{d}_effort" for d in self.efforts], feedthrough=True)
        self.session = session
        self._pairs = [(d, i + 1) for i, d in enumerate(self.commands)]
        self._errors = hal_errors(session.cfg.file)

    def output(self, t: float) -> None:
        u = self.u
        values = {d: float(u[i]) for d, i in self._pairs}
        with self._errors:
            applied = self.session.write_cycle(t, values)
        y = self.y
        y[0] = self.session.k
        if self.efforts:
            for i, v in enumerate(applied, 1):   # (a few scalars: cheaper than a slice from a list)
                y[i] = v

    def close(self) -> None:
        self.session.close()


class PlantBridge(_Bridge):
    """``hil_plant``: the emulate side's cycle, driven by the host's SYNC and commands.

    Parameters
    ----------
    session : EmulateSession
    samples : list of (component, port)
        Plant outputs sampled by the emulators (inputs).
    efforts : list of str
        Drivers whose applied effort is an output ``<driver>_effort``.

    Ports
    -----
    inputs : one per sample, ``<component>_<port>`` (the plant output's unit).
    outputs : ``<driver>_effort`` (N m for a joint, N for a winch) the effort each
        emulated driver applies to the plant this cycle.
    """

    _ports = ("samples", "efforts")

    def __init__(self, name: str, session: Any, samples: Sequence[Sequence[str]] = (),
                 efforts: Sequence[str] = ()) -> None:
        self.samples = [tuple(s) for s in samples]
        self.efforts = list(efforts)
        super().__init__(name, [f"{c}_{p}" for c, p in self.samples],
                         ["cycle"] + [f"{d}_effort" for d in self.efforts], feedthrough=True)
        self.session = session
        self.sample_index = {s: i for i, s in enumerate(self.samples)}
        self._errors = hal_errors(session.cfg.file)

    def setup(self, t0: float, h: float) -> None:
        with self._errors:
            self.session.start(t0, h, self.u, self.sample_index)

    def output(self, t: float) -> None:
        with self._errors:
            applied = self.session.plant_cycle(t)
        y = self.y
        y[0] = self.session.k
        if self.efforts:
            y[1:] = applied

    def metrics(self) -> dict[str, Any]:
        return self.session.metrics()

    def close(self) -> None:
        self.session.close()
