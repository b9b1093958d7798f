"""Components: blocks with named real-valued input and output ports.

A component is stepped by the master (:mod:`hfcosim.cosim.master`) on the fixed grid
``t_k = t0 + k*h``.  Within one macro step the master

1. calls :meth:`Component.output` for every component in Gauss-Seidel order (sources
   before the components whose outputs depend on them directly), after copying the
   component's inputs from the outputs they are connected to;
2. records the signals;
3. copies every input once more and calls :meth:`Component.advance` on each component,
   which moves its state from ``t_k`` to ``t_k + h`` with the inputs held (zero-order
   hold, as a digital controller's command is held between samples).

Inputs and outputs live in one float64 array owned by the master; a component sees
its slices as ``self.u`` and ``self.y`` (bound before :meth:`setup`).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import WiringError

__all__ = ["Component"]


class Component:
    """Base class of every co-simulation block.

    Parameters
    ----------
    name : str
        Instance name, unique in a scenario; ports are addressed as ``name.port``.
    inputs, outputs : sequence of str
        Port names.
    feedthrough : bool, mapping or None, optional
        Which outputs depend *directly* (within the same step) on which inputs.
        ``True`` (default): every output on every input, as for a static map or a
        sampled controller; ``False`` or ``None``: no output depends on an input at the
        same instant (an integrator, a plant with states only on its outputs); a mapping
        ``{output: [inputs...]}`` for the exact structure.
    """

    #: Subclasses that have no state (``advance`` does nothing) set this to False so
    #: the master skips them in the advance phase.
    stateful = True

    def __init__(self, name: str, inputs: Sequence[str] = (), outputs: Sequence[str] = (),
                 feedthrough: bool | Mapping[str, Sequence[str]] | None = True) -> None:
        self.name = str(name)
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        for kind, ports in (("input", self.inputs), ("output", self.outputs)):
            if len(set(ports)) != len(ports):
                raise WiringError(f"component {self.name!r}: duplicate {kind} port names {ports}")
        if feedthrough is True:
            self.feedthrough = {o: frozenset(self.inputs) for o in self.outputs}
        elif feedthrough is False or feedthrough is None:
            self.feedthrough = {o: frozenset() for o in self.outputs}
        else:
            unknown = [p for p in feedthrough if p not in self.outputs]
            unknown += [i for deps in feedthrough.values() for i in deps if i not in self.inputs]
            if unknown:
                raise WiringError(f"component {self.name!r}: feedthrough names unknown ports {unknown}")
            self.feedthrough = {o: frozenset(feedthrough.get(o, ())) for o in self.outputs}
        self.u = np.zeros(len(self.inputs))
        self.y = np.zeros(len(self.outputs))

    # -- wiring ----------------------------------------------------------------

    @property
    def has_feedthrough(self) -> bool:
        """True if any output depends directly on an input."""
        return any(self.feedthrough.values())

    def bind(self, u: np.ndarray, y: np.ndarray) -> None:
        """Attach the input and output views into the master's signal array."""
        self.u = u
        self.y = y

    def input_index(self, port: str) -> int:
        """Position of input ``port`` in ``self.u``; WiringError naming the port if unknown."""
        try:
            return self.inputs.index(port)
        except ValueError:
            raise WiringError(f"component {self.name!r} has no input {port!r}; "
                              f"inputs: {', '.join(self.inputs) or '(none)'}") from None

    def output_index(self, port: str) -> int:
        """Position of output ``port`` in ``self.y``; WiringError naming the port if unknown."""
        try:
            return self.outputs.index(port)
        except ValueError:
            raise WiringError(f"component {self.name!r} has no output {port!r}; "
                              f"outputs: {', '.join(self.outputs) or '(none)'}") from None

    # -- life cycle (override) ---------------------------------------------------

    def setup(self, t0: float, h: float) -> None:
        """Prepare for a run that starts at ``t0`` with communication step ``h`` (s)."""

    def output(self, t: float) -> None:
        """Compute ``self.y`` at time ``t`` from the state and ``self.u``."""

    def advance(self, t: float, h: float) -> None:
        """Advance the state from ``t`` to ``t + h`` with ``self.u`` held."""

    def step_batch(self) -> Any:
        """None, or a handle that lets the master drive this component together with its neighbours.

        Asked once per run, after :meth:`setup`.  A handle has a ``fuse`` attribute, a
        callable ``fuse(phase, items, signals)`` that returns one callable for a run of
        consecutive components of a phase (see :mod:`hfcosim.cosim.master`, "Batches");
        the master fuses neighbours whose handles have the same ``fuse``.  A handle may also
        have a ``steps`` attribute, with which the master runs whole steps in one call when
        each phase is one batch (same docstring).  The base class returns None: the
        component is called on its own, as always.
        """
        return None

    def metrics(self) -> dict[str, Any]:
        """Figures of merit for metrics.json, a dict of JSON-serialisable values."""
        return {}

    def close(self) -> None:
        """Release resources; idempotent."""

    def __enter__(self) -> Component:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}>"
