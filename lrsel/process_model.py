"""The learned process model of VGBP and MLAC: s' = β_s s + β_a a + β_b by LLR (eq. 6-29)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lrsel.llr import LlrFit, LocalLinearModel, Replacement
from lrsel.rewards import angle_periods, wrap_angle


class ProcessModel:
    """Local linear model of one control step, learned from observed transitions.

    The memory stores inputs [s; a] and, as outputs, the state *increments* s' − s with
    periodic components wrapped. Deviation from the thesis (which stores s'): a pendulum
    sample that crosses θ = ±π would otherwise put a 2π jump into the neighbours' fit; the
    increment is smooth across the wrap and gives the same β_a = ∂s'/∂a. Distances along
    periodic state components are wrapped too.

    ``scaling`` is diag(W) over [s; a] (Tables 6-2 and 6-4).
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
    ) -> None:
        self.n, self.m = state_dim, action_dim
        self.periodic = np.asarray(periodic, dtype=bool)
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

    def increment(self, s: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        d = s_next - s
        if self.periodic.any():
            d[self.periodic] = wrap_angle(d[self.periodic])
        return d

    def add(
        self, s: np.ndarray, a: np.ndarray, s_next: np.ndarray, fit: LlrFit | None = None
    ) -> None:
        """Store the transition (s, a) → s'.

        ``fit``, a fit from ``local`` at the same s (with another query action), stands in
        for the fit at (s, a) that the redundancy rule scores the new sample with: its
        neighbours and their residuals are reused and its prediction is evaluated at (s, a).
        This saves one neighbour search per step; without it the memory searches again.
        """
        x = np.concatenate([s, a])
        if fit is not None and fit.residuals is not None:
            y = fit.beta[:, :-1] @ x + fit.beta[:, -1]
            fit = LlrFit(y, fit.beta, fit.blocks, fit.indices, fit.status, fit.residuals)
        self.llr.add(x, self.increment(s, s_next), fit)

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
        if self.periodic.any():
            s_next[self.periodic] = wrap_angle(s_next[self.periodic])
        return s_next

    def stored_states(self) -> np.ndarray:
        """The states s of the stored samples ``(size, n)`` (a copy)."""
        mem = self.llr.memory
        return mem.X[: mem.size, : self.n].copy()

    def __len__(self) -> int:
        return len(self.llr)
