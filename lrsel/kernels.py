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
own (:func:`dgelsy`), the one the NumPy path calls through SciPy's wrapper. One reduction
is compiled: :func:`jacobian_dot`, the contraction ``einsum("bnd,n->bd")`` for d ≥ 2, where
einsum itself sums each entry sequentially over n (tested over random shapes). So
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

_PI, _TAU = np.pi, 2.0 * np.pi  # the constants of lrsel.rewards.wrap_angles_at

__all__ = [
    "ENABLED",
    "KernelSet",
    "add_sq_dist",
    "llr_design",
    "llr_lstsq",
    "transition_sample",
    "store_sample",
    "move_rows",
    "smooth_scores",
    "rbf_exponents",
    "rbf_normalise",
    "rbf_phi",
    "rbf_outer",
    "jacobian_dot",
    "lstd_step",
    "wrap_periodic",
    "clipped_first_order",
    "clipped_noisy",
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
def llr_lstsq(
    A, Aw, Yn, Yf, X, Y, idx, x, periodic, periods, scaling, jpvt, work, ints, rcond, y, beta
):
    """The least-squares fit of an LLR query: :func:`llr_design` into ``A`` and its copy
    ``Aw``, the neighbours' outputs ``Y[idx]`` into ``Yn`` and its copy ``Yf``, then
    :func:`dgelsy` on ``(Aw, Yf)`` (solution ``coef`` in ``Yf[:n + 1]``); returns the rank.
    At full rank also the intercept ``y = coef[n]`` and the slopes ``beta[:, :n] =
    coef[:n]ᵀ W`` (:meth:`lrsel.llr.LocalLinearModel._fit`); ``beta[:, n]`` is left to the
    caller (a BLAS gemv)."""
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
    rank = dgelsy(Aw, Yf, jpvt, rcond, work, ints)
    n = x.shape[0]
    if rank == n + 1:
        for i in range(y.shape[0]):
            y[i] = Yf[n, i]
            for j in range(n):
                beta[i, j] = Yf[j, i] * scaling[j]
    return rank


@_jit
def _wrap_angle(z):
    """``(z + π) % 2π − π``: an angle in rad wrapped to [−π, π) by the operations of
    :func:`lrsel.rewards.wrap_angle` (numba's float ``%`` is NumPy's and Python's floor
    remainder)."""
    return (z + _PI) % _TAU - _PI


@_jit
def transition_sample(x, y, s, a, s_next, wrapped):
    """The process model's sample of ``s → s'`` under ``a``: ``x = [s; a]`` and
    ``y = s' - s`` with the ``wrapped`` components taken to [-π, π) as ``(d + π) % 2π - π``
    (:meth:`lrsel.process_model.ProcessModel.add`, :func:`lrsel.rewards.wrap_angles_at`)."""
    n = s.shape[0]
    for j in range(n):
        x[j] = s[j]
        d = s_next[j] - s[j]
        if wrapped[j]:
            d = _wrap_angle(d)
        y[j] = d
    for j in range(a.shape[0]):
        x[n + j] = a[j]


@_jit
def store_sample(X, Y, score, Xw, xw_lin, lin, x, y, value, scaling, slot):
    """Write sample ``(x, y)`` with score ``value`` into row ``slot`` of the memory, ``W x``
    into ``Xw[slot]`` and its linear components ``lin`` into ``xw_lin``
    (:meth:`lrsel.llr.SampleMemory._store`)."""
    for j in range(x.shape[0]):
        X[slot, j] = x[j]
        Xw[slot, j] = x[j] * scaling[j]
    for r in range(lin.shape[0]):
        xw_lin[r] = Xw[slot, lin[r]]
    for j in range(y.shape[0]):
        Y[slot, j] = y[j]
    score[slot] = value


@_jit
def move_rows(Y, idx, step, low, high, size):
    """``Y[idx] = clip(Y[idx] + step, low, high)`` (``step``, ``low``, ``high`` of shape
    ``(m,)``), every new row computed from the rows before the write, as NumPy's fancy
    assignment does; the clip is :func:`lrsel.arrays.clip`'s ``minimum(maximum(·, low),
    high)`` with NaN propagating. False, and nothing written, if an index is outside
    ``[0, size)`` (:meth:`lrsel.llr.SampleMemory.move_outputs`)."""
    K, m = idx.shape[0], Y.shape[1]
    for r in range(K):
        if idx[r] < 0 or idx[r] >= size:
            return False
    new = np.empty((K, m))
    for r in range(K):
        i = idx[r]
        for j in range(m):
            v = Y[i, j] + step[j]
            if v == v:
                lo = low[j]
                if lo != lo or lo > v:
                    v = lo
            if v == v:
                hi = high[j]
                if hi != hi or hi < v:
                    v = hi
            new[r, j] = v
    for r in range(K):
        for j in range(m):
            Y[idx[r], j] = new[r, j]
    return True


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
def rbf_exponents(D, Q, S, C, P):
    """Displacements ``D = s_j - c_jk`` (periodic wrapped) and exponents ``Q = -(D² h + pad)``.

    Shapes ``(B, d, cmax)``. ``C`` (2, d, cmax) holds the padded centres ``C[0]`` and ``pad``
    ``C[1]`` (0 on real centres, +inf on padding slots, so their exponential is 0); ``P``
    (4, d) the per-dimension constants: periodic flag (1.0 or 0.0), period, ``h = 1/(2b)``
    and ``1/b`` (:meth:`lrsel.features.rbf.RbfGrid._profiles`).
    """
    B, d, cmax = D.shape
    for b in range(B):
        for j in range(d):
            s = S[b, j]
            periodic = P[0, j] != 0.0
            p = P[1, j]
            h = 0.5 * p
            w = P[2, j]
            for k in range(cmax):
                z = s - C[0, j, k]
                if periodic:
                    z = (z + h) % p - h
                D[b, j, k] = z
                q = z * z
                q = q * w
                q = q + C[1, j, k]
                Q[b, j, k] = -q


@_jit
def _tiny(tot, tiny):
    """Whether some 1-D normaliser in ``tot`` (B, d) is below ``tiny`` (``min(tot) < tiny``)."""
    for b in range(tot.shape[0]):
        for j in range(tot.shape[1]):
            if tot[b, j] < tiny:
                return True
    return False


@_jit
def _divide_profiles(E, tot):
    """``E /= tot``: the 1-D profiles (B, d, cmax) divided by their normalisers (B, d)."""
    B, d, cmax = E.shape
    for b in range(B):
        for j in range(d):
            t = tot[b, j]
            for k in range(cmax):
                E[b, j, k] = E[b, j, k] / t


@_jit
def rbf_normalise(E, tot, D, P, tiny):
    """``E /= tot`` (the normalised 1-D profiles) and ``D *= 1/b`` (u = (s - c) / b), unless
    some normaliser is below ``tiny``: then nothing is written and False is returned (the
    caller recomputes E with shifted exponents). ``P`` as in :func:`rbf_exponents`."""
    if _tiny(tot, tiny):
        return False
    _divide_profiles(E, tot)
    B, d, cmax = E.shape
    for b in range(B):
        for j in range(d):
            v = P[3, j]
            for k in range(cmax):
                D[b, j, k] = D[b, j, k] * v
    return True


@_jit
def _prefix(F, b, idx, d):
    """Π_{j<d-1} F[b, j, idx_j], multiplied left to right (the first d-1 factors of φ_i)."""
    p = F[b, 0, idx[0]]
    for j in range(1, d - 1):
        p = p * F[b, j, idx[j]]
    return p


@_jit
def _advance(idx, counts, d):
    """The next multi-index prefix (dimensions 0 … d-2) in C order, in place."""
    j = d - 2
    while j >= 0:
        idx[j] += 1
        if idx[j] < counts[j]:
            return
        idx[j] = 0
        j -= 1


@_jit
def _outer_phi(phi, F, counts):
    """φ_i = Π_j F[j, i_j] (left to right) over the grid of ``counts`` (d,) in C order (the
    feature order of :class:`lrsel.features.base.TensorGrid`): the product of the first d-1
    factors is formed once per run of the last index, the same multiplications in the
    same order as feature by feature."""
    B, d = F.shape[0], F.shape[1]
    last = counts[d - 1]
    idx = np.zeros(d, np.intp)
    for b in range(B):
        if d == 1:
            for k in range(last):
                phi[b, k] = F[b, 0, k]
            continue
        idx[:] = 0
        for i in range(0, phi.shape[1], last):
            p = _prefix(F, b, idx, d)
            for k in range(last):
                phi[b, i + k] = p * F[b, d - 1, k]
            _advance(idx, counts, d)


@_jit
def rbf_phi(phi, E, tot, counts, tiny):
    """φ alone: ``E /= tot``, then φ_i = Π_j E[j, i_j] (left to right) into ``phi`` (B, n);
    False (nothing written) if some normaliser is below ``tiny``, as :func:`rbf_normalise`
    (:meth:`lrsel.features.base.TensorGrid.outer`, ``RbfGrid._phi``)."""
    if _tiny(tot, tiny):
        return False
    _divide_profiles(E, tot)
    _outer_phi(phi, E, counts)
    return True


@_jit
def rbf_outer(phi, jac, F, U, ubar, counts):
    """φ_i = Π_j F[j, i_j] (left to right) and ∂φ_i/∂s_j = (ubar_j - U[j, i_j]) φ_i over the
    grid of ``counts`` (d,) in C order (``RbfGrid._phi_jac``); as :func:`_outer_phi`, the
    factors that do not change along a run of the last index are formed once per run."""
    B, d = F.shape[0], F.shape[1]
    last = counts[d - 1]
    idx = np.zeros(d, np.intp)
    c = np.empty(d)
    for b in range(B):
        idx[:] = 0
        for i in range(0, phi.shape[1], last):
            p = _prefix(F, b, idx, d) if d > 1 else 1.0
            for j in range(d - 1):
                c[j] = ubar[b, j] - U[b, j, idx[j]]
            u_last = ubar[b, d - 1]
            for k in range(last):
                v = p * F[b, d - 1, k] if d > 1 else F[b, 0, k]
                phi[b, i + k] = v
                for j in range(d - 1):
                    jac[b, i + k, j] = c[j] * v
                jac[b, i + k, d - 1] = (u_last - U[b, d - 1, k]) * v
            if d > 1:
                _advance(idx, counts, d)


@_jit
def jacobian_dot(jac, theta, out):
    """``out[b, j] = Σ_i jac[b, i, j] θ_i``, each sum from 0.0 in feature order: what
    ``np.einsum("bnd,n->bd", jac, θ)`` computes for d ≥ 2, whose inner loop runs over j
    with θ_i broadcast (:func:`lrsel.critics.base.jacobian_dot`)."""
    B, n, d = jac.shape
    for b in range(B):
        for j in range(d):
            acc = 0.0
            for i in range(n):
                acc += jac[b, i, j] * theta[i]
            out[b, j] = acc


# -- LSTD (lrsel.critics.lstd) --------------------------------------------------------------
@_jit
def lstd_record(E_row, U_row, b, e, u, r):
    """Buffer the rank-one factors (``E_row = e``, ``U_row = u``) and ``b += r e``
    (:meth:`lrsel.critics.lstd.LstdSystem.record`, for critics that form e and u themselves,
    e.g. LSTD-Q; not in ``__all__``, since the VGBP agents' LSTD goes through
    :func:`lstd_step`)."""
    for i in range(e.shape[0]):
        E_row[i] = e[i]
        U_row[i] = u[i]
        b[i] = b[i] + r * e[i]


@_jit
def lstd_step(E, U, m, b, e, u, phi, phi_next, decay, gamma, r, terminal):
    """One LSTD(λ) step's elementwise work (:meth:`lrsel.critics.lstd.LstdCritic._update`):
    ``e ← decay e + φ``; ``u = φ`` if ``terminal`` else ``u = (-γ) φ' + φ``; the rank-one
    factors into row ``m`` of the buffers (``E[m] = e``, ``U[m] = u``) and ``b += r e``."""
    ng = -gamma
    for i in range(e.shape[0]):
        x = e[i] * decay
        x = x + phi[i]
        e[i] = x
        if terminal:
            y = phi[i]
        else:
            y = phi_next[i] * ng
            y = y + phi[i]
        u[i] = y
        E[m, i] = x
        U[m, i] = y
        b[i] = b[i] + r * x


# -- TD (lrsel.critics.td) ------------------------------------------------------------------
@_jit
def td_step(theta, e, phi, decay, step):
    """The accumulating TD(λ) update after δ (:meth:`lrsel.critics.TdCritic._update`):
    ``e ← decay e + φ`` and ``θ += step e`` with ``step = αδ`` (not in ``__all__``: the
    VGBP-LSTD agent that checks every listed kernel is used does not run it)."""
    for i in range(e.shape[0]):
        x = e[i] * decay
        x = x + phi[i]
        e[i] = x
        theta[i] = theta[i] + step * x


# -- VGBP / MLAC acting (lrsel.agents.value_gradient, lrsel.agents.acting) -------------------
@_jit
def _clip_entry(x, low, high):
    """``np.minimum(np.maximum(x, low), high)`` for one entry, by NumPy's rules: NaN
    propagates, and of two equal operands (±0) the second is returned."""
    y = x if (x > low or x != x) else low
    return y if (y < high or y != y) else high


@_jit
def wrap_periodic(X, periodic):
    """``X[b, j] ← (X[b, j] + π) % 2π − π`` in place where ``periodic[j]``: the operations
    of :meth:`lrsel.rewards.QuadraticReward.wrap` (``+=``, ``np.remainder``, ``-=``) on
    each periodic column of a batch ``(B, n)``."""
    for j in range(X.shape[1]):
        if periodic[j]:
            for b in range(X.shape[0]):
                X[b, j] = _wrap_angle(X[b, j])


@_jit
def clipped_first_order(t, c, P, low, high):
    """``t ← clip(c t / P, low, high)`` in place: with ``t = β_aᵀ ∂V/∂sᵀ`` and ``c = ½γ`` the
    clipped action of eq. 6-39 (:func:`lrsel.agents.value_gradient.clipped_first_order_action`)."""
    for i in range(t.shape[0]):
        x = c * t[i]
        x = x / P[i]
        t[i] = _clip_entry(x, low[i], high[i])


@_jit
def clipped_noisy(noise, a, low, high):
    """``noise ← clip(a + noise, low, high)`` in place: the explored action
    (:meth:`lrsel.agents.acting.PredictedNoisyActing.sent`)."""
    for i in range(noise.shape[0]):
        noise[i] = _clip_entry(a[i] + noise[i], low[i], high[i])
