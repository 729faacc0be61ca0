"""Fused loop of the linear action-value update (Sarsa(λ), Q(λ)), compiled by numba.

:class:`lrsel.critics.action_values.LinearActionValues` updates, per transition, every entry
of the eligibility trace e ``(A, n)`` and of the weights θ ``(A, n)`` (eqs. 6-13, 6-14):

    e ← λ e;  e_a += φ(s);  θ ← θ + (α δ) e

In NumPy these are three passes over the arrays and one temporary (``(α δ) e``), ≈ 25 µs per
step at A·n = 1200 on the pendulum, dominated by call overhead; one loop does it in ≈ 2 µs.
The loop performs exactly the IEEE operations of the NumPy code in the same order (per entry
``v = e λ``, ``v + φ_j`` in row a, ``θ + c v`` with ``c = α δ`` formed by the caller), and
numba does not contract ``θ + c v`` into a fused multiply-add without ``fastmath``; so the
result is identical bit for bit (``tests/test_kernels_q.py`` checks it). δ itself, a dot
product whose summation order BLAS chooses, stays a NumPy call.

numba is optional, as for :mod:`lrsel.kernels`, whose switch this shares: without it, or
with ``LRSEL_NUMBA=0``, :data:`lrsel.kernels.ENABLED` is False and the block runs its NumPy
code. numba is imported on the first kernel call only; the compiled code is cached next to
this file.
"""

from __future__ import annotations

from lrsel.kernels import KernelSet

__all__ = ["trace_step"]

_jit = KernelSet(globals())
NAMES: list[str] = _jit.names
"""Every function of this module compiled by numba."""


@_jit
def trace_step(theta_out, theta, e, a, phi, decay, c):
    """``e ← decay e``, ``e[a] += phi``, ``theta_out = theta + c e`` (in place on ``e``).

    ``theta_out`` may be ``theta`` itself (an in-place update) or another ``(A, n)`` buffer.
    """
    A, n = e.shape
    for b in range(A):
        if b == a:
            for j in range(n):
                v = e[b, j] * decay
                v = v + phi[j]
                e[b, j] = v
                theta_out[b, j] = theta[b, j] + c * v
        else:
            for j in range(n):
                v = e[b, j] * decay
                e[b, j] = v
                theta_out[b, j] = theta[b, j] + c * v
