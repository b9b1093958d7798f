"""How each claim's measured value is computed from the runs' metrics (the ``measure`` of a :class:`Claim`),
and the derived bounds (:func:`force_passivity_bound`)."""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from .model import Measurement, _num
from .studies import (
    LINK_MASSES_KG, NOISE_FACTORS, PATH_DIRECTIONS_DEG, _MASS_ONLY, _SIGMA_F, _SIGMA_M, _mass_name, _noise_name,
    _path_name,
)

__all__ = ["force_passivity_bound", "noise_crossing"]


def force_passivity_bound(config: Mapping[str, Any]) -> float:
    """Largest static contact force compatible with ``E + S <= E0 + S0``, N.

    At rest in contact, E holds the impedance spring ``F^2 n^T Kd^-1 n / 2`` and the
    wall spring ``F^2 / (2 ke)``; with S >= 0 this gives
    ``F <= sqrt(2 (E0 + S0) / (n^T Kd^-1 n + 1/ke))`` whatever the model errors.  E0 = 0
    (start at rest on the impedance centre).

    Parameters
    ----------
    config : dict
        A resolved ch4 config with a wall.
    """
    comps = config["components"]
    wall = comps["wall"]["parameters"]
    nx, ny = float(wall["nx"]), float(wall["ny"])
    norm = math.hypot(nx, ny)
    nx, ny = nx / norm, ny / norm
    kd1, kd2 = comps["ctrl"]["Kd"]
    compliance = nx * nx / kd1 + ny * ny / kd2 + 1.0 / float(wall["ke"])
    return math.sqrt(2.0 * float(comps["ctrl"]["S0"]) / compliance)


# -- measures ----------------------------------------------------------------------

def _impedance_force(m):
    steady = _num(m, "impedance_wall", "steady_contact_force_N")
    pred = _num(m, "impedance_wall", "predicted_contact_force_N")
    rel = abs(steady - pred) / pred
    return Measurement(100 * rel, rel <= 0.01, details=f"steady {steady:.4f} N, springs in "
                       f"series {pred:.4f} N", numbers={
                           "steady_force": {"value": steady, "unit": "N"},
                           "predicted_force": {"value": pred, "unit": "N"}})


def _cog_filtered(name, limit_mm):
    def measure(m):
        f = 1e3 * _num(m, name, "cog_max_error_m")
        full = 1e3 * _num(m, name, "cog_max_error_full_run_m")
        raw = 1e3 * _num(m, name, "cog_max_error_raw_m")
        return Measurement(f, f <= limit_mm, details=(
            f"filtered after 1 s {f:.3f} mm; filtered over the full run {full:.3f} mm; raw "
            f"per-sample estimate after 1 s {raw:.2f} mm"), numbers={
            "filtered_full_run": {"value": full, "unit": "mm"},
            "raw_after_1s": {"value": raw, "unit": "mm"}})
    return measure


def noise_crossing(factors: Sequence[float], errors_mm: Sequence[float], limit_mm: float) -> float | None:
    """Noise factor at which the error meets ``limit_mm`` (log-log interpolation).

    Parameters
    ----------
    factors : sequence of float
        Noise factors, increasing.
    errors_mm : sequence of float
        Max error at each factor, mm.

    Returns
    -------
    float or None
        The largest factor with error <= limit, interpolated between the bracketing
        points; None if no factor meets it.
    """
    f, e = np.asarray(factors, float), np.asarray(errors_mm, float)
    ok = np.nonzero(e <= limit_mm)[0]
    if not len(ok):
        return None
    i = ok[-1]
    if i == len(f) - 1:
        return float(f[i])
    x0, x1, y0, y1 = map(math.log, (f[i], f[i + 1], e[i], e[i + 1]))
    if y1 == y0:
        return float(f[i])
    return float(math.exp(x0 + (math.log(limit_mm) - y0) * (x1 - x0) / (y1 - y0)))


def _noise_sweep(base):
    names = [_noise_name(base, f) for f in NOISE_FACTORS]
    return names


