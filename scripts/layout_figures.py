"""Layout figures of a source tree: the largest modules and functions, import cycles (at
module level, and counting imports inside functions), functions that import, and imports
from hal into hfcosim.

    python3 scripts/layout_figures.py [TREE]        # default: this checkout

Reads the files with ``ast`` and runs none of them; imports under ``if TYPE_CHECKING:``
(annotations only) are not counted.  tests/test_layout.py enforces the layers of
docs/architecture.md.
"""

import ast
import sys
from pathlib import Path


def modules(root):
    """Dotted module name -> (path, is_package) for hfcosim and hal under ``root``."""
    out = {}
    for pkg in ("hfcosim", "hal"):
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


def _runtime_children(node):
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and getattr(child.test, "id", None) == "TYPE_CHECKING":
            yield from child.orelse
        else:
            yield child


def imports(module, path, is_pkg, known):
    """(target, inside_a_function) for every import of a known module."""
    found = []

    def visit(node, in_function):
        for child in _runtime_children(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.Import):
                names = [a.name for a in child.names]
            elif isinstance(child, ast.ImportFrom):
                base = module.split(".") if is_pkg else module.split(".")[:-1]
                if child.level > 1:
                    base = base[: len(base) - (child.level - 1)]
                prefix = ".".join(base + ([child.module] if child.module else [])) if child.level else child.module
                names = [prefix] + [f"{prefix}.{a.name}" for a in child.names]
            else:
                names = []
            for name in names:
                while name and name not in known:
                    name = name.rpartition(".")[0]
                if name and name != module:
                    found.append((name, in_function))
            visit(child, inner)

    visit(ast.parse(path.read_text()), False)
    return found


def cycles(edges):
    """Strongly connected groups of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in list(edges):
        if v not in index:
            strong(v)
    return out


def main(root):
    known = modules(root)
    top, every, sizes, functions, importing = {}, {}, [], [], 0
    for module, (path, is_pkg) in known.items():
        text = path.read_text()
        sizes.append((len(text.splitlines()), str(path.relative_to(root))))
        tree = ast.parse(text)
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                functions.append((node.end_lineno - node.lineno + 1, f"{path.relative_to(root)}:{node.name}"))
        for target, in_function in imports(module, path, is_pkg, known):
            every.setdefault(module, set()).add(target)
            if not in_function:
                top.setdefault(module, set()).add(target)
        importing += sum(1 for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)
                         and any(isinstance(n, (ast.Import, ast.ImportFrom)) for n in ast.walk(node)))
    # a package importing its own submodules (and they it) is how packages export names
    def real(groups):
        return [g for g in groups if not all(any(o.startswith(m + ".") or m.startswith(o + ".")
                                                 for o in g if o != m) for m in g)]
    print("largest modules (lines):", sorted(sizes, reverse=True)[:3])
    print("largest functions (lines):", sorted(functions, reverse=True)[:3])
    print("import cycles at module level:", real(cycles(top)))
    print("import cycles counting imports inside functions:", real(cycles(every)))
    print("functions that contain an import:", importing)
    print("hal -> hfcosim imports:", sorted((m, t) for m, ts in every.items() if m.startswith("hal")
                                           for t in ts if t.startswith("hfcosim")))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1])
