"""Mutated configs: every shipped config (scenarios, HIL, sweeps) changed one thing at a time.

1,000 seeded variants (keys deleted and added, wrong types, NaN, inf, zero, negative, huge
and tiny numbers, garbage, long strings, path tricks, deep nesting) go through the loader,
the validator, the builder and the kind's or HIL plan's checks in this process.  Each must
end cleanly: accepted, or one ConfigError/HalError line naming the file.  A few accepted
variants run for real and must not write a non-finite value with exit status 0.
"""

import collections
import math
import random
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import _mutations as M  # noqa: E402

from hfcosim.config import read_toml  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
CASES = 1000


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    root = tmp_path_factory.mktemp("mut")
    shutil.copytree(CONFIGS, root / "configs")
    return root / "configs"


def test_every_mutation_ends_cleanly(tree):
    files = sorted(tree.rglob("*.toml"))
    kinds = {f: M.kind_of(f) for f in files}
    assert {"scenario", "hil", "sweep"} <= set(kinds.values())
    rng = random.Random(20261217)
    counts, bad, seen = collections.Counter(), [], set()
    for i in range(CASES):
        f = files[i % len(files)]
        seen.add(f)
        desc, doc = M.mutate(read_toml(f), rng)
        out = f.with_name(f"m{i}_{f.name}")
        M.write(doc, out)
        try:
            result, msg = M.outcome(out, kinds[f])
        finally:
            out.unlink()
        counts[result] += 1
        if result not in ("clean-error", "accepted"):
            bad.append(f"{f.name}: {desc}: {result}: {msg[:200]}")
    assert seen == set(files)
    assert not bad, f"{len(bad)} of {CASES} not clean ({dict(counts)}):\n" + "\n".join(bad[:20])
    assert counts["clean-error"] > CASES // 2  # the mutations do reach the checks


@pytest.mark.parametrize("mutation", [
    ("scenario", "name", "../../escaped"),
    ("scenario", "step", 1e-300),
    ("scenario", "stop_time", 1e12),
    ("scenario", "output_interval", 1e308),
    ("scenario", "name", "x" * 100_000),
])
def test_named_refusals(tree, mutation):
    table, key, value = mutation
    f = tree / "impedance_wall.toml"
    raw = read_toml(f)
    raw[table][key] = value
    out = f.with_name("named.toml")
    M.write(raw, out)
    result, msg = M.outcome(out, "scenario")
    assert result == "clean-error", msg
    assert f"{table}." in msg and len(msg) < 400


def test_nan_initial_of_a_delayed_connection_is_refused(tree):
    f = tree / "impedance_wall.toml"
    raw = read_toml(f)
    first = raw["wiring"]["connections"][0]
    src, dst = (p.strip() for p in first.split("->")) if isinstance(first, str) else (first["from"], first["to"])
    raw["wiring"]["connections"][0] = {"from": src, "to": dst, "delay": 1, "initial": math.nan}
    out = f.with_name("nan_initial.toml")
    M.write(raw, out)
    result, msg = M.outcome(out, "scenario")
    assert result == "clean-error" and "wiring.connections[0].initial" in msg, msg


def test_deep_nesting_is_one_line(tree):
    out = tree / "deep.toml"
    out.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    result, msg = M.outcome(out, "scenario")
    assert result == "clean-error" and "nest" in msg, msg


def test_sweep_key_replacing_a_table(tree):
    f = tree / "sweeps" / "wall_stiffness.toml"
    raw = read_toml(f)
    raw["sweep"]["parameters"] = {"components.wall": [1.0, 2.0]}
    out = f.with_name("replace_table.toml")
    M.write(raw, out)
    result, msg = M.outcome(out, "sweep")
    assert result == "clean-error" and "components.wall" in msg, msg


def test_huge_sweep_is_refused_before_planning(tree):
    f = tree / "sweeps" / "wall_stiffness.toml"
    raw = read_toml(f)
    raw["sweep"].update(mode="random", samples=10**7,
                        parameters={"components.wall.parameters.ke": {"low": 1.0, "high": 2.0}})
    out = f.with_name("huge.toml")
    M.write(raw, out)
    result, msg = M.outcome(out, "sweep")
    assert result == "clean-error" and "sweep.samples" in msg, msg


@pytest.mark.parametrize("key, value, expected", [
    ("frames", ["nonexistent"], "has no frame"),
    ("n_bits", 1000, "1000 bit flips in frames of 64 bits"),
    ("cycles", 10**9, "exceeds the run"),
    ("start_cycle", 10**9, "after the run"),
])
def test_fault_injection_is_checked_against_the_bus(tree, key, value, expected):
    f = tree / "hil" / "pric_case4_faults.toml"
    raw = read_toml(f)
    kind = "delay" if key == "cycles" else "corrupt"
    next(x for x in raw["faults"]["inject"] if x["kind"] == kind)[key] = value
    out = f.with_name(f"fault_{key}.toml")
    M.write(raw, out)
    result, msg = M.outcome(out, "hil")
    assert result == "clean-error" and expected in msg and f".{key}" in msg, msg


def test_accepted_variants_run_without_silent_non_finite_values(tree, tmp_path):
    """Accepted mutations of the impedance scenario, run for 0.2 s: exit 0 means no NaN or inf written."""
    import json

    from hfcosim.cosim.builder import load_config
    from hfcosim.errors import HfcosimError
    from hfcosim.experiments.run import run_scenario

    f = tree / "impedance_wall.toml"
    rng = random.Random(7)
    ran = 0
    for i in range(200):
        raw = read_toml(f)
        desc, doc = M.mutate(raw, rng)
        if isinstance(doc, str) or "scenario" not in doc or not isinstance(doc["scenario"], dict):
            continue
        doc["scenario"]["stop_time"] = 0.2
        out = f.with_name(f"run{i}.toml")
        M.write(doc, out)
        try:
            config = load_config(out)
        except Exception:  # noqa: BLE001 - refused variants are the other test's business
            continue
        finally:
            out.unlink()
        try:
            outcome = run_scenario(config, tmp_path / f"r{i}", plots=False)
        except HfcosimError:  # refused when built: a clean error, counted by the other test
            continue
        metrics = json.loads((tmp_path / f"r{i}" / "metrics.json").read_text())
        if outcome.status == "complete":
            text = (tmp_path / f"r{i}" / "results.csv").read_text().lower()
            assert "nan" not in text and "inf" not in text, desc
            bad = [k for k, v in metrics.items()
                   if v in ("nan", "inf", "-inf") and k not in metrics["undefined_metrics"]]
            assert not bad, (desc, bad)
        ran += 1
        if ran == 5:
            break
    assert ran == 5
