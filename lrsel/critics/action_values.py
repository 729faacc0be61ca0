"""Linear action values over a discrete action set: the Sarsa(λ) and Q-learning updates.

Q(s, a) = θ_aᵀ φ(s): one weight row per discrete action over the same state features
(eq. 2-30; the thesis' Sarsa of 6-7-1 gives every action its own copy of the 20×20 RBFs,
θ ∈ R^{3·400}). Per transition (s, a, r, s'):

    δ = target − Q(s, a)
    e ← λ e + ∂Q(s, a)/∂θ              (eq. 6-13: accumulating, decays with λ alone;
                                        "gamma_lambda" for the conventional γλ)
    θ ← θ + α δ e                      (eq. 6-14)

with the target
    Sarsa (eqs. 2-24, 6-10):           r + γ Q(s', a'), a' the next action actually taken
    Q-learning (eq. 2-25, Watkins):    r + γ max_b Q(s', b); the traces are cut (e ← 0)
                                        after a step whose next action a' is not greedy
and r alone for a true terminal s'. With one-hot φ (a table) these are the tabular updates
of section 2-2-1 with accumulating traces. Every array operation is over whole rows; with
numba the trace and weight update runs as one fused loop (:mod:`lrsel.kernels_q`), identical
bit for bit to the NumPy code.

θ is double-buffered: an update writes the new weights into a second array and makes it
``theta``; the previous array keeps the old weights, unchanged, until the update after. So a
caller holding ``theta`` from before an update can still evaluate Q under the old weights
(the agents' greedy action, computed only when asked for); code that wants the current
weights reads ``theta`` again.
"""

from __future__ import annotations

import math

import numpy as np

from lrsel import kernels, kernels_q
from lrsel.checks import as_int, as_positive, as_unit
from lrsel.critics.base import TraceDecay, trace_factor

__all__ = ["LinearActionValues"]


class LinearActionValues:
    """θ ``(A, n)`` with Q(s, ·) = θ φ(s), its eligibility trace and the two TD updates.

    Parameters
    ----------
    n_features:
        n, the length of φ(s).
    n_actions:
        A, the number of discrete actions.
    alpha, gamma, lam:
        Learning rate α (> 0), discount γ, trace decay λ (in [0, 1]).
    trace_decay:
        ``"lambda"`` (thesis eq. 6-13, default) or ``"gamma_lambda"``.
    theta0:
        Initial weights (scalar), default 0.
    """

    def __init__(
        self,
        n_features: int,
        n_actions: int,
        alpha: float,
        gamma: float,
        lam: float,
        trace_decay: TraceDecay = "lambda",
        theta0: float = 0.0,
    ) -> None:
        self.n_features = as_int(n_features, "n_features", minimum=1)
        self.n_actions = as_int(n_actions, "n_actions", minimum=1)
        self.alpha = as_positive(alpha, "alpha")
        self.gamma = as_unit(gamma, "gamma")
        self.lam = as_unit(lam, "lam")
        self._decay = trace_factor(self.gamma, self.lam, trace_decay)
        self.theta = np.full((self.n_actions, self.n_features), float(theta0))
        self.trace = np.zeros_like(self.theta)
        self._spare = np.empty_like(self.theta)  # where the next update writes θ

    def __setstate__(self, state: dict) -> None:  # objects pickled before the double buffer
        self.__dict__.update(state)
        if "_spare" not in state:
            self._spare = np.empty_like(self.theta)

    def values(self, phi: np.ndarray) -> np.ndarray:
        """Q(s, ·) ``(A,)`` from φ(s) ``(n,)``, or ``(B, A)`` from a batch ``(B, n)``."""
        if phi.ndim == 1:  # φᵀθᵀ as θ φ: the same BLAS gemv, without matmul's overhead
            return self.theta.dot(phi)
        return phi @ self.theta.T

    def _step(self, phi: np.ndarray, a: int, target: float, alpha: float | None) -> float:
        theta, out = self.theta, self._spare
        delta = target - float(theta[a].dot(phi))
        c = (self.alpha if alpha is None else alpha) * delta
        if kernels.ENABLED:
            kernels_q.trace_step(out, theta, self.trace, a, phi, self._decay, c)
        else:
            e = self.trace
            e *= self._decay
            e[a] += phi
            np.add(theta, c * e, out=out)
        self.theta, self._spare = out, theta
        return delta

    def sarsa(
        self,
        phi: np.ndarray,
        a: int,
        r: float,
        phi_next: np.ndarray,
        a_next: int,
        terminal: bool = False,
        alpha: float | None = None,
    ) -> float:
        """One Sarsa(λ) step (eqs. 6-10, 6-13, 6-14); returns δ. ``alpha`` overrides α for
        this step (e.g. a decaying step size)."""
        target = r if terminal else r + self.gamma * float(self.theta[a_next].dot(phi_next))
        return self._step(phi, a, target, alpha)

    def q_learning(
        self,
        phi: np.ndarray,
        a: int,
        r: float,
        phi_next: np.ndarray,
        a_next: int | None = None,
        terminal: bool = False,
        alpha: float | None = None,
        q_next: np.ndarray | None = None,
    ) -> float:
        """One Watkins Q(λ) step (eq. 2-25); returns δ. If the next action ``a_next`` is not
        greedy at s', the traces are cut afterwards (λ = 0 makes this moot). ``q_next``:
        ``values(phi_next)`` under the current θ if the caller already has it (the agent's
        action choice at s'), else it is computed here."""
        if q_next is None:
            q_next = self.values(phi_next)
        q = q_next.tolist()  # a few values: Python's max is exact and 4× faster than NumPy's
        best = max(q)
        if math.isnan(sum(q)):  # a NaN (or inf − inf): NumPy's max, which propagates NaN
            best = float(q_next.max())
        target = r if terminal else r + self.gamma * best
        delta = self._step(phi, a, target, alpha)
        if a_next is not None and q[a_next] < best:
            self.trace.fill(0.0)
        return delta

    def end_trial(self) -> None:
        """Traces start at 0 in every trial (e₀ = 0, eq. 6-13)."""
        self.trace.fill(0.0)
