"""estimation: contact-point and centre-of-gravity estimation from 6-axis force sensors (ch. 3).

Pure functions (numpy only) that turn a measured wrench into contact estimates and two
arms' contacts into the CoG of a held cylinder; every result carries ``valid`` and
``reason`` instead of NaNs.  Derivations: ``docs/estimation.md``.

* :func:`estimate_contact` - one contact on a cylindrical arm link (3.1.5-3.1.27)
* :func:`estimate_two_contacts` - two contacts with known normals (3.1.28-3.1.33)
* :func:`estimate_cog` - CoG of a uniform cylinder held by two arms (3.1.34-3.1.36)
* :func:`transform_wrench`, :func:`transform_point`, :func:`compose_poses` - frames (3.1.1)

Also owns the Kalman design and smoothing (:mod:`.kalman`) and the components that run
them in a scenario (:mod:`.sensor`, :mod:`.components`).

The components' per-step path for valid estimates is compiled from ``_ch3_kernel.c``
(:mod:`._kernel`, built and cached like the FMUs); the Python functions stay the reference
and the fallback without a compiler.

May import: numpy, scipy, filterpy, :mod:`hfcosim.errors`; the component modules also
:mod:`hfcosim.config` (``Field``), :mod:`hfcosim.cosim.component` and hal's sensor model
(:mod:`hal.ftmodel`); the kernel loader :mod:`hfcosim.fmu.compiler` and
:mod:`hfcosim.fmu.build` (the cache folder).
"""

from .cog import THESIS_CYLINDER, CogEstimate, CylinderObject, estimate_cog
from .contact import (
    BOUNDARY,
    CLOSEST,
    INVALID,
    LINE_INTERSECTS,
    ContactEstimate,
    TwoContactEstimate,
    contact_normals,
    estimate_contact,
    estimate_two_contacts,
)
from .frames import EstimationInputError, Wrench, compose_poses, transform_point, transform_wrench

__all__ = [
    "ContactEstimate",
    "TwoContactEstimate",
    "estimate_contact",
    "estimate_two_contacts",
    "contact_normals",
    "LINE_INTERSECTS",
    "CLOSEST",
    "BOUNDARY",
    "INVALID",
    "CylinderObject",
    "THESIS_CYLINDER",
    "CogEstimate",
    "estimate_cog",
    "EstimationInputError",
    "Wrench",
    "transform_wrench",
    "transform_point",
    "compose_poses",
]
