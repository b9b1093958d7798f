"""models: the controllers' own rigid-body and cable models (their parameter estimates).

Owns :class:`TwoLinkArm` (M, C, g, J, Jdot, energies, forward dynamics; its per-step
terms as the named :class:`ArmTerms`) and the cable kinematics of chapter 5
(:class:`CableArm`: lengths, structure matrix A(q), routing checks).  The plants are the
FMUs built from the same equations in ``fmus/``.

May import: numpy and :mod:`hfcosim.errors` only.
"""

from .twolink import ArmTerms, TwoLinkArm
from .cables import Cable, CableArm, CableRouting, DEFAULT_ROUTING, circle_path

__all__ = ["TwoLinkArm", "ArmTerms", "Cable", "CableArm", "CableRouting", "DEFAULT_ROUTING",
           "circle_path"]
