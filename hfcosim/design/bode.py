"""Bode plots, margins and bandwidths of the PRIC observer design (``hfcosim design bode``).

For each PRIC controller of a scenario config and each task axis (one when both axes
have the same impedance) three systems are drawn, continuous (solid) and discretised
at the scenario step (dashed), magnitude and phase:

* ``Q(s) = (Md s^2 + Dd s + Kd) / ((T s + b)(s + leak))`` (4.4.5) and its discrete
  realisation by the controller's method (Tustin by default);
* the closed disturbance path ``-f_c / f_m = 1 / (T s^2 + b s + 1)`` and its discrete
  counterpart, ``Q_d`` in feedback with the ZOH equivalent of ``1 / Z``;
* the desired admittance ``1 / (Md s^2 + Dd s + Kd)`` and its ZOH equivalent.

Margins are those of the observer loop ``L = Q / Z = 1 / (T s^2 + b s)`` (continuous)
and ``Q_d P_zoh`` (discrete), from ``control.stability_margins``; bandwidths (-3 dB
below the DC gain) of the closed path and of the admittance come from
``control.bandwidth`` (continuous) and from the sampled frequency response (discrete).
All responses are computed with ``control.frequency_response``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from . import observer as obs
from collections.abc import Callable
from typing import Any

__all__ = ["ObserverDesign", "designs_from_config", "bode_report"]


class ObserverDesign:
    """The observer of one PRIC axis: parameters, systems, margins and bandwidths."""

    def __init__(self, label: str, Md: float, Dd: float, Kd: float, T: float, b: float, h: float,
                 method: str = "tustin", leak: float = 0.0, cutoff_hz: float | None = None) -> None:
        import control as ct
        self.label = label
        self.cutoff_hz = cutoff_hz
        self.Md, self.Dd, self.Kd, self.T, self.b = Md, Dd, Kd, T, b
        self.h, self.method, self.leak = h, method, leak
        self.Q = obs.observer_tf(Md, Dd, Kd, T, b, leak)
        self.Q_d = ct.sample_system(self.Q, h, method=method)
        self.H = obs.disturbance_path_tf(T, b, leak)
        self.H_d = obs.discrete_disturbance_path(Md, Dd, Kd, T, b, h, method, leak)
        self.Y = obs.admittance_tf(Md, Dd, Kd)
        self.Y_d = ct.sample_system(self.Y, h, method="zoh")
        self.L = obs.loop_tf(T, b, leak)
        self.L_d = self.Q_d * self.Y_d
        # measurement error (quantisation, noise) of x_e -> f_c, without and with the filter
        self.N_d = obs.noise_to_force_tf(Md, Dd, Kd, T, b, h, None, method, leak)
        if cutoff_hz is not None:
            self.F = obs.measurement_filter_tf(cutoff_hz)
            self.NF_d = obs.noise_to_force_tf(Md, Dd, Kd, T, b, h, cutoff_hz, method, leak)
            self.LF_d = self.NF_d * self.Y_d

    def systems(self) -> dict[str, tuple[Any, Any, str]]:
        """``{name: (continuous, discrete, title)}``."""
        return {
            "Q": (self.Q, self.Q_d, f"observer Q(s), discrete: {self.method}"),
            "disturbance_path": (self.H, self.H_d, "closed disturbance path -f_c/f_m"),
            "admittance": (self.Y, self.Y_d, "desired admittance 1/(Md s^2 + Dd s + Kd), discrete: zoh"),
            "noise_to_force": (self.Q, self.N_d, "measurement error of x_e (m) -> f_c (N), no filter"),
            **({"noise_to_force_filtered": (self.Q * self.F, self.NF_d,
                                            f"measurement error of x_e (m) -> f_c (N), "
                                            f"filter {self.cutoff_hz:g} Hz")}
               if self.cutoff_hz is not None else {}),
        }

    def frequencies(self, n: int = 500) -> np.ndarray:
        """rad/s, from 0.01 rad/s to just below the Nyquist frequency."""
        return np.logspace(-2, math.log10(0.999 * math.pi / self.h), n)

    def margins(self) -> dict[str, Any]:
        """Loop margins and bandwidths as a dict (dB, deg, rad/s)."""
        import warnings

        import control as ct
        out = {"axis": self.label, "Md": self.Md, "Dd": self.Dd, "Kd": self.Kd, "T": self.T,
               "b": self.b, "step_s": self.h, "method": self.method, "leak": self.leak}
        for tag, loop in (("continuous", self.L), ("discrete", self.L_d)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gm, pm, _, wcg, wcp, _ = ct.stability_margins(loop)
            out[f"gain_margin_dB_{tag}"] = 20 * math.log10(gm) if np.isfinite(gm) and gm > 0 else math.inf
            out[f"phase_margin_deg_{tag}"] = float(pm)
            out[f"phase_crossover_rad_s_{tag}"] = float(wcg) if np.isfinite(wcg) else math.nan
            out[f"gain_crossover_rad_s_{tag}"] = float(wcp)
        w = self.frequencies(4000)
        for name, cont, disc in (("disturbance_path", self.H, self.H_d),
                                 ("admittance", self.Y, self.Y_d)):
            out[f"bandwidth_rad_s_{name}_continuous"] = float(ct.bandwidth(cont))
            out[f"bandwidth_rad_s_{name}_discrete"] = _bandwidth_from_response(disc, w)
        # gain from a position measurement error to f_c near the Nyquist frequency (a Tustin
        # filter has its zeros at Nyquist itself) and at a quarter of the sampling frequency
        nyq, quarter = [0.999 * math.pi / self.h], [0.5 * math.pi / self.h]
        out["noise_gain_nyquist_N_per_m"] = float(abs(ct.frequency_response(self.N_d, nyq).complex[0]))
        out["noise_gain_quarter_rate_N_per_m"] = float(abs(ct.frequency_response(self.N_d, quarter).complex[0]))
        out["measurement_filter_hz"] = self.cutoff_hz
        if self.cutoff_hz is not None:
            out["noise_gain_nyquist_N_per_m_filtered"] = float(abs(ct.frequency_response(self.NF_d,
                                                                                         nyq).complex[0]))
            out["noise_gain_quarter_rate_N_per_m_filtered"] = float(
                abs(ct.frequency_response(self.NF_d, quarter).complex[0]))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gm, pm, _, _, wcp, _ = ct.stability_margins(self.LF_d)
            out["phase_margin_deg_discrete_filtered"] = float(pm)
            out["gain_margin_dB_discrete_filtered"] = (20 * math.log10(gm) if np.isfinite(gm) and gm > 0
                                                       else math.inf)
        dev = obs.compare_methods(self.Md, self.Dd, self.Kd, self.T, self.b, self.h, self.leak)
        for method, value in dev.items():
            out[f"max_deviation_disturbance_path_{method}"] = value
        return out


def _bandwidth_from_response(sys, w):
    import control as ct
    mag = np.abs(ct.frequency_response(sys, w).complex)
    dc = abs(complex(ct.frequency_response(sys, [w[0] * 1e-3]).complex[0]))
    below = np.nonzero(mag < dc / math.sqrt(2.0))[0]
    if not len(below):
        return math.inf
    i = below[0]
    if i == 0:
        return float(w[0])
    # interpolate the -3 dB crossing in log frequency
    m0, m1 = 20 * np.log10(mag[i - 1]), 20 * np.log10(mag[i])
    target = 20 * math.log10(dc / math.sqrt(2.0))
    frac = (m0 - target) / (m0 - m1)
    return float(10 ** (math.log10(w[i - 1]) + frac * (math.log10(w[i]) - math.log10(w[i - 1]))))


def designs_from_config(config: dict[str, Any]) -> list[ObserverDesign]:
    """One :class:`ObserverDesign` per PRIC controller and distinct axis of a resolved config."""
    file = config.get("_file")
    h = config["scenario"]["step"]
    designs = []
    for name, cfg in config["components"].items():
        if cfg.get("type") != "pric":
            continue
        axes = list(zip(("x", "y"), cfg["Md"], cfg["Dd"], cfg["Kd"]))
        if axes[0][1:] == axes[1][1:]:
            axes = [("x=y",) + axes[0][1:]]
        for axis, Md, Dd, Kd in axes:
            try:
                designs.append(ObserverDesign(f"{name}.{axis}", Md, Dd, Kd, cfg["T"], cfg["b"], h,
                                              cfg["observer_method"], cfg["observer_leak"],
                                              cfg.get("measurement_filter_hz")))
            except ValueError as exc:
                raise ConfigError(str(exc), file=file, key=f"components.{name}") from None
    if not designs:
        raise ConfigError("no PRIC controller (a component with type = \"pric\") in this "
                          "config: nothing to design", file=file, key="components")
    return designs


def _safe(label):
    return label.replace("=", "").replace(".", "_")


def bode_report(config: dict[str, Any], outdir: str | Path, log: Callable[[str], None] = print) -> list[Path]:
    """Write the Bode PNGs and CSVs of every observer in ``config`` into ``outdir``.

    Returns
    -------
    list of Path
        The files written: ``bode_<ctrl>_<axis>_<system>.png`` and ``.csv`` (columns
        ``omega_rad_s, mag_dB_continuous, phase_deg_continuous, mag_dB_discrete,
        phase_deg_discrete``) and ``margins.csv`` (one row per axis).
    """
    import control as ct

    from ..plotting import plt, save
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    written, rows = [], []
    for design in designs_from_config(config):
        w = design.frequencies()
        for key, (cont, disc, title) in design.systems().items():
            rc = ct.frequency_response(cont, w)
            rd = ct.frequency_response(disc, w)
            mag_c, ph_c = 20 * np.log10(rc.magnitude), np.degrees(np.unwrap(rc.phase))
            mag_d, ph_d = 20 * np.log10(rd.magnitude), np.degrees(np.unwrap(rd.phase))
            fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5))
            ax1.semilogx(w, mag_c, label="continuous")
            ax1.semilogx(w, mag_d, "--", label=f"discrete, h = {design.h:g} s")
            ax1.set_ylabel("magnitude (dB)")
            ax1.set_title(f"{design.label}: {title}", fontsize=9)
            ax1.legend(fontsize=8)
            ax2.semilogx(w, ph_c)
            ax2.semilogx(w, ph_d, "--")
            ax2.set_ylabel("phase (deg)")
            ax2.set_xlabel("frequency (rad/s)")
            for ax in (ax1, ax2):
                ax.grid(alpha=0.3, which="both")
                ax.axvline(math.pi / design.h, color="k", lw=0.8, ls=":")
            stem = f"bode_{_safe(design.label)}_{key}"
            written.append(save(fig, outdir / f"{stem}.png"))
            path = outdir / f"{stem}.csv"
            with open(path, "w", newline="") as f:
                wr = csv.writer(f)
                wr.writerow(["omega_rad_s", "mag_dB_continuous", "phase_deg_continuous",
                             "mag_dB_discrete", "phase_deg_discrete"])
                for row in zip(w, mag_c, ph_c, mag_d, ph_d):
                    wr.writerow([f"{v:.8g}" for v in row])
            written.append(path)
        m = design.margins()
        rows.append(m)
        log(f"{design.label}: Md={design.Md:g} Dd={design.Dd:g} Kd={design.Kd:g} "
            f"T={design.T:g} b={design.b:g} h={design.h:g} s ({design.method})")
        log(f"  observer loop L = 1/(T s^2 + b s): phase margin "
            f"{m['phase_margin_deg_continuous']:.1f} deg at {m['gain_crossover_rad_s_continuous']:.2f} rad/s "
            f"(continuous), {m['phase_margin_deg_discrete']:.1f} deg at "
            f"{m['gain_crossover_rad_s_discrete']:.2f} rad/s, gain margin "
            f"{m['gain_margin_dB_discrete']:.1f} dB at "
            f"{m['phase_crossover_rad_s_discrete']:.1f} rad/s (discrete)")
        log(f"  bandwidth of -f_c/f_m: {m['bandwidth_rad_s_disturbance_path_continuous']:.2f} rad/s "
            f"(continuous), {m['bandwidth_rad_s_disturbance_path_discrete']:.2f} rad/s (discrete)")
        log(f"  bandwidth of the admittance: {m['bandwidth_rad_s_admittance_continuous']:.4f} rad/s "
            f"(continuous), {m['bandwidth_rad_s_admittance_discrete']:.4f} rad/s (discrete)")
        log("  max |discrete - continuous| of -f_c/f_m up to Nyquist: " + ", ".join(
            f"{k}: {m['max_deviation_disturbance_path_' + k]:.4f}" for k in obs.METHODS))
    path = outdir / "margins.csv"
    with open(path, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(rows[0]))
        wr.writeheader()
        for row in rows:
            wr.writerow(row)
    written.append(path)
    return written
