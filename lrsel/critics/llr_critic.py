"""LLR critic (thesis section 6-6-2, eq 6-30; Grondman et al. 2012b).

The memory holds samples ``(s_i, V_i)``; the value of a state is the local affine fit of its
K nearest stored samples, ``V(s) = β_s s + β_b`` (eq 6-30), so ``∂V/∂s = β_s`` directly.

The stored values are the parameters. What is implemented per transition (s, r, s'),
following Grondman's ``LocLinReg`` critic update that the thesis used (Appendix B):

1. ``δ = r + γ V(s') - V(s)`` with the current memory (eq 6-15; V(s') = 0 if terminal).
2. Every stored sample has an eligibility trace; all decay by λ (``"lambda"``, thesis
   eq 6-16) or γλ (``"gamma_lambda"``, as in Grondman's code), and the K neighbours that
   produced V(s) get trace 1 (replacing traces: ∂V(s)/∂V_i is the neighbour's weight in the
   local fit; Grondman uses 1 for every neighbour).
3. The sample ``(s, V(s))`` is inserted with trace 1 (replacement rule of the memory),
   unless a stored sample lies within ``merge_radius`` of s (scaled distance): then that
   sample, already a neighbour with trace 1, stands for it. Without this every trial of a
   task with a fixed start state (the pendulum's [π, 0]) adds one more copy of it; once
   the K nearest samples are all copies the local fit has no slope, ∂V/∂s = 0 at the
   start and VGBP stops swinging up (observed: learning collapsed after ~60 trials).
4. ``V_i ← V_i + α δ e_i`` for every stored sample (eq 6-17), then optionally clipped to
   ``value_bounds`` (:meth:`lrsel.llr.LocalLinearModel.move_toward`, the write primitive
   the LLR actor of MLAC shares).

All of it is vectorised over the memory (no Python loop over samples). Memory replacement
defaults to ``"oldest"``: the stored values follow a changing policy, so the oldest values
are the most outdated. ``"redundancy"`` (Grondman's misfit rule) is available, but note that
the inserted sample is the model's own prediction V(s), so its misfit score is 0 and, once the
memory is full, it is the next one overwritten (the memory then stops taking new states —
as in Grondman's code).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lrsel.arrays import same_state
from lrsel.checks import as_positive, as_scalar, as_states, as_unit, as_vector
from lrsel.critics.base import Critic, TraceDecay, trace_factor
from lrsel.llr import LlrFit, LocalLinearModel, Replacement

__all__ = ["LlrCritic"]


class LlrCritic(Critic):
    """State-value critic on local linear regression.

    Parameters
    ----------
    dim:
        State dimension d.
    capacity:
        Memory size N^C, default 2000 (Table 6-2).
    k:
        Nearest neighbours K, default 20 (Table 6-2).
    scaling:
        diag(W) of the neighbour distance, default ones (Table 6-2 uses ``[1, 0.1]``).
    alpha:
        Learning rate α of the stored values, default 0.1 (Table 6-2).
    gamma:
        Discount γ, default 0.97.
    lam:
        Trace decay λ, default 0.65 (Table 6-2).
    trace_decay:
        ``"lambda"`` (thesis, default) or ``"gamma_lambda"`` (Grondman's code).
    replacement:
        Memory replacement rule, default ``"oldest"`` (see the module docstring).
    initial_value:
        V of any state while the memory is empty, and the value a first sample gets,
        default 0.
    value_bounds:
        Optional ``(low, high)`` clip of the stored values after each update; default
        ``None`` (no clipping).
    ridge, rcond, periods:
        Passed to :class:`lrsel.llr.LocalLinearModel` (defaults 1e-6, 1e-10, None).
    merge_radius:
        A state closer than this scaled distance to a stored sample is not stored again
        (default 0: always store, as Grondman's code; see the module docstring).

    Attributes
    ----------
    model:
        The :class:`lrsel.llr.LocalLinearModel` (``model.memory.Y[:, 0]`` are the values).
    trace:
        Eligibility of every memory slot ``(N,)``.
    """

    def __init__(
        self,
        dim: int,
        capacity: int = 2000,
        k: int = 20,
        scaling: Sequence[float] | float | None = None,
        alpha: float = 0.1,
        gamma: float = 0.97,
        lam: float = 0.65,
        trace_decay: TraceDecay = "lambda",
        replacement: Replacement = "oldest",
        initial_value: float = 0.0,
        value_bounds: tuple[float, float] | None = None,
        ridge: float = 1e-6,
        rcond: float = 1e-10,
        merge_radius: float = 0.0,
        periods: Sequence[float | None] | None = None,
    ) -> None:
        self.model = LocalLinearModel(
            dim,
            1,
            capacity,
            k,
            scaling=scaling,
            replacement=replacement,
            ridge=ridge,
            rcond=rcond,
            periods=periods,
            empty_output=as_scalar(initial_value, "initial_value"),
        )
        self.dim = self.model.input_dim
        self.alpha = as_positive(alpha, "alpha")
        self.gamma = as_unit(gamma, "gamma")
        self.lam = as_unit(lam, "lam")
        self.trace_decay: TraceDecay = trace_decay
        self._decay = trace_factor(self.gamma, self.lam, trace_decay)
        if value_bounds is not None:
            lo, hi = (as_scalar(v, "value_bounds") for v in value_bounds)
            if not lo < hi:
                raise ValueError(f"value_bounds: expected low < high, got {value_bounds!r}")
            value_bounds = (lo, hi)
        self.value_bounds = value_bounds
        self.trace = np.zeros(self.model.memory.capacity)
        self.merge_radius = as_scalar(merge_radius, "merge_radius")

    def query(self, s: np.ndarray) -> LlrFit:
        """The local fit at one state ``(d,)``; ``blocks = (β_s (1, d), β_b (1,))``."""
        return self.model.query(s)

    def value(self, s: np.ndarray) -> float | np.ndarray:
        S, batched = as_states(s, self.dim, "s")
        if not batched:
            return float(self.model._fit(S[0]).y[0])
        return np.array([self.model._fit(x).y[0] for x in S])

    def gradient(self, s: np.ndarray) -> np.ndarray:
        S, batched = as_states(s, self.dim, "s")
        if not batched:  # once per step in VGBP and MLAC: no lists, and the fit is kept
            return self._kept_fit(S[0]).beta[0, : self.dim].copy()
        return self.value_and_gradient(S)[1]

    _kept: tuple | None = None  # (state, memory writes, fit); a class default for old pickles

    def _kept_fit(self, s: np.ndarray) -> LlrFit:
        """The fit at s (validated), reused if the last one kept was made at s with the
        memory unchanged since (VGBP's ∂V/∂s at s, then its update at s), else made and
        kept; with residuals under the redundancy rule, which the update needs."""
        mem = self.model.memory
        kept = self._kept
        if kept is not None and kept[1] == mem.writes and same_state(kept[0], s):
            return kept[2]
        fit = self.model._fit(s, residuals=mem.replacement == "redundancy")
        self._kept = (s.copy(), mem.writes, fit)
        return fit

    def value_and_gradient(self, s: np.ndarray) -> tuple[float | np.ndarray, np.ndarray]:
        S, batched = as_states(s, self.dim, "s")
        fits = [self.model._fit(x) for x in S]
        v = np.array([f.y[0] for f in fits])
        g = np.stack([f.beta[0, : self.dim] for f in fits])
        return (v, g) if batched else (float(v[0]), g[0])

    def observe(self, s: np.ndarray, r: float, s_next: np.ndarray, terminal: bool = False) -> float:
        s = as_vector(s, self.dim, "s")
        s_next = as_vector(s_next, self.dim, "s_next")
        r = as_scalar(r, "r")
        model, mem = self.model, self.model.memory
        fit = self._kept_fit(s)
        v = float(fit.y[0])
        v_next = 0.0 if terminal else float(model._fit(s_next).y[0])
        target = r + self.gamma * v_next
        delta = target - v
        e = self.trace
        e *= self._decay
        e[fit.indices] = 1.0
        if not self._is_stored(s, fit):
            e[model.add(s, fit.y, fit=fit)] = 1.0
        # V_i ← V_i + α δ e_i (eq 6-17): the shared LLR write primitive, trace-weighted
        model.move_toward(fit, target, self.alpha, weights=e[: mem.size], bounds=self.value_bounds)
        return delta

    def _is_stored(self, s: np.ndarray, fit: LlrFit) -> bool:
        """True if a stored sample lies within ``merge_radius`` of s (scaled distance)."""
        if fit.indices.size == 0 or self.merge_radius <= 0:
            return False
        Z = self.model._design(s, fit.indices)[:, : self.dim]
        return bool(np.einsum("ij,ij->i", Z, Z).min() < self.merge_radius**2)

    def stored_states(self) -> np.ndarray:
        """The states of the stored value samples ``(size, d)`` (a copy)."""
        mem = self.model.memory
        return mem.X[: mem.size].copy()

    def end_trial(self) -> None:
        self.trace[:] = 0.0

    def reset(self) -> None:
        self.model.memory.clear()
        self.trace[:] = 0.0
