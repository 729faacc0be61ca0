"""Polynomial basis (thesis Appendix B ``pbf``): all monomials up to a total degree.

The state is rescaled to ``x = 2 (s - low) / (high - low) - 1`` (so the box maps to
[-1, 1]^d, which keeps the monomials O(1)) and feature i is ``Π_j x_j^{p_{i,j}}`` for every
exponent vector with ``Σ_j p_{i,j} <= degree``; the first feature is the constant 1. There
are ``C(d + degree, degree)`` features, ordered by total degree, then lexicographically.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from lrsel.checks import as_int
from lrsel.features.base import Features, box, product_jacobian

__all__ = ["PolynomialBasis"]


class PolynomialBasis(Features):
    """Monomials of the box-normalised state up to ``degree``.

    Parameters
    ----------
    low, high:
        Box mapped to [-1, 1]^d (state units); scalars broadcast, but then ``dim`` is needed.
    degree:
        Highest total degree (``>= 1``).
    dim:
        State dimension; default: the length of ``low`` or ``high`` (1 if both scalars).

    Attributes
    ----------
    exponents:
        Integer matrix ``(n, d)``, row i holds the powers p_i.
    """

    def __init__(
        self,
        low: Sequence[float] | float,
        high: Sequence[float] | float,
        degree: int,
        dim: int | None = None,
    ) -> None:
        self.low, self.high = box(low, high, dim)
        d = self.low.size
        self.degree = as_int(degree, "degree", minimum=1)
        self.dim = d
        exps = [
            p
            for total in range(self.degree + 1)
            for p in sorted(itertools.product(range(total + 1), repeat=d), reverse=True)
            if sum(p) == total
        ]
        self.exponents = np.array(exps, dtype=np.intp)
        self.n_features = self.exponents.shape[0]
        self._scale = 2.0 / (self.high - self.low)  # dx/ds
        k = self.degree + 1
        self._flat = (np.arange(d) * k + self.exponents).ravel()  # into powers (B, d, k)
        self._powers_int = np.arange(k, dtype=np.float64)

    def _powers(self, S: np.ndarray) -> np.ndarray:
        x = (S - self.low) * self._scale - 1.0
        P = np.empty(S.shape + (self.degree + 1,))
        P[..., 0] = 1.0
        P[..., 1:] = x[..., None]
        np.cumprod(P, axis=-1, out=P)
        return P  # (B, d, degree + 1): x_j^p

    def _take(self, P: np.ndarray) -> np.ndarray:
        B = P.shape[0]
        return P.reshape(B, -1).take(self._flat, axis=1).reshape(B, self.n_features, self.dim)

    def _phi(self, S: np.ndarray) -> np.ndarray:
        return self._take(self._powers(S)).prod(axis=2)

    def _phi_jac(self, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        P = self._powers(S)
        # d/dx x^p = p x^(p-1): shift the power table by one and weight by p
        dP = np.zeros_like(P)
        dP[..., 1:] = P[..., :-1] * self._powers_int[1:]
        dP *= self._scale[:, None]
        return product_jacobian(self._take(P), self._take(dP))
