"""Degenerate numbers are flagged where they happen, never written as NaN: a run without
contact, an object without weight (zero force at the sensors)."""

import math

import numpy as np

import hfcosim
from conftest import ROOT


def _silent(result):
    """Non-finite recorded signals, and non-finite metrics that undefined_metrics does not name."""
    bad = [n for n in result.names if not np.all(np.isfinite(result[n]))]
    named = set(result.metrics.get("undefined_metrics", ()))

    def walk(table, prefix=""):
        for key, value in table.items():
            if isinstance(value, dict):
                walk(value, f"{prefix}{key}.")
            elif isinstance(value, float) and not math.isfinite(value) and f"{prefix}{key}" not in named:
                bad.append(f"{prefix}{key}")
    walk(result.metrics)
    return bad


def test_no_contact_reports_zero_force_and_no_prediction_error(fmu_paths):
    s = hfcosim.load(ROOT / "configs" / "impedance_wall.toml").set("components.wall.parameters.c", 5.0)
    r = s.run(stop_time=1.0)
    assert r.status == "complete" and not _silent(r)
    assert r.metrics["steady_contact_force_N"] == 0.0 and r.metrics["max_contact_force_N"] == 0.0
    assert r.metrics["predicted_contact_force_N"] == 0.0
    assert "contact_force_relative_error" not in r.metrics      # undefined without contact: absent, not NaN


def test_zero_force_at_the_sensors_is_counted_with_its_first_time_and_reason(fmu_paths):
    s = hfcosim.load(ROOT / "configs" / "ch3" / "single_u010.toml")
    s.set("components.arms.parameters.object_mass", 0.0)
    r = s.run(stop_time=0.2)
    assert r.status == "complete" and not _silent(r)
    invalid = {k: v for k, v in r.metrics.items() if k.endswith(".invalid_samples")}
    assert invalid and all(v == len(r.time) for v in invalid.values()), invalid
    first = r.metrics["contact_ideal_R.first_invalid"]
    assert first["t"] == 0.0 and "no line of action" in first["reason"]
    # 0.2 s is inside the excluded first second: the after-1-s maxima are undefined and named
    assert {"cog_max_error_m", "cog_max_error_raw_m"} <= set(r.metrics["undefined_metrics"])