def _cog_raw(base, limit_mm):
    def measure(m):
        raw = 1e3 * _num(m, base, "cog_max_error_raw_m")
        factors = list(NOISE_FACTORS) + [1.0]
        errors = [1e3 * _num(m, n, "cog_max_error_raw_m") for n in _noise_sweep(base)] + [raw]
        cross = noise_crossing(factors, errors, limit_mm)
        numbers = {f"raw_at_x{f:g}": {"value": e, "unit": "mm"} for f, e in zip(factors, errors)}
        if cross is None:
            details = (f"the per-sample estimate exceeds {limit_mm:g} mm even at "
                       f"{NOISE_FACTORS[0]:g} x the chosen noise")
        else:
            numbers["sigma_force_at_limit"] = {"value": cross * _SIGMA_F, "unit": "N"}
            numbers["sigma_moment_at_limit"] = {"value": cross * _SIGMA_M, "unit": "N m"}
            details = (f"raw per-sample estimate at the chosen noise (sigma_F = {_SIGMA_F:g} N, "
                       f"sigma_M = {_SIGMA_M:g} N m); it meets {limit_mm:g} mm for sensor noise "
                       f"up to sigma_F = {cross * _SIGMA_F:.2g} N, sigma_M = "
                       f"{cross * _SIGMA_M:.2g} N m ({cross:.2g} x the chosen noise)")
        return Measurement(raw, raw <= limit_mm, corrected=cross is not None, details=details,
                           numbers=numbers)
    return measure


def _noise_free(m):
    names = ("ch3/single_u010", "ch3/single_u025", "ch3/dual")
    worst = max(1e3 * _num(m, n, "cog_max_error_noise_free_m") for n in names)
    return Measurement(worst, worst <= 1e-6, details="max over u = 0.10 m, u = 0.25 m and dual")


def _grows_with_u(m):
    a = 1e3 * _num(m, "ch3/single_u010", "contact_rms_error_raw_m")
    b = 1e3 * _num(m, "ch3/single_u025", "contact_rms_error_raw_m")
    return Measurement(100 * (b / a - 1), b > 1.2 * a, details=(
        f"raw contact-point RMS error {a:.3f} mm at u = 0.10 m, {b:.3f} mm at u = 0.25 m"),
        numbers={"u010": {"value": a, "unit": "mm"}, "u025": {"value": b, "unit": "mm"}})


def _pic_exact_force(m):
    f = _num(m, "ch4/pic_exact", "steady_contact_force_N")
    slow = _num(m, "ch4/pic_exact_slow", "steady_contact_force_N")
    bound = _num(m, "ch4/pic_exact", "force_passivity_bound_N")
    passive = bool(m["ch4/pic_exact"].get("passive"))
    within = passive and f <= bound * (1 + 1e-3) and slow <= bound * (1 + 1e-3)
    return Measurement(f, passive and abs(f - 1.0) <= 0.02, corrected=within and
                       slow >= 0.98 * bound, details=(
                           f"passive; passivity bound {bound:.4f} N; slow approach "
                           f"{slow:.4f} N"), numbers={
                           "passivity_bound": {"value": bound, "unit": "N"},
                           "slow_approach_force": {"value": slow, "unit": "N"}})


def _after_impact(m):
    f = _num(m, "ch4/pic_mass18", "max_contact_force_after_impact_N")
    peak = _num(m, "ch4/pic_mass18", "max_contact_force_N")
    exact_peak = _num(m, "ch4/pic_exact", "max_contact_force_N")
    exact_after = _num(m, "ch4/pic_exact", "max_contact_force_after_impact_N")
    return Measurement(f, f > 1.0, details=(
        f"peak with impact {peak:.2f} N, exact model {exact_peak:.2f} N (the wall-damping "
        f"spike); after impact the exact model reaches {exact_after:.3f} N"), numbers={
        "peak_with_impact": {"value": peak, "unit": "N"},
        "exact_model_peak_with_impact": {"value": exact_peak, "unit": "N"},
        "exact_model_after_impact": {"value": exact_after, "unit": "N"}})


