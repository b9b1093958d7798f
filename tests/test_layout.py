"""The package layout as docs/architecture.md states it: layers only look down, every public
module says what it exports, every component documents its ports."""

import ast
import importlib
import inspect
import re

import pytest

from conftest import ROOT

#: Layers of hfcosim, lowest first (docs/architecture.md, "Layers"); a module may import
#: its own layer and those below.
LAYERS = {
    "hfcosim.errors": 0,
    "hfcosim.config": 1, "hfcosim.progress": 1, "hfcosim.plotting": 1,
    "hfcosim.cosim": 2,
    "hfcosim.fmu": 3, "hfcosim.models": 3,
    "hfcosim.design": 4,
    "hfcosim.control": 5, "hfcosim.estimation": 5, "hfcosim.monitors": 5,
    "hfcosim.experiments": 6,
    "hfcosim.hil": 7,
    "hfcosim.experiments.reproduce": 8, "hfcosim.experiments.sweep": 8,
    "hfcosim.cli": 9, "hfcosim.__main__": 9, "hfcosim.hil.__main__": 9, "hfcosim.api": 9,
}


def _modules():
    out = {}
    for pkg in ("hfcosim", "hal"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


MODULES = _modules()


def _layer(module):
    best = None
    for prefix, rank in LAYERS.items():
        if module == prefix or module.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, rank)
    return None if best is None else best[1]


