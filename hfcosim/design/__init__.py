"""design: control design with python-control, the PRIC disturbance observer and its Bode report.

* :mod:`hfcosim.design.observer` - Q(s), loop, closed disturbance path, admittance;
  discretisation at the control period (used by the PRIC controller at setup).
* :mod:`hfcosim.design.bode` - Bode plots, margins and bandwidths as PNG and CSV.
* :mod:`hfcosim.design.cli` - the ``hfcosim design bode CONFIG`` command (``add_parser``).

May import: numpy, python-control (by the functions that need it, not by this package),
:mod:`hfcosim.errors`, :mod:`hfcosim.cosim.builder` (the command loads a config) and the
plot helpers of :mod:`hfcosim.plotting` (for the PNG files).
"""

__all__: list[str] = []
