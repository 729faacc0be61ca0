"""Fused loops for the per-step work of the actor-critic agents, compiled by numba.

The companions of :mod:`lrsel.kernels` for the blocks of VAC, NAC and SAC
(:mod:`lrsel.agents.actor_critic`): the rank-one additions of the Fisher sum and of SAC's
actor step, the eligibility-trace and feature-vector work of the TD-Q and LSTD-Q critics,
and the discount of A and the 1-norm of the Woodbury capacitance matrix of
:mod:`lrsel.critics.lstd_factored`. The same rules hold as there: each kernel performs
exactly the IEEE operations of the NumPy code it replaces, in the same order (numba does not
contract ``a * b + c`` into a fused multiply- add without ``fastmath``), every dot product
stays a NumPy/BLAS call, and ``tests/test_kernels_ac.py`` checks each kernel against its
NumPy reference bit for bit. So results do not depend on whether numba is installed.

The switch is the one of :mod:`lrsel.kernels`: callers test ``lrsel.kernels.ENABLED`` at
every call (``LRSEL_NUMBA=0`` or no numba: the NumPy references run). Each kernel's NumPy
reference is the function ``<name>_reference`` next to it; the blocks call those when the
kernels are off.
"""

from __future__ import annotations

import numpy as np

from lrsel import kernels

__all__ = [
    "abs_colsum_max",
    "abs_colsum_max_reference",
    "add_outer",
    "add_outer_reference",
    "discount_prior",
    "discount_prior_reference",
    "lstdq_vectors",
    "lstdq_vectors_reference",
    "td_trace_step",
    "td_trace_step_reference",
]

_jit = kernels.KernelSet(globals())
NAMES: list[str] = _jit.names
"""Every function of this module compiled by numba."""


# -- rank-one additions: the Fisher sum Σ φφᵀ (4-6) and SAC's actor step (2-43) -------------
@_jit
def add_outer(M, x, y):
    """``M += x yᵀ`` in place, each entry as ``M_ij + x_i y_j`` (no temporary matrix)."""
    for i in range(x.shape[0]):
        xi = x[i]
        for j in range(y.shape[0]):
            M[i, j] = M[i, j] + xi * y[j]


def add_outer_reference(M: np.ndarray, x: np.ndarray, y: np.ndarray, buf: np.ndarray) -> None:
    """NumPy ``M += np.outer(x, y)`` through the preallocated ``buf`` (shape of M)."""
    np.multiply.outer(x, y, out=buf)
    M += buf


# -- TD(λ) on [φ; ψ] (lrsel.critics.tdq, eq 4-18) ------------------------------------------
@_jit
def td_trace_step(trace, params, hat, decay, step):
    """``e ← decay · e + φ̂`` and ``Θ ← Θ + step · e`` (step = α_c δ), in place."""
    for i in range(trace.shape[0]):
        t = trace[i] * decay
        t = t + hat[i]
        trace[i] = t
        params[i] = params[i] + step * t


def td_trace_step_reference(
    trace: np.ndarray, params: np.ndarray, hat: np.ndarray, decay: float, step: float
) -> None:
    trace *= decay
    trace += hat
    params += step * trace


# -- LSTD-Q(λ) (lrsel.critics.lstdq, eqs 2-58 to 2-60) -------------------------------------
@_jit
def lstdq_vectors(hat, e, u, phi, psi, psi_scale, phi_next, gamma, decay, has_next):
    """φ̂ = [φ; c ψ] (c = ``psi_scale``, skipped when 1), ``e ← decay · e + φ̂`` and
    ``u = φ̂ − γ [φ'; 0]`` (``u = φ̂`` without ``has_next``), in place."""
    nc = phi.shape[0]
    for i in range(nc):
        h = phi[i]
        hat[i] = h
        t = e[i] * decay
        e[i] = t + h
        if has_next:
            u[i] = h - gamma * phi_next[i]
        else:
            u[i] = h
    for k in range(psi.shape[0]):
        h = psi[k]
        if psi_scale != 1.0:
            h = h * psi_scale
        i = nc + k
        hat[i] = h
        t = e[i] * decay
        e[i] = t + h
        u[i] = h


def lstdq_vectors_reference(
    hat: np.ndarray,
    e: np.ndarray,
    u: np.ndarray,
    phi: np.ndarray,
    psi: np.ndarray,
    psi_scale: float,
    phi_next: np.ndarray,
    gamma: float,
    decay: float,
    has_next: bool,
) -> None:
    nc = phi.shape[0]
    hat[:nc] = phi
    if psi_scale == 1.0:
        hat[nc:] = psi
    else:
        np.multiply(psi, psi_scale, out=hat[nc:])
    e *= decay
    e += hat
    u[:] = hat
    if has_next:
        u[:nc] -= gamma * phi_next


# -- the 1-norm of LSTD-Q's capacitance matrix (lrsel.critics.lstd_factored) -----------------
@_jit
def abs_colsum_max(C):
    """‖C‖₁ = max_j Σ_i |C_ij|, each column summed over the rows in order (how NumPy reduces
    ``axis=0`` of a row-major array); NaN if any column sum is NaN, as ``max`` gives."""
    m, k = C.shape
    sums = np.zeros(k)
    for i in range(m):
        for j in range(k):
            sums[j] = sums[j] + abs(C[i, j])
    best = -np.inf
    for j in range(k):
        if np.isnan(sums[j]):
            return np.nan
        if sums[j] > best:
            best = sums[j]
    return best


def abs_colsum_max_reference(C: np.ndarray) -> float:
    return float(np.abs(C).sum(axis=0).max())


# -- the discount of LSTD-Q's A after an actor update (eq 4-10) ------------------------------
@_jit
def discount_prior(A, eta, add):
    """``A ← η A`` and ``A_ii ← A_ii + add`` (add = (1 − η) q), in place, in one pass."""
    n = A.shape[0]
    for i in range(n):
        for j in range(A.shape[1]):
            A[i, j] = A[i, j] * eta
        A[i, i] = A[i, i] + add


def discount_prior_reference(A: np.ndarray, eta: float, add: float, restore: bool) -> None:
    """NumPy: ``A *= η``, then (``restore``) ``add`` on the diagonal."""
    A *= eta
    if restore:
        A[np.diag_indices(A.shape[0])] += add
