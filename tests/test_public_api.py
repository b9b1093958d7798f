"""The public API of every hfcosim and hal module.

Every public function and method of the names in a module's ``__all__`` is annotated
(parameters and return); every co-simulation component has a ports section with units in
its class docstring; every package docstring says what it may import.  (``__all__`` itself
is checked for every module by tests/test_layout.py.)
"""

import importlib
import inspect
import pkgutil

import pytest

from hfcosim.cosim.component import Component

#: Packages whose docstring starts with their name and says what they may import.
PACKAGES = ("hfcosim.models", "hfcosim.control", "hfcosim.estimation", "hfcosim.design")


def public_modules():
    """Every module of hfcosim and hal whose dotted name has no part starting with ``_``."""
    names = []
    for top in ("hfcosim", "hal"):
        package = importlib.import_module(top)
        names += [info.name for info in pkgutil.walk_packages(package.__path__, prefix=f"{top}.")
                  if not any(part.startswith("_") for part in info.name.split("."))]
    return sorted(names)


def unannotated(function):
    """Names of the parameters (and ``return``) of ``function`` without an annotation."""
    signature = inspect.signature(function)
    missing = [name for name, p in signature.parameters.items()
               if name not in ("self", "cls") and p.annotation is inspect.Parameter.empty]
    if signature.return_annotation is inspect.Signature.empty:
        missing.append("return")
    return missing


def own_functions(module, obj):
    """Public functions and methods defined by ``obj`` itself in ``module``."""
    if inspect.isfunction(obj):
        return [(obj.__qualname__, obj)] if obj.__module__ == module.__name__ else []
    if not inspect.isclass(obj) or obj.__module__ != module.__name__:
        return []
    out = []
    for name, member in vars(obj).items():
        if isinstance(member, (classmethod, staticmethod)):
            member = member.__func__
        if inspect.isfunction(member) and (not name.startswith("_") or name == "__init__"):
            if tuple not in obj.__mro__:  # NamedTuple-generated methods are not ours
                out.append((f"{obj.__qualname__}.{name}", member))
    return out


@pytest.mark.parametrize("name", public_modules())
def test_the_public_api_is_annotated(name):
    module = importlib.import_module(name)
    problems = []
    for public in getattr(module, "__all__", ()):   # a package without exports has none
        for qualname, function in own_functions(module, getattr(module, public)):
            missing = unannotated(function)
            if missing:
                problems.append(f"{qualname}: {', '.join(missing)}")
    assert not problems, f"{name}: unannotated {problems}"


def components():
    found = {}
    for name in public_modules():
        module = importlib.import_module(name)
        for obj in vars(module).values():
            if (inspect.isclass(obj) and issubclass(obj, Component) and obj is not Component
                    and obj.__module__ == name and not obj.__name__.startswith("_")
                    and obj.__name__ != "Monitor"):     # bases without ports of their own
                found[f"{name}.{obj.__name__}"] = obj
    return found


def test_components_are_found():
    assert {"hfcosim.control.pic.PassiveImpedanceController",
            "hfcosim.estimation.sensor.ForceTorqueSensor"} <= set(components())


@pytest.mark.parametrize("name, cls", sorted(components().items()))
def test_every_component_documents_its_ports(name, cls):
    doc = inspect.getdoc(cls) or ""
    lines = doc.splitlines()
    headers = {lines[i].strip() for i in range(len(lines) - 1)
               if set(lines[i + 1].strip()) == {"-"} and lines[i].strip()}
    assert "Ports" in headers or {"Inputs", "Outputs"} <= headers, \
        f"{name}: no 'Ports' (or 'Inputs' and 'Outputs') section in its docstring"
    section = doc[doc.index("Ports" if "Ports" in headers else "Inputs"):]
    assert "(" in section and ")" in section, f"{name}: its ports section gives no units"


def test_the_package_docstrings_say_what_they_may_import():
    for package in PACKAGES:
        doc = importlib.import_module(package).__doc__ or ""
        assert doc.startswith(package.split(".")[-1] + ":"), package
        assert "May import" in doc, package
    compiler = importlib.import_module("hfcosim.fmu.compiler")
    assert compiler.__doc__ and "Imports only" in compiler.__doc__
