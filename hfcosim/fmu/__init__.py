"""FMUs: the FMU component, the ``fmu`` config type, and building the package's C FMUs.

``component`` (:class:`FMUComponent`, fmpy's FMI 2.0 slave behind named ports),
``config`` (the ``fmu`` component type), ``build`` (compiling ``fmus/`` into cached
.fmu files and validating them), ``compiler`` (the C compiler, its flags and atomic
cached builds, shared by ``build`` and the compiled control kernels), ``stepper`` (the
compiled FMU stepper: the FMI calls of each run of consecutive co-simulation FMUs in one
call per phase of the master's step).  Imports the core
(:mod:`hfcosim.cosim.component`), the config schemas and fmpy.
"""
