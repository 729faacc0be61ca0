"""Critic interface: state-value estimates V(s), their state gradient and learning updates.

Conventions shared by every critic in :mod:`lrsel.critics`:

* ``value(s)``: one state ``(d,)`` → ``float``; a batch ``(B, d)`` → ``(B,)``.
* ``gradient(s)``: ∂V/∂s, ``(d,)`` → ``(d,)``; ``(B, d)`` → ``(B, d)``.
* ``observe(s, r, s_next, terminal=False)`` learns from one transition and returns the TD
  error ``δ = r + γ V(s') - V(s)`` computed with the parameters *before* the update
  (eq 6-15). ``terminal=True`` marks a true terminal state s' (e.g. the arm leaving its
  operating range): then V(s') is taken as 0, i.e. φ(s') = 0. A time-limit truncation is
  *not* terminal: pass ``terminal=False`` and the critic bootstraps from s'.
* ``end_trial()`` is called once after the last transition of every trial (it resets the
  eligibility trace; batched critics may solve there); ``solve()`` forces the parameters to
  be recomputed from the statistics gathered so far (a no-op for incremental critics).
* Linear critics own their feature cache: ``observe(s, r, s', ...)`` evaluates φ(s') once and
  keeps it (with ∂φ/∂s' when ``cache_jacobian``), so the next ``observe`` from s' and a
  ``value``/``gradient`` query at s' in between reuse it. Only ``observe`` writes the cache;
  queries read it, so querying a critic never changes a later result.

Eligibility traces. The thesis writes ``e ← λ e + ∂V(s_k)/∂θ`` (eqs 2-32, 6-16, 6-33): the
trace decays with λ alone. The conventional TD(λ)/LSTD(λ) decay is γλ. Both are offered,
``trace_decay="lambda"`` (thesis, default) or ``"gamma_lambda"``; :func:`trace_factor`
returns the factor applied to e.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Literal

import numpy as np

from lrsel import kernels
from lrsel.checks import as_scalar, as_states, as_unit, as_vector
from lrsel.features.base import Features, SeparableGrid, grid_states

__all__ = ["Critic", "LinearCritic", "LinearValue", "TraceDecay", "trace_factor"]

TraceDecay = Literal["lambda", "gamma_lambda"]


def trace_factor(gamma: float, lam: float, trace_decay: TraceDecay) -> float:
    """Decay applied to the eligibility trace per step: λ (thesis) or γλ (conventional)."""
    if trace_decay == "lambda":
        return lam
    if trace_decay == "gamma_lambda":
        return gamma * lam
    raise ValueError(f"trace_decay: expected 'lambda' or 'gamma_lambda', got {trace_decay!r}")


class Critic(ABC):
    """Abstract state-value critic (see the module docstring for shapes and conventions)."""

    dim: int
    gamma: float

    @abstractmethod
    def value(self, s: np.ndarray) -> float | np.ndarray:
        """V(s): ``(d,)`` → float, ``(B, d)`` → ``(B,)``."""

    @abstractmethod
    def gradient(self, s: np.ndarray) -> np.ndarray:
        """∂V/∂s: ``(d,)`` → ``(d,)``, ``(B, d)`` → ``(B, d)``."""

    def value_and_gradient(self, s: np.ndarray) -> tuple[float | np.ndarray, np.ndarray]:
        """Both V(s) and ∂V/∂s (critics override this to share work)."""
        return self.value(s), self.gradient(s)

    def batch_values(self, S: np.ndarray) -> np.ndarray:
        """V at a batch ``(B, d)`` of finite float64 states the caller has validated,
        ``(B,)``: the same numbers as ``value(S)``; critics override it to skip the checks
        on per-step paths (VGBP's next-state action search)."""
        return np.asarray(self.value(S))

    def batch_gradients(self, S: np.ndarray) -> np.ndarray:
        """∂V/∂s at a validated batch ``(B, d)``, ``(B, d)``: as ``gradient(S)`` (see
        :meth:`batch_values`)."""
        return self.gradient(S)

    @abstractmethod
    def observe(self, s: np.ndarray, r: float, s_next: np.ndarray, terminal: bool = False) -> float:
        """Learn from the transition (s, r, s'); returns δ before the update."""

    def value_on_grid(self, axes) -> np.ndarray:
        """V on the tensor grid spanned by ``axes`` (one coordinate array or value per state
        component), shape ``(P_0, …)``: one batched ``value`` call."""
        S, shape = grid_states(axes, self.dim)
        return np.asarray(self.value(S), dtype=float).reshape(shape)

    def end_trial(self) -> None:  # noqa: B027 - optional hook, no-op by default
        """Close a trial: reset the eligibility trace (and solve, for batched critics)."""

    def solve(self) -> None:  # noqa: B027 - optional hook, no-op by default
        """Recompute the parameters from the gathered statistics (no-op by default)."""

    @abstractmethod
    def reset(self) -> None:
        """Return to the initial, untrained state."""


def jacobian_dot(jac: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """θᵀ ∂φ/∂s per state: ``(B, n, d)``, ``(n,)`` → ``(B, d)`` (eq 6-31 for a batch), as
    ``einsum("bnd,n->bd")``. With the kernels and d ≥ 2 a compiled loop sums in einsum's
    order for that case (each sum sequential over the features, tests/test_kernels.py): 1 µs
    instead of 8 for two states of a 400-RBF grid. For d = 1 einsum sums in another order."""
    if kernels.ENABLED and jac.shape[2] > 1:
        out = np.empty((jac.shape[0], jac.shape[2]))
        kernels.jacobian_dot(jac, theta, out)
        return out
    return np.einsum("bnd,n->bd", jac, theta)


class LinearValue:
    """V(s) = θᵀ φ(s) on a :class:`lrsel.features.Features` map (eqs 2-30, 6-23), with
    ∂V/∂s = θᵀ ∂φ/∂s (eq 6-31), a one-state feature cache, and heat maps on grids.

    Subclasses provide ``theta`` and call :meth:`_transition_features` from their ``observe``.
    """

    def __init__(self, features: Features, cache_jacobian: bool = False) -> None:
        if not isinstance(features, Features):
            raise ValueError(
                f"features: expected a Features instance, got {type(features).__name__}"
            )
        self.features = features
        self.dim = features.dim
        self.n_features = features.n_features
        self.cache_jacobian = bool(cache_jacobian)
        self._memo_phi = np.zeros(self.n_features)
        self._memo_jac: np.ndarray | None = None

    theta: np.ndarray

    # -- the cache ---------------------------------------------------------------------
    _memo_key: list[float] | None = None
    """The cached state's entries as a list (``s.tolist()``), ``None`` while empty (and in
    critics pickled before the key existed, which then miss the cache once)."""

    def _cached(self, s: np.ndarray) -> bool:
        """Whether ``s`` is an array holding the cached state's numbers (the comparison of
        :func:`lrsel.arrays.same_state`: elementwise ``==``, so NaN equals nothing). A hit
        needs no validation: ``s`` equals a state that was validated when it was cached."""
        return type(s) is np.ndarray and s.tolist() == self._memo_key

    def cached_features(self, s: np.ndarray) -> np.ndarray | None:
        """φ(s) if s ``(dim,)`` is the state whose features were evaluated last (s' of the
        last observed transition), else ``None``: for an agent whose own features are the
        critic's, so that it evaluates them once per step. Read-only."""
        return self._memo_phi if self._cached(s) else None

    def _remember(self, s: np.ndarray) -> np.ndarray:
        """φ(s) computed now and kept (with ∂φ/∂s if ``cache_jacobian``); s validated."""
        S = s.reshape(1, -1)
        if self.cache_jacobian:
            phi, jac = self.features._phi_jac(S)
            self._memo_jac = jac[0]
        else:
            phi = self.features._phi(S)
            self._memo_jac = None
        self._memo_key = s.tolist()
        self._memo_phi = phi[0]
        return self._memo_phi

    def _transition_features(
        self, s: np.ndarray, s_next: np.ndarray, terminal: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """φ(s) (from the cache if s is the last s') and φ(s'), which is cached; with
        ``terminal`` φ(s') is not needed (``None``) and the cache is left alone."""
        if self._cached(s):  # s' of the last transition: validated then
            phi = self._memo_phi
            s_next = as_vector(s_next, self.dim, "s_next")
        else:
            s = as_vector(s, self.dim, "s")
            s_next = as_vector(s_next, self.dim, "s_next")
            phi = self.features._phi(s.reshape(1, -1))[0]
        if terminal:
            return phi, None
        return phi, self._remember(s_next)

    # -- queries (they read the cache, never write it) ---------------------------------
    # ``x.dot(θ)`` is the BLAS call of ``x @ θ`` (ddot, dgemv) for these contiguous float64
    # operands without the matmul machinery: the same numbers, a few µs less per step.
    def value(self, s: np.ndarray) -> float | np.ndarray:
        if self._cached(s):
            return float(self._memo_phi.dot(self.theta))
        S, batched = as_states(s, self.dim, "s")
        if not batched and self._cached(S[0]):
            return float(self._memo_phi.dot(self.theta))
        v = self.batch_values(S)
        return v if batched else float(v[0])

    def gradient(self, s: np.ndarray) -> np.ndarray:
        if self._memo_jac is not None and self._cached(s):  # e.g. VGBP acting in s'
            return self._memo_jac.T.dot(self.theta)
        S, batched = as_states(s, self.dim, "s")
        if batched:  # value_and_gradient's contraction, without its values
            return self.batch_gradients(S)
        if self._memo_jac is not None and self._cached(S[0]):
            return self._memo_jac.T.dot(self.theta)
        return self.features._phi_jac(S)[1][0].T.dot(self.theta)

    def value_and_gradient(self, s: np.ndarray) -> tuple[float | np.ndarray, np.ndarray]:
        S, batched = as_states(s, self.dim, "s")
        phi, jac = self.features._phi_jac(S)
        th = self.theta
        v = phi @ th
        g = jacobian_dot(jac, th)
        return (v, g) if batched else (float(v[0]), g[0])

    def batch_values(self, S: np.ndarray) -> np.ndarray:
        """V at a validated batch ``(B, d)``: ``value(S)``'s numbers without its checks
        (:meth:`Critic.batch_values`)."""
        return self.features._phi(S) @ self.theta

    def batch_gradients(self, S: np.ndarray) -> np.ndarray:
        """∂V/∂s at a validated batch ``(B, d)``: ``gradient(S)`` without its checks."""
        return jacobian_dot(self.features._phi_jac(S)[1], self.theta)

    def value_on_grid(self, axes) -> np.ndarray:
        """V on the tensor grid spanned by ``axes`` (one coordinate array or value per state
        component), shape ``(P_0, …)``; one small matrix product per axis on separable
        features, one batched evaluation otherwise."""
        if isinstance(self.features, SeparableGrid):
            return self.features.grid_evaluate(self.theta, axes)
        S, shape = grid_states(axes, self.dim)
        return (self.features._phi(S) @ self.theta).reshape(shape)


class LinearCritic(LinearValue, Critic):
    """A state-value critic V(s) = θᵀφ(s) (see :class:`LinearValue`) that learns with
    :meth:`_update` on feature vectors; :meth:`observe` evaluates (and caches) the features.
    """

    def __init__(
        self,
        features: Features,
        gamma: float,
        lam: float,
        trace_decay: TraceDecay,
        cache_jacobian: bool = False,
    ):
        super().__init__(features, cache_jacobian)
        self.gamma = as_unit(gamma, "gamma")
        self.lam = as_unit(lam, "lam")
        self.trace_decay: TraceDecay = trace_decay
        self._decay = trace_factor(self.gamma, self.lam, trace_decay)
        self.trace = np.zeros(self.n_features)

    @property
    @abstractmethod
    def theta(self) -> np.ndarray:
        """Current parameter vector θ ``(n,)`` (read-only view semantics)."""

    def observe(self, s: np.ndarray, r: float, s_next: np.ndarray, terminal: bool = False) -> float:
        phi, phi_next = self._transition_features(s, s_next, bool(terminal))
        if phi_next is None:
            phi_next = phi  # ignored: a terminal s' has φ(s') = 0
        return self._update(phi, as_scalar(r, "r"), phi_next, bool(terminal))

    def update(
        self, phi: np.ndarray, r: float, phi_next: np.ndarray, terminal: bool = False
    ) -> float:
        """Learn from one transition given φ(s) and φ(s') ``(n,)``; returns δ.

        For agents that already hold the features. With ``terminal=True`` ``phi_next`` is
        ignored (φ(s') = 0).
        """
        n = self.n_features
        phi = as_vector(phi, n, "phi")
        phi_next = as_vector(phi_next, n, "phi_next")
        return self._update(phi, as_scalar(r, "r"), phi_next, bool(terminal))

    @abstractmethod
    def _update(self, phi: np.ndarray, r: float, phi_next: np.ndarray, terminal: bool) -> float:
        """:meth:`update` on validated inputs."""

    def end_trial(self) -> None:
        self.trace[:] = 0.0
