"""LSTD(λ) critic for V (thesis eqs 2-32 to 2-35 / 6-33 to 6-36).

Per transition (s_k, r_{k+1}, s_{k+1}) with features φ:

    e ← λ e + φ(s_k)                          (2-32; "gamma_lambda": e ← γλ e + φ(s_k))
    A ← A + e (φ(s_k) - γ φ(s_{k+1}))ᵀ        (2-33)
    b ← b + e r_{k+1}                         (2-34)
    θ = A⁻¹ b                                 (2-35)

with ``A₀ = q I``, ``b₀`` given (θ₀ = b₀ / q, section 7-1-1) and e = 0 at the start of every
trial, so the first step's trace is φ(s₀) (the thesis' ``e₀ = φ(s₀)``). A true terminal s'
uses φ(s') = 0.

Two update modes:

* ``"per_step"``: θ after every transition, by the recursive (Sherman–Morrison) update of
  ``B = A⁻¹``: with ``u = φ(s) - γφ(s')``,
  ``B ← B - (B e)(uᵀ B) / (1 + uᵀ B e)`` and ``θ ← θ + B e (r - uᵀθ) / (1 + uᵀ B e)``.
  O(n²) per step, done in place with BLAS ``dger`` — no O(n³) solve.
  Its rounding error scales like ε / (q · visits) (B starts at I/q): with a tiny q
  (≲ 1e-8) call :meth:`LstdCritic.resync` now and then (one O(n³) inverse) to restart it
  from A.
* ``"batched"``: A and b are accumulated and θ is solved once every ``block_trials``
  trials (section 6-7-3: end of a trial, or of a block of four trials on the arm) by an LU
  factorisation.

In both modes the rank-one terms of A are buffered and added with one matrix product per
``buffer_rows`` steps (what section 7-2-2 did by moving the update of A out of the real-time
loop); reading ``LstdCritic.A`` flushes them first.

Conditioning (section 7-2-2: with 2401 RBFs A became ill conditioned before a solution was
learned). After every trial the 1-norm condition number of A is stored in ``cond``: exact as
``‖A‖₁‖A⁻¹‖₁`` in per-step mode, LAPACK's ``dgecon`` estimate from the LU factors in batched
mode. Above ``cond_warn`` an :class:`IllConditionedWarning` is emitted.
"""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np
import scipy.linalg as sla
from scipy.linalg import blas, lapack

from lrsel import kernels
from lrsel.checks import as_int, as_per_dim, as_positive, as_unit
from lrsel.critics.base import LinearCritic, TraceDecay
from lrsel.features.base import Features

__all__ = ["LstdSystem", "LstdStatistics", "LstdCritic", "IllConditionedWarning", "Mode"]

Mode = Literal["per_step", "batched"]

# Sherman–Morrison is abandoned for a fresh inverse when |1 + uᵀBe| falls below this
# fraction of max(1, |uᵀBe|), i.e. when A + e uᵀ is singular to working precision.
_SM_BREAKDOWN = 1e-12


class IllConditionedWarning(RuntimeWarning):
    """The LSTD matrix A is numerically close to singular (θ = A⁻¹b is unreliable)."""


