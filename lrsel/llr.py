"""Local linear regression (LLR), thesis sections 2-2-1 and 6-5-1 (eqs 2-36, 6-20 to 6-22).

A lazy, memory-based approximator of ``y = f(x)``, ``x ∈ Rⁿ``, ``y ∈ Rᵐ``: samples
``(x_i, y_i)`` are kept in a :class:`SampleMemory` of fixed capacity N; a query at x takes the
K nearest stored inputs under the diagonal input scaling W (distance ``‖W (x_i - x)‖₂``) and
fits the affine model ``ŷ = β [x; 1]`` (eq 6-20) to them by least squares (eq 6-22).

``β`` has shape ``(m, n + 1)``: ``y = β[:, :n] @ x + β[:, n]``. With ``input_blocks`` the
input columns are split into named blocks, e.g. for the process model of eq 6-29
(input ``[s; a]``, output s')::

    model = LocalLinearModel(input_dim=3, output_dim=2, capacity=2500, k=30,
                             scaling=[1, 0.1, 1], input_blocks=(2, 1))   # Table 6-2
    fit = model.query(np.r_[s, a])
    beta_s, beta_a, beta_b = fit.blocks      # (2, 2), (2, 1), (2,)   beta_a = ∂s'/∂a

Numerics. The fit is computed in centred, scaled coordinates ``z = W (x_i - x)``, which
makes the intercept the prediction and keeps the regression matrix well scaled. It is solved
with LAPACK ``dgelsy`` (QR with column pivoting; rank decided with ``rcond``). Fallbacks,
reported in :attr:`LlrFit.status`:

* ``"lstsq"``: at least n + 1 neighbours and numerically full column rank — plain
  least squares.
* ``"ridge"``: fewer than n + 1 stored samples, or a rank-deficient neighbourhood (e.g.
  duplicate inputs, or all neighbours on a line): the slopes get the Tikhonov penalty
  ``ridge · ‖G‖²`` (G the slopes in scaled units; the intercept is not penalised). Slopes
  along directions without spread become 0 and the prediction tends to the neighbours' mean
  (exactly the mean for duplicate inputs). Never NaN.
* ``"empty"``: no samples yet — the prediction is ``empty_output`` and β = 0.

Fewer stored samples than K: all stored samples are used.

Speed: with numba installed the search's periodic distances, the regression matrices and
the score update run as fused loops (:mod:`lrsel.kernels`), identical bit for bit to the
NumPy code, and the least-squares fit calls LAPACK from the same compiled loop; the
neighbour selection (``argpartition``) and every product stay NumPy/BLAS.

Memory replacement (the thesis leaves memory management out of scope, section 6-5-1; its
LLR was Grondman's ``LocLinReg``). Two documented rules:

* ``"redundancy"`` (default for :class:`LocalLinearModel`; Grondman's model-misfit rule):
  every sample carries a redundancy score. A new sample scores ``‖y - ŷ(x)‖²``, its misfit
  under the model fitted to its neighbours *before* insertion; each of those neighbours'
  scores is smoothed towards its own residual, ``score ← ρ score + (1 - ρ) ‖r_i‖²`` with
  ``ρ = redundancy_smoothing`` (0.95 in Grondman's code). When the memory is full the sample
  with the lowest score — the one the others predict best — is overwritten. This keeps the
  coverage of rarely visited states (e.g. the swing-up arc, visited a few steps per trial),
  which a first-in-first-out memory forgets after N steps, and suits a stationary process.
  It costs one extra neighbour query per insertion unless the caller passes the fit it
  already has at that input.
* ``"oldest"``: overwrite the oldest sample (a ring buffer). Right for non-stationary targets
  such as the stored values of the LLR critic, which the policy keeps changing.

Deviation from Grondman's code: distances are Euclidean in the scaled inputs (his code used
the 1-norm) because the squared Euclidean distance vectorises as ``‖X‖² - 2 X q`` with
cached norms — the measured fastest neighbour search (see ``scripts/bench_blocks.py``) —
and his step that overwrites neighbours' outputs with the model output on insertion is not
done (stored outputs stay the observed ones).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from scipy.linalg import lapack

from lrsel import kernels
from lrsel.arrays import clip
from lrsel.checks import as_int, as_per_dim, as_positive, as_states, as_unit, as_vector

__all__ = ["SampleMemory", "LocalLinearModel", "LlrFit"]

Replacement = Literal["redundancy", "oldest"]


def _is_vector(x, m: int) -> bool:
    """Whether ``x`` is a float64 array of shape ``(m,)`` (a bound the kernels take)."""
    return type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (m,)


class SampleMemory:
    """Preallocated store of N input-output samples with a replacement rule.

    Parameters
    ----------
    capacity:
        N, the number of samples kept (``>= 1``).
    input_dim, output_dim:
        n and m.
    scaling:
        diag(W), per-input weights of the neighbour distance (default ones). Larger weight =
        that input matters more; e.g. ``[1, 0.1]`` for the pendulum ``[θ, ω]`` (Table 6-2).
    replacement:
        ``"redundancy"`` (overwrite the lowest score) or ``"oldest"`` (ring buffer); see the
        module docstring.
    periods:
        Optional per-input period (e.g. ``[2 * pi, None]`` for a wrapped angle): distances
        along that input are wrapped. ``None`` (default): no periodic input.

    Attributes
    ----------
    X, Y, score:
        Full buffers ``(N, n)``, ``(N, m)``, ``(N,)``; rows ``[:size]`` hold samples. ``Y`` may
        be modified in place by owners (the LLR critic updates stored values) through
        :meth:`move_outputs`.
    writes:
        Count of the changes made through the methods (stores, output moves, rescaling,
        clearing): a fit made at one count holds until the next.
    """

    writes: int = 0  # (a class default for memories saved before it)

    def __init__(
        self,
        capacity: int,
        input_dim: int,
        output_dim: int,
        scaling: Sequence[float] | float | None = None,
        replacement: Replacement = "redundancy",
        periods: Sequence[float | None] | None = None,
    ) -> None:
        self.capacity = as_int(capacity, "capacity", minimum=1)
        self.input_dim = as_int(input_dim, "input_dim", minimum=1)
        self.output_dim = as_int(output_dim, "output_dim", minimum=1)
        n, N = self.input_dim, self.capacity
        w = as_per_dim(1.0 if scaling is None else scaling, n, "scaling")
        if not (w > 0).all():
            raise ValueError(f"scaling: expected positive weights, got {w}")
        self.scaling = w
        if replacement not in ("redundancy", "oldest"):
            raise ValueError(f"replacement: expected 'redundancy' or 'oldest', got {replacement!r}")
        self.replacement: Replacement = replacement
        if periods is None:
            per = np.full(n, np.nan)
        else:
            per = np.array([np.nan if p is None else p for p in periods], dtype=np.float64)
            if per.shape != (n,) or (per[~np.isnan(per)] <= 0).any():
                raise ValueError(f"periods: expected {n} positive periods or None, got {periods!r}")
        self._periodic = ~np.isnan(per)
        self.any_periodic = bool(self._periodic.any())
        self._period_w = np.where(self._periodic, per, 0.0) * w  # period in scaled units
        self.periods = per
        self.X = np.zeros((N, n))
        self.Y = np.zeros((N, self.output_dim))
        self.score = np.zeros(N)
        self._Xw = np.zeros((N, n), order="F")  # scaled inputs, column-major for a fast gemv
        self._sqn = np.full(N, np.inf)  # |W x_i|², +inf on empty slots so they are never picked
        self._dist = np.empty(N)
        self._lin_idx = np.flatnonzero(~self._periodic)
        self._neg2 = np.where(self._periodic, 0.0, -2.0)
        self._cols = np.flatnonzero(self._periodic)
        self._periodic_cols = self._cols.tolist()
        self._col, self._col2 = np.empty(N), np.empty(N)
        self.size = 0
        self._next = 0  # ring pointer of the "oldest" rule

    @property
    def full(self) -> bool:
        return self.size == self.capacity

    def set_scaling(self, scaling: Sequence[float]) -> None:
        """Change diag(W) of the distance, keeping the samples (rebuilds the scaled copy)."""
        w = as_per_dim(scaling, self.input_dim, "scaling")
        if not (w > 0).all():
            raise ValueError(f"scaling: expected positive weights, got {w}")
        self.writes += 1
        self.scaling = w
        self._period_w = np.where(self._periodic, np.nan_to_num(self.periods), 0.0) * w
        n = self.size
        self._Xw[:n] = self.X[:n] * w
        lin = self._Xw[:n][:, self._lin_idx]
        self._sqn[:n] = np.einsum("ij,ij->i", lin, lin)

    def clear(self) -> None:
        """Forget every sample."""
        self.writes += 1
        self.size = 0
        self._next = 0
        self._sqn[:] = np.inf
        self._Xw[:] = 0.0

    def slot_for_new(self) -> int:
        """Index the next :meth:`add` writes to (a free slot, or the one to overwrite)."""
        if self.size < self.capacity:
            return self.size
        if self.replacement == "oldest":
            return self._next
        return int(self.score.argmin())  # np.argmin's call, without its wrapper

    def add(self, x: np.ndarray, y: np.ndarray, score: float = 0.0) -> int:
        """Store ``(x, y)`` (shapes ``(n,)``, ``(m,)``) with ``score``; returns its slot."""
        return self._store(
            as_vector(x, self.input_dim, "x"), as_vector(y, self.output_dim, "y"), score
        )

    def _store(self, x: np.ndarray, y: np.ndarray, score: float) -> int:
        """:meth:`add` on validated inputs."""
        self.writes += 1
        i = self.slot_for_new()
        if kernels.ENABLED:  # the row writes, one call
            xw_lin = np.empty(self._lin_idx.size)
            kernels.store_sample(
                self.X, self.Y, self.score, self._Xw, xw_lin, self._lin_idx, x, y, score,
                self.scaling, i,
            )  # fmt: skip
        else:
            self.X[i] = x
            self.Y[i] = y
            self.score[i] = score
            xw = x * self.scaling
            self._Xw[i] = xw
            xw_lin = xw.take(self._lin_idx) if self.any_periodic else xw
        self._sqn[i] = xw_lin @ xw_lin  # periodic inputs are handled apart in nearest()
        if self.size < self.capacity:
            self.size += 1
        self._next = (i + 1) % self.capacity
        return i

    def move_outputs(
        self,
        increment: np.ndarray | float,
        indices: np.ndarray | None = None,
        weights: np.ndarray | None = None,
        bounds: tuple[np.ndarray | float, np.ndarray | float] | None = None,
    ) -> None:
        """The write primitive of memory-based learners: ``Y_i ← clip(Y_i + w_i Δ)``.

        ``increment`` Δ (scalar or ``(m,)``) is added to the stored outputs of the slots
        ``indices`` (e.g. the K nearest of a query), each scaled by its weight ``w_i``
        (``weights`` ``(len(indices),)``, default 1). ``indices=None`` writes every stored
        sample ``[:size]``; then ``weights`` ``(size,)`` are per-slot (eligibility traces).
        No other sample changes. ``bounds`` ``(low, high)`` clips the written rows only.
        Used by the LLR critic (Δ = α δ, weights = traces, eq 6-17) and the LLR actor of
        MLAC (Δ = α_a ∂ρ/∂a, the K nearest, eq 6-18).
        """
        self.writes += 1
        inc = np.asarray(increment, dtype=np.float64)
        if indices is None:
            rows = self.Y[: self.size]
            if self.output_dim == 1 and inc.ndim == 0:
                col = rows[:, 0]  # a view: in place on the single output column
                if weights is None:
                    col += inc
                else:
                    col += inc * weights
                if bounds is not None:
                    clip(col, *bounds, out=col)
                return
            rows += inc if weights is None else np.multiply.outer(weights, inc)
            if bounds is not None:
                clip(rows, *bounds, out=rows)
            return
        idx = np.asarray(indices, dtype=np.intp)
        m = self.output_dim
        if kernels.ENABLED and weights is None and bounds is not None and inc.shape == (m,):
            low, high = bounds  # MLAC's actor write: the box as (m,) arrays
            if _is_vector(low, m) and _is_vector(high, m):
                if not kernels.move_rows(self.Y, idx, inc, low, high, self.size):
                    raise ValueError(
                        f"indices: expected stored slots in [0, {self.size}), got {idx}"
                    )
                return
        if idx.size and (idx.min() < 0 or idx.max() >= self.size):
            raise ValueError(f"indices: expected stored slots in [0, {self.size}), got {idx}")
        step = inc if inc.shape == (m,) else np.broadcast_to(inc, (m,))
        new = self.Y[idx] + (step if weights is None else np.multiply.outer(weights, step))
        if bounds is not None:
            clip(new, *bounds, out=new)
        self.Y[idx] = new

    def nearest(self, x: np.ndarray, k: int) -> np.ndarray:
        """Indices of the ``min(k, size)`` stored inputs nearest to ``x`` (unordered).

        Vectorised over the memory: ``‖W x_i‖² - 2 (W x_i)·(W x)`` with cached norms and
        ``argpartition``. Periodic inputs are left out of that product and add their wrapped
        squared differences column by column (over the filled slots; the empty ones are +inf).
        """
        kk = min(k, self.size)
        if kk == self.size:
            return np.arange(kk)
        dist = self._dist
        xw = x * self.scaling
        # -2 W x with 0 for the periodic inputs (their sign of zero cannot change dist)
        np.dot(self._Xw, xw * self._neg2, out=dist)
        if not self.any_periodic:
            dist += self._sqn
        elif kernels.ENABLED:
            kernels.add_sq_dist(
                dist, self._sqn, self._Xw, xw, self._cols, self._period_w, self.size
            )
        else:
            dist += self._sqn
            n = self.size
            d, scratch, filled = self._col[:n], self._col2[:n], dist[:n]
            for j in self._periodic_cols:
                period = self._period_w[j]
                np.subtract(self._Xw[:n, j], xw[j], out=d)
                np.abs(d, out=d)
                if d.max() >= period:  # else fmod(d, P) is d itself (and costs 40 ns each)
                    np.fmod(d, period, out=d)
                np.subtract(period, d, out=scratch)
                np.minimum(d, scratch, out=d)
                d *= d
                filled += d
        return dist.argpartition(kk - 1)[:kk]  # np.argpartition's call, without its wrapper


class LlrFit:
    """Result of one LLR query at input ``x`` (a plain record: built once or twice per
    control step, where a frozen dataclass's ``__init__`` costs 3 µs more).

    Attributes
    ----------
    y:
        Prediction ``(m,)``.
    beta:
        Model matrix ``(m, n + 1)``: ``y = beta[:, :n] @ x + beta[:, n]`` (eq 6-20).
    blocks:
        ``beta`` split by the model's ``input_blocks``, then the bias: e.g. ``(β_s, β_a, β_b)``
        with shapes ``(m, n_s)``, ``(m, n_a)``, ``(m,)`` (eq 6-29). Views of ``beta``.
    indices:
        Memory slots of the neighbours used ``(K_eff,)``.
    status:
        ``"lstsq"``, ``"ridge"`` or ``"empty"`` (see the module docstring).
    residuals:
        ``y_i - ŷ(x_i)`` of the neighbours ``(K_eff, m)``; computed only for the
        redundancy rule (``LocalLinearModel.query(x, residuals=True)``), else ``None``.
    """

    __match_args__ = ("y", "beta", "blocks", "indices", "status", "residuals")

    def __init__(
        self,
        y: np.ndarray,
        beta: np.ndarray,
        blocks: tuple[np.ndarray, ...],
        indices: np.ndarray,
        status: str,
        residuals: np.ndarray | None,
    ) -> None:
        self.y = y
        self.beta = beta
        self.blocks = blocks
        self.indices = indices
        self.status = status
        self.residuals = residuals

    def __repr__(self) -> str:
        return f"LlrFit(status={self.status!r}, y={self.y!r}, K={self.indices.size})"


class LocalLinearModel:
    """K-nearest-neighbour local affine regression on a :class:`SampleMemory`.

    Parameters
    ----------
    input_dim, output_dim:
        n and m.
    capacity:
        Memory size N.
    k:
        Number of nearest neighbours K (``>= 1``).
    scaling:
        diag(W) of the neighbour distance (default ones), see :class:`SampleMemory`.
    input_blocks:
        Sizes of consecutive input blocks summing to n, e.g. ``(2, 1)`` for ``[s; a]``;
        default one block of size n. Determines :attr:`LlrFit.blocks`.
    replacement:
        Memory replacement rule, default ``"redundancy"`` (module docstring).
    redundancy_smoothing:
        ρ of the redundancy score update, in [0, 1], default 0.95 (Grondman).
    ridge:
        Tikhonov penalty on the slopes in scaled input units, used only by the ``"ridge"``
        fallback; default 1e-6.
    rcond:
        Relative threshold on the pivoted-QR diagonal below which the neighbourhood counts
        as rank deficient (``dgelsy``'s ``rcond``); default 1e-10.
    periods:
        Optional per-input periods (wrapped distances and local coordinates).
    empty_output:
        Prediction while the memory is empty (scalar or ``(m,)``), default 0.
    """

    def __init__(
        self,
        input_dim: int,
        output_dim: int,
        capacity: int,
        k: int,
        scaling: Sequence[float] | float | None = None,
        input_blocks: Sequence[int] | None = None,
        replacement: Replacement = "redundancy",
        redundancy_smoothing: float = 0.95,
        ridge: float = 1e-6,
        rcond: float = 1e-10,
        periods: Sequence[float | None] | None = None,
        empty_output: Sequence[float] | float = 0.0,
    ) -> None:
        self.memory = SampleMemory(capacity, input_dim, output_dim, scaling, replacement, periods)
        n, m = self.memory.input_dim, self.memory.output_dim
        self.input_dim, self.output_dim = n, m
        self.k = as_int(k, "k", minimum=1)
        blocks = (n,) if input_blocks is None else tuple(int(b) for b in input_blocks)
        if sum(blocks) != n or any(b < 1 for b in blocks):
            raise ValueError(f"input_blocks: expected positive sizes summing to {n}, got {blocks}")
        self.input_blocks = blocks
        ends = np.cumsum(blocks).tolist()
        self._slices = [slice(e - b, e) for b, e in zip(blocks, ends, strict=True)]
        self.redundancy_smoothing = as_unit(redundancy_smoothing, "redundancy_smoothing")
        self.ridge = as_positive(ridge, "ridge")
        self.rcond = as_positive(rcond, "rcond")
        self.empty_output = as_per_dim(empty_output, m, "empty_output")
        self._lwork: dict[tuple[int, int], int] = {}
        self._scratch: dict[int, tuple[np.ndarray, ...]] = {}
        self._ridge_rows = np.sqrt(self.ridge) * np.eye(n, n + 1)

    def __getstate__(self) -> dict:
        # the scratch buffers of the fits are no state (and their layout may change)
        return {k: v for k, v in self.__dict__.items() if k != "_scratch"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._scratch = {}

    # -- fitting -----------------------------------------------------------------------
    def _lwork_for(self, M: int, p: int, nrhs: int) -> int:
        key = (M, p)
        lw = self._lwork.get(key)
        if lw is None:
            work, _ = lapack.dgelsy_lwork(M, p, nrhs, self.rcond)
            lw = self._lwork[key] = max(1, int(work))
        return lw

    def _gelsy(self, A: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, int]:
        p = A.shape[1]
        lw = self._lwork_for(A.shape[0], p, Y.shape[1])
        jpvt = np.zeros(p, dtype=np.int32)
        _, sol, _, rank, info = lapack.dgelsy(A, Y, jpvt, self.rcond, lw, 1, 1)
        if info != 0:  # pragma: no cover - LAPACK argument errors only
            raise RuntimeError(f"dgelsy failed with info={info}")
        return sol[:p], rank

    def _design(self, x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Regression matrix ``[W (x_i - x), 1]`` of the neighbours, Fortran order."""
        mem, n = self.memory, self.input_dim
        A = np.empty((idx.size, n + 1), order="F")
        if kernels.ENABLED:
            kernels.llr_design(A, mem.X, idx, x, mem._periodic, mem.periods, mem.scaling)
            return A
        Z = A[:, :n]
        np.subtract(mem.X.take(idx, axis=0), x, out=Z)
        for j in mem._periodic_cols:  # (z + P/2) % P - P/2, in place on the column
            z, p = Z[:, j], mem.periods[j]
            z += 0.5 * p
            np.remainder(z, p, out=z)
            z -= 0.5 * p
        Z *= mem.scaling
        A[:, n] = 1.0
        return A

    def _fit(self, x: np.ndarray, residuals: bool = False) -> LlrFit:
        mem = self.memory
        n, m = self.input_dim, self.output_dim
        if mem.size == 0:
            beta = np.zeros((m, n + 1))
            beta[:, n] = self.empty_output
            return self._result(self.empty_output.copy(), beta, np.arange(0), "empty", None)
        idx = mem.nearest(x, self.k)
        K = idx.size
        coef = None
        y, beta = np.empty(m), np.empty((m, n + 1))
        if K >= n + 1:  # plain least squares
            A, Yn, coef, rank = self._lstsq(x, idx, y, beta)
            status = "lstsq"
            if rank < n + 1:
                coef = None
        else:
            A, Yn = self._design(x, idx), mem.Y.take(idx, axis=0)
        if coef is None:  # ridge fallback: append sqrt(ridge) I rows for the slopes
            status = "ridge"
            Ya = np.zeros((K + n, m), order="F")
            Ya[:K] = Yn
            coef, _ = self._gelsy(np.asfortranarray(np.vstack([A, self._ridge_rows])), Ya)
        # coef (n + 1, m): rows 0..n-1 slopes per scaled input, row n intercept = ŷ(x);
        # the compiled full-rank fit has written y and the slopes already
        if status != "lstsq" or not kernels.ENABLED:
            y[:] = coef[n]
            np.multiply(coef[:n].T, mem.scaling, out=beta[:, :n])  # ∂y/∂x = G W
        beta[:, n] = y - beta[:, :n].dot(x)  # .dot: the BLAS call of @, with less overhead
        resid = Yn - A.dot(coef) if residuals else None
        return self._result(y, beta, idx, status, resid)

    def _lstsq(
        self, x: np.ndarray, idx: np.ndarray, y: np.ndarray, beta: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """``(A, Y[idx], coef, rank)`` of the neighbours' least-squares fit by ``dgelsy``:
        ``A`` (:meth:`_design`) and ``Y[idx]`` intact, ``coef`` ``(n + 1, m)``.

        The kernel path builds the system in reused scratch buffers and calls LAPACK from
        the same compiled loop (:func:`lrsel.kernels.llr_lstsq`), which at full rank also
        writes the intercept ``y`` and the slopes ``beta[:, :n]``; buffers never leave
        :meth:`_fit`. The NumPy path leaves ``y`` and ``beta`` to :meth:`_fit`.
        """
        mem = self.memory
        p = self.input_dim + 1
        if kernels.ENABLED:
            bufs = self._scratch.get(idx.size) or self._new_scratch(idx.size)
            A, Aw, Yn, Yf, jpvt, work, ints, rcond = bufs
            rank = kernels.llr_lstsq(
                A, Aw, Yn, Yf, mem.X, mem.Y, idx, x, mem._periodic, mem.periods, mem.scaling,
                jpvt, work, ints, rcond, y, beta,
            )  # fmt: skip
            if ints[7] != 0:  # pragma: no cover - LAPACK argument errors only
                raise RuntimeError(f"dgelsy failed with info={ints[7]}")
            return A, Yn, Yf[:p], int(rank)
        A = self._design(x, idx)
        Yn = mem.Y.take(idx, axis=0)
        coef, rank = self._gelsy(A.copy(order="F"), Yn.copy(order="F"))
        return A, Yn, coef, rank

    def _new_scratch(self, K: int) -> tuple[np.ndarray, ...]:
        """Buffers of the compiled fit for K neighbours: A and its copy for dgelsy, Y rows
        (C and Fortran order), dgelsy's pivots, workspace, integer arguments and rcond."""
        n, m = self.input_dim, self.output_dim
        lw = self._lwork_for(K, n + 1, m)
        bufs = (
            np.empty((K, n + 1), order="F"),
            np.empty((K, n + 1), order="F"),
            np.empty((K, m)),
            np.empty((K, m), order="F"),
            np.zeros(n + 1, dtype=np.int32),
            np.empty(lw),
            np.array([K, n + 1, m, K, K, 0, lw, 0], dtype=np.int32),
            np.array([self.rcond]),
        )
        self._scratch[K] = bufs
        return bufs

    def _result(
        self,
        y: np.ndarray,
        beta: np.ndarray,
        idx: np.ndarray,
        status: str,
        resid: np.ndarray | None,
    ) -> LlrFit:
        blocks = tuple([beta[:, sl] for sl in self._slices] + [beta[:, self.input_dim]])
        return LlrFit(y, beta, blocks, idx, status, resid)

    # -- public API --------------------------------------------------------------------
    def query(self, x: np.ndarray, residuals: bool = False) -> LlrFit:
        """Fit the local affine model at one input ``x`` ``(n,)``; see :class:`LlrFit`.

        ``residuals=True`` also returns the neighbours' residuals (needed when the fit is
        passed on to :meth:`add` under the redundancy rule).
        """
        return self._fit(as_vector(x, self.input_dim, "x"), residuals)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """ŷ for one input ``(n,)`` → ``(m,)`` or a batch ``(B, n)`` → ``(B, m)``.

        A batch is a loop over queries (each one vectorised over the memory).
        """
        X, batched = as_states(x, self.input_dim, "x")
        out = np.stack([self._fit(xi).y for xi in X])
        return out if batched else out[0]

    def add(self, x: np.ndarray, y: np.ndarray, fit: LlrFit | None = None) -> int:
        """Insert the sample ``(x, y)``; returns its memory slot.

        Under the ``"redundancy"`` rule the sample's score is its misfit under the model
        at x before insertion (``fit`` may pass a query result at the same x to avoid a
        second neighbour search) and the neighbours' scores are smoothed towards their
        residuals. Under ``"oldest"`` no fit is needed.
        """
        return self._add(as_vector(x, self.input_dim, "x"), as_vector(y, self.output_dim, "y"), fit)

    def _add(
        self, x: np.ndarray, y: np.ndarray, fit: LlrFit | None, y_hat: np.ndarray | None = None
    ) -> int:
        """:meth:`add` on validated inputs (finite float64 ``(n,)`` and ``(m,)``).

        ``y_hat``, if given, is the prediction at x that scores the new sample in place of
        ``fit.y`` (a fit made at a nearby input, whose neighbours and residuals are reused).
        """
        mem = self.memory
        if mem.replacement == "oldest":
            return mem._store(x, y, 0.0)
        if fit is None or fit.residuals is None:
            fit, y_hat = self._fit(x, residuals=True), None
        err = y - (fit.y if y_hat is None else y_hat)
        if fit.indices.size:
            rho = self.redundancy_smoothing
            sq = np.einsum("ij,ij->i", fit.residuals, fit.residuals)
            if kernels.ENABLED:
                kernels.smooth_scores(mem.score, fit.indices, sq, rho)
            else:
                s = mem.score[fit.indices]
                s *= rho
                s += (1.0 - rho) * sq
                mem.score[fit.indices] = s
        return mem._store(x, y, float(err @ err))

    def move_toward(
        self,
        fit: LlrFit,
        target: np.ndarray | float,
        step: float,
        weights: np.ndarray | None = None,
        bounds: tuple[np.ndarray | float, np.ndarray | float] | None = None,
    ) -> np.ndarray:
        """Move the stored outputs behind ``fit`` toward ``target`` by ``step``.

        The increment is ``Δ = step · (target − ŷ(x))`` with ŷ(x) = ``fit.y`` the local
        prediction at the query: every one of the K nearest samples ``fit.indices`` gets Δ
        (so the local fit's prediction at x moves by the fraction ``step`` of its error, the
        other samples are untouched). With ``weights`` ``(size,)`` every stored sample gets
        ``weights_i Δ`` instead (eligibility traces; the LLR critic, eq 6-17). Returns Δ.
        """
        delta = step * (np.asarray(target, dtype=np.float64) - fit.y)
        if weights is None:
            self.memory.move_outputs(delta, fit.indices, bounds=bounds)
        else:
            self.memory.move_outputs(delta[0] if delta.size == 1 else delta,
                                     weights=weights, bounds=bounds)  # fmt: skip
        return delta

    def __len__(self) -> int:
        return self.memory.size
