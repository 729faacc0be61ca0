"""TD(λ) critic for V with a linear approximator (thesis eqs 2-29, 6-15 to 6-17).

    δ = r_{k+1} + γ V(s_{k+1}) - V(s_k)          (6-15; V(s') = 0 for a true terminal s')
    e ← λ e + φ(s_k)                             (6-16, accumulating trace)
    θ ← θ + α δ e                                (6-17)

with e = 0 at the start of every trial. Replacing traces generalise eq 2-27 to real-valued
features as ``e ← max(λ e, φ(s_k))`` element-wise, which is exactly eq 2-27 for tabular
(one-hot) features. ``trace_decay="gamma_lambda"`` uses γλ instead of λ (conventional).

With numba the accumulating trace and θ updates after δ run as one fused loop
(:func:`lrsel.kernels.td_step`); the two dot products of δ stay NumPy calls, so the result is
identical bit for bit.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from lrsel import kernels
from lrsel.checks import as_per_dim, as_positive
from lrsel.critics.base import LinearCritic, TraceDecay
from lrsel.features.base import Features

__all__ = ["TdCritic"]


class TdCritic(LinearCritic):
    """Gradient TD(λ) critic, V(s) = θᵀφ(s).

    Parameters
    ----------
    features:
        Feature map φ.
    alpha:
        Learning rate α (``> 0``), default 0.1 (critic of Table 6-2).
    gamma:
        Discount γ, default 0.97.
    lam:
        Trace decay λ, default 0.65 (critic of Table 6-2).
    traces:
        ``"accumulating"`` (default, eq 6-16) or ``"replacing"``.
    trace_decay:
        ``"lambda"`` (thesis, default) or ``"gamma_lambda"``.
    theta0:
        Initial θ, scalar or ``(n,)``, default 0.
    cache_jacobian:
        Also keep ∂φ/∂s' of the last observed s' (for agents that need ∂V/∂s there).
    """

    def __init__(
        self,
        features: Features,
        alpha: float = 0.1,
        gamma: float = 0.97,
        lam: float = 0.65,
        traces: Literal["accumulating", "replacing"] = "accumulating",
        trace_decay: TraceDecay = "lambda",
        theta0: np.ndarray | float = 0.0,
        cache_jacobian: bool = False,
    ) -> None:
        super().__init__(features, gamma, lam, trace_decay, cache_jacobian)
        self.alpha = as_positive(alpha, "alpha")
        if traces not in ("accumulating", "replacing"):
            raise ValueError(f"traces: expected 'accumulating' or 'replacing', got {traces!r}")
        self.traces = traces
        self.theta0 = as_per_dim(theta0, self.n_features, "theta0")
        self._theta = self.theta0.copy()

    @property
    def theta(self) -> np.ndarray:
        return self._theta

    def _update(self, phi: np.ndarray, r: float, phi_next: np.ndarray, terminal: bool) -> float:
        th, e = self._theta, self.trace
        v_next = 0.0 if terminal else float(phi_next.dot(th))  # BLAS ddot, as phi_next @ th
        delta = r + self.gamma * v_next - float(phi.dot(th))
        if kernels.ENABLED and self.traces == "accumulating":
            kernels.td_step(th, e, phi, self._decay, self.alpha * delta)
            return delta
        e *= self._decay
        if self.traces == "accumulating":
            e += phi
        else:
            np.maximum(e, phi, out=e)
        th += (self.alpha * delta) * e
        return delta

    def reset(self) -> None:
        self._theta[:] = self.theta0
        self.trace[:] = 0.0