class LstdSystem:
    """The linear system ``A θ = b`` of LSTD, with rank-one accumulation and solving.

    Shared by :class:`LstdCritic` and :class:`lrsel.critics.LstdQCritic`.

    Parameters
    ----------
    n:
        Number of unknowns.
    q:
        ``A₀ = q I`` (``> 0``).
    b0:
        ``b₀``, scalar or ``(n,)``.
    recursive:
        Maintain ``B = A⁻¹`` and θ after every :meth:`record` (per-step mode).
    buffer_rows:
        Rank-one terms buffered before they are added to A with one matrix product.
    cond_warn:
        Warn when the condition number found by :meth:`condition_number` exceeds this;
        ``None`` disables the warning.
    """

    def __init__(
        self,
        n: int,
        q: float,
        b0: np.ndarray | float,
        recursive: bool,
        buffer_rows: int,
        cond_warn: float | None,
    ) -> None:
        self.n = as_int(n, "n", minimum=1)
        self.q = as_positive(q, "q")
        self.b0 = as_per_dim(b0, self.n, "b0")
        self.recursive = bool(recursive)
        self.buffer_rows = as_int(buffer_rows, "buffer_rows", minimum=1)
        self.cond_warn = None if cond_warn is None else as_positive(cond_warn, "cond_warn")
        self._E = np.empty((self.buffer_rows, self.n))
        self._U = np.empty((self.buffer_rows, self.n))
        self._Be = np.empty(self.n)
        self._uB = np.empty(self.n)
        self.reset()

    def reset(self) -> None:
        n = self.n
        self.A = np.eye(n) * self.q
        self.b = self.b0.copy()
        self.theta = self.b0 / self.q
        self.B = np.eye(n) / self.q if self.recursive else None
        self._m = 0
        self._lu: tuple[np.ndarray, np.ndarray] | None = None
        self.cond = 1.0
        self.steps = 0

    # -- accumulation ------------------------------------------------------------------
    def record(self, e: np.ndarray, u: np.ndarray, r: float) -> float:
        """Add ``e uᵀ`` to A and ``r e`` to b; returns ``r - uᵀθ`` (the TD error).

        ``r - uᵀθ = r + γV(s') - V(s)`` with the θ before this step.
        """
        return self._recorded(e, u, self._buffer(e, u, r))

    def step(
        self,
        e: np.ndarray,
        u: np.ndarray,
        phi: np.ndarray,
        phi_next: np.ndarray,
        decay: float,
        gamma: float,
        r: float,
        terminal: bool,
    ) -> float:
        """One LSTD(λ) transition on validated features (:meth:`LstdCritic._update`): the
        trace ``e ← decay e + φ`` and ``u = φ - γφ'`` (``φ`` if ``terminal``) in place, then
        :meth:`record`; with the kernels one fused loop for all the elementwise work."""
        if not kernels.ENABLED:
            e *= decay
            e += phi
            if terminal:
                u[:] = phi
            else:
                np.multiply(phi_next, -gamma, out=u)
                u += phi
            return self.record(e, u, r)
        m = self._m
        kernels.lstd_step(self._E, self._U, m, self.b, e, u, phi, phi_next, decay, gamma, r,
                          terminal)  # fmt: skip
        self._m = m + 1
        return self._recorded(e, u, r - float(u.dot(self.theta)))

    def _recorded(self, e: np.ndarray, u: np.ndarray, delta: float) -> float:
        """The rest of :meth:`record` once the step is buffered: flush a full buffer, drop
        the LU factors, and (per-step mode) the Sherman–Morrison update; returns δ."""
        if self._m == self.buffer_rows:
            self.flush()
        self._lu = None
        self.steps += 1
        if self.recursive:
            self._sherman_morrison(e, u, delta)
        return delta

    def _buffer(self, e: np.ndarray, u: np.ndarray, r: float) -> float:
        """Buffer the rank-one term ``e uᵀ`` (added to A at the next flush), add ``r e`` to b;
        returns ``r - uᵀθ`` with the θ before this step."""
        delta = r - float(u.dot(self.theta))  # BLAS ddot, as u @ θ, with less overhead
        m = self._m
        if kernels.ENABLED:
            kernels.lstd_record(self._E[m], self._U[m], self.b, e, u, r)
        else:
            self._E[m] = e
            self._U[m] = u
            self.b += r * e
        self._m = m + 1
        return delta

    def _sherman_morrison(self, e: np.ndarray, u: np.ndarray, delta: float) -> None:
        B, Be, uB = self.B, self._Be, self._uB
        np.dot(B, e, out=Be)
        np.dot(u, B, out=uB)
        denom = 1.0 + float(u @ Be)
        if not abs(denom) > _SM_BREAKDOWN * max(1.0, abs(denom - 1.0)):
            # A + e uᵀ is (numerically) singular: the rank-one formula breaks down
            self.flush()
            self.resync()
            return
        self.theta += Be * (delta / denom)
        # B ← B - (B e)(uᵀB)/denom, in place: on the Fortran view Bᵀ, dger adds α x yᵀ
        blas.dger(-1.0 / denom, uB, Be, a=B.T, overwrite_a=True)

    def flush(self) -> None:
        """Add the buffered rank-one terms to A (one BLAS ``dgemm``, in place)."""
        m = self._m
        if m:
            blas.dgemm(
                1.0, self._U[:m], self._E[:m], beta=1.0, c=self.A.T, trans_a=1, overwrite_c=1
            )
            self._m = 0

    # -- solving -----------------------------------------------------------------------
    def _factor(self) -> bool:
        """LU factors of A (cached until A changes); False if A is exactly singular."""
        self.flush()
        if self._lu is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", sla.LinAlgWarning)
                self._lu = sla.lu_factor(self.A, check_finite=False)
        return bool(np.all(np.diagonal(self._lu[0]) != 0.0))

    def _singular(self) -> np.ndarray:
        """Pseudo-inverse of a singular A (minimum-norm least squares), with a warning."""
        warnings.warn(
            f"LSTD matrix A is singular after {self.steps} steps (n = {self.n}); using the "
            "minimum-norm least-squares solution",
            IllConditionedWarning,
            stacklevel=4,
        )
        self.cond = np.inf
        return sla.pinv(self.A)

    def solve(self) -> np.ndarray:
        """θ = A⁻¹ b from a fresh LU factorisation (pseudo-inverse if A is singular)."""
        if self._factor():
            self.theta = sla.lu_solve(self._lu, self.b, check_finite=False)
        else:
            self.theta = self._singular() @ self.b
        return self.theta

    def resync(self) -> None:
        """Recompute θ and (per-step mode) B = A⁻¹ from scratch, removing rounding drift."""
        if self._factor():
            self.theta = sla.lu_solve(self._lu, self.b, check_finite=False)
            if self.recursive:
                B = sla.lu_solve(self._lu, np.eye(self.n), check_finite=False)
                self.B = np.ascontiguousarray(B)
        else:
            P = self._singular()
            self.theta = P @ self.b
            if self.recursive:
                self.B = np.ascontiguousarray(P)

    def condition_number(self) -> float:
        """1-norm condition number of A: exact (per-step) or LAPACK estimate (batched)."""
        self.flush()
        anorm = float(np.abs(self.A).sum(axis=0).max())
        if self.recursive:
            cond = anorm * float(np.abs(self.B).sum(axis=0).max())
        elif self._factor():
            rcond, _ = lapack.dgecon(self._lu[0], anorm, norm="1")
            cond = np.inf if rcond == 0.0 else 1.0 / rcond
        else:
            cond = np.inf
        return self._record_cond(cond)

    def _record_cond(self, cond: float) -> float:
        """Keep ``cond`` and warn if it exceeds ``cond_warn`` (the caller's caller is named)."""
        self.cond = cond
        if self.cond_warn is not None and not cond <= self.cond_warn:
            warnings.warn(
                f"LSTD matrix A is ill conditioned: cond_1(A) = {cond:.3g} > {self.cond_warn:.3g}"
                f" after {self.steps} steps (n = {self.n}); θ = A⁻¹b is unreliable",
                IllConditionedWarning,
                stacklevel=4,
            )
        return cond

    def end_trial(self, trials: int, block_trials: int) -> None:
        """After trial number ``trials``: per-step, refresh θ = B b (dropping the recursion's
        rounding drift in θ) and ``cond``; batched, solve after every ``block_trials``."""
        if self.recursive:
            self.flush()
            self.theta = self.B @ self.b
            self.condition_number()
        elif trials % block_trials == 0:
            self.solve()
            self.condition_number()

    def set_prior(self, q: float) -> None:
        """Replace ``A₀ = qI`` by the new q, keeping every recorded step: A ← A + (q' − q)I,
        θ re-solved (O(n³)). The result equals LSTD started with A₀ = q'I on the same data
        (b₀ is kept)."""
        q = as_positive(q, "q")
        self.flush()
        self.A[np.diag_indices(self.n)] += q - self.q
        self.q = q
        self._lu = None
        self.resync()
        self.condition_number()

    def forget(self, eta: float, restore_prior: bool = True) -> None:
        """Discount old statistics: ``A ← ηA (+ (1-η) A₀)``, ``b ← ηb`` (eqs 2-64, 4-10).

        ``restore_prior=True`` re-adds the share of ``A₀ = qI`` lost by the discount (eq 4-10,
        VAC); ``False`` is the plain NAC discount of eq 2-64. θ is re-solved (O(n³)).
        """
        eta = as_unit(eta, "eta")
        self.flush()
        self.A *= eta
        if restore_prior:
            self.A[np.diag_indices(self.n)] += (1.0 - eta) * self.q
        self.b *= eta
        self._lu = None
        self.resync()


