"""The learned process model of VGBP and MLAC: s' = β_s s + β_a a + β_b by LLR (eq. 6-29).

``k="auto"`` / ``scaling="auto"`` (feature F4, our extension of the thesis' recommendation
9-2 (4): "automatic tuning of the LLR parameters W and K, the most influential VGBP model
parameters") select K and diag(W) online by their one-step prediction error on samples the
memory has not seen yet — the online form of leave-one-out: every new transition is first
predicted from the memory without it, by every candidate, then stored (``ModelSelection``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from lrsel import kernels
from lrsel.llr import LlrFit, LocalLinearModel, Replacement
from lrsel.rewards import angle_periods, wrap_angles_at

K_CANDIDATES = (10, 20, 30, 50, 80)
"""The K of ``k="auto"`` (F4's "K ∈ {10, 20, 30, 50, 80}")."""
SCALING_STEP = 3.0
"""``scaling="auto"`` compares W with W where one input's weight is × or ÷ this factor."""


class ModelSelection:
    """Online choice of an LLR model's K and/or diag(W) by prequential prediction error.

    Candidates: K from ``K_CANDIDATES`` (or the fixed K) × scalings {W} ∪ {W with component
    j × 3^±1} (or the fixed W). For every new sample (x, y), before it is stored, each
    candidate predicts y from the memory: its K nearest stored inputs under its W, a local
    affine least-squares fit centred at x (the intercept is the prediction, as in
    ``LocalLinearModel``; a tiny ridge keeps the normal equations solvable). The squared
    error, each output divided by its running variance, is averaged per candidate; every
    ``every`` samples the best candidate is adopted (ties keep the current one) and, for W,
    the candidates are re-centred on it, so W can walk by factors of 3 per selection.

    Vectorised: one distance product for all scalings, one ``argpartition``, prefix sums of
    the neighbours' normal equations for all K, one batched solve.
    """

    def __init__(self, llr: LocalLinearModel, auto_k: bool, auto_scaling: bool, every: int):
        self.llr = llr
        self.auto_k, self.auto_scaling = bool(auto_k), bool(auto_scaling)
        self.every = int(every)
        self.history: list[tuple[int, int, list[float]]] = []
        self._y_mean = np.zeros(llr.output_dim)
        self._y_m2 = np.zeros(llr.output_dim)
        self.seen = 0
        self._centre()

    def _centre(self) -> None:
        mem = self.llr.memory
        self.ks = np.array(K_CANDIDATES if self.auto_k else (self.llr.k,))
        w = mem.scaling
        cands = [w]
        if self.auto_scaling:
            for j in range(len(w)):
                for f in (SCALING_STEP, 1.0 / SCALING_STEP):
                    c = w.copy()
                    c[j] *= f
                    cands.append(c)
        self.scalings = np.array(cands)
        self.sums = np.zeros((len(self.scalings), len(self.ks)))
        self.count = 0

    def errors(self, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """Each candidate's normalised squared error at (x, y) ``(scalings, ks)``."""
        mem = self.llr.memory
        size = mem.size
        p = mem.input_dim + 1
        if size < p:
            return None
        D = mem.X[:size] - x
        for j in mem._periodic_cols:
            per = mem.periods[j]
            D[:, j] = (D[:, j] + 0.5 * per) % per - 0.5 * per
        dist = (D * D) @ (self.scalings**2).T  # (size, c)
        kmax = min(int(self.ks.max()), size)
        idx = np.argpartition(dist, kmax - 1, axis=0)[:kmax] if kmax < size else (
            np.broadcast_to(np.arange(size)[:, None], dist.shape))  # fmt: skip
        order = np.argsort(np.take_along_axis(dist, idx, 0), axis=0, kind="stable")
        idx = np.take_along_axis(idx, order, 0).T  # (c, kmax), nearest first
        A = np.concatenate([D[idx], np.ones((*idx.shape, 1))], axis=-1)  # (c, kmax, p)
        Yn = mem.Y[idx]  # (c, kmax, m)
        G = np.cumsum(A[..., :, None] * A[..., None, :], axis=1)
        R = np.cumsum(A[..., :, None] * Yn[..., None, :], axis=1)
        kk = np.minimum(self.ks, kmax) - 1
        Gk, Rk = G[:, kk], R[:, kk]  # (c, nk, p, p), (c, nk, p, m)
        tr = np.trace(Gk, axis1=-2, axis2=-1)[..., None, None]
        Gk = Gk + (1e-9 * tr / p + 1e-12) * np.eye(p)
        pred = np.linalg.solve(Gk, Rk)[..., p - 1, :]
        var = self._y_m2 / max(self.seen - 1, 1)
        scale = np.where(var > 0, var, 1.0)
        return (((y - pred) ** 2) / scale).sum(-1)

    def observe(self, x: np.ndarray, y: np.ndarray) -> None:
        """Score the candidates on the new sample (call before it is stored)."""
        self.seen += 1
        delta = y - self._y_mean
        self._y_mean += delta / self.seen
        self._y_m2 += delta * (y - self._y_mean)
        e = self.errors(x, y)
        if e is not None:
            self.sums += e
            self.count += 1
        if self.count >= self.every:
            self.select()

    def select(self) -> None:
        """Adopt the candidate with the lowest mean error, then restart the means."""
        i, j = np.unravel_index(np.argmin(self.sums), self.sums.shape)
        current = self.sums[0, int(np.argmin(np.abs(self.ks - self.llr.k)))]
        if self.sums[i, j] < current:  # ties keep the current candidate
            self.llr.k = int(self.ks[j])
            if i != 0:
                self.llr.memory.set_scaling(self.scalings[i])
        self.history.append((self.seen, self.llr.k, self.llr.memory.scaling.tolist()))
        self._centre()


class ProcessModel:
    """Local linear model of one control step, learned from observed transitions.

    The memory stores inputs [s; a] and, as outputs, the state *increments* s' − s with
    periodic components wrapped. Deviation from the thesis (which stores s'): a pendulum
    sample that crosses θ = ±π would otherwise put a 2π jump into the neighbours' fit; the
    increment is smooth across the wrap and gives the same β_a = ∂s'/∂a. Distances along
    periodic state components are wrapped too.

    ``scaling`` is diag(W) over [s; a] (Tables 6-2 and 6-4). ``auto`` names what
    ``ModelSelection`` chooses online, starting from ``k`` and ``scaling``, re-selecting
    every ``select_every`` stored samples (one pendulum trial by default).
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        capacity: int,
        k: int,
        scaling: Sequence[float],
        periodic: Sequence[bool],
        replacement: Replacement = "redundancy",
        auto: Sequence[Literal["k", "scaling"]] = (),
        select_every: int = 100,
    ) -> None:
        self.n, self.m = state_dim, action_dim
        self.periodic = np.asarray(periodic, dtype=bool)
        self.wrapped_indices = np.flatnonzero(self.periodic).tolist()
        periods = angle_periods(self.periodic) + [None] * action_dim
        self.llr = LocalLinearModel(
            state_dim + action_dim,
            state_dim,
            capacity,
            k,
            scaling=scaling,
            input_blocks=(state_dim, action_dim),
            replacement=replacement,
            periods=periods,
        )
        self._x = np.empty(state_dim + action_dim)
        self._eye = np.eye(state_dim)
        self.selection = (
            ModelSelection(self.llr, "k" in auto, "scaling" in auto, select_every)
            if auto else None
        )  # fmt: skip

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        # models saved before these attributes existed: no online model selection (F4),
        # the wrapped components from the flags
        self.__dict__.setdefault("selection", None)
        if "wrapped_indices" not in state:
            self.wrapped_indices = np.flatnonzero(self.periodic).tolist()

    def increment(self, s: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        return wrap_angles_at(s_next - s, self.wrapped_indices)

    def add(
        self, s: np.ndarray, a: np.ndarray, s_next: np.ndarray, fit: LlrFit | None = None
    ) -> None:
        """Store the transition (s, a) → s'.

        ``fit``, a fit from ``local`` at the same s (with another query action), stands in
        for the fit at (s, a) that the redundancy rule scores the new sample with: its
        neighbours and their residuals are reused and its prediction is evaluated at (s, a).
        This saves one neighbour search per step; without it the memory searches again.
        The inputs are not checked again: the agents' critics have checked s and s', and a
        is the agent's own (finite, clipped) action.
        """
        if kernels.ENABLED:
            x, y = np.empty(self.n + self.m), np.empty(self.n)
            kernels.transition_sample(x, y, s, a, s_next, self.periodic)
        else:
            x, y = np.concatenate([s, a]), self.increment(s, s_next)
        if self.selection is not None:
            self.selection.observe(x, y)
            fit = None  # K or W may have changed since the fit
        y_hat = None
        if fit is not None and fit.residuals is not None:
            y_hat = fit.beta[:, :-1].dot(x) + fit.beta[:, -1]
        self.llr._add(x, y, fit, y_hat)

    def local(
        self, s: np.ndarray, a: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, LlrFit]:
        """(β_s, β_a, β_b, fit) of s' = β_s s + β_a a + β_b fitted around (s, a), eq. 6-29.

        ``β_s`` is (n, n), ``β_a`` (n, m) — the ∂s'/∂a that VGBP needs —, ``β_b`` (n,).
        """
        self._x[: self.n], self._x[self.n :] = s, a
        fit = self.llr.query(self._x, residuals=self.llr.memory.replacement == "redundancy")
        d_s, d_a, d_b = fit.blocks
        return d_s + self._eye, d_a, d_b, fit

    def predict(self, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        """ŝ' = s + (fitted increment at (s, a)), periodic components wrapped: one control
        step of the learned model (eq. 6-29); no side effects (the predictor's f)."""
        x = np.concatenate([s, a])
        s_next = s + self.llr.query(x).y
        return wrap_angles_at(s_next, self.wrapped_indices)

    def stored_states(self) -> np.ndarray:
        """The states s of the stored samples ``(size, n)`` (a copy)."""
        mem = self.llr.memory
        return mem.X[: mem.size, : self.n].copy()

    def __len__(self) -> int:
        return len(self.llr)
