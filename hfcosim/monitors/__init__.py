"""Monitors: components that watch the signals of a run and report figures in metrics.json.

``contact`` (contact force and penetration), ``energy`` (the storage functions and the
energy supplied to the environment for the passivity claims of chapter 4).  Imports the
core (:mod:`hfcosim.cosim`), the config schemas and the controllers' models.
"""
