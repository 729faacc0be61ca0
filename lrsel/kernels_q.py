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

numba is optional, as for :mod:`lrsel.kernels`: without it, or with ``LRSEL_NUMBA=0``,
:data:`ENABLED` is False and the block runs its NumPy code. numba is imported on the first
kernel call only; the compiled code is cached next to this file.
"""

from __future__ import annotations

import os
from importlib.util import find_spec

__all__ = ["ENABLED", "trace_step"]

ENABLED: bool = os.environ.get("LRSEL_NUMBA", "1") != "0" and find_spec("numba") is not None
"""Whether the block uses these kernels (read at every call, so tests can switch it)."""

NAMES: list[str] = []
"""Every function of this module compiled by numba."""

_COMPILED: dict = {}


def _jit(fn):
    """Register ``fn``; compile it with numba on its first call (``py_func``: the plain loop)."""
    NAMES.append(fn.__name__)
    if not ENABLED:
        return fn

    def stub(*args):
        if fn.__name__ not in _COMPILED:
            import numba

            _COMPILED[fn.__name__] = numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
            if globals()[fn.__name__] is stub:  # not if a test put something in its place
                globals()[fn.__name__] = _COMPILED[fn.__name__]
        return _COMPILED[fn.__name__](*args)

    stub.py_func = fn
    stub.__name__ = fn.__name__
    stub.__doc__ = fn.__doc__
    return stub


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
