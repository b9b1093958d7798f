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
They are created by the runner only (the session is not part of any TOML file).
"""

from ..cosim.component import Component
from ..errors import ConfigError
from .errors import HILError

__all__ = ["HostReadBridge", "HostWriteBridge", "PlantBridge"]

#: Component types of the bridges (registered in hfcosim.cosim.registry at run time).
def _hal_error():
    from hal.errors import HalError
    return HalError


def _quantity_getter(quantity):
    if quantity in ("position", "velocity", "effort"):
        return lambda s, q=quantity: getattr(s, q)
    if quantity in ("valid", "fault"):
        return lambda s, q=quantity: 1.0 if getattr(s, q) else 0.0
    if quantity == "sample_cycle":
        return lambda s: float(s.sample_cycle)
    part, axis = quantity.split("_")
    i = "xyz".index(axis)
    if part == "force":
        return lambda s: s.force[i]
    return lambda s: s.moment[i]


class _Bridge(Component):
    config_schema = {}
    stateful = False

    @classmethod
    def from_config(cls, name, cfg, context):
        session = cfg.get("_session")
        spec = cfg.get("_ports")
        if session is None or spec is None:
            raise ConfigError(f"component type {cfg.get('type')!r} is created by the HIL runner "
                              f"(hfcosim hil / emulate / control), not by a scenario file",
                              file=context.file, key=f"components.{name}.type")
        return cls(name, session, **spec)


class HostReadBridge(_Bridge):
    """``hil_in``: SYNC, the devices answer, the host reads (see the module doc).

    Parameters
    ----------
    session : InProcessSession or ControlSession
    samples : list of (component, port)
        Plant outputs sampled by the emulators (inputs, in order); empty on the control side.
    reads : list of (device, quantity)
        Device quantities offered as outputs ``<device>_<quantity>``.
    """

    #: The outputs are measurements that came over the bus (for scenario kinds that tell
    #: ideal from measured signal paths by the feeding component).
    hil_measured = True

    def __init__(self, name, session, samples=(), reads=()):
        self.samples = [tuple(s) for s in samples]
        self.reads = [tuple(r) for r in reads]
        inputs = [f"{c}_{p}" for c, p in self.samples]
        outputs = ["cycle"] + [f"{d}_{q}" for d, q in self.reads]
        super().__init__(name, inputs, outputs, feedthrough=bool(inputs))
        self.session = session
        self.sample_index = {s: i for i, s in enumerate(self.samples)}
        self._plan = [(j + 1, d, _quantity_getter(q)) for j, (d, q) in enumerate(self.reads)]

    def setup(self, t0, h):
        try:
            if self.session.role == "control":
                self.session.start(t0, h)
            else:
                self.session.start(t0, h, self.u, self.sample_index)
        except _hal_error() as exc:
            raise HILError(str(exc)) from exc

    def output(self, t):
        try:
            state = self.session.read_cycle(t)
        except _hal_error() as exc:
            raise HILError(str(exc)) from exc
        y = self.y
        y[0] = self.session.k
        if state is None:
            return
        devices = state.devices
        for j, name, get in self._plan:
            y[j] = get(devices[name])

    def metrics(self):
        return self.session.metrics()

    def close(self):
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
    """

    def __init__(self, name, session, commands=(), efforts=()):
        self.commands = list(commands)
        self.efforts = list(efforts)
        # "done" (the cycle index after the commands went out) gives the bridge an output
        # with feedthrough even without effort outputs: the master copies the inputs of a
        # component before output() only if some output depends on them.
        super().__init__(name, ["cycle"] + [f"{d}_command" for d in self.commands],
                         ["done"] + [f"{d}_effort" for d in self.efforts], feedthrough=True)
        self.session = session
        self._pairs = [(d, i + 1) for i, d in enumerate(self.commands)]

    def output(self, t):
        u = self.u
        values = {d: float(u[i]) for d, i in self._pairs}
        try:
            applied = self.session.write_cycle(t, values)
        except _hal_error() as exc:
            raise HILError(str(exc)) from exc
        y = self.y
        y[0] = self.session.k
        if self.efforts:
            y[1:] = applied

    def close(self):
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
    """

    def __init__(self, name, session, samples=(), efforts=()):
        self.samples = [tuple(s) for s in samples]
        self.efforts = list(efforts)
        super().__init__(name, [f"{c}_{p}" for c, p in self.samples],
                         ["cycle"] + [f"{d}_effort" for d in self.efforts], feedthrough=True)
        self.session = session
        self.sample_index = {s: i for i, s in enumerate(self.samples)}

    def setup(self, t0, h):
        try:
            self.session.start(t0, h, self.u, self.sample_index)
        except _hal_error() as exc:
            raise HILError(str(exc)) from exc

    def output(self, t):
        try:
            applied = self.session.plant_cycle(t)
        except _hal_error() as exc:
            raise HILError(str(exc)) from exc
        y = self.y
        y[0] = self.session.k
        if self.efforts:
            y[1:] = applied

    def metrics(self):
        return self.session.metrics()

    def close(self):
        self.session.close()
