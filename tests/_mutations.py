"""Seeded generator of mutated config files and the clean-outcome check (used by test_mutations.py).

A mutation changes one thing of a shipped config (a key deleted or added, a value
replaced by a wrong type, NaN, inf, zero, a negative, huge or tiny number, garbage, a
long string, a path trick, deep nesting) and writes it next to a copy of the configs
tree, so that relative paths keep working.  ``outcome(path)`` loads and checks the file
through the same path the commands use (loader, validator, builder, the kind's or the
HIL plan's checks) and classifies the result.
"""

from __future__ import annotations

import copy
import math
import random
import re
import sys
from pathlib import Path

from hfcosim.config import dump_toml, read_toml

BAD_VALUES = [
    float("nan"), float("inf"), float("-inf"), 0, 0.0, -1, -1.0, 1e308, 1e-308, 1e-300, 1e12, 10**9, 10**18,
    True, False, "garbage", "", "x" * 100_000, [], [1, 2, 3], {}, {"a": 1}, [float("nan")],
    "../../../../tmp/escape", "/etc/passwd", "a/../../b", "\x00", [[[[[]]]]], 10**7,
]
ADDED = ["unexpected_key", "zz", "type"]


def _paths(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,), v
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield prefix + (i,), v
            yield from _paths(v, prefix + (i,))


def _set(node, path, value):
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _delete(node, path):
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]


def mutate(raw: dict, rng: random.Random) -> tuple[str, dict | str]:
    """One mutation of ``raw``: (description, new document or TOML text)."""
    paths = [p for p, _ in _paths(raw)]
    choice = rng.random()
    doc = copy.deepcopy(raw)
    if choice < 0.04:
        depth = rng.choice([200, 1000, 5000])
        return f"nesting {depth}", dump_toml(raw) + "\ndeep = " + "[" * depth + "]" * depth + "\n"
    if choice < 0.06:
        return "garbage text", "[[[ = not toml \x00"
    path = rng.choice(paths)
    if choice < 0.22:
        _delete(doc, path)
        return f"delete {path}", doc
    if choice < 0.30:
        parent = path[:-1]
        target = doc
        for p in parent:
            target = target[p]
        if isinstance(target, dict):
            target[rng.choice(ADDED)] = rng.choice(BAD_VALUES)
            return f"add key in {parent}", doc
    value = rng.choice(BAD_VALUES)
    _set(doc, path, value)
    return f"set {path} = {str(value)[:40]!r}", doc


def kind_of(path: Path) -> str:
    raw = read_toml(path)
    if "sweep" in raw:
        return "sweep"
    if "hil" in raw or "extends" in raw or "hal" in raw:
        return "hil"
    return "scenario"


def check(path: Path, kind: str) -> None:
    """Load and check ``path`` as the commands do (no simulation)."""
    if kind == "scenario":
        from hfcosim.cosim.builder import load_config
        from hfcosim.experiments.run import prepare

        config = load_config(path)
        _, system = prepare(config)
        system.close()
    elif kind == "hil":
        from hfcosim.hil.runner import _load
        from hfcosim.hil.runner import prepare as hil_prepare

        plan = hil_prepare(_load(path))
        close = getattr(plan, "close", None)
        if close:
            close()
    else:
        from hfcosim.cosim.builder import resolve_config
        from hfcosim.experiments.sweep import _point_config, load_sweep, plan_points

        sweep, base_raw, base = load_sweep(path)
        for point in plan_points(sweep)[:3]:
            resolve_config(_point_config(base_raw, sweep, point), file=str(base), base_dir=base.parent)


def write(doc, path: Path) -> None:
    text = doc if isinstance(doc, str) else dump_toml(doc)
    path.write_text(text, encoding="utf-8", errors="surrogatepass")


def is_finite_tree(node) -> bool:
    if isinstance(node, float):
        return math.isfinite(node)
    if isinstance(node, dict):
        return all(is_finite_tree(v) for v in node.values())
    if isinstance(node, list):
        return all(is_finite_tree(v) for v in node)
    return True


def outcome(path: Path, kind: str) -> tuple[str, str]:
    """("clean", message) for a one-line HfcosimError/HalError naming the file or for an
    accepted config; ("traceback", ...) for anything else; ("unnamed", ...) for an error
    that does not name the file."""
    from hal.errors import HalError
    from hfcosim.errors import HfcosimError

    limit = sys.getrecursionlimit()
    try:
        check(path, kind)
    except (HfcosimError, HalError) as exc:
        msg = str(exc)
        if "\n" in msg.strip():
            return "multiline", msg
        head = msg.split(": ", 1)[0]
        if path.name not in msg and not re.search(r"\S+\.(toml|fmu)\b", msg) and not Path(head).exists():
            return "unnamed", msg
        return "clean-error", msg
    except Exception as exc:  # noqa: BLE001 - that is what the test counts
        return "traceback", f"{type(exc).__name__}: {str(exc)[:200]}"
    finally:
        sys.setrecursionlimit(limit)
    return "accepted", ""
