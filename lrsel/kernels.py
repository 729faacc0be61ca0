"""Fused loops for the per-step hot paths of the numerical blocks, compiled by numba.

The agents call the blocks (LLR fits, RBF features, LSTD updates) once or a few times per
control step on small arrays, where NumPy's per-call overhead (≈ 0.5-1 µs per array
operation) outweighs the arithmetic. Each kernel here fuses a run of *elementwise* work —
subtractions, angle wraps, scalings, products, copies, comparisons — into one loop.

Bit-for-bit rule: every reduction whose order NumPy or BLAS chooses (matrix products, dot
products, ``sum``, ``einsum``) and NumPy's vectorised ``exp`` (which differs from libm's in
the last bit for about 5 % of arguments) stay the same NumPy/BLAS calls on both paths; the
kernels only perform the IEEE operations the NumPy code performs, in the same order, and
numba does not contract ``a * b + c`` into a fused multiply-add without ``fastmath``. One
LAPACK routine, ``dgelsy`` of the LLR fits, is called from compiled code, but it is SciPy's
own (:func:`dgelsy`), the one the NumPy path calls through SciPy's wrapper. So
results are identical with and without numba (``tests/test_kernels.py`` checks every kernel
against its NumPy reference bit for bit), and learning curves do not depend on whether the
optional ``fast`` extra is installed.

numba is optional (``pip install 'lrsel[fast]'``). Without it, or with the environment
variable ``LRSEL_NUMBA=0``, :data:`ENABLED` is False and the blocks run their NumPy code.
Compiled code is cached next to this file (``cache=True``), so only the first use on a
machine pays the compilation (a few seconds, see docs/results/speed.md).
"""

from __future__ import annotations

import os
from importlib.util import find_spec

import numpy as np
from scipy.linalg import lapack

__all__ = [
    "ENABLED",
    "KernelSet",
    "add_sq_dist",
    "llr_design",
    "llr_lstsq",
    "smooth_scores",
    "rbf_exponents",
    "rbf_normalise",
    "rbf_outer",
    "lstd_record",
]

ENABLED: bool = os.environ.get("LRSEL_NUMBA", "1") != "0" and find_spec("numba") is not None
"""Whether the blocks use these kernels (read at every call, so tests can switch it)."""


class KernelSet:
    """The numba kernels of one module, compiled together on the first call of any of them.

    Used as the decorator of each kernel (``_jit = KernelSet(globals())``). Importing numba
    and initialising its compiler costs about 1 s per process, which a process that never
    runs an agent (``lrsel list``, the CLI's parent) should not pay; so a decorated function
    becomes a stub whose first call compiles every kernel of the module (callees first, so
    kernels calling kernels see compiled code) and puts the compiled functions in place of
    the stubs still in the module (not of functions a test put in their place).
    ``stub.py_func`` is the plain loop. Without numba (:data:`ENABLED` False) the functions
    stay plain Python.
    """

    def __init__(self, namespace: dict) -> None:
        self.namespace = namespace
        self.names: list[str] = []
        """Every function registered (the public kernels and their helpers)."""
        self._stubs: dict = {}
        self._compiled: dict = {}
        self._prepare: list = []

    def prepare(self, hook):
        """Register ``hook()`` to run once before the first compilation (e.g. to make a
        native routine known to numba); a decorator."""
        self._prepare.append(hook)
        return hook

    def __call__(self, fn):
        self.names.append(fn.__name__)
        if not ENABLED:
            return fn
        compiled = self._compiled

        def stub(*args):
            if not compiled:
                self._compile_all()
            return compiled[fn.__name__](*args)

        stub.py_func = fn
        stub.__name__ = fn.__name__
        stub.__doc__ = fn.__doc__
        self._stubs[fn.__name__] = (fn, stub)
        return stub

    def _compile_all(self) -> None:
        import numba

        for hook in self._prepare:
            hook()
        for name, (fn, stub) in self._stubs.items():  # definition order: callees first
            self._compiled[name] = numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
            if self.namespace[name] is stub:
                self.namespace[name] = self._compiled[name]


_jit = KernelSet(globals())
NAMES: list[str] = _jit.names
"""Every function of this module compiled by numba (the public kernels and their helpers)."""


# -- LLR (lrsel.llr) ------------------------------------------------------------------------
@_jit
def _nearer_wrap(d, period):
    """``min(d, P - d)`` for ``0 <= d < P``: the distance the other way round the circle."""
    s = period - d
    return s if s < d else d


