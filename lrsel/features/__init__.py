"""Feature maps φ(s) with state Jacobians ∂φ/∂s (see :mod:`lrsel.features.base`).

Shapes: one state ``(d,)`` → φ ``(n,)``, ∂φ/∂s ``(n, d)``; a batch ``(B, d)`` → ``(B, n)``,
``(B, n, d)``.
"""

from lrsel.features.base import Features, SeparableGrid, TensorGrid, product_jacobian
from lrsel.features.fourier import FourierBasis
from lrsel.features.polynomial import PolynomialBasis
from lrsel.features.rbf import RbfGrid
from lrsel.features.state_action import DiscreteActionFeatures
from lrsel.features.triangular import TriangularGrid

__all__ = [
    "Features",
    "SeparableGrid",
    "TensorGrid",
    "product_jacobian",
    "RbfGrid",
    "TriangularGrid",
    "FourierBasis",
    "PolynomialBasis",
    "DiscreteActionFeatures",
]