def _runtime_nodes(tree):
    """Every node except those under ``if TYPE_CHECKING:`` (imports for annotations only)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and getattr(child.test, "id", None) == "TYPE_CHECKING":
                stack.extend(child.orelse)
                continue
            stack.append(child)


def _imports(module):
    """Every hfcosim/hal module that ``module`` imports at run time, at module level or in a function."""
    path, is_pkg = MODULES[module]
    found = set()
    for node in _runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = module.split(".") if is_pkg else module.split(".")[:-1]
            if node.level > 1:
                base = base[: len(base) - (node.level - 1)]
            prefix = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module
            names = [prefix] + [f"{prefix}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in MODULES:
                name = name.rpartition(".")[0]
            if name and name != module:
                found.add(name)
    return found


def test_layers_only_look_down():
    upward = []
    for module in MODULES:
        own = _layer(module)
        if own is None:
            continue
        for target in _imports(module):
            other = _layer(target)
            if other is not None and other > own:
                upward.append(f"{module} (layer {own}) imports {target} (layer {other})")
    assert not upward, "\n".join(upward)


def test_every_import_of_the_packages_names_a_module_that_exists():
    """A relative or absolute import into hfcosim/hal resolves to a module or a package's name."""
    import importlib.util
    missing = []
    for module, (path, is_pkg) in MODULES.items():
        for node in _runtime_nodes(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            base = module.split(".") if is_pkg else module.split(".")[:-1]
            if node.level > 1:
                base = base[: len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module
            if target.split(".")[0] in ("hfcosim", "hal") and importlib.util.find_spec(target) is None:
                missing.append(f"{module}: {target}")
    assert not missing, missing


def test_hal_never_imports_hfcosim():
    bad = [(m, t) for m in MODULES if m.split(".")[0] == "hal" for t in _imports(m) if t.startswith("hfcosim")]
    assert not bad


def test_every_hfcosim_module_is_in_a_layer():
    assert [m for m in MODULES if m.startswith("hfcosim") and _layer(m) is None] == ["hfcosim"]


PUBLIC = [m for m, (p, is_pkg) in MODULES.items()
          if not any(part.startswith("_") for part in m.split(".")) and not is_pkg]


@pytest.mark.parametrize("module", PUBLIC)
def test_public_module_declares_all(module):
    mod = importlib.import_module(module)
    assert isinstance(getattr(mod, "__all__", None), (list, tuple)), f"{module} has no __all__"
    missing = [n for n in mod.__all__ if not hasattr(mod, n)]
    assert not missing, f"{module}.__all__ names what it does not define: {missing}"
    assert mod.__doc__ and mod.__doc__.strip(), f"{module} has no docstring"


@pytest.mark.parametrize("package", sorted(m for m, (p, is_pkg) in MODULES.items() if is_pkg))
def test_every_package_says_what_it_owns(package):
    mod = importlib.import_module(package)
    assert mod.__doc__ and len(mod.__doc__.split()) >= 8, f"{package} needs a docstring saying what it owns"


def _shipped_components():
    from hfcosim.cosim.builder import build_system, load_config
    seen = {}
    for path in sorted((ROOT / "configs").rglob("*.toml")):
        if path.parent.name in ("hil", "sweeps"):
            continue
        config = load_config(path)
        with build_system(config) as system:
            for c in system.components:
                if type(c).__name__ == "ConfiguredFMU":
                    continue
                entry = seen.setdefault(type(c), set())
                entry.update(c.inputs)
                entry.update(c.outputs)
    return seen


def _ports_text(doc):
    """The ``Ports`` (or ``Inputs``/``Outputs``) sections of a numpydoc docstring."""
    lines, out, inside = doc.splitlines(), [], False
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and line.strip() and set(lines[i + 1].strip()) == {"-"}:
            inside = line.strip() in ("Ports", "Inputs", "Outputs")
        elif inside:
            out.append(line)
    return "\n".join(out)


def _documented_names(doc):
    """Port names a docstring documents, and the prefixes it documents by pattern.

    Besides plain names: ``left_x/y/z`` (one name per suffix), ``r_pa_*`` (a prefix),
    ``T1 ... Tn`` or ``gamma_a_lo ... gamma_c_hi`` (the common prefix of a range), and
    "the same with ``l_``" (a side prefix that mirrors the names given for the other).
    """
    names = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", doc))
    prefixes = set()
    for stem, rest in re.findall(r"([A-Za-z_][A-Za-z0-9_]*_)([a-z0-9]+(?:/[a-z0-9]+)+)", doc):
        names.update(stem + part for part in rest.split("/"))
    prefixes.update(re.findall(r"([A-Za-z_][A-Za-z0-9_]*)\*", doc))
    for a, b in re.findall(r"([A-Za-z_][A-Za-z0-9_]*)\s*(?:\.\.\.|\u2026|\.\.)\s*([A-Za-z_][A-Za-z0-9_]*)", doc):
        common = ""
        for x, y in zip(a, b):
            if x != y:
                break
            common += x
        if "_" in common:
            prefixes.add(common[: common.rindex("_") + 1])
    sides = set(re.findall(r"``([a-z]{1,2}_)``", doc))
    return names, prefixes, sides


def _documents(doc, port, found=None):
    names, prefixes, sides = found or _documented_names(doc)
    if port in names or any(port.startswith(p) for p in prefixes):
        return True
    stem = re.match(r"([A-Za-z_]+?)(\d+)$", port)
    if stem and re.search(rf"(?<!\w){stem.group(1)}(1|i|k)\b", doc):     # "T1..Tn", "q1, q2"
        return True
    for side in sides:                                            # "the same with ``l_``"
        if port.startswith(side):
            rest = port[len(side):]
            if any(_documents(doc, other + rest, (names, prefixes, set())) for other in ("r_", "", "right_")):
                return True
    return False


def test_every_component_documents_its_ports(fmu_paths):
    undocumented = []
    for cls, ports in _shipped_components().items():
        doc = inspect.getdoc(cls) or ""
        assert re.search(r"^(Ports|Inputs|Outputs)\s*$", doc, re.M), f"{cls.__name__} has no Ports section"
        section = _ports_text(doc)
        found = _documented_names(section)
        undocumented += [f"{cls.__name__}.{p}" for p in sorted(ports) if not _documents(section, p, found)]
    assert not undocumented, ", ".join(undocumented)
