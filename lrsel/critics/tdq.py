"""TD(λ) critic on the compatible parameterisation of NAC/VAC (thesis 4-3, eq 4-18, Table 4-4).

The thesis gives only the w-part of the update, "because it provides an easier insight":

    w(i) ← w(i) + α_c δ_{k+1} ((a_k − μ(s_k))/σ²) φ_{a,i}(s_k)        (4-18)

and one critic learning rate α_c per agent (Table 4-4). The full form used here is gradient
TD(λ) on the same parameter vector Θ = [θ; w] and the same feature vectors as LSTD-Q
(:class:`lrsel.critics.LstdQCritic`, eqs 2-58 to 2-60):

    φ̂_k = [φ_c(s_k); ψ_k],   φ̃_k = [φ_c(s_{k+1}); 0]
    δ_{k+1} = r_{k+1} + γ Θᵀφ̃_k − Θᵀφ̂_k = r + γθᵀφ_c(s') − θᵀφ_c(s) − ψᵀw
    e ← λ e + φ̂_k,   Θ ← Θ + α_c δ_{k+1} e

With λ = 0 its w block is exactly eq 4-18. ``V(s) = θᵀφ_c(s)`` is also Q at the policy
mean (ψ = 0 there).

Forgetting (:meth:`TdQCritic.forget`, our reading; the thesis defines η_c only for LSTD):
after an actor update ``w ← η_c w`` and the w block of the trace ``← η_c``, θ and its trace
are kept. The thesis' "TD-NAC is able to learn a proper policy when the advantage function
parameter w is completely forgotten after each update" (4-3) is then η_c = 0; θ, the state
values, are not outdated by a small policy change the way the advantage is, so they stay.
"""

from __future__ import annotations

import numpy as np

from lrsel import kernels, kernels_ac
from lrsel.checks import as_int, as_positive, as_scalar, as_unit, as_vector
from lrsel.critics.base import LinearValue, TraceDecay, trace_factor
from lrsel.features.base import Features

__all__ = ["TdQCritic"]


class TdQCritic(LinearValue):
    """TD(λ) over [φ_c; ψ]: state values θᵀφ_c(s) and advantage weights w.

    Parameters
    ----------
    features:
        Critic features φ_c over the state.
    n_policy_params:
        n_w, the length of ψ.
    alpha:
        Critic learning rate α_c (``> 0``), shared by θ and w (Table 4-4).
    gamma, lam, trace_decay:
        Discount γ, trace decay λ and its form (as :class:`lrsel.critics.TdCritic`).

    ``observe(s, r, s', terminal, psi=ψ)`` returns δ before the update.
    """

    def __init__(
        self,
        features: Features,
        n_policy_params: int,
        alpha: float = 0.1,
        gamma: float = 0.97,
        lam: float = 0.85,
        trace_decay: TraceDecay = "lambda",
    ) -> None:
        super().__init__(features)
        self.n_w = as_int(n_policy_params, "n_policy_params", minimum=1)
        self.alpha = as_positive(alpha, "alpha")
        self.gamma = as_unit(gamma, "gamma")
        self.lam = as_unit(lam, "lam")
        self._decay = trace_factor(self.gamma, self.lam, trace_decay)
        n = self.n_features + self.n_w
        self.params = np.zeros(n)
        self.trace = np.zeros(n)
        self._hat = np.zeros(n)

    @property
    def theta(self) -> np.ndarray:
        """State-value weights θ ``(n_c,)`` (a view)."""
        return self.params[: self.n_features]

    @property
    def w(self) -> np.ndarray:
        """Advantage weights w ``(n_w,)``, the natural-gradient estimate (a view)."""
        return self.params[self.n_features :]

    def observe(
        self,
        s: np.ndarray,
        r: float,
        s_next: np.ndarray,
        terminal: bool = False,
        *,
        psi: np.ndarray,
    ) -> float:
        """Learn from (s, a, r, s') given ψ(s, a); returns δ before the update."""
        psi = as_vector(psi, self.n_w, "psi")
        phi, phi_next = self._transition_features(s, s_next, bool(terminal))
        nc = self.n_features
        hat = self._hat
        hat[:nc] = phi
        hat[nc:] = psi
        v_next = 0.0 if phi_next is None else float(phi_next @ self.theta)
        delta = as_scalar(r, "r") + self.gamma * v_next - float(hat @ self.params)
        step = kernels_ac.td_trace_step if kernels.ENABLED else kernels_ac.td_trace_step_reference
        step(self.trace, self.params, hat, self._decay, self.alpha * delta)
        return delta

    def forget(self, eta: float) -> None:
        """After an actor update: ``w ← η w`` and the w block of the trace ``← η``."""
        eta = as_unit(eta, "eta")
        if eta == 1.0:
            return  # x · 1 = x exactly: nothing is forgotten (TD-VAC's η_c = 1)
        nc = self.n_features
        self.params[nc:] *= eta
        self.trace[nc:] *= eta

    def end_trial(self) -> None:
        self.trace[:] = 0.0

    def reset(self) -> None:
        self.params[:] = 0.0
        self.trace[:] = 0.0
