"""Scenario kinds: per kind of scenario, the roles it needs (checked before t = 0), its
metrics and its plots.  See :mod:`hfcosim.experiments.run` for the interface."""
