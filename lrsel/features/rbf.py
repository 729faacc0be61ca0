"""Normalised Gaussian RBFs on an equidistant grid (thesis eqs 2-31, 4-13, 6-24, 6-25).

    φ_i(s) = φ̄_i(s) / Σ_i' φ̄_i'(s),   φ̄_i(s) = exp(-½ (s - c_i)ᵀ B⁻¹ (s - c_i)),

with one diagonal ``B = diag(b_1 … b_d)`` shared by all centres. The variance ``b_j`` is chosen
so that the unnormalised Gaussian is ``neighbour_height`` (½ in the thesis, section 4-2-2)
at the neighbouring centre along dimension j: ``b_j = Δ_j² / (-2 ln neighbour_height)``, i.e.
``Δ_j² / (2 ln 2)`` by default, with Δ_j the grid spacing.

Computed separably (section 7-2-2, ``rbfDiag``): because the grid is a tensor product and B
is diagonal, φ̄_i is a product of 1-D Gaussians and so is the normalisation,
``Σ_i φ̄_i = Π_j Σ_k exp(-(s_j - c_{j,k})² / 2b_j)``. Hence φ is the outer product of d
normalised 1-D profiles: Σ_j count_j exponentials per state instead of Π_j count_j. The 1-D
exponents are shifted by their minimum before exponentiating, which leaves φ unchanged and
keeps it finite (no 0/0) for states far outside the grid.

Jacobian (eq 6-32 / A-64), per dimension j with ``u_{j,k} = (s_j - c_{j,k}) / b_j``:
``∂φ_i/∂s_j = -φ_i (u_{j,i_j} - Σ_k φ̂_{j,k} u_{j,k})``, φ̂_j the normalised 1-D profile.

With numba installed the elementwise work of φ and ∂φ/∂s runs as fused loops
(:mod:`lrsel.kernels`) around the same NumPy ``exp``, sums and ``einsum``: identical bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from lrsel import kernels
from lrsel.checks import as_scalar
from lrsel.features.base import SeparableGrid

__all__ = ["RbfGrid"]

_TINY = 1e-280  # below this 1-D normaliser the profile is recomputed with shifted exponents


class RbfGrid(SeparableGrid):
    """Normalised Gaussian RBF grid.

    Parameters
    ----------
    low, high, count, periodic:
        The centre grid, see :class:`lrsel.features.base.TensorGrid` (both ends included for
        non-periodic dimensions; periodic dimensions are off by default, as in the thesis).
        E.g. the thesis pendulum grids: ``RbfGrid([-pi, -25], [pi, 25], [10, 10])``
        (Table 4-2) or ``[20, 20]`` (section 6-7-1); the arm critic
        ``RbfGrid([-1.2, -0.8, -1.2, -0.8], [1.2, 0.8, 1.2, 0.8], [5, 3, 5, 3])`` (Table 6-4).
    neighbour_height:
        Height in (0, 1) of the unnormalised Gaussian at the neighbouring centres, default
        0.5 (section 4-2-2).

    Attributes
    ----------
    variance:
        ``b_j`` per dimension, shape ``(d,)``, state units squared.
    """

    def __init__(
        self,
        low: Sequence[float] | float,
        high: Sequence[float] | float,
        count: Sequence[int] | int,
        periodic: Sequence[bool] | bool | None = None,
        neighbour_height: float = 0.5,
    ) -> None:
        h = as_scalar(neighbour_height, "neighbour_height")
        if not 0.0 < h < 1.0:
            raise ValueError(f"neighbour_height: expected a value in (0, 1), got {h}")
        super().__init__(low, high, count, periodic)
        self.neighbour_height = h
        self.variance = self.grid.spacing**2 / (-2.0 * math.log(h))
        self._half_inv_var = (0.5 / self.variance)[:, None]  # (d, 1)
        self._inv_var = (1.0 / self.variance)[:, None]
        self._hiv, self._iv = self._half_inv_var[:, 0].copy(), self._inv_var[:, 0].copy()
        self._no_jac = np.empty((1, 1, 1))  # placeholder argument of the φ-only kernel

    def _factors(
        self, S: np.ndarray, dims: np.ndarray | None, derivative: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        F, U = self._profiles(S, dims, derivative)
        if not derivative:
            return F, None
        ubar = np.einsum("bjk,bjk->bj", F, U)
        return F, -F * (U - ubar[:, :, None])

    def _profiles(
        self, S: np.ndarray, dims: np.ndarray | None, derivative: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Normalised 1-D profiles φ̂ ``(B, k, cmax)`` and (optionally) u = (s - c) / b."""
        g = self.grid
        D = g.displacement(S, dims)
        Q = D * D
        Q *= self._half_inv_var if dims is None else self._half_inv_var[dims]
        if g.ragged:
            Q += g._pad if dims is None else g._pad[dims]
        np.negative(Q, out=Q)
        E = np.exp(Q, out=Q)
        tot = E.sum(axis=2, keepdims=True)
        # every profile underflows only ~30 spacings outside the grid: then shift exponents
        if (min(tot.ravel().tolist()) if tot.size <= 16 else tot.min()) < _TINY:
            E = self._shifted(D, dims)
            tot = E.sum(axis=2, keepdims=True)
        E /= tot
        if not derivative:
            return E, None
        D *= self._inv_var if dims is None else self._inv_var[dims]
        return E, D

    def _shifted(self, D: np.ndarray, dims: np.ndarray | None) -> np.ndarray:
        """exp(-(q - min q)) profiles, finite for any state (slow path of ``_profiles``)."""
        g = self.grid
        Q = D * D * (self._half_inv_var if dims is None else self._half_inv_var[dims])
        Q += g._pad if dims is None else g._pad[dims]
        Q -= Q.min(axis=2, keepdims=True)
        return np.exp(-Q)

    def _phi(self, S: np.ndarray) -> np.ndarray:
        if kernels.ENABLED:
            return self._fused(S, False)[0]
        return super()._phi(S)

    def _phi_jac(self, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if kernels.ENABLED:
            return self._fused(S, True)
        g = self.grid
        F, U = self._profiles(S, None, True)
        phi = g.outer(F)
        ubar = np.einsum("bjk,bjk->bj", F, U)
        jac = g.gather(U)
        np.subtract(ubar[:, None, :], jac, out=jac)
        jac *= phi[:, :, None]
        return phi, jac

    def _fused(self, S: np.ndarray, derivative: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """:meth:`_phi_jac` (or :meth:`_phi`) with the elementwise work in three kernels.

        The same operations as the NumPy path in the same order; ``exp``, the profile sums
        and ``ubar`` are the same NumPy calls, so the result is identical bit for bit.
        """
        g = self.grid
        B = S.shape[0]
        D = np.empty((B, g.dim, g._cpad.shape[1]))
        Q = np.empty_like(D)
        kernels.rbf_exponents(D, Q, S, g._cpad, g.periodic, g.period, self._hiv, g._pad)
        E = np.exp(Q, out=Q)
        tot = E.sum(axis=2)
        if (min(tot.ravel().tolist()) if tot.size <= 16 else tot.min()) < _TINY:
            E = self._shifted(D, None)
            tot = E.sum(axis=2)
        kernels.rbf_normalise(E, tot, D, self._iv)
        phi = np.empty((B, g.n_features))
        if derivative:
            jac = np.empty((B, g.n_features, g.dim))
            ubar = np.einsum("bjk,bjk->bj", E, D)
        else:
            jac, ubar = self._no_jac, tot
        kernels.rbf_outer(phi, jac, E, D, ubar, g.index, derivative)
        return phi, (jac if derivative else None)

    def unnormalised(self, s: np.ndarray) -> np.ndarray:
        """φ̄(s) (eq 6-25) for one state ``(d,)`` → ``(n,)`` or a batch → ``(B, n)``.

        Diagnostic only (it underflows far from the grid); the features use φ.
        """
        from lrsel.checks import as_states

        S, batched = as_states(s, self.dim, "s")
        D = self.grid.displacement(S)
        E = np.exp(-(D * D) * self._half_inv_var) * self.grid.valid
        out = self.grid.outer(E)
        return out if batched else out[0]