class LstdStatistics:
    """What every LSTD critic does with its statistics: an :class:`LstdSystem` ``system``,
    an eligibility ``trace`` over its unknowns, and ``trials``/``block_trials`` counters."""

    system: LstdSystem
    trace: np.ndarray
    trials: int
    block_trials: int

    @property
    def cond(self) -> float:
        """1-norm condition number of A at the last ``end_trial``/``solve``."""
        return self.system.cond

    def end_trial(self) -> None:
        """Reset the trace; per-step: refresh the solution from B b; batched: solve after
        every block of ``block_trials`` trials."""
        self.trace[:] = 0.0
        self.trials += 1
        self.system.end_trial(self.trials, self.block_trials)

    def solve(self) -> None:
        """Solve A x = b now (LU) and refresh ``cond``."""
        self.system.solve()
        self.system.condition_number()

    def resync(self) -> None:
        """Recompute the solution (and, per-step, B = A⁻¹) from A and b, discarding rounding
        drift."""
        self.system.resync()

    def forget(self, eta: float, restore_prior: bool = True) -> None:
        """Discount A, b and the trace by η after an actor update (Algorithms 2.1 and 4.1:
        "e ← η e, A ← η A, b ← η b"; eqs 2-64 / 4-10), see :meth:`LstdSystem.forget`."""
        self.system.forget(eta, restore_prior)
        self.trace *= eta

    def reset(self) -> None:
        self.system.reset()
        self.trace[:] = 0.0
        self.trials = 0


