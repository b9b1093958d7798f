"""Speed of the single-contact estimate: closed form vs a constrained optimiser.

Measures microseconds per estimate of :func:`hfcosim.estimation.estimate_contact`
(closed form, plain Python floats; the shipped implementation) on 1000 seeded random
inputs, of the same closed form written with numpy 3-vectors, and of scipy's SLSQP on
problem (3.1.6) on the first 100 of those inputs.  Not a test: it prints a table and
writes JSON (to stdout, or to the path given with ``--json``).

Usage::

    python benchmarks/bench_estimation.py [--json results.json] [--repeat 5]
"""

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.optimize import minimize

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hfcosim.estimation import estimate_contact  # noqa: E402

TARGET_RATIO = 100.0
TARGET_US = 20.0


def make_inputs(n, seed=12345):
    """Random (force N, moment N m, radius m) mixing lines that hit and miss the cylinder."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        r = rng.uniform(0.03, 0.1)
        if i % 2 == 0:  # contact on the surface, force pushing in, moment noise
            phi = rng.uniform(0, 2 * np.pi)
            p = np.array([r * np.cos(phi), r * np.sin(phi), rng.uniform(-0.3, 0.3)])
            radial = np.array([np.cos(phi), np.sin(phi), 0.0])
            f = rng.uniform(1, 20) * (-rng.uniform(0.2, 1) * radial + rng.normal(scale=0.5, size=3))
        else:  # force applied outside the cylinder
            phi = rng.uniform(0, 2 * np.pi)
            rho = rng.uniform(1.2, 4.0) * r
            p = np.array([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(-0.3, 0.3)])
            f = rng.normal(scale=10.0, size=3)
        m = np.cross(p, f) + rng.normal(scale=0.05 * r * np.linalg.norm(f), size=3)
        out.append((f, m, r))
    return out


def closed_form_numpy(force, moment, radius, min_force=1e-6, axial_tol=1e-9):
    """The same closed form as estimate_contact, written with numpy 3-vectors.

    Returns (point, case) or None for degenerate input (same checks as the shipped one).
    """
    f = np.asarray(force, dtype=float)
    m = np.asarray(moment, dtype=float)
    if f.shape != (3,) or m.shape != (3,) or not (np.isfinite(f).all() and np.isfinite(m).all()):
        return None
    if not (np.isfinite(radius) and radius > 0):
        return None
    ff = f @ f
    sf = f.copy()
    sf[2] = 0.0
    sf2 = sf @ sf
    if not np.sqrt(ff) > min_force or sf2 <= axial_tol**2 * ff:
        return None
    a = np.cross(f, m) / ff
    h = a - ((a @ sf) / sf2) * f
    sh = h.copy()
    sh[2] = 0.0
    d2 = sh @ sh
    if d2 <= radius * radius:
        return h - np.sqrt((radius * radius - d2) / sf2) * f, "line-intersects"
    p = (radius / np.sqrt(d2)) * sh
    p[2] = h[2]
    return p, "closest"


def optimiser(force, moment, radius):
    """SLSQP on (3.1.6) in scaled units, one start: the radial projection of F x M/|F|^2."""
    fn = np.linalg.norm(force)
    fh, mh = force / fn, moment / (fn * radius)
    gh = fh[:2] / np.linalg.norm(fh[:2])
    a = np.cross(fh, mh)
    x0 = np.array([a[0], a[1], a[2]])
    rho = np.hypot(a[0], a[1])
    x0[:2] = a[:2] / rho if rho > 1e-9 else -gh

    def fun(x):
        e = np.cross(fh, x) + mh
        return e @ e

    def jac(x):
        return -2.0 * np.cross(fh, np.cross(fh, x) + mh)

    cons = [
        {"type": "eq", "fun": lambda x: x[0] ** 2 + x[1] ** 2 - 1.0,
         "jac": lambda x: np.array([2 * x[0], 2 * x[1], 0.0])},
        {"type": "ineq", "fun": lambda x: -(x[0] * gh[0] + x[1] * gh[1]),
         "jac": lambda x: np.array([-gh[0], -gh[1], 0.0])},
    ]
    res = minimize(fun, x0, jac=jac, constraints=cons, method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
    return res.x * radius


def best_time(fn, inputs, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for f, m, r in inputs:
            fn(f, m, r)
        best = min(best, time.perf_counter() - t0)
    return best / len(inputs) * 1e6


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON to PATH (default: stdout)")
    parser.add_argument("--repeat", type=int, default=5, help="timing repetitions; the best is reported")
    parser.add_argument("--n-closed", type=int, default=1000)
    parser.add_argument("--n-optimiser", type=int, default=100)
    args = parser.parse_args(argv)

    inputs = make_inputs(args.n_closed)
    as_lists = [(f.tolist(), m.tolist(), r) for f, m, r in inputs]
    opt_inputs = inputs[: args.n_optimiser]

    # correctness cross-checks before timing
    for f, m, r in inputs:
        est = estimate_contact(f, m, r)
        ref = closed_form_numpy(f, m, r)
        assert est.valid and ref is not None and ref[1] == est.case
        assert np.allclose(ref[0], est.point, atol=1e-12)
    agree = not_worse = 0
    for f, m, r in opt_inputs:
        p_opt = optimiser(f, m, r)
        est = estimate_contact(f, m, r)
        agree += bool(np.linalg.norm(p_opt - est.point) < 1e-6)
        obj_opt = np.sum((np.cross(f, p_opt) + m) ** 2)
        not_worse += bool(est.residual**2 <= obj_opt + 1e-9 * (np.linalg.norm(f) * r) ** 2)

    us_closed = best_time(estimate_contact, inputs, args.repeat)
    us_closed_lists = best_time(estimate_contact, as_lists, args.repeat)
    us_numpy = best_time(closed_form_numpy, inputs, args.repeat)
    us_opt = best_time(optimiser, opt_inputs, max(1, args.repeat // 2))
    ratio = us_opt / us_closed

    results = {
        "benchmark": "single-contact estimate (thesis eqs. 3.1.5-3.1.27)",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "machine": platform.machine(),
        "n_closed_form": len(inputs),
        "n_optimiser": len(opt_inputs),
        "us_per_estimate": {
            "closed_form_floats_ndarray_input": us_closed,
            "closed_form_floats_list_input": us_closed_lists,
            "closed_form_numpy_vectors": us_numpy,
            "scipy_slsqp_single_start": us_opt,
        },
        "speedup_optimiser_over_closed_form": ratio,
        "optimiser_agrees_within_1um": agree / len(opt_inputs),
        "closed_form_objective_not_above_optimiser": not_worse / len(opt_inputs),
        "targets": {"ratio_min": TARGET_RATIO, "closed_form_us_max": TARGET_US},
        "targets_met": bool(ratio >= TARGET_RATIO and us_closed <= TARGET_US),
    }

    rows = [
        ("closed form, float math (ndarray in)", us_closed, len(inputs)),
        ("closed form, float math (list in)", us_closed_lists, len(inputs)),
        ("closed form, numpy 3-vectors", us_numpy, len(inputs)),
        ("scipy SLSQP, single start", us_opt, len(opt_inputs)),
    ]
    out = sys.stderr if args.json is None else sys.stdout
    print(f"{'method':<40} {'inputs':>7} {'us/estimate':>12}", file=out)
    for name, us, n in rows:
        print(f"{name:<40} {n:>7} {us:>12.2f}", file=out)
    print(f"optimiser / closed form: {ratio:.0f}x   (targets: >= {TARGET_RATIO:.0f}x, <= {TARGET_US:.0f} us;"
          f" met: {results['targets_met']})", file=out)
    print(f"optimiser within 1 um of the closed form on {agree}/{len(opt_inputs)} inputs; closed-form objective "
          f"<= optimiser's on {not_worse}/{len(opt_inputs)} (single-start SLSQP can stop at a local KKT point)",
          file=out)

    text = json.dumps(results, indent=2)
    if args.json is None:
        print(text)
    else:
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