@_jit
def add_sq_dist(dist, sqn, Xw, xw, cols, period_w, size):
    """``dist += sqn``, then the wrapped squared differences of the periodic columns.

    ``dist`` (N,) holds ``-2 (W x_i)·(W x)`` over the linear inputs (a BLAS gemv); ``Xw``
    (N, n) the scaled inputs, ``xw`` the scaled query, ``cols`` the periodic columns with
    scaled periods ``period_w``. Per column, over the ``size`` filled slots (the others
    hold +inf): ``d = |Xw_ij - xw_j| mod P``, ``min(d, P - d)²``
    (:meth:`lrsel.llr.SampleMemory.nearest`). ``fmod`` is ``d`` itself for ``0 <= d < P``,
    so a column takes it only when some ``d >= P``: a call inside the loop keeps the loop
    scalar, 8× slower.
    """
    for i in range(dist.shape[0]):
        dist[i] += sqn[i]
    for c in range(cols.shape[0]):
        j = cols[c]
        period = period_w[j]
        q = xw[j]
        wide = False
        for i in range(size):
            wide |= abs(Xw[i, j] - q) >= period
        if wide:
            for i in range(size):
                d = abs(Xw[i, j] - q)
                if d >= period:
                    d = np.fmod(d, period)
                d = _nearer_wrap(d, period)
                dist[i] += d * d
        else:
            for i in range(size):
                d = _nearer_wrap(abs(Xw[i, j] - q), period)
                dist[i] += d * d


@_jit
def _design_rows(A, X, idx, x, periodic, periods, scaling):
    """The loop of :func:`llr_design` (a helper, so that replacing ``llr_design`` in a test
    cannot reach into :func:`llr_system`)."""
    n = x.shape[0]
    for r in range(idx.shape[0]):
        row = idx[r]
        for j in range(n):
            z = X[row, j] - x[j]
            if periodic[j]:
                p = periods[j]
                h = 0.5 * p
                z = (z + h) % p - h
            A[r, j] = z * scaling[j]
        A[r, n] = 1.0


@_jit
def llr_design(A, X, idx, x, periodic, periods, scaling):
    """Regression matrix ``A = [W (x_i - x), 1]`` of the neighbours ``idx`` (in place).

    Periodic inputs are wrapped to ``[-P/2, P/2)`` as ``(z + P/2) % P - P/2``
    (:meth:`lrsel.llr.LocalLinearModel._design`).
    """
    _design_rows(A, X, idx, x, periodic, periods, scaling)


def dgelsy(A, B, jpvt, rcond, work, ints):
    """LAPACK ``dgelsy`` on Fortran-ordered ``A`` (M, N) and ``B`` (M, NRHS), in place.

    ``ints`` (int32) is ``[M, N, NRHS, LDA, LDB, RANK, LWORK, INFO]``, ``rcond`` a 1-array,
    ``work`` of LWORK doubles, ``jpvt`` (N,) int32 zeros; returns the rank (also in
    ``ints[5]``). Plain Python: SciPy's wrapper of the routine; in compiled kernels the same
    routine of SciPy's LAPACK called directly (registered by :func:`_native_dgelsy`), so the
    two give the same bits without the wrapper's 5-10 µs per call.
    """
    _, _, _, rank, info = lapack.dgelsy(A, B, jpvt, rcond[0], int(ints[6]), 1, 1)
    ints[5], ints[7] = rank, info
    return ints[5]


@_jit.prepare
def _native_dgelsy() -> None:
    """Make SciPy's ``dgelsy`` a symbol numba links against and :func:`dgelsy` call it in
    compiled code (a link-time symbol, so compiled kernels stay cacheable)."""
    import llvmlite.binding as llvm
    from numba import types
    from numba.extending import get_cython_function_address, overload

    global _DGELSY
    address = get_cython_function_address("scipy.linalg.cython_lapack", "dgelsy")
    llvm.add_symbol("lrsel_dgelsy", address)
    _DGELSY = types.ExternalFunction("lrsel_dgelsy", types.void(*([types.voidptr] * 13)))

    @overload(dgelsy)
    def _compiled_dgelsy(A, B, jpvt, rcond, work, ints):
        def call(A, B, jpvt, rcond, work, ints):
            _DGELSY(
                ints[0:1].ctypes, ints[1:2].ctypes, ints[2:3].ctypes, A.ctypes,
                ints[3:4].ctypes, B.ctypes, ints[4:5].ctypes, jpvt.ctypes, rcond.ctypes,
                ints[5:6].ctypes, work.ctypes, ints[6:7].ctypes, ints[7:8].ctypes,
            )  # fmt: skip
            return ints[5]

        return call