def _passive(name, expect=True):
    def measure(m):
        margin = 1e3 * _num(m, name, "passivity_margin_J")
        tol = 1e3 * _num(m, name, "passivity_tolerance_J")
        passive = bool(m[name].get("passive"))
        return Measurement(margin, passive is expect, details=(
            f"max(E + S) - (E0 + S0) = {margin:.3g} mJ, tolerance {tol:.3g} mJ"),
            numbers={"tolerance": {"value": tol, "unit": "mJ"}})
    return measure


def _mass18_passivity(m):
    return _passive("ch4/pic_mass18", expect=False)(m)


def _rpic_force(m):
    f = _num(m, "ch4/rpic_mass18", "steady_contact_force_N")
    passive = bool(m["ch4/rpic_mass18"].get("passive"))
    return Measurement(f, passive and f <= 1.0 * (1 + 1e-3), details=f"passive = {passive}")


def _path_study(m):
    names = [_path_name(d) for d in PATH_DIRECTIONS_DEG]
    excess = [1e3 * _num(m, n, "passivity_margin_J") for n in names]
    lost = [not bool(m[n].get("passive")) for n in names]
    worst = max(excess)
    shown = 1e3 * _num(m, "ch4/case2_pic_errors_free", "passivity_margin_J")
    shown_lost = not bool(m["ch4/case2_pic_errors_free"].get("passive"))
    wall = 1e3 * _num(m, "ch4/case2_pic_errors", "passivity_margin_J")
    mass_only = 1e3 * _num(m, _MASS_ONLY, "passivity_margin_J")
    frac = sum(lost) / len(lost)
    return Measurement(shown, shown_lost, details=(
        f"scenario case2_pic_errors_free: excess {shown:.3g} mJ; path study: {sum(lost)} of "
        f"{len(lost)} directions lose passivity ({100 * frac:.0f} %), worst excess "
        f"{worst:.3g} mJ at {PATH_DIRECTIONS_DEG[int(np.argmax(excess))]} deg; with the mass "
        f"scaling alone (lg_hat = lg) the 300 deg path exceeds E0 + S0 by {mass_only:.3g} mJ; "
        f"the wall path of case2_pic_errors stays passive ({wall:.2g} mJ)"), numbers={
        "mass_scaling_only_excess_300deg": {"value": mass_only, "unit": "mJ"},
        "fraction_of_paths_losing_passivity": {"value": frac, "unit": "1"},
        "worst_excess": {"value": worst, "unit": "mJ"},
        "wall_path_excess": {"value": wall, "unit": "mJ"}})


def _rms_ratio(m):
    r4 = _num(m, "ch4/case4_pric_errors", "rms_error_to_reference_m")
    r2 = _num(m, "ch4/case2_pic_errors", "rms_error_to_reference_m")
    r3 = _num(m, "ch4/case3_rpic_errors", "rms_error_to_reference_m")
    ratio = min(r2, r3) / r4
    return Measurement(ratio, ratio >= 10.0, details=(
        f"RMS |x - x_r|: PRIC {1e3 * r4:.3g} mm, PIC {1e3 * r2:.3g} mm, RPIC {1e3 * r3:.3g} mm"))


def _below(name, key, bound, scale=1.0, strict=True):
    def measure(m):
        v = scale * _num(m, name, key)
        return Measurement(v, v < bound if strict else v <= bound)
    return measure


def _violation_zero(name):
    def measure(m):
        v = _num(m, name, "max_tension_violation_N")
        return Measurement(v, v == 0.0)
    return measure


def _gamma1_tensions(m):
    base = _violation_zero("ch5/gamma1")(m)
    adapted = _num(m, "ch5/gamma1", "gamma_adapted_steps")
    base.holds = base.holds and adapted == 0      # gamma really stayed 1
    parts, numbers = [], {}
    for mass in LINK_MASSES_KG:
        v = _num(m, _mass_name(mass), "max_tension_violation_N")
        parts.append(f"{mass:g} kg: {v:.3g} N")
        numbers[f"violation_links_{mass:g}kg"] = {"value": v, "unit": "N"}
    base.details = (f"gamma adapted in {adapted:.0f} steps; with gamma held at 1, max "
                    f"violation for link masses " + ", ".join(parts))
    base.numbers = numbers
    return base


