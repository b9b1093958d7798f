"""Experiments: scenario runs and their kinds, the thesis claims, the reproduction report, sweeps.

``run`` (one scenario run and its run folder; the scenario-kind interface), ``kinds``
(metrics, checks and plots per kind of scenario), ``reproduce`` (``hfcosim reproduce``),
``sweep`` (``hfcosim sweep`` on Dask).  Imports everything below it (core, FMUs,
components); only the HIL package and the CLI import it.
"""