class LstdCritic(LstdStatistics, LinearCritic):
    """LSTD(λ) state-value critic, V(s) = θᵀφ(s).

    Parameters
    ----------
    features:
        Feature map φ (e.g. :class:`lrsel.features.RbfGrid`).
    gamma:
        Discount factor γ, default 0.97 (Tables 4-1, 6-1, 6-3).
    lam:
        Trace decay λ, default 0.3 (VGBP-LSTD, sections 6-7-1 and 6-7-3).
    q:
        ``A₀ = q I``, default 0.5 (sections 6-7-1 and Table 6-4; VAC used 1e-3).
    b0:
        ``b₀`` (scalar or ``(n,)``), default 0, so θ₀ = b₀ / q = 0 (optimistic for negative
        rewards, section 7-1-1).
    mode:
        ``"per_step"`` (recursive, θ after every step) or ``"batched"`` (θ solved every
        ``block_trials`` trials), default ``"per_step"``.
    trace_decay:
        ``"lambda"`` (thesis, default) or ``"gamma_lambda"`` (conventional LSTD(λ)).
    block_trials:
        Trials per batched solve, default 1 (the arm used 4, section 6-7-3).
    cond_warn:
        Condition-number threshold of the :class:`IllConditionedWarning`, default 1e8;
        ``None`` disables it.
    buffer_rows:
        Steps buffered before the rank-one terms are added to A, default 256.
    cache_jacobian:
        Also keep ∂φ/∂s' of the last observed s' (for agents that need ∂V/∂s there).

    Attributes
    ----------
    theta:
        θ ``(n,)``. ``A``, ``b``: the LSTD statistics (reading ``A`` flushes the buffer).
    cond:
        1-norm condition number of A at the last ``end_trial``/``solve``.
    """

    def __init__(
        self,
        features: Features,
        gamma: float = 0.97,
        lam: float = 0.3,
        q: float = 0.5,
        b0: np.ndarray | float = 0.0,
        mode: Mode = "per_step",
        trace_decay: TraceDecay = "lambda",
        block_trials: int = 1,
        cond_warn: float | None = 1e8,
        buffer_rows: int = 256,
        cache_jacobian: bool = False,
    ) -> None:
        super().__init__(features, gamma, lam, trace_decay, cache_jacobian)
        if mode not in ("per_step", "batched"):
            raise ValueError(f"mode: expected 'per_step' or 'batched', got {mode!r}")
        self.mode: Mode = mode
        self.block_trials = as_int(block_trials, "block_trials", minimum=1)
        n = self.n_features
        self.system = LstdSystem(n, q, b0, mode == "per_step", buffer_rows, cond_warn)
        self.trace = np.zeros(n)
        self._u = np.empty(n)
        self.trials = 0

    @property
    def theta(self) -> np.ndarray:
        return self.system.theta

    @property
    def A(self) -> np.ndarray:
        """The LSTD matrix A ``(n, n)`` including every recorded step (flushes the buffer)."""
        self.system.flush()
        return self.system.A

    @property
    def b(self) -> np.ndarray:
        return self.system.b

    def _update(self, phi: np.ndarray, r: float, phi_next: np.ndarray, terminal: bool) -> float:
        return self.system.step(
            self.trace, self._u, phi, phi_next, self._decay, self.gamma, r, terminal
        )
