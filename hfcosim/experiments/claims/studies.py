"""The studies' derived runs (:data:`VARIANTS`): the case (2) path study, the chapter-3 noise sweep, the
chapter-5 link-mass sensitivity, and the constants they use."""

from __future__ import annotations

import math

from .model import Variant

__all__ = ["IMPACT_WINDOW_S", "LINK_MASSES_KG", "NOISE_FACTORS", "PATH_DIRECTIONS_DEG", "PATH_LENGTH_M", "VARIANTS"]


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
