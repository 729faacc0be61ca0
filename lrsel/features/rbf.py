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

_exp, _add_reduce = np.exp, np.add.reduce  # ``E.sum(axis=2)`` is ``np.add.reduce(E, 2)``
try:  # what ``np.einsum`` calls (``optimize=False``), without its dispatch layer
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover - other NumPy layouts
    _einsum = np.einsum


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
        and ``ubar`` are the same NumPy calls, so the result is identical bit for bit. One
        state (the per-step case) works in arrays kept by the instance (:meth:`_new_work`);
        only the returned φ and ∂φ/∂s are new arrays, which callers may keep.
        """
        g = self.grid
        B = S.shape[0]
        D, Q, tot, ubar = (self._work1 or self._new_work(1)) if B == 1 else self._new_work(B)
        C, P = self._consts or self._kernel_consts()
        kernels.rbf_exponents(D, Q, S, C, P)
        E = _exp(Q, Q)
        _add_reduce(E, 2, None, tot)
        phi = np.empty((B, g.n_features))
        if not derivative:
            if not kernels.rbf_phi(phi, E, tot, g.count, _TINY):
                kernels.rbf_phi(phi, self._shifted_sums(D, tot), tot, g.count, -np.inf)
            return phi, None
        if not kernels.rbf_normalise(E, tot, D, P, _TINY):
            E = self._shifted_sums(D, tot)
            kernels.rbf_normalise(E, tot, D, P, -np.inf)
        jac = np.empty((B, g.n_features, g.dim))
        _einsum("bjk,bjk->bj", E, D, out=ubar)
        kernels.rbf_outer(phi, jac, E, D, ubar, g.count)
        return phi, jac

    def _shifted_sums(self, D: np.ndarray, tot: np.ndarray) -> np.ndarray:
        """:meth:`_shifted` profiles, their sums written into ``tot`` (slow path of
        :meth:`_fused`)."""
        E = self._shifted(D, None)
        _add_reduce(E, 2, None, tot)
        return E

    # Work arrays and packed constants of :meth:`_fused`, made on first use (so RbfGrids
    # pickled before they existed load unchanged).
    _work1: tuple[np.ndarray, ...] | None = None
    _consts: tuple[np.ndarray, np.ndarray] | None = None

    def _new_work(self, B: int) -> tuple[np.ndarray, ...]:
        """D, Q ``(B, d, cmax)`` and the profile sums and ``ubar`` ``(B, d)``; for one state
        they are kept and reused by every call (they never leave :meth:`_fused`)."""
        g = self.grid
        shape = (B, g.dim, g._cpad.shape[1])
        work = (np.empty(shape), np.empty(shape), np.empty((B, g.dim)), np.empty((B, g.dim)))
        if B == 1:
            self._work1 = work
        return work

    def _kernel_consts(self) -> tuple[np.ndarray, np.ndarray]:
        """The grid's constants packed for :func:`lrsel.kernels.rbf_exponents`: ``C`` = the
        padded centres and the padding mask ``(2, d, cmax)``, ``P`` = periodic flag, period,
        ``1/(2b)`` and ``1/b`` ``(4, d)``."""
        g = self.grid
        C = np.stack([g._cpad, g._pad])
        P = np.stack([g.periodic.astype(np.float64), g.period, self._hiv, self._iv])
        self._consts = (C, P)
        return self._consts

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_work1", None)  # scratch, remade on first use
        return state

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
