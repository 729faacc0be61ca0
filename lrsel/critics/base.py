"""Critic interface: state-value estimates V(s), their state gradient and learning updates.

Conventions shared by every critic in :mod:`lrsel.critics`:

* ``value(s)``: one state ``(d,)`` → ``float``; a batch ``(B, d)`` → ``(B,)``.
* ``gradient(s)``: ∂V/∂s, ``(d,)`` → ``(d,)``; ``(B, d)`` → ``(B, d)``.
* ``observe(s, r, s_next, terminal=False)`` learns from one transition and returns the TD
  error ``δ = r + γ V(s') - V(s)`` computed with the parameters *before* the update
  (eq 6-15). ``terminal=True`` marks a true terminal state s' (e.g. the arm leaving its
  operating range): then V(s') is taken as 0, i.e. φ(s') = 0. A time-limit truncation is
  *not* terminal: pass ``terminal=False`` and the critic bootstraps from s'.
* ``end_of_trial()`` is called once after the last transition of every trial (it resets the
  eligibility trace; batched critics may solve there); ``solve()`` forces the parameters to
  be recomputed from the statistics gathered so far (a no-op for incremental critics).

Eligibility traces. The thesis writes ``e ← λ e + ∂V(s_k)/∂θ`` (eqs 2-32, 6-16, 6-33): the
trace decays with λ alone. The conventional TD(λ)/LSTD(λ) decay is γλ. Both are offered,
``trace_decay="lambda"`` (thesis, default) or ``"gamma_lambda"``; :func:`trace_factor`
returns the factor applied to e.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Literal

import numpy as np

from lrsel.checks import as_scalar, as_states, as_unit, as_vector
from lrsel.features.base import Features

__all__ = ["Critic", "LinearCritic", "TraceDecay", "trace_factor"]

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

    @abstractmethod
    def observe(self, s: np.ndarray, r: float, s_next: np.ndarray, terminal: bool = False) -> float:
        """Learn from the transition (s, r, s'); returns δ before the update."""

    def end_of_trial(self) -> None:  # noqa: B027 - optional hook, no-op by default
        """Close a trial: reset the eligibility trace (and solve, for batched critics)."""

    def solve(self) -> None:  # noqa: B027 - optional hook, no-op by default
        """Recompute the parameters from the gathered statistics (no-op by default)."""

    @abstractmethod
    def reset(self) -> None:
        """Return to the initial, untrained state."""


class LinearCritic(Critic):
    """V(s) = θᵀ φ(s) on a :class:`lrsel.features.Features` map (eqs 2-30, 6-23).

    ∂V/∂s = θᵀ ∂φ/∂s (eq 6-31). Subclasses implement :meth:`update` on feature vectors;
    :meth:`observe` evaluates the features and calls it.
    """

    def __init__(self, features: Features, gamma: float, lam: float, trace_decay: TraceDecay):
        if not isinstance(features, Features):
            raise ValueError(
                f"features: expected a Features instance, got {type(features).__name__}"
            )
        self.features = features
        self.dim = features.dim
        self.n_features = features.n_features
        self.gamma = as_unit(gamma, "gamma")
        self.lam = as_unit(lam, "lam")
        self.trace_decay: TraceDecay = trace_decay
        self._decay = trace_factor(self.gamma, self.lam, trace_decay)
        self.trace = np.zeros(self.n_features)

    @property
    @abstractmethod
    def theta(self) -> np.ndarray:
        """Current parameter vector θ ``(n,)`` (read-only view semantics)."""

    def value(self, s: np.ndarray) -> float | np.ndarray:
        S, batched = as_states(s, self.dim, "s")
        v = self.features._phi(S) @ self.theta
        return v if batched else float(v[0])

    def gradient(self, s: np.ndarray) -> np.ndarray:
        return self.value_and_gradient(s)[1]

    def value_and_gradient(self, s: np.ndarray) -> tuple[float | np.ndarray, np.ndarray]:
        S, batched = as_states(s, self.dim, "s")
        phi, jac = self.features._phi_jac(S)
        th = self.theta
        v = phi @ th
        g = np.einsum("bnd,n->bd", jac, th)
        return (v, g) if batched else (float(v[0]), g[0])

    def observe(self, s: np.ndarray, r: float, s_next: np.ndarray, terminal: bool = False) -> float:
        phi, phi_next = self._transition_features(s, s_next)
        return self._update(phi, as_scalar(r, "r"), phi_next, bool(terminal))

    def _transition_features(self, s: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        """φ(s) and φ(s') ``(2, n)`` for one transition, validating both states."""
        S = np.stack([as_vector(s, self.dim, "s"), as_vector(s_next, self.dim, "s_next")])
        return self.features._phi(S)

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

    def end_of_trial(self) -> None:
        self.trace[:] = 0.0
