"""Package layout that pyproject.toml cannot express statically.

The FMU sources in ``fmus/`` ship inside the distribution as ``hfcosim/_fmu_sources``
so that an installed package can compile its FMUs, and the scenario configs in
``configs/`` as ``hfcosim/_configs`` so that ``hfcosim reproduce`` finds them; each
folder is listed as a data-only package.
"""

from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).resolve().parent
FMU_DIRS = sorted(p.name for p in (HERE / "fmus").iterdir() if p.is_dir())
SOURCES = "hfcosim._fmu_sources"
CONFIG_DIRS = sorted(p.name for p in (HERE / "configs").iterdir() if p.is_dir())
CONFIGS = "hfcosim._configs"

setup(
    packages=find_packages(include=["hfcosim", "hfcosim.*", "hal", "hal.*"])
    + [SOURCES] + [f"{SOURCES}.{d}" for d in FMU_DIRS]
    + [CONFIGS] + [f"{CONFIGS}.{d}" for d in CONFIG_DIRS],
    package_dir={SOURCES: "fmus", **{f"{SOURCES}.{d}": f"fmus/{d}" for d in FMU_DIRS},
                 CONFIGS: "configs", **{f"{CONFIGS}.{d}": f"configs/{d}" for d in CONFIG_DIRS}},
    package_data={f"{SOURCES}.{d}": ["*.c", "*.h", "*.xml", "*.md"] for d in FMU_DIRS}
    | {CONFIGS: ["*.toml"]} | {f"{CONFIGS}.{d}": ["*.toml"] for d in CONFIG_DIRS}
    | {"hal.dbc": ["*.dbc"], "hal.eds": ["*.eds"]} | {"hfcosim.control": ["*.c"]}  # the compiled PVFC step
    | {"hfcosim.fmu": ["*.c"]}  # the compiled FMU stepper
    | {"hfcosim.estimation": ["*.c"]}  # the compiled chapter-3 estimator step
    | {"hfcosim.hil.session": ["*.c"]},  # the compiled lockstep cycle
)