def _gamma5_outside(m):
    iv = m["ch5/gamma5_fixed"].get("gamma_at_t0_interval") or {}
    highs = [v[1] for v in iv.values() if isinstance(v, (list, tuple))]
    if not highs:
        raise KeyError("ch5/gamma5_fixed: gamma_at_t0_interval missing")
    top = max(highs)
    return Measurement(top, top < 5.0, details="upper ends at t = 0: " + ", ".join(
        f"rule ({k}) {v[1]:.3g}" for k, v in iv.items() if isinstance(v, (list, tuple))))


def _gamma5_violated(m):
    v = _num(m, "ch5/gamma5_fixed", "max_tension_violation_N")
    return Measurement(v, v > 0.0)


def _rule_a(m):
    s = m["ch5/gamma5_rule_a"]
    v = _num(m, "ch5/gamma5_rule_a", "max_tension_violation_N")
    ce = s.get("first_violation")
    if v > 0 and isinstance(ce, dict) and ce.get("gamma_in_rule_interval"):
        details = (f"counterexample at t = {ce['t_s']:.3f} s, q = ({ce['q1']:.4f}, "
                   f"{ce['q2']:.4f}) rad, q_dot = ({ce['qd1']:.4f}, {ce['qd2']:.4f}) rad/s: "
                   f"gamma = {ce['gamma']:.4g} inside rule (a)'s interval "
                   f"[{ce['rule_interval'][0]:.4g}, {ce['rule_interval'][1]:.4g}] but the "
                   f"tensions leave [0, 5] N by {ce['violation_N']:.3g} N; the exact box "
                   f"interval there is {ce['box_interval']}")
        return Measurement(v, False, counterexample=ce, details=details)
    return Measurement(v, v == 0.0,
          details="no state found where rule (a) admits a violating gamma")


def _hil_faults(m):
    s = m["hil/pric_case4_faults"]
    injected = _num(m, "hil/pric_case4_faults", "faults_injected")
    within = _num(m, "hil/pric_case4_faults", "faults_detected_within_bound")
    safe = bool(s.get("safe_state_entered"))
    return Measurement(within, injected > 0 and within == injected and safe, details=(
        f"{within:.0f} of {injected:.0f} fault kinds detected within their bound; safe state "
        f"entered = {safe}"))


def _hil_effort(name):
    """The HIL claims of a rehearsal against its direct run (:mod:`hfcosim.hil.effort`).

    The value is the peak-command ratio HIL/direct of the worst actuator; the claim holds
    when every HIL claim of the run holds (peak ratio, chatter, positions, passivity).
    """
    def measure(m):
        s = m[name]
        figures = s.get("hil_claim_figures")
        if not isinstance(figures, dict) or "peak_effort" not in figures:
            raise KeyError(f"{name}: no HIL claim figures (was the direct run compared?)")
        parts, numbers = [], {}
        for key, fig in figures.items():
            value = fig.get("figure")
            state = "holds" if s.get(f"claim_hil_{key}") else "FAILED"
            shown = f"{value:.3g}" if isinstance(value, float) else str(value)
            parts.append(f"{key} {shown} {fig.get('unit', '')} (bound {fig.get('bound')}) {state}")
            if isinstance(value, float):
                numbers[key] = {"value": value, "unit": fig.get("unit", "")}
        peak = figures["peak_effort"]["figure"]
        if not isinstance(peak, (int, float)) or not math.isfinite(peak):
            raise ValueError(f"{name}: peak ratio {peak!r} is not a finite number")
        return Measurement(float(peak), bool(s.get("hil_claims_hold")), details="; ".join(parts),
                           numbers=numbers)
    return measure


# -- figures drawn from several runs ----------------------------------------------------
