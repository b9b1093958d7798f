"""The thesis' claims: one declared table that the report, the tests and the kinds share.

A :class:`Claim` is one statement of the thesis with: the scenario runs it reads, how
its measured value is computed from their metrics (``measure``), the claim's unit and
bound, the verdict this project expects with a one-line reason and the docs section
that derives it, and the figure that plots the claimed quantity with the bound drawn.

Verdicts (:data:`VERDICTS`), decided by :func:`verdict` from a :class:`Measurement`:

``reproduced``
    the statement holds as the thesis states it;
``reproduced under chosen conditions``
    it holds, but only with values the thesis does not give (listed in ``conditions``);
``thesis imprecise``
    the statement as written does not hold, a corrected statement or derived bound does;
``method gap``
    the method does not guarantee what is claimed: a counterexample state is reported;
``not reproduced``
    neither the statement nor a correction holds.

Scenario names are config paths relative to ``configs/`` without ``.toml``; the names
in :data:`VARIANTS` are derived runs (a shipped config with keys overridden), used by
the studies (path dependence of case (2), sensor-noise sweep of chapter 3, link-mass
sensitivity of chapter 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping

import numpy as np

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["VERDICTS", "REPRODUCED", "CHOSEN", "IMPRECISE", "GAP", "NOT_REPRODUCED",
           "Claim", "Measurement", "Variant", "CLAIMS", "VARIANTS", "verdict", "scenarios",
           "force_passivity_bound", "PATH_DIRECTIONS_DEG", "PATH_LENGTH_M", "NOISE_FACTORS",
           "LINK_MASSES_KG", "IMPACT_WINDOW_S", "evaluate"]

REPRODUCED = "reproduced"
CHOSEN = "reproduced under chosen conditions"
IMPRECISE = "thesis imprecise"
GAP = "method gap"
NOT_REPRODUCED = "not reproduced"

#: Every verdict and what it means (README, report legend).
VERDICTS = {
    REPRODUCED: "the statement holds as the thesis states it",
    CHOSEN: "it holds with values the thesis does not give; the conditions are listed",
    IMPRECISE: "the statement as written does not hold; the derived bound or corrected "
               "statement given beside it does",
    GAP: "the method does not guarantee what is claimed; a counterexample state is given",
    NOT_REPRODUCED: "neither the statement nor a correction holds",
}


@dataclass(frozen=True)
class Variant:
    """A derived run: a shipped config with keys overridden.

    Attributes
    ----------
    base : str
        Config name (relative to configs/, no suffix).
    overrides : tuple of (str, object)
        Dotted config keys and their values (``components.ctrl.duration``).
    drop : tuple of str
        Components left out, with every connection to or from them.
    plots : bool
        Whether the run writes its PNG plots.
    """

    base: str
    overrides: tuple[tuple[str, Any], ...] = ()
    drop: tuple[str, ...] = ()
    plots: bool = False


@dataclass
class Measurement:
    """What a claim measured.

    Attributes
    ----------
    value : float
        The measured value in the claim's unit.
    holds : bool
        The statement as the thesis states it (with the claim's bound).
    corrected : bool or None
        The corrected statement or derived bound holds (None: there is none).
    counterexample : dict or None
        A state that violates the claimed guarantee (method gaps).
    details : str
        One or two sentences with the other figures (raw, full run, study results).
    numbers : dict
        The other figures as numbers, for claims.json (``{name: {"value", "unit"}}``).
    """

    value: float
    holds: bool
    corrected: bool | None = None
    counterexample: dict[str, Any] | None = None
    details: str = ""
    numbers: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class Claim:
    """One claim of the thesis (see module doc).

    Attributes
    ----------
    id : str
        Stable identifier, e.g. ``"4.5.1-pic-exact-force"``.
    chapter, section : str
    statement : str
        What the thesis states.
    scenarios : tuple of str
        Runs it reads.
    measure : callable
        ``measure(metrics) -> Measurement`` with ``metrics[scenario] -> dict``.
    unit : str
        Unit of the measured value and the bound.
    bound : str
        The bound or expected value as stated (``"<= 0.2"``, ``"= 1 (within 2 %)"``).
    expected : str
        Expected verdict (one of :data:`VERDICTS`).
    reason : str
        One line: why that verdict.
    docs : str
        ``docs/page.md#anchor`` of the derivation.
    figure : str
        ``scenario/file.png`` (a run's plot) or ``claims/file.png`` (drawn by ``draw``).
    caption : str
        What to look at in the figure.
    conditions : tuple of str
        The chosen values the claim depends on (for ``reproduced under chosen conditions``).
    corrected_statement : str
        The derived bound or corrected statement (thesis imprecise).
    draw : callable or None
        ``draw(runs_dir, metrics, path)`` for a ``claims/`` figure.
    """

    id: str
    chapter: str
    section: str
    statement: str
    scenarios: tuple[str, ...]
    measure: Callable[[Mapping[str, Mapping[str, Any]]], Measurement]
    unit: str
    bound: str
    expected: str
    reason: str
    docs: str
    figure: str
    caption: str
    conditions: tuple[str, ...] = ()
    corrected_statement: str = ""
    draw: Callable[[Path, Mapping[str, Mapping[str, Any]], Path], Any] | None = None


def verdict(claim: Claim, m: Measurement) -> str:
    """The verdict of ``claim`` for measurement ``m`` (see module doc)."""
    if m.holds:
        return CHOSEN if claim.conditions else REPRODUCED
    if m.counterexample is not None:
        return GAP
    if m.corrected:
        return IMPRECISE
    return NOT_REPRODUCED


def _num(metrics, scenario, key):
    value = metrics[scenario].get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise KeyError(f"{scenario}: metric {key!r} missing or not a finite number")
    return float(value)


# -- chosen conditions and study settings ------------------------------------------

#: Length of the impact transient excluded when the force after impact is judged, s.
IMPACT_WINDOW_S = 0.05
#: Free-motion directions of the case (2) path study (24, every 15 degrees), deg.
PATH_DIRECTIONS_DEG = tuple(range(0, 360, 15))
#: Length of each free-motion centre path from the start (1, 1) m, m.  The largest round
#: length that keeps the path inside the reachable workspace (|x| < 2 m) in every direction.
PATH_LENGTH_M = 0.5
#: Centre speed of the case (2) scenario: 1.328 m in 8 s, m/s; the study keeps it.
_CASE2_SPEED = math.hypot(2.2666666666666666 - 1.0, 1.4 - 1.0) / 8.0
#: Factors on the chosen sensor noise (sigma_F = 0.05 N, sigma_M = 0.0025 N m).
NOISE_FACTORS = (0.01, 0.03, 0.1, 0.3)
_SIGMA_F, _SIGMA_M = 0.05, 0.0025
#: Link masses of the chapter-5 sensitivity (0.5 kg is the shipped choice), kg.
LINK_MASSES_KG = (0.5, 1.0, 2.0)


def _path_variant(deg):
    th = math.radians(deg)
    end = [1.0 + PATH_LENGTH_M * math.cos(th), 1.0 + PATH_LENGTH_M * math.sin(th)]
    return Variant("ch4/case2_pic_errors", (
        ("components.wall.parameters.c", 3.0),          # out of reach: free motion
        ("components.ctrl.centre_end", end),
        ("components.ctrl.duration", PATH_LENGTH_M / _CASE2_SPEED),
))


def _noise_variant(base, factor):
    keys = []
    for side in ("R", "L"):
        keys += [(f"components.sensor_{side}.sigma_force", _SIGMA_F * factor),
                 (f"components.sensor_{side}.sigma_moment", _SIGMA_M * factor)]
    # only the raw path: the sweep needs neither the noise-free nor the filtered chain
    drop = tuple(f"{c}_{side}" for c in ("ideal", "kf", "contact_ideal", "contact_kf")
                 for side in ("R", "L")) + ("cog_ideal", "cog_kf")
    return Variant(base, tuple(keys), drop)


def _mass_variant(mass):
    inertia = mass * 1.0 ** 2 / 12.0
    params = {"m1": mass, "m2": mass, "I1": inertia, "I2": inertia}
    keys = [(f"components.arm.parameters.{k}", v) for k, v in params.items()]
    keys += [(f"components.ctrl.model.{k}", v) for k, v in params.items()]
    # gamma held at 1 (the shipped rule (c) would adapt it where 1 is not admissible)
    keys.append(("components.ctrl.gamma_rule", "fixed"))
    return Variant("ch5/gamma1", tuple(keys))


def _path_name(deg):
    return f"studies/case2_paths/dir{deg:03d}"


def _noise_name(base, factor):
    return f"studies/ch3_noise/{base.split('/')[-1]}_x{factor:g}"


def _mass_name(mass):
    return f"studies/gamma1_mass/m{mass:g}kg"


#: The worst direction of the path study with the mass scaling alone (lg_hat = lg).
_MASS_ONLY = "studies/case2_paths/mass_only_dir300"

VARIANTS = {
    **{_path_name(d): _path_variant(d) for d in PATH_DIRECTIONS_DEG},
    _MASS_ONLY: Variant("ch4/case2_pic_errors", _path_variant(300).overrides
                        + (("components.ctrl.com_scale", 1.0),)),
    **{_noise_name(b, f): _noise_variant(b, f) for b in ("ch3/single_u010", "ch3/dual")
       for f in NOISE_FACTORS},
    **{_mass_name(m): _mass_variant(m) for m in LINK_MASSES_KG},
}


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


def noise_crossing(factors, errors_mm, limit_mm):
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


# -- figures drawn from several runs ----------------------------------------------------

def _columns(run_dir, names):
    """Columns of a run's results.csv: {name: array}."""
    path = run_dir / "results.csv"
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    idx = [header.index(n) for n in names]
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=idx, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def _force_since_contact(run_dir):
    c = _columns(run_dir, ["time", "wall.fx", "wall.fy"])
    f = np.hypot(c["wall.fx"], c["wall.fy"])
    touch = np.nonzero(f > 0)[0]
    t0 = c["time"][touch[0]] if len(touch) else 0.0
    return c["time"] - t0, f


def _draw_pic_force(runs, metrics, path):
    from ..plotting import plt, save
    bound = metrics["ch4/pic_exact"]["force_passivity_bound_N"]
    fig, ax = plt.subplots(figsize=(7.5, 4))
    for name, label in (("ch4/pic_exact", "fast approach (shipped: 4 s path)"),
                        ("ch4/pic_exact_slow", "slow approach (40 s path)")):
        t, f = _force_since_contact(runs / name)
        keep = t >= 0.0
        ax.plot(t[keep], f[keep], lw=1.2, label=f"{label}: steady "
                f"{metrics[name]['steady_contact_force_N']:.4f} N")
    ax.axhline(1.0, color="k", ls=":", lw=1, label="thesis: 1 N")
    ax.axhline(bound, color="r", ls="--", lw=1, label=f"passivity bound {bound:.4f} N")
    ax.set_ylim(0.0, 1.2)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlim(0.0, None)
    ax.set_xlabel("time since first contact (s, linear to 1 s, log beyond)")
    ax.set_ylabel("|contact force| (N)")
    ax.set_title("PIC, exact model (4.5.1): the force settles below the passivity bound\n"
                 "(impact spike above 1.2 N clipped)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3, which="both")
    save(fig, path)


def _draw_after_impact(runs, metrics, path):
    from ..plotting import plt, save
    fig, ax = plt.subplots(figsize=(7.5, 4))
    for name, label in (("ch4/pic_mass18", "m_hat = 1.8 m"), ("ch4/pic_exact", "exact model")):
        t, f = _force_since_contact(runs / name)
        keep = t >= -0.2
        ax.plot(t[keep], f[keep], lw=1.2, label=f"{label}: max after impact "
                f"{metrics[name]['max_contact_force_after_impact_N']:.3f} N, peak "
                f"{metrics[name]['max_contact_force_N']:.2f} N")
    ax.axvspan(0, IMPACT_WINDOW_S, color="0.85", label=f"impact window {IMPACT_WINDOW_S:g} s")
    ax.axhline(1.0, color="k", ls=":", lw=1, label="thesis: exceeds 1 N")
    ax.set_ylim(0.0, 1.5)
    ax.set_xlabel("time since first contact (s)")
    ax.set_ylabel("|contact force| (N)")
    ax.set_title("PIC with m_hat = 1.8 m (4.5.1): force after the impact spike (clipped)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    save(fig, path)


def _draw_path_study(runs, metrics, path):
    from ..plotting import plt, save
    names = [_path_name(d) for d in PATH_DIRECTIONS_DEG]
    excess = np.array([1e3 * metrics[n]["passivity_margin_J"] for n in names])
    lost = np.array([not metrics[n]["passive"] for n in names])
    tol = 1e3 * metrics[names[0]]["passivity_tolerance_J"]
    th = np.radians(PATH_DIRECTIONS_DEG)
    fig = plt.figure(figsize=(11, 4.6))
    ax = fig.add_subplot(1, 2, 1, projection="polar")
    ax.bar(th, np.maximum(excess, 0), width=np.radians(12), color=np.where(lost, "tab:red",
           "tab:blue"), alpha=0.8)
    ring = np.linspace(0, 2 * np.pi, 200)
    ax.plot(ring, np.full_like(ring, tol), "k--", lw=1)
    ax.set_title("excess max(E + S) - (E0 + S0) (mJ) by direction\nof the centre path; "
                 "dashed: tolerance", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.bar(PATH_DIRECTIONS_DEG, excess, width=12, color=np.where(lost, "tab:red", "tab:blue"))
    ax2.axhline(tol, color="k", ls="--", lw=1, label=f"tolerance {tol:.3g} mJ (1 % of E0 + S0)")
    ax2.axhline(0, color="k", lw=0.8)
    ax2.set_xlabel("direction of the free-motion centre path (deg, from +x)")
    ax2.set_ylabel("max(E + S) - (E0 + S0) (mJ)")
    ax2.set_title(f"case (2) model errors, {PATH_LENGTH_M:g} m paths from (1, 1) m: "
                  f"{lost.sum()} of {len(lost)} lose passivity (red)", fontsize=9)
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    save(fig, path)


def _draw_noise_sweep(runs, metrics, path):
    from ..plotting import plt, save
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for base, limit, colour in (("ch3/single_u010", 0.2, "tab:blue"), ("ch3/dual", 0.3,
                                                                      "tab:orange")):
        factors = list(NOISE_FACTORS) + [1.0]
        err = [1e3 * metrics[n]["cog_max_error_raw_m"] for n in _noise_sweep(base)]
        err.append(1e3 * metrics[base]["cog_max_error_raw_m"])
        sig = [f * _SIGMA_F for f in factors]
        ax.loglog(sig, err, "o-", color=colour, label=f"{base}: raw per-sample estimate")
        ax.axhline(limit, color=colour, ls="--", lw=1, label=f"thesis bound {limit:g} mm")
        cross = noise_crossing(factors, err, limit)
        if cross is not None:
            ax.plot([cross * _SIGMA_F], [limit], "kx", ms=9)
            ax.annotate(f"{cross * _SIGMA_F:.2g} N", (cross * _SIGMA_F, limit),
                        textcoords="offset points", xytext=(5, -14), fontsize=8)
        filt = 1e3 * metrics[base]["cog_max_error_m"]
        ax.plot([_SIGMA_F], [filt], "s", color=colour, mfc="none",
                label=f"{base}: Kalman-filtered (chosen tau)")
    ax.axvline(_SIGMA_F, color="0.5", ls=":", lw=1, label="chosen sigma_F = 0.05 N")
    ax.set_xlabel("sensor force noise sigma_F (N); sigma_M = sigma_F x 0.05 m")
    ax.set_ylabel("max CoG error after 1 s (mm)")
    ax.set_title("3.2.3: sensor noise at which the per-sample estimate meets the bound (x)",
                 fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    save(fig, path)


def _draw_mass(runs, metrics, path):
    from ..plotting import plt, save
    viol = []
    for mass in LINK_MASSES_KG:
        viol.append(metrics[_mass_name(mass)]["max_tension_violation_N"])
    fig, ax = plt.subplots(figsize=(6.5, 4))
    pos = np.arange(len(LINK_MASSES_KG))
    ax.bar(pos, viol, color=["tab:green" if v == 0 else "tab:red" for v in viol])
    for p, v in zip(pos, viol):
        ax.annotate(f"{v:.3g} N", (p, v), textcoords="offset points", xytext=(0, 3),
                    ha="center", fontsize=9)
    ax.set_yscale("symlog", linthresh=0.01)
    ax.axhline(0.0, color="k", lw=1, label="claim: no violation (0 N)")
    ax.set_xticks(pos, [f"{m:g} kg" + (" (shipped)" if m == 0.5 else "") for m in LINK_MASSES_KG])
    ax.set_xlabel("mass of each link (Table 5.1 lost; I = m L^2 / 12)")
    ax.set_ylabel("max tension violation of [0, 5] N (N, symlog)")
    ax.set_title("gamma = 1 held fixed (5.4): tension limits against the lost link masses",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3, axis="y")
    save(fig, path)


def _draw_rms(runs, metrics, path):
    from ..plotting import plt, save
    names = ("ch4/case2_pic_errors", "ch4/case3_rpic_errors", "ch4/case4_pric_errors")
    rms = [1e3 * metrics[n]["rms_error_to_reference_m"] for n in names]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.bar(["(2) PIC", "(3) RPIC", "(4) PRIC"], rms, color=["tab:red", "tab:orange", "tab:green"])
    ax.axhline(rms[2] * 10, color="k", ls="--", lw=1, label="10 x PRIC")
    ax.set_yscale("log")
    ax.set_ylabel("RMS |x - x_r| (mm, log)")
    ax.set_title("4.5.2: distance to the ideal impedance response, cases (2)-(4)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y", which="both")
    save(fig, path)


def _draw_u(runs, metrics, path):
    from ..plotting import plt, save
    vals = [1e3 * metrics[n]["contact_rms_error_raw_m"] for n in ("ch3/single_u010",
                                                                  "ch3/single_u025")]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.bar(["u = 0.10 m", "u = 0.25 m"], vals, color="tab:blue")
    ax.axhline(1.2 * vals[0], color="k", ls="--", lw=1, label="+20 % of u = 0.10 m")
    ax.set_ylabel("raw contact-point RMS error (mm)")
    ax.set_title("3.3: the estimation error grows with the contact distance u", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    save(fig, path)


def _draw_noise_free(runs, metrics, path):
    from ..plotting import plt, save
    names = ("ch3/single_u010", "ch3/single_u025", "ch3/dual")
    vals = [max(1e3 * metrics[n]["cog_max_error_noise_free_m"], 1e-16) for n in names]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.bar([n.split("/")[1] for n in names], vals, color="tab:blue")
    ax.axhline(1e-6, color="r", ls="--", lw=1, label="bound 1e-6 mm (1e-9 m)")
    ax.set_yscale("log")
    ax.set_ylim(1e-17, 1e-3)
    ax.set_ylabel("max CoG error, noise-free, whole run (mm, log)")
    ax.set_title("3.2: with ideal sensors the estimate is exact", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y", which="both")
    save(fig, path)


def _draw_faults(runs, metrics, path):
    from ..plotting import plt, save
    faults = metrics["hil/pric_case4_faults"].get("faults", [])
    kinds = [f"{f['kind']} ({f['device']})" for f in faults]
    lat = [f.get("detection_latency_cycles", np.nan) for f in faults]
    bnd = [f.get("detection_bound_cycles", np.nan) for f in faults]
    fig, ax = plt.subplots(figsize=(7.5, 4))
    pos = np.arange(len(kinds))
    ax.bar(pos - 0.2, lat, width=0.4, label="detection latency")
    ax.bar(pos + 0.2, bnd, width=0.4, color="0.6", label="bound")
    ax.set_xticks(pos, kinds, rotation=20, fontsize=8)
    ax.set_ylabel("control cycles (1 ms each)")
    ax.set_title("HIL fault rehearsal: detection latency against its bound", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    save(fig, path)


#: Docs sections that derive the verdicts.
_DOC_LINK_MASS = "docs/cable_pvfc.md#link-mass"
_DOC_CH5_RESULTS = "docs/cable_pvfc.md#results-measured-this-implementation"
_DOC_RULE_A = "docs/cable_pvfc.md#rule-a"
_DOC_CH3_RESULTS = "docs/cog_estimation.md#6-results-seeded-configsch3toml-as-shipped"
_DOC_NOISE_SWEEP = "docs/cog_estimation.md#noise-sweep"
_DOC_CH3_BOUNDS = "docs/cog_estimation.md#the-323-bounds-and-their-conditions"
_DOC_FORCE_BOUND = "docs/passivity.md#3-the-passivity-bound-of-the-static-contact-force"
_DOC_RPIC = "docs/passivity.md#4-rpic-the-torque-and-the-premise-43"
_DOC_PRIC = "docs/passivity.md#5-pric-reference-model-observer-discretisation-integrator-44"
_DOC_PVFC = "docs/passivity.md#6-pvfc-413-4113-and-the-velocity-field-22"
_DOC_CH4_RESULTS = "docs/passivity.md#7-scenarios-and-results"
_DOC_CASE2 = "docs/passivity.md#case-2-path-dependence-452"
_DOC_PIC_MASS18 = "docs/passivity.md#pic-with-m_hat--18-m-the-force-exceeds-1-n-451"
_DOC_PIC_EXACT = "docs/passivity.md#pic-with-the-exact-model-the-force-converges-to-1-n-451"

# -- the claims ---------------------------------------------------------------------------

_CH3_CONDITIONS = ("sensor noise sigma_F = 0.05 N, sigma_M = 0.0025 N m plus quantisation "
                   "(not in the thesis)",
                   "Kalman filter, time constant 0.2 s (the thesis uses the per-sample estimate)",
                   "error window from 1 s on (not in the thesis)")

CLAIMS = [
    Claim("2.4-impedance-force", "Foundation", "2.4.1-2.4.2",
          "Impedance control with an exact model: the contact force settles to the impedance "
          "and wall springs in series", ("impedance_wall",), _impedance_force, "%",
          "<= 1 (relative error)", REPRODUCED,
          "the steady force equals the series-spring prediction",
          _DOC_FORCE_BOUND,
          "impedance_wall/contact_force.png",
          "the force settles on the dashed prediction"),
    # -- chapter 3 --------------------------------------------------------------
    Claim("3.2.3-single-u010", "Chapter 3", "3.2.3",
          "Single contact (u = 0.10 m): maximum CoG error of each component 0.2 mm",
          ("ch3/single_u010",), _cog_filtered("ch3/single_u010", 0.2), "mm", "<= 0.2", CHOSEN,
          "holds only with the chosen noise, the Kalman filter and the 1 s window",
          _DOC_CH3_BOUNDS, "ch3/single_u010/cog.png",
          "bottom: filtered error inside the red 0.2 mm lines after the grey 1 s mark; middle: "
          "the raw per-sample error", conditions=_CH3_CONDITIONS),
    Claim("3.2.3-single-u025", "Chapter 3", "3.2.3",
          "Single contact (u = 0.25 m): maximum CoG error of each component 0.2 mm",
          ("ch3/single_u025",), _cog_filtered("ch3/single_u025", 0.2), "mm", "<= 0.2", CHOSEN,
          "as u = 0.10 m; the max is the z error from the load ratio, which does not depend "
          "on u, so both single-contact values are equal", _DOC_CH3_BOUNDS,
          "ch3/single_u025/cog.png", "as for u = 0.10 m", conditions=_CH3_CONDITIONS),
    Claim("3.2.3-dual", "Chapter 3", "3.2.3",
          "Dual contact: maximum CoG error of each component 0.3 mm", ("ch3/dual",),
          _cog_filtered("ch3/dual", 0.3), "mm", "<= 0.3", CHOSEN,
          "holds only with the chosen noise, the Kalman filter and the 1 s window",
          _DOC_CH3_BOUNDS, "ch3/dual/cog.png",
          "bottom: filtered error inside the red 0.3 mm lines after 1 s",
          conditions=_CH3_CONDITIONS),
    Claim("3.2.3-single-raw", "Chapter 3", "3.2.3",
          "Single contact, the thesis' per-sample estimate (no filter): maximum CoG error "
          "0.2 mm", ("ch3/single_u010",) + tuple(_noise_sweep("ch3/single_u010")),
          _cog_raw("ch3/single_u010", 0.2), "mm", "<= 0.2", IMPRECISE,
          "the thesis gives no noise level: the bound holds only below the sensor noise "
          "found by the sweep", _DOC_NOISE_SWEEP,
          "claims/ch3_noise_sweep.png",
          "the raw error falls with the noise; x marks where it meets the dashed bound",
          corrected_statement="the per-sample estimate meets 0.2 mm only for sensor noise "
                              "at or below the sigma_F given in the measured column",
          draw=_draw_noise_sweep),
    Claim("3.2.3-dual-raw", "Chapter 3", "3.2.3",
          "Dual contact, the thesis' per-sample estimate (no filter): maximum CoG error "
          "0.3 mm", ("ch3/dual",) + tuple(_noise_sweep("ch3/dual")),
          _cog_raw("ch3/dual", 0.3), "mm", "<= 0.3", IMPRECISE,
          "the thesis gives no noise level: the bound holds only below the sensor noise "
          "found by the sweep", _DOC_NOISE_SWEEP,
          "claims/ch3_noise_sweep.png",
          "the raw error falls with the noise; x marks where it meets the dashed bound",
          corrected_statement="the per-sample estimate meets 0.3 mm only for sensor noise "
                              "at or below the sigma_F given in the measured column",
          draw=_draw_noise_sweep),
    Claim("3.2-noise-free-exact", "Chapter 3", "3.2",
          "Without sensor noise the CoG estimate is exact",
          ("ch3/single_u010", "ch3/single_u025", "ch3/dual"), _noise_free, "mm", "<= 1e-6",
          REPRODUCED, "the estimator inverts the equilibrium exactly",
          _DOC_CH3_RESULTS, "claims/ch3_noise_free.png",
          "every bar far below the dashed 1e-6 mm line", draw=_draw_noise_free),
    Claim("3.3-grows-with-u", "Chapter 3", "3.3",
          "The estimation error grows with the contact distance u",
          ("ch3/single_u010", "ch3/single_u025"), _grows_with_u, "%", "> 20 (growth)",
          REPRODUCED, "the contact point along the arm is less certain further out",
          _DOC_CH3_RESULTS, "claims/ch3_contact_vs_u.png",
          "the u = 0.25 m bar is above the +20 % line", draw=_draw_u),
    # -- chapter 4 --------------------------------------------------------------
    Claim("4.5.1-pic-exact-force", "Chapter 4", "4.5.1, Figs. 4.5-4.7",
          "PIC with the exact model is passive and the contact force converges to 1 N",
          ("ch4/pic_exact", "ch4/pic_exact_slow"), _pic_exact_force, "N",
          "= 1 (within 2 %, our tolerance)", IMPRECISE,
          "passivity caps the static force at sqrt(2 (E0 + S0) / (1/kd + 1/ke)) = 0.968 N < "
          "1 N; a slow approach reaches the bound",
          _DOC_PIC_EXACT,
          "claims/pic_exact_force.png",
          "both runs settle below the red passivity bound; the slow one reaches it",
          corrected_statement="the force converges to at most the passivity bound "
                              "sqrt(2 (E0 + S0) / (1/kd + 1/ke)); slow approaches reach it",
          draw=_draw_pic_force),
    Claim("4.5.1-pic-mass18-passivity", "Chapter 4", "4.5.1, Figs. 4.8-4.10",
          "PIC with m_hat = 1.8 m loses passivity", ("ch4/pic_mass18",), _mass18_passivity,
          "mJ", "> tolerance (excess of E + S)", REPRODUCED,
          "a heavier model supplies energy through the model-error force",
          _DOC_CH4_RESULTS, "ch4/pic_mass18/energy.png",
          "E + S rises above the dashed E0 + S0"),
    Claim("4.5.1-pic-mass18-force", "Chapter 4", "4.5.1, Figs. 4.8-4.10",
          "PIC with m_hat = 1.8 m: the contact force exceeds 1 N (judged after the impact)",
          ("ch4/pic_mass18", "ch4/pic_exact"), _after_impact, "N", "> 1", NOT_REPRODUCED,
          "after the 0.05 s impact window the force stays below 1 N; the peak is the "
          "wall-damping spike the exact model shows too",
          _DOC_PIC_MASS18,
          "claims/pic_mass18_after_impact.png",
          "right of the grey impact window neither curve crosses the 1 N line",
          draw=_draw_after_impact),
    Claim("4.5.1-rpic-mass18", "Chapter 4", "4.5.1, Figs. 4.11-4.13",
          "RPIC with m_hat = 1.8 m is passive and the force settles at or below 1 N",
          ("ch4/rpic_mass18",), _rpic_force, "N", "<= 1", REPRODUCED,
          "the premise M - J^T Md J > 0 holds for the chosen arm",
          _DOC_RPIC,
          "ch4/rpic_mass18/contact_force.png", "the force settles below the 1 N line"),
    Claim("4.5.2-case1", "Chapter 4", "4.5.2", "Case (1), PIC with the exact model: passive",
          ("ch4/case1_pic_exact",), _passive("ch4/case1_pic_exact"), "mJ",
          "<= tolerance (excess of E + S)", REPRODUCED, "exact model, no model-error force",
          _DOC_CH4_RESULTS, "ch4/case1_pic_exact/energy.png",
          "E + S never above the dashed E0 + S0"),
    Claim("4.5.2-case2", "Chapter 4", "4.5.2",
          "Case (2), PIC with model errors (m_hat = 0.5 m, lg_hat = 0.5 lg): passivity is lost",
          ("ch4/case2_pic_errors_free", "ch4/case2_pic_errors", _MASS_ONLY)
          + tuple(_path_name(d) for d in PATH_DIRECTIONS_DEG), _path_study, "mJ",
          "> tolerance (excess of E + S)", CHOSEN,
          "the loss depends on the (lost) path: the wall path hides it, free motions in "
          "downward directions show it", _DOC_CASE2,
          "claims/case2_path_study.png",
          "red bars: directions whose excess is above the dashed tolerance",
          conditions=("centre path: 0.5 m free motion at 300 deg (the worst direction of the "
                      "study) instead of the thesis' lost path",
                      "wall moved out of reach (c = 3 m)"),
          draw=_draw_path_study),
    Claim("4.5.2-case3", "Chapter 4", "4.5.2", "Case (3), RPIC with model errors: passive",
          ("ch4/case3_rpic_errors",), _passive("ch4/case3_rpic_errors"), "mJ",
          "<= tolerance (excess of E + S)", REPRODUCED, "the RPIC premise holds",
          _DOC_RPIC, "ch4/case3_rpic_errors/energy.png",
          "E + S never above the dashed E0 + S0"),
    Claim("4.5.2-case4", "Chapter 4", "4.5.2", "Case (4), PRIC with model errors: passive",
          ("ch4/case4_pric_errors",), _passive("ch4/case4_pric_errors"), "mJ",
          "<= tolerance (excess of E + S)", REPRODUCED, "the observer removes the model-error "
          "force", _DOC_PRIC, "ch4/case4_pric_errors/energy.png",
          "E + S never above the dashed E0 + S0"),
    Claim("4.5.2-rms-ratio", "Chapter 4", "4.5.2, Figs. 4.14-4.18",
          "Case (4), PRIC follows the ideal impedance response far better than cases (2), (3)",
          ("ch4/case2_pic_errors", "ch4/case3_rpic_errors", "ch4/case4_pric_errors"),
          _rms_ratio, "x", ">= 10 (ratio of RMS |x - x_r|)", REPRODUCED,
          "the observer cancels the model errors", _DOC_PRIC,
          "claims/case234_rms.png", "the PIC and RPIC bars are above the dashed 10 x PRIC line",
          draw=_draw_rms),
    Claim("4.1.3-pvfc-energy", "Chapter 4", "4.1.3",
          "PVFC free motion with the exact model: the augmented kinetic energy is constant",
          ("ch4/pvfc_circle",), _below("ch4/pvfc_circle", "augmented_energy_drift_rel", 1e-4),
          "1", "< 1e-4 (relative drift over 20 s)", REPRODUCED,
          "the velocity field only rotates the velocity", _DOC_PVFC,
          "ch4/pvfc_circle/energy_drift.png", "the relative drift stays under the dashed 1e-4"),
    Claim("4.1.3-pvfc-contour", "Chapter 4", "2.2, 4.1.3",
          "PVFC free motion: the arm converges to the contour", ("ch4/pvfc_circle",),
          _below("ch4/pvfc_circle", "contour_error_final_m", 1.0, scale=1e3), "mm",
          "< 1 after 5 s", REPRODUCED, "the field's normal term pulls onto the circle",
          _DOC_PVFC, "ch4/pvfc_circle/contour_error.png",
          "the error falls under the dashed 1 mm line"),
    Claim("4.1.3-pvfc-wall", "Chapter 4", "4.1.3",
          "PVFC with a wall: the kinetic energy never exceeds its initial value",
          ("ch4/pvfc_wall",), _passive("ch4/pvfc_wall"), "mJ", "<= tolerance", REPRODUCED,
          "the wall only takes energy", _DOC_PVFC,
          "ch4/pvfc_wall/energy.png",
          "the augmented energy never above the dashed initial value"),
    # -- chapter 5 ---------------------------------------------------------------
    Claim("5.4-gamma1-tensions", "Chapter 5", "5.4, Fig. 5.9",
          "gamma = 1: every tension stays in [0, 5] N", ("ch5/gamma1",)
          + tuple(_mass_name(x) for x in LINK_MASSES_KG), _gamma1_tensions, "N",
          "= 0 (max violation)", CHOSEN,
          "holds for the chosen 0.5 kg links; heavier links violate the limits",
          _DOC_LINK_MASS, "claims/gamma1_link_mass.png",
          "only the shipped 0.5 kg bar is at 0 N",
          conditions=("link masses m1 = m2 = 0.5 kg (Table 5.1 lost)",), draw=_draw_mass),
    Claim("5.4-gamma1-contour", "Chapter 5", "5.4, Fig. 5.6",
          "gamma = 1: the arm tracks the circle", ("ch5/gamma1",),
          _below("ch5/gamma1", "contour_error_final_m", 5.0, scale=1e3), "mm",
          "< 5 (max over the last 1 s)", REPRODUCED, "PVFC converges to the field's contour",
          _DOC_CH5_RESULTS, "ch5/gamma1/contour_error.png",
          "the error is under the dashed 5 mm line at the end"),
    Claim("5.4-gamma5-outside", "Chapter 5", "5.4, Figs. 5.7-5.8",
          "gamma = 5 lies outside the admissible interval at t = 0", ("ch5/gamma5_fixed",),
          _gamma5_outside, "1", "< 5 (upper end of every rule's interval)", REPRODUCED,
          "the tension box admits only gamma < 2.5 there", _DOC_CH5_RESULTS,
          "ch5/gamma5_fixed/gamma_bounds.png",
          "right panel: the red nominal line is above every upper bound at t = 0"),
    Claim("5.4-gamma5-forced", "Chapter 5", "5.4, Fig. 5.10",
          "gamma = 5 forced: the tension limits are violated", ("ch5/gamma5_fixed",),
          _gamma5_violated, "N", "> 0 (max violation)", REPRODUCED, "gamma outside the interval",
          _DOC_CH5_RESULTS, "ch5/gamma5_fixed/tensions.png",
          "tensions cross the dashed limits"),
    Claim("5.3.3-rule-a", "Chapter 5", "5.3.3, (5.3.21)",
          "gamma adapted by the range (5.3.21) (rule (a)) keeps the tensions within the limits",
          ("ch5/gamma5_rule_a",), _rule_a, "N", "= 0 (max violation)", GAP,
          "(5.3.21) is only necessary for the ball, and the ball is only an inner set of the "
          "tension box", _DOC_RULE_A, "ch5/gamma5_rule_a/counterexample.png",
          "at the marked state gamma is inside rule (a)'s band but the tensions leave [0, 5] N"),
    Claim("5.3.3-rule-b", "Chapter 5", "5.3.3",
          "gamma adapted by the exact ball interval (rule (b)) keeps the tensions within the "
          "limits", ("ch5/gamma5_rule_b",), _violation_zero("ch5/gamma5_rule_b"), "N",
          "= 0 (max violation)", REPRODUCED, "the ball lies inside the box",
          _DOC_CH5_RESULTS, "ch5/gamma5_rule_b/tensions.png",
          "every tension inside the dashed limits"),
    Claim("5.3.3-rule-c", "Chapter 5", "5.3.3",
          "gamma adapted by the exact box interval (rule (c)) keeps the tensions within the "
          "limits", ("ch5/gamma5_rule_c",), _violation_zero("ch5/gamma5_rule_c"), "N",
          "= 0 (max violation)", REPRODUCED, "the interval is exact for the box",
          _DOC_CH5_RESULTS, "ch5/gamma5_rule_c/tensions.png",
          "every tension inside the dashed limits"),
    Claim("5.4-wall", "Chapter 5", "5.4, Fig. 5.13",
          "Wall x + y = 1: the augmented kinetic energy never exceeds its initial value",
          ("ch5/gamma1_wall",), _passive("ch5/gamma1_wall"), "mJ", "<= tolerance", REPRODUCED,
          "the wall only takes energy", _DOC_CH5_RESULTS,
          "ch5/gamma1_wall/energy.png", "the black curve never above the dashed initial value"),
    # -- hardware-in-the-loop rehearsals (lockstep, in-process CAN bus) -----------------
    Claim("hil-pric-case4", "HIL", "4.5.2 over CAN",
          "PRIC case (4) over classic CAN (quantised frames) stays passive",
          ("hil/pric_case4",), _passive("hil/pric_case4"), "mJ", "<= tolerance", REPRODUCED,
          "frame quantisation adds less than the tolerance", "docs/hil.md",
          "hil/pric_case4/energy.png", "E + S never above the dashed E0 + S0"),
    Claim("hil-faults", "HIL", "rehearsal",
          "PRIC case (4) with injected faults: every fault detected within its bound, safe "
          "state entered", ("hil/pric_case4_faults",), _hil_faults, "fault kinds",
          "= injected (6)", REPRODUCED, "each fault kind has a detector", "docs/hil.md",
          "claims/hil_faults.png", "every latency bar at or below its grey bound",
          draw=_draw_faults),
    Claim("hil-cable-gamma1", "HIL", "5.4 over CAN FD",
          "Cable PVFC gamma = 1 over CAN FD: every tension within [0, 5] N",
          ("hil/cable_gamma1_fd",), _violation_zero("hil/cable_gamma1_fd"), "N",
          "= 0 (max violation)", CHOSEN, "as the co-simulation, for the chosen 0.5 kg links",
          _DOC_LINK_MASS, "hil/cable_gamma1_fd/tensions.png",
          "every tension inside the dashed limits",
          conditions=("link masses m1 = m2 = 0.5 kg (Table 5.1 lost)",)),
    Claim("hil-cog-single", "HIL", "3.2.3 over CAN",
          "CoG estimation from the CAN F/T sensors, single contact: maximum error 0.2 mm",
          ("hil/cog_single",), _cog_filtered("hil/cog_single", 0.2), "mm", "<= 0.2", CHOSEN,
          "as the co-simulation, with the chosen noise, filter and window",
          _DOC_CH3_BOUNDS, "hil/cog_single/cog.png",
          "bottom: filtered error inside the red lines after 1 s", conditions=_CH3_CONDITIONS),
]


def scenarios(claims: Iterable[Claim] | None = None) -> list[str]:
    """Every run the claims need, in first-use order."""
    needed = []
    for claim in claims if claims is not None else CLAIMS:
        for s in claim.scenarios:
            if s not in needed:
                needed.append(s)
    return needed


def evaluate(claim: Claim, metrics: Mapping[str, Mapping[str, Any]],
             errors: Mapping[str, str] | None = None) -> dict[str, Any]:
    """One claim's row: measured value, bound, unit, verdict and expectation.

    A claim whose runs are missing, or whose metrics are missing or not finite, gets
    ``value = None`` and the verdict ``not reproduced`` with the reason in ``details``.

    Returns
    -------
    dict
        JSON-ready (numbers as numbers).
    """
    errors = errors or {}
    absent = [s for s in claim.scenarios if s not in metrics]
    row = {"id": claim.id, "chapter": claim.chapter, "section": claim.section,
           "statement": claim.statement, "scenarios": list(claim.scenarios),
           "unit": claim.unit, "bound": claim.bound, "expected": claim.expected,
           "reason": claim.reason, "docs": claim.docs, "figure": claim.figure,
           "caption": claim.caption, "conditions": list(claim.conditions),
           "corrected_statement": claim.corrected_statement}
    if absent:
        m = None
        row["details"] = "not run: " + "; ".join(f"{s}: {errors.get(s, 'no metrics')}"
                                                 for s in absent)
    else:
        try:
            m = claim.measure(metrics)
            row["details"] = m.details
        except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
            m = None
            row["details"] = f"cannot evaluate: {exc}"
    if m is None:
        row.update(value=None, holds=False, verdict=NOT_REPRODUCED, numbers={},
                   counterexample=None)
    else:
        value = float(m.value)
        row.update(value=value if math.isfinite(value) else None, holds=bool(m.holds),
                   verdict=verdict(claim, m), numbers=m.numbers,
                   counterexample=m.counterexample)
    row["as_expected"] = row["verdict"] == claim.expected
    return row
