"""Fourier cosine basis (Konidaris et al., 2011; thesis Appendix B ``four``/``fourGen``).

With the state rescaled to the unit box, ``x = (s - low) / (high - low)``, feature i is
``φ_i(s) = cos(π c_iᵀ x)`` for every integer coefficient vector ``c_i ∈ {0 … order}^d``
(the "full" Fourier basis, ``(order + 1)^d`` features, the first one the constant 1).
Jacobian: ``∂φ_i/∂s_j = -π c_{i,j} sin(π c_iᵀ x) / (high_j - low_j)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lrsel.checks import as_int
from lrsel.features.base import Features, box

__all__ = ["FourierBasis"]


class FourierBasis(Features):
    """Full Fourier cosine basis of a given order over the box ``[low, high]``.

    Parameters
    ----------
    low, high:
        Per-dimension box bounds (state units) mapped to [0, 1]; scalars broadcast, but
        then ``dim`` must be given.
    order:
        Highest frequency index per dimension (``>= 1``).
    dim:
        State dimension; default: the length of ``low`` or ``high`` (1 if both scalars).

    Attributes
    ----------
    coefficients:
        Integer matrix ``(n, d)``, row i is c_i (C order over ``{0 … order}^d``).
    """

    def __init__(
        self,
        low: Sequence[float] | float,
        high: Sequence[float] | float,
        order: int,
        dim: int | None = None,
    ) -> None:
        self.low, self.high = box(low, high, dim)
        d = self.low.size
        self.order = as_int(order, "order", minimum=1)
        self.dim = d
        self.coefficients = np.indices((self.order + 1,) * d).reshape(d, -1).T.copy()
        self.n_features = self.coefficients.shape[0]
        width = self.high - self.low
        self._freq = (np.pi * self.coefficients / width).T.copy()  # (d, n), rad per state unit
        self._offset = -(self.low @ self._freq)  # (n,)
        self._freq_nd = self._freq.T.copy()  # (n, d) for the Jacobian

    def _arg(self, S: np.ndarray) -> np.ndarray:
        z = S @ self._freq
        z += self._offset
        return z

    def _phi(self, S: np.ndarray) -> np.ndarray:
        return np.cos(self._arg(S))

    def _phi_jac(self, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = self._arg(S)
        return np.cos(z), -np.sin(z)[:, :, None] * self._freq_nd
