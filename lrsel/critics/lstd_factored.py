"""The LSTD system ``A θ = b`` solved after every step from LU factors plus Woodbury terms.

The per-step mode of :class:`lrsel.critics.LstdSystem` keeps ``B = A⁻¹`` by Sherman–Morrison,
so every discount of an actor-critic (``A ← ηA + (1−η)A₀``, ``b ← ηb``, eq 4-10; ``A ← ηA``,
eq 2-64) costs a fresh inverse (an LU and n solves, ~8/3 n³ flops). VAC and NAC discount
after every actor update, about every other step. This mode gives the same θ = A_k⁻¹ b_k
after every step (eq 2-35 / 2-63, to rounding) without an inverse:

* at a *refactorisation* A_f = A is LU-factored (``getrf``, ~2/3 n³ flops) and θ = A_f⁻¹ b;
* each step adds the rank-one term ``e_k u_kᵀ`` (eq 2-33 / 2-61) to the list E, U since the
  refactorisation: ``A_k = A_f + E Uᵀ`` with m columns. One triangular solve gives
  ``z_k = A_f⁻¹ e_k`` (a new column of Z = A_f⁻¹E), ``y = A_f⁻¹ b_k`` is kept by
  ``y ← y + r z_k``, and by the Woodbury identity

      θ_k = A_k⁻¹ b_k = y − Z (I_m + Uᵀ Z)⁻¹ Uᵀ y,

  a solve with the m×m capacitance matrix C = I_m + UᵀZ (grown by one row and column per
  step). O(n² + mn + m³) per step;
* a refactorisation happens when m reaches ``cap``, at every discount that re-adds A₀
  (:meth:`forget` with ``restore_prior=True``), at :meth:`solve`/:meth:`resync`, at the end of
  every trial, and when C is numerically singular (LAPACK's reciprocal condition estimate of C
  below ``_CAP_RCOND``): the Woodbury correction would lose accuracy, a fresh LU does not;
* ``forget(η, restore_prior=False)`` (eq 2-64) scales A and b alike, so θ, y, Z and C are
  unchanged (A_f ← ηA_f is kept as a scale on its LU factors and E ← ηE): O(n²), no
  refactorisation.

A singular A (an exactly zero pivot of its LU) falls back to the minimum-norm least-squares
θ = pinv(A) b with :class:`lrsel.critics.IllConditionedWarning`, as the recursive mode does;
while A stays singular every step refactorises.

Conditioning: ``cond`` (after every trial) is LAPACK's ``dgecon`` 1-norm estimate from the LU
factors, not the exact ‖A‖₁‖A⁻¹‖₁ of the recursive mode (which has A⁻¹ at hand).

Results differ from the recursive mode's only by rounding (the same θ by a different
sequence of floating-point operations; measured in :mod:`lrsel.critics.lstdq`).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import blas, lapack

from lrsel import kernels, kernels_ac
from lrsel.checks import as_int, as_unit
from lrsel.critics.lstd import LstdSystem

__all__ = ["FactoredLstdSystem", "DEFAULT_CAP"]

DEFAULT_CAP = 32
"""Woodbury terms kept before a refactorisation (chosen by measurement, see lstdq.py)."""

# refactorise instead of solving with C when its reciprocal 1-norm condition estimate is below
# this (the Woodbury correction would then carry ≲ 8 correct digits)
_CAP_RCOND = 1e-8


class FactoredLstdSystem(LstdSystem):
    """:class:`lrsel.critics.LstdSystem` with θ = A⁻¹b after every step from LU + Woodbury.

    Parameters
    ----------
    n, q, b0, cond_warn:
        As in :class:`lrsel.critics.LstdSystem`.
    cap:
        Most Woodbury terms (steps) kept before a refactorisation, default ``DEFAULT_CAP``.

    ``B`` is ``None``: A⁻¹ is never formed. ``A`` is the matrix at the last refactorisation
    until :meth:`flush` adds the terms since then.
    """

    def __init__(
        self,
        n: int,
        q: float,
        b0: np.ndarray | float,
        cond_warn: float | None,
        cap: int = DEFAULT_CAP,
    ) -> None:
        cap = as_int(cap, "cap", minimum=1)
        n = as_int(n, "n", minimum=1)
        self._Z = np.empty((cap, n))
        self._C = np.empty((cap, cap))
        super().__init__(n, q, b0, False, cap, cond_warn)
        self.cap = cap

    def reset(self) -> None:
        super().reset()
        self.B = None
        self.refactorisations = 0
        # A_f = _scale · M, _lu the LU factors of Mᵀ (A is C-ordered: its transpose is the
        # Fortran array LAPACK factors without a transposing copy; solves use trans=1)
        self._scale = 1.0
        self._y = self.theta.copy()  # A_f⁻¹ b
        # A₀ = qI: its LU is I·q with no pivoting (getrf of a diagonal matrix)
        self._lu = (np.eye(self.n) * self.q, np.arange(self.n, dtype=np.int32))

    # -- accumulation ------------------------------------------------------------------
    def record(self, e: np.ndarray, u: np.ndarray, r: float) -> float:
        """Add ``e uᵀ`` to A and ``r e`` to b, θ = A⁻¹b; returns ``r - uᵀθ`` (θ before)."""
        delta = self._buffer(e, u, r)
        m = self._m - 1
        self.steps += 1
        if self._lu is None or self._m == self.cap:
            self._refactor()
            return delta
        z = self._Z[m]
        z[:] = lapack.dgetrs(self._lu[0], self._lu[1], e, trans=1)[0]
        if self._scale != 1.0:
            z /= self._scale
        self._y += r * z
        Z, U, C = self._Z[: m + 1], self._U[: m + 1], self._C
        np.dot(Z, u, out=C[m, : m + 1])  # row m: u_mᵀ z_j
        C[:m, m] = U[:m] @ z  # column m: u_iᵀ z_m
        C[m, m] += 1.0
        if not self._woodbury():
            self._refactor()
        return delta

    def _woodbury(self) -> bool:
        """θ = y − Z C⁻¹ Uᵀ y; False if C is numerically singular (θ left unchanged)."""
        m = self._m
        Cm = self._C[:m, :m]
        lu, piv, info = lapack.dgetrf(Cm)
        if info != 0:
            return False
        if kernels.ENABLED:
            cnorm = float(kernels_ac.abs_colsum_max(Cm))  # ‖C‖₁, the same bits
        else:
            cnorm = kernels_ac.abs_colsum_max_reference(Cm)
        rcond, _ = lapack.dgecon(lu, cnorm, norm="1")
        if not rcond >= _CAP_RCOND:
            return False
        g, _ = lapack.dgetrs(lu, piv, self._U[:m] @ self._y)
        self.theta = self._y - g @ self._Z[:m]
        return True

    def flush(self) -> None:
        """Add the rank-one terms since the last refactorisation to A (one ``dgemm``); the
        LU factors are then stale and the next step or solve refactorises."""
        m = self._m
        if m:
            blas.dgemm(
                1.0, self._U[:m], self._E[:m], beta=1.0, c=self.A.T, trans_a=1, overwrite_c=1
            )
            self._m = 0
            self._lu = None

    # -- solving -----------------------------------------------------------------------
    def _factor(self) -> bool:
        """LU factors of A (LAPACK ``getrf`` directly); False if A is exactly singular."""
        self.flush()
        if self._lu is None:
            lu, piv, info = lapack.dgetrf(self.A.T)
            self._lu = (lu, piv)
            return info == 0
        return bool(np.all(np.diagonal(self._lu[0]) != 0.0))

    def _refactor(self) -> None:
        """LU of the current A, θ = y = A⁻¹b (pseudo-inverse with a warning if singular)."""
        self.flush()
        self._lu = None
        self._scale = 1.0
        self.refactorisations += 1
        if self._factor():
            self._y = lapack.dgetrs(self._lu[0], self._lu[1], self.b, trans=1)[0]
            self.theta = self._y.copy()
        else:
            self._lu = None  # singular: no Woodbury base; the next step refactorises
            self.theta = self._singular() @ self.b

    def solve(self) -> np.ndarray:
        """θ = A⁻¹ b from a fresh LU factorisation (pseudo-inverse if A is singular)."""
        self._refactor()
        return self.theta

    def resync(self) -> None:
        """Refactorise A and recompute θ, removing the Woodbury terms' rounding."""
        self._refactor()

    def condition_number(self) -> float:
        """LAPACK ``dgecon`` estimate of the 1-norm condition number of A (refactorises if
        there are Woodbury terms); warns above ``cond_warn``."""
        if self._m or self._lu is None:
            self._refactor()
        if self._lu is None:
            cond = np.inf
        else:
            anorm = float(np.abs(self.A).sum(axis=0).max()) / self._scale
            # cond_1(A) = cond_∞(Aᵀ), and ‖Aᵀ‖_∞ = ‖A‖₁
            rcond, _ = lapack.dgecon(self._lu[0], anorm, norm="I")
            cond = np.inf if rcond == 0.0 else 1.0 / rcond
        return self._record_cond(cond)

    def end_trial(self, trials: int, block_trials: int) -> None:
        """After every trial: refactorise (θ = A⁻¹b afresh) and refresh ``cond``."""
        self._refactor()
        self.condition_number()

    def forget(self, eta: float, restore_prior: bool = True) -> None:
        """Discount old statistics: ``A ← ηA (+ (1-η) A₀)``, ``b ← ηb`` (eqs 2-64, 4-10).

        ``restore_prior=True`` re-adds the share of ``A₀ = qI`` lost by the discount (eq 4-10,
        VAC): one refactorisation (LU, O(n³)). ``False`` is the plain NAC discount of eq 2-64:
        θ = (ηA)⁻¹(ηb) is unchanged, so only A, b and the Woodbury terms are scaled (O(n²)).
        """
        eta = as_unit(eta, "eta")
        if restore_prior or eta == 0.0 or self._lu is None:
            self.flush()
            add = (1.0 - eta) * self.q if restore_prior else 0.0
            if kernels.ENABLED and restore_prior:
                kernels_ac.discount_prior(self.A, eta, add)  # one pass, the same numbers
            else:
                kernels_ac.discount_prior_reference(self.A, eta, add, restore_prior)
            self.b *= eta
            self._refactor()
            return
        m = self._m
        self.A *= eta
        self._E[:m] *= eta
        self.b *= eta
        self._scale *= eta  # A_f ← ηA_f; Z = A_f⁻¹E, C, y = A_f⁻¹b and θ are unchanged
