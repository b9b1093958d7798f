"""The claim table (:data:`CLAIMS`), the runs it needs (:func:`scenarios`) and one claim's row of the report
(:func:`evaluate`)."""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping

from .model import CHOSEN, Claim, GAP, IMPRECISE, NOT_REPRODUCED, REPRODUCED, verdict
from .studies import LINK_MASSES_KG, PATH_DIRECTIONS_DEG, _MASS_ONLY, _mass_name, _path_name
from .measures import (
    _after_impact, _below, _cog_filtered, _cog_raw, _gamma1_tensions, _gamma5_outside, _gamma5_violated,
    _grows_with_u, _hil_effort, _hil_faults, _impedance_force, _mass18_passivity, _noise_free, _noise_sweep, _passive,
    _path_study, _pic_exact_force, _rms_ratio, _rpic_force, _rule_a, _violation_zero,
)
from .figures import (
    _draw_after_impact, _draw_faults, _draw_mass, _draw_noise_free, _draw_noise_sweep, _draw_path_study,
    _draw_pic_force, _draw_rms, _draw_u,
)

__all__ = ["CLAIMS", "evaluate", "scenarios"]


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


def _effort_claim(cid: str, name: str, statement: str, expected: str, reason: str,
                  docs: str = "docs/hil.md#actuator-effort-and-the-hil-claims",
                  conditions: tuple[str, ...] = ()) -> Claim:
    """The HIL effort claim of the rehearsal ``hil/<name>`` (:func:`_hil_effort`, its effort.png)."""
    run = f"hil/{name}"
    return Claim(cid, "HIL", "rehearsal", statement, (run,), _hil_effort(run), "HIL/direct", "<= 1.2 (peak)",
                 expected, reason, docs, f"{run}/effort.png",
                 "the HIL command (orange) against the direct one (blue)", conditions=conditions)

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
    # -- HIL claims against the direct run (hfcosim.hil.effort.HIL_CLAIM_BOUNDS): peak
    #    command within 1.2x, chatter <= 0.05 per cycle, positions within 5 mrad / 5 mm,
    #    passive.  A rehearsal that breaks one is the finding, shown with its figures.
    _effort_claim("hil-pric-case4-effort", "pric_case4",
                  "PRIC case (4) over classic CAN, coarse feedback layout (1e-3 rad, 1e-3 rad/s): "
                  "commands within 1.2x of the direct run, chatter <= 0.05 N m per cycle, positions "
                  "within 5 mrad / 5 mm, passive",
                  NOT_REPRODUCED,
                  "the observer turns one position count into newtons: the commands chatter at the "
                  "driver's limit"),
    _effort_claim("hil-pric-case4-encoder-effort", "pric_case4_encoder",
                  "PRIC case (4) with 2^17-count encoders over CAN FD and the encoder estimator: "
                  "commands within 1.2x of the direct run, chatter <= 0.05 N m per cycle, positions "
                  "within 5 mrad / 5 mm, passive",
                  CHOSEN,
                  "the estimator takes the position from the velocity and only low-frequency "
                  "corrections from the counts, outside the observer loop",
                  conditions=("2^17 counts per revolution",
                              "estimator velocity_noise 1e-4 rad/s")),
    _effort_claim("hil-pric-case4-encoder-delay-effort", "pric_case4_encoder_delay",
                  "PRIC case (4), 2^17-count encoders, estimator, one cycle of measurement delay: "
                  "commands within 1.2x of the direct run, chatter <= 0.05 N m per cycle, positions "
                  "within 5 mrad / 5 mm, passive",
                  CHOSEN,
                  "1 ms costs the observer loop 3 degrees of phase at its crossover",
                  conditions=("2^17 counts per revolution",
                              "estimator velocity_noise 1e-4 rad/s")),
    _effort_claim("hil-pric-case4-encoder-ftnoise-effort", "pric_case4_encoder_ftnoise",
                  "PRIC case (4), 2^17-count encoders, estimator, F/T noise 0.05 N: commands within "
                  "1.2x of the direct run, chatter <= 0.05 N m per cycle, positions within 5 mrad / 5"
                  " mm, passive",
                  NOT_REPRODUCED,
                  "the measured force enters the command unfiltered (impedance bracket and -J^T f_e):"
                  " chatter and peak fail, positions and passivity hold"),
    _effort_claim("hil-pric-case4-faults-effort", "pric_case4_faults",
                  "PRIC case (4) with injected faults, coarse layout: commands within 1.2x of the "
                  "direct run, chatter <= 0.05 N m per cycle, positions within 5 mrad / 5 mm, passive",
                  NOT_REPRODUCED,
                  "as the coarse rehearsal, plus the faults"),
    _effort_claim("hil-cable-gamma1-effort", "cable_gamma1_fd",
                  "Cable PVFC gamma = 1 over CAN FD: tensions within 1.2x of the direct run, chatter "
                  "<= 0.05 N per cycle, positions within 5 mrad / 5 mm, passive",
                  CHOSEN,
                  "the FD layouts carry the states finer than the kernel needs",
                  conditions=("link masses m1 = m2 = 0.5 kg (Table 5.1 lost)",
                              "chatter bound 0.05 N per cycle (the joint bound in the winch's unit)")),
    _effort_claim("hil-pric-case4-cia402-effort", "pric_case4_cia402",
                  "PRIC case (4) with CiA 402 joint drives over classic CAN (2^17-count encoders, "
                  "torque in per mille of 10 N m, two TPDOs per drive) and the encoder estimator: "
                  "commands within 1.2x of the direct run, chatter <= 0.05 N m per cycle, positions "
                  "within 5 mrad / 5 mm, passive",
                  CHOSEN,
                  "the int32 counts carry the encoder's resolution on classic CAN; the estimator "
                  "keeps them out of the observer loop",
                  docs="docs/hil.md#the-pric-rehearsal-with-cia-402-drives",
                  conditions=("2^17 counts per revolution",
                              "estimator velocity_noise 1e-4 rad/s",
                              "rated torque 10 N m",
                              "lockstep bus without a bandwidth limit: the frames need 109.6 % of one 1 Mbit/s "
                              "classic bus at 1 kHz (two buses or CAN FD on hardware)")),
    _effort_claim("hil-cable-gamma1-cia402-effort", "cable_gamma1_cia402_fd",
                  "Cable PVFC gamma = 1 over CAN FD with CiA 402 winch drives (tension in per mille "
                  "of 5 N from the load cell, 2^17-count encoders): tensions within 1.2x of the "
                  "direct run, chatter <= 0.05 N per cycle, positions within 5 mrad / 5 mm, passive",
                  CHOSEN,
                  "one per mille of the rated tension (0.005 N) is fine enough for the kernel",
                  docs="docs/hil.md#the-cable-arm-with-cia-402-winch-drives",
                  conditions=("link masses m1 = m2 = 0.5 kg (Table 5.1 lost)",
                              "chatter bound 0.05 N per cycle (the joint bound in the winch's unit)",
                              "rated tension 5 N (chosen: the maximum tension)")),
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