_DGELSY = None


@_jit
def llr_lstsq(A, Aw, Yn, Yf, X, Y, idx, x, periodic, periods, scaling, jpvt, work, ints, rcond):
    """The least-squares fit of an LLR query: :func:`llr_design` into ``A`` and its copy
    ``Aw``, the neighbours' outputs ``Y[idx]`` into ``Yn`` and its copy ``Yf``, then
    :func:`dgelsy` on ``(Aw, Yf)`` (solution in ``Yf[:n + 1]``); returns the rank."""
    _design_rows(A, X, idx, x, periodic, periods, scaling)
    for r in range(idx.shape[0]):
        row = idx[r]
        for j in range(A.shape[1]):
            Aw[r, j] = A[r, j]
        for j in range(Y.shape[1]):
            Yn[r, j] = Y[row, j]
            Yf[r, j] = Y[row, j]
    for j in range(jpvt.shape[0]):
        jpvt[j] = 0
    return dgelsy(Aw, Yf, jpvt, rcond, work, ints)


@_jit
def smooth_scores(score, idx, sq, rho):
    """Redundancy scores of the neighbours: ``score ← ρ score + (1 - ρ) ‖r‖²`` (in place)."""
    w = 1.0 - rho
    for r in range(idx.shape[0]):
        i = idx[r]
        a = score[i] * rho
        b = w * sq[r]
        score[i] = a + b


# -- separable RBF grid (lrsel.features.rbf) -------------------------------------------------
@_jit
def rbf_exponents(D, Q, S, cpad, periodic, period, half_inv_var, pad):
    """Displacements ``D = s_j - c_jk`` (periodic wrapped) and exponents ``Q = -(D² h + pad)``.

    Shapes ``(B, d, cmax)``; ``pad`` is 0 on real centres and +inf on padding slots, so
    their exponential is 0 (:meth:`lrsel.features.rbf.RbfGrid._profiles`).
    """
    B, d, cmax = D.shape
    for b in range(B):
        for j in range(d):
            s = S[b, j]
            p = period[j]
            h = 0.5 * p
            w = half_inv_var[j]
            for k in range(cmax):
                z = s - cpad[j, k]
                if periodic[j]:
                    z = (z + h) % p - h
                D[b, j, k] = z
                q = z * z
                q = q * w
                q = q + pad[j, k]
                Q[b, j, k] = -q


@_jit
def rbf_normalise(E, tot, D, inv_var):
    """``E /= tot`` (the normalised 1-D profiles) and ``D *= 1/b`` (u = (s - c) / b)."""
    B, d, cmax = E.shape
    for b in range(B):
        for j in range(d):
            t = tot[b, j]
            v = inv_var[j]
            for k in range(cmax):
                E[b, j, k] = E[b, j, k] / t
                D[b, j, k] = D[b, j, k] * v


@_jit
def rbf_outer(phi, jac, F, U, ubar, index, derivative):
    """φ_i = Π_j F[j, i_j] (left to right) and ∂φ_i/∂s_j = (ubar_j - U[j, i_j]) φ_i.

    ``index`` (n, d) holds the multi-indices of the features; with ``derivative`` False
    only φ is written (:meth:`lrsel.features.base.TensorGrid.outer`, ``RbfGrid._phi_jac``).
    """
    B = F.shape[0]
    n, d = index.shape
    for b in range(B):
        for i in range(n):
            v = F[b, 0, index[i, 0]]
            for j in range(1, d):
                v = v * F[b, j, index[i, j]]
            phi[b, i] = v
            if derivative:
                for j in range(d):
                    jac[b, i, j] = (ubar[b, j] - U[b, j, index[i, j]]) * v


# -- LSTD (lrsel.critics.lstd) --------------------------------------------------------------
@_jit
def lstd_record(E_row, U_row, b, e, u, r):
    """Buffer the rank-one factors (``E_row = e``, ``U_row = u``) and ``b += r e``."""
    for i in range(e.shape[0]):
        E_row[i] = e[i]
        U_row[i] = u[i]
        b[i] = b[i] + r * e[i]
