"""control: the controllers as co-simulation components, with the laws they share.

Owns the impedance controller (2.4.2) and ``Ramp2D``; chapter 4: PIC, RPIC, PRIC (with its
reference impedance and disturbance observer), PVFC and the circle velocity field;
chapter 5: the cable PVFC (its step also compiled from ``_cable_kernel.c``), the tension
rules and distributions, and the cable baselines.  Controllers use only measured states
and their own models.

May import: numpy, scipy, :mod:`hfcosim.errors`, :mod:`hfcosim.config` (``Field``),
:mod:`hfcosim.cosim.component`, :mod:`hfcosim.models`, :mod:`hfcosim.design.observer`,
:mod:`hfcosim.fmu.compiler` and :mod:`hfcosim.fmu.build` (the cache folder of the compiled
kernel).  Import the controller modules themselves (``hfcosim.control.pic``...); this
package imports nothing.
"""

__all__: list[str] = []
