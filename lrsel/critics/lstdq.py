"""LSTD-Q(λ) critic for the compatible advantage features of NAC and VAC (eqs 2-57 to 2-63).

The Q-function is approximated as ``Q(s, a) = ψ(s, a)ᵀ w + θᵀ φ_c(s)`` (eq 2-57) with the
compatible features ``ψ = ∂ ln π(s, a) / ∂ϑ`` supplied by the actor (e.g.
``(a - μ) φ_a(s) / σ²`` for a Gaussian policy, Algorithm 4.1). Per transition:

    φ̂ = [φ_c(s_k); ψ_k],   φ̃ = [φ_c(s_{k+1}); 0]              (2-58, 2-59)
    e ← λ e + φ̂                                               (2-60)
    A ← A + e (φ̂ - γ φ̃)ᵀ,   b ← b + e r_{k+1}                   (2-61, 2-62)
    [θ; w] = A⁻¹ b                                            (2-63)

(eq 2-62 as printed lacks the ``b_k +``; Algorithms 2.1 and 4.1 have it.) w is the natural
policy gradient (eq 2-55). After an actor update :meth:`forget` discounts the statistics,
re-adding the lost share of ``A₀`` (eq 4-10) by default. ``A₀ = qI`` with q = 1e-3 and
λ = 0.6 by default (section 4-2-2, VAC on the pendulum).

It is an :class:`lrsel.critics.LstdCritic` on ``n_c + n_w`` unknowns and shares its modes,
conditioning report and terminal handling; ``theta`` is the V part, ``w`` the advantage part.
"""

from __future__ import annotations

import numpy as np

from lrsel.checks import as_int, as_scalar, as_vector
from lrsel.critics.base import TraceDecay
from lrsel.critics.lstd import LstdCritic, Mode
from lrsel.features.base import Features

__all__ = ["LstdQCritic"]


class LstdQCritic(LstdCritic):
    """LSTD-Q(λ): state values θᵀφ_c(s) plus advantage weights w (the natural gradient).

    Parameters
    ----------
    features:
        Critic features φ_c over the state.
    n_policy_params:
        n_w, the length of ψ = ∂ ln π / ∂ϑ (the number of actor parameters).
    gamma, q, b0, mode, trace_decay, block_trials, cond_warn, buffer_rows:
        As in :class:`lrsel.critics.LstdCritic` (``b0`` has length ``n_c + n_w`` if a
        vector); defaults ``gamma=0.97``, ``q=1e-3``.
    lam:
        Trace decay λ, default 0.6 (section 4-2-3).

    ``observe`` and ``update`` need the keyword ``psi`` (shape ``(n_w,)``) and return the
    TD error of the Q estimate, ``r + γ V(s') - V(s) - ψᵀw``, before the update.
    """

    def __init__(
        self,
        features: Features,
        n_policy_params: int,
        gamma: float = 0.97,
        lam: float = 0.6,
        q: float = 1e-3,
        b0: np.ndarray | float = 0.0,
        mode: Mode = "per_step",
        trace_decay: TraceDecay = "lambda",
        block_trials: int = 1,
        cond_warn: float | None = 1e8,
        buffer_rows: int = 256,
    ) -> None:
        self.n_w = as_int(n_policy_params, "n_policy_params", minimum=1)
        super().__init__(
            features, gamma, lam, q, b0, mode, trace_decay, block_trials, cond_warn, buffer_rows
        )
        self._phi_hat = np.zeros(self.n_features + self.n_w)

    def _extra_unknowns(self) -> int:
        return self.n_w

    @property
    def theta(self) -> np.ndarray:
        """State-value weights θ ``(n_c,)``."""
        return self.system.theta[: self.n_features]

    @property
    def w(self) -> np.ndarray:
        """Advantage weights w ``(n_w,)``: the natural gradient estimate (eq 2-55)."""
        return self.system.theta[self.n_features :]

    def advantage(self, psi: np.ndarray) -> float:
        """ψᵀw for compatible features ψ ``(n_w,)``."""
        return float(as_vector(psi, self.n_w, "psi") @ self.w)

    def observe(  # type: ignore[override]
        self,
        s: np.ndarray,
        r: float,
        s_next: np.ndarray,
        terminal: bool = False,
        *,
        psi: np.ndarray,
    ) -> float:
        phi, phi_next = self._transition_features(s, s_next)
        return self.update(phi, r, phi_next, terminal, psi=psi)

    def update(  # type: ignore[override]
        self,
        phi: np.ndarray,
        r: float,
        phi_next: np.ndarray,
        terminal: bool = False,
        *,
        psi: np.ndarray,
    ) -> float:
        n = self.n_features
        phi = as_vector(phi, n, "phi")
        phi_next = as_vector(phi_next, n, "phi_next")
        psi = as_vector(psi, self.n_w, "psi")
        return self._update_q(phi, as_scalar(r, "r"), phi_next, bool(terminal), psi)

    def _update(self, phi: np.ndarray, r: float, phi_next: np.ndarray, terminal: bool) -> float:
        raise TypeError("LstdQCritic needs the compatible features: pass psi=...")

    def _update_q(
        self, phi: np.ndarray, r: float, phi_next: np.ndarray, terminal: bool, psi: np.ndarray
    ) -> float:
        nc = self.n_features
        hat, e, u = self._phi_hat, self.trace, self._u
        hat[:nc] = phi
        hat[nc:] = psi
        e *= self._decay
        e += hat
        u[:] = hat
        if not terminal:
            u[:nc] -= self.gamma * phi_next
        return self.system.record(e, u, r)
