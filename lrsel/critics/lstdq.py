"""LSTD-Q(λ) critic for the compatible advantage features of NAC and VAC (eqs 2-57 to 2-63).

The Q-function is approximated as ``Q(s, a) = ψ(s, a)ᵀ w + θᵀ φ_c(s)`` (eq 2-57) with the
compatible features ``ψ = ∂ ln π(s, a) / ∂ϑ`` supplied by the actor (e.g.
``(a - μ) φ_a(s) / σ²`` for a Gaussian policy, Algorithm 4.1). Per transition:

    φ̂ = [φ_c(s_k); ψ_k],   φ̃ = [φ_c(s_{k+1}); 0]              (2-58, 2-59)
    e ← λ e + φ̂                                               (2-60)
    A ← A + e (φ̂ - γ φ̃)ᵀ,   b ← b + e r_{k+1}                   (2-61, 2-62)
    [θ; w] = A⁻¹ b                                            (2-63)

(eq 2-62 as printed lacks the ``b_k +``; Algorithms 2.1 and 4.1 have it.) w is the natural
policy gradient (eq 2-55). After an actor update :meth:`LstdQCritic.forget` discounts the
statistics, re-adding the lost share of ``A₀`` (eq 4-10) by default. ``A₀ = qI`` with
q = 1e-3 and λ = 0.6 by default (section 4-2-2, VAC on the pendulum).

It is built from the same parts as :class:`lrsel.critics.LstdCritic` — an
:class:`lrsel.critics.LstdSystem` on ``n_c + n_w`` unknowns and the state-value reading
``V(s) = θᵀφ_c(s)`` of :class:`lrsel.critics.LinearValue` — but it is not a state-value
critic: its ``observe`` needs ψ. ``V(s)`` is also Q at the policy mean, where ψ = 0.

``mode="factored"`` (:class:`lrsel.critics.FactoredLstdSystem`, what ``vac-lstd`` and
``nac-lstd`` use) gives the same θ and w after every step as ``"per_step"`` to rounding,
from the LU factors of A and Woodbury terms instead of B = A⁻¹, so that the discount after
every actor update costs one LU instead of LU + inverse. Measured on the pendulum (n = 200,
seed 0, 40 trials, single-threaded OpenBLAS, CPU seconds of the run on a machine at load 7-10):
vac-lstd 15.1-16.1 s → 7.8 s, nac-lstd 9.1-11.8 s → 5.6-6.4 s. The learning curves change in
the last bits only at first (the first five trial returns of seed 0 agree to ≲ 1e-9
relative); as the actor's angle test and steps feed back, the rounding differences grow
over a run like any change of floating-point order would. Seeds 1-6, 20 trials, before/after:
trial-1 returns agree to ≤ 3e-14 relative, trials 1-5 to ≤ 3e-8; returns first differ by
> 1e-6 relative at trial 6-21 (vac-lstd) and 12-21 (nac-lstd); the mean return of trials
16-20 differs by −32 ± 83 (vac-lstd, paired sd, Wilcoxon p = 0.44) and +14 ± 29 (nac-lstd,
p = 0.44): statistically the same. ``cap`` = 32 from a per-step benchmark at n = 200
(caps 16-64 within noise of each other; 8 and 128 slower).

``q_w`` (ours, not in the thesis) gives the w block its own prior, ``A₀ = diag(q I, q_w I)``:
a Tikhonov damping of the natural gradient w ≈ (N F + q_w I)⁻¹(…) where the thesis' A₀ = qI
is negligible against the ψ block (ψ ∝ 1/σ; on the arm σ = 0.05 N m, so ψψᵀ is 400 times the
pendulum's for the same q). It is computed without a second system: the critic runs on
``[φ_c; c ψ]`` with ``c = √(q/q_w)`` and the usual ``A₀ = qI`` and reports ``w = c w'``. With
``D = diag(I, cI)`` the statistics are ``D (Σ e uᵀ) D + qI = D (Σ e uᵀ + diag(qI, q_w I)) D``
and ``b' = D b``, so ``[θ; w'] = D⁻¹ [θ; w]`` exactly, forgetting (eq 4-10) included.
``q_w = q`` (the default) is the thesis' critic, unchanged bit for bit.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from lrsel import kernels, kernels_ac
from lrsel.checks import as_int, as_positive, as_scalar, as_unit, as_vector
from lrsel.critics.base import LinearValue, TraceDecay, trace_factor
from lrsel.critics.lstd import LstdStatistics, LstdSystem
from lrsel.critics.lstd_factored import DEFAULT_CAP, FactoredLstdSystem
from lrsel.features.base import Features

__all__ = ["LstdQCritic"]


class LstdQCritic(LstdStatistics, LinearValue):
    """LSTD-Q(λ): state values θᵀφ_c(s) plus advantage weights w (the natural gradient).

    Parameters
    ----------
    features:
        Critic features φ_c over the state.
    n_policy_params:
        n_w, the length of ψ = ∂ ln π / ∂ϑ (the number of actor parameters).
    gamma:
        Discount γ, default 0.97.
    lam:
        Trace decay λ, default 0.6 (section 4-2-3).
    q:
        ``A₀ = q I``, default 1e-3 (section 4-2-2).
    b0:
        ``b₀``, scalar or ``(n_c + n_w,)``, default 0.
    q_w:
        ``A₀``'s w block ``q_w I`` (``> 0``), default ``None``: q (module docstring).
    mode:
        ``"per_step"`` (θ and w after every step, by Sherman–Morrison; what the angle test of
        Algorithm 4.1 needs), ``"factored"`` (θ and w after every step from the LU factors of
        A and Woodbury terms, :class:`lrsel.critics.FactoredLstdSystem`: the same solution
        to rounding, several times faster when the critic forgets often, as VAC and NAC do;
        ``cond`` is then LAPACK's estimate) or ``"batched"`` (solved every ``block_trials``
        trials).
    trace_decay, block_trials, cond_warn, buffer_rows:
        As in :class:`lrsel.critics.LstdCritic` (``buffer_rows`` is unused by ``"factored"``).
    cap:
        ``"factored"`` only: Woodbury terms kept before A is refactorised, default 32.

    ``observe(s, r, s', terminal, psi)`` returns the TD error of the Q estimate,
    ``r + γ V(s') - V(s) - ψᵀw``, before the update.
    """

    def __init__(
        self,
        features: Features,
        n_policy_params: int,
        gamma: float = 0.97,
        lam: float = 0.6,
        q: float = 1e-3,
        b0: np.ndarray | float = 0.0,
        q_w: float | None = None,
        mode: Literal["per_step", "batched", "factored"] = "per_step",
        trace_decay: TraceDecay = "lambda",
        block_trials: int = 1,
        cond_warn: float | None = 1e8,
        buffer_rows: int = 256,
        cap: int = DEFAULT_CAP,
    ) -> None:
        super().__init__(features)
        if mode not in ("per_step", "batched", "factored"):
            raise ValueError(f"mode: expected 'per_step', 'batched' or 'factored', got {mode!r}")
        self.n_w = as_int(n_policy_params, "n_policy_params", minimum=1)
        self.gamma = as_unit(gamma, "gamma")
        self.lam = as_unit(lam, "lam")
        self.trace_decay: TraceDecay = trace_decay
        self._decay = trace_factor(self.gamma, self.lam, trace_decay)
        self.mode = mode
        self.block_trials = as_int(block_trials, "block_trials", minimum=1)
        q = as_positive(q, "q")
        q_w = q if q_w is None else as_positive(q_w, "q_w")
        # ψ's scale c = √(q/q_w): w' = w/c is solved with A₀ = qI (module docstring)
        self.psi_scale = 1.0 if q_w == q else math.sqrt(q / q_w)
        n = self.n_features + self.n_w
        if self.psi_scale != 1.0:
            b0 = np.array(np.broadcast_to(np.asarray(b0, dtype=float), (n,)))
            b0[self.n_features :] *= self.psi_scale  # b₀' = D b₀
        if mode == "factored":
            self.system: LstdSystem = FactoredLstdSystem(n, q, b0, cond_warn, cap)
        else:
            self.system = LstdSystem(n, q, b0, mode == "per_step", buffer_rows, cond_warn)
        self.trace = np.zeros(n)
        self._hat = np.zeros(n)
        self._u = np.empty(n)
        self.trials = 0

    @property
    def theta(self) -> np.ndarray:
        """State-value weights θ ``(n_c,)``."""
        return self.system.theta[: self.n_features]

    @property
    def w(self) -> np.ndarray:
        """Advantage weights w ``(n_w,)``: the natural gradient estimate (eq 2-55)."""
        w = self.system.theta[self.n_features :]
        return w if self.psi_scale == 1.0 else self.psi_scale * w

    def advantage(self, psi: np.ndarray) -> float:
        """ψᵀw for compatible features ψ ``(n_w,)``."""
        return float(as_vector(psi, self.n_w, "psi") @ self.w)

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
        has_next = phi_next is not None
        # φ̂, e and u (2-58 to 2-60) in one pass (lrsel.kernels_ac; the same numbers)
        fast = kernels.ENABLED
        vectors = kernels_ac.lstdq_vectors if fast else kernels_ac.lstdq_vectors_reference
        vectors(
            self._hat, self.trace, self._u, phi, psi, self.psi_scale,
            phi_next if has_next else phi, self.gamma, self._decay, has_next,
        )  # fmt: skip
        return self.system.record(self.trace, self._u, as_scalar(r, "r"))
