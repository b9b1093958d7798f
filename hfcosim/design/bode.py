"""Bode plots, margins and bandwidths of the PRIC observer design (``hfcosim design bode``).

For each PRIC controller of a scenario config and each task axis (one when both axes
have the same impedance) three systems are drawn, continuous (solid) and discretised
at the scenario step (dashed), magnitude and phase:

* ``Q(s) = (Md s^2 + Dd s + Kd) / ((T s + b)(s + leak))`` (4.4.5) and its discrete
  realisation by the controller's method (Tustin by default);
* the closed disturbance path ``-f_c / f_m = 1 / (T s^2 + b s + 1)`` and its discrete
  counterpart, ``Q_d`` in feedback with the ZOH equivalent of ``1 / Z``;
* the desired admittance ``1 / (Md s^2 + Dd s + Kd)`` and its ZOH equivalent;
* the open transfer from a position measurement error (quantisation, noise) of ``x_e``
  to ``f_c``: ``Q`` alone, ``Q F`` with the low-pass ``measurement_filter_hz``, and
  ``Q F_e`` with the encoder estimator (``encoder_counts_per_rev``, ``velocity_noise``;
  ``F_e = K z / (z - (1 - K))``, continuous trace: its pole mapped, ``wc / (s + wc)``);
* the closed transfer of the same error to ``f_c``, the loop through the plant included
  (:func:`hfcosim.design.observer.closed_noise_to_force_tf`; discrete only, the
  continuous trace repeats it): its peak is where a toggling count sustains a limit
  cycle.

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
                 method: str = "tustin", leak: float = 0.0, cutoff_hz: float | None = None,
                 counts_per_rev: int | None = None, velocity_noise: float | None = None) -> None:
        import control as ct
        self.label = label
        self.cutoff_hz = cutoff_hz
        self.counts_per_rev, self.velocity_noise = counts_per_rev, velocity_noise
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
            Fd = ct.sample_system(self.F, h, method=method)
            self.CF_d = obs.closed_noise_to_force_tf(Md, Dd, Kd, T, b, h, Fd, Fd, method, leak)
        self.C_d = obs.closed_noise_to_force_tf(Md, Dd, Kd, T, b, h, 1.0, 1.0, method, leak)
        self.estimator_gain = None
        if counts_per_rev is not None:
            self.estimator_gain = K = obs.encoder_estimator_gain(counts_per_rev, velocity_noise, h)
            self.E_d, _ = obs.encoder_estimator_tf(K, h)
            wc = -math.log(1.0 - K) / h if K < 1 else math.inf
            self.estimator_bandwidth = wc
            self.NE = self.Q * ct.tf([wc], [1.0, wc])
            self.NE_d = self.Q_d * self.E_d
            # the estimator returns the true position: the loop sees no filter
            self.CE_d = obs.closed_noise_to_force_tf(Md, Dd, Kd, T, b, h, self.E_d, 1.0, method, leak)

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
            "closed_noise_to_force": (self.C_d, self.C_d, "closed: measurement error (m) -> f_c (N), "
                                      "loop included, no filter (discrete)"),
            **({"closed_noise_to_force_filtered": (self.CF_d, self.CF_d,
                                                   f"closed: measurement error (m) -> f_c (N), filter "
                                                   f"{self.cutoff_hz:g} Hz in the loop (discrete)")}
               if self.cutoff_hz is not None else {}),
            **({"noise_to_force_estimator": (self.NE, self.NE_d,
                                             f"count error (m) -> f_c (N), encoder estimator K = "
                                             f"{self.estimator_gain:.4g}"),
                "closed_noise_to_force_estimator": (self.CE_d, self.CE_d,
                                                    f"closed: count error (m) -> f_c (N), encoder "
                                                    f"estimator K = {self.estimator_gain:.4g} (discrete)")}
               if self.estimator_gain is not None else {}),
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
        peak = _peak(self.C_d, w)
        out["closed_noise_gain_peak_N_per_m"], out["closed_noise_gain_peak_rad_s"] = peak
        if self.cutoff_hz is not None:
            peak = _peak(self.CF_d, w)
            out["closed_noise_gain_peak_N_per_m_filtered"], out["closed_noise_gain_peak_rad_s_filtered"] = peak
        out["encoder_counts_per_rev"] = self.counts_per_rev
        out["velocity_noise_rad_s"] = self.velocity_noise
        out["encoder_estimator_gain"] = self.estimator_gain
        if self.estimator_gain is not None:
            out["encoder_estimator_bandwidth_rad_s"] = self.estimator_bandwidth
            out["noise_gain_nyquist_N_per_m_estimator"] = float(abs(ct.frequency_response(self.NE_d,
                                                                                          nyq).complex[0]))
            peak = _peak(self.CE_d, w)
            out["closed_noise_gain_peak_N_per_m_estimator"], out["closed_noise_gain_peak_rad_s_estimator"] = peak
        dev = obs.compare_methods(self.Md, self.Dd, self.Kd, self.T, self.b, self.h, self.leak)
        for method, value in dev.items():
            out[f"max_deviation_disturbance_path_{method}"] = value
        return out


def _peak(sys, w):
    import control as ct
    mag = np.abs(ct.frequency_response(sys, w).complex)
    i = int(np.argmax(mag))
    return float(mag[i]), float(w[i])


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
                                              cfg.get("measurement_filter_hz"),
                                              cfg.get("encoder_counts_per_rev"), cfg.get("velocity_noise")))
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
        line = (f"  measurement error -> f_c, closed loop: peak {m['closed_noise_gain_peak_N_per_m']:.0f} N/m "
                f"at {m['closed_noise_gain_peak_rad_s']:.0f} rad/s (no filter)")
        if design.cutoff_hz is not None:
            line += (f", {m['closed_noise_gain_peak_N_per_m_filtered']:.0f} N/m at "
                     f"{m['closed_noise_gain_peak_rad_s_filtered']:.0f} rad/s ({design.cutoff_hz:g} Hz filter, "
                     f"phase margin {m['phase_margin_deg_discrete_filtered']:.1f} deg, gain margin "
                     f"{m['gain_margin_dB_discrete_filtered']:.1f} dB)")
        log(line)
        if design.estimator_gain is not None:
            log(f"  encoder estimator ({design.counts_per_rev} counts/rev, velocity noise "
                f"{design.velocity_noise:g} rad/s): K = {design.estimator_gain:.4g}, bandwidth "
                f"{m['encoder_estimator_bandwidth_rad_s']:.2f} rad/s; count error -> f_c: "
                f"{m['noise_gain_nyquist_N_per_m_estimator']:.1f} N/m at Nyquist, closed peak "
                f"{m['closed_noise_gain_peak_N_per_m_estimator']:.0f} N/m at "
                f"{m['closed_noise_gain_peak_rad_s_estimator']:.0f} rad/s (loop margins unchanged)")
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
