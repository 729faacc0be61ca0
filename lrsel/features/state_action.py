"""State-action features for discrete-action Q-functions (thesis section 6-7-1, Sarsa).

Each of the ``n_actions`` actions has its own copy of the state features φ_b(s) ∈ Rⁿ; the
state-action feature vector is zero except for the block of the chosen action, e.g. with
three actions ``φ(s, a_1) = [0ᵀ φ_b(s)ᵀ 0ᵀ]ᵀ`` and ``Q(s, a) = θᵀ φ(s, a)``, θ ∈ R^{3n}.
Actions are indices ``0 … n_actions - 1`` (the caller maps them to e.g. {-3, 0, 3} V).

As a :class:`lrsel.features.Features` the map takes the joint input ``x = [s; a]`` of
dimension ``d + 1`` (the action index as the last entry, a float holding an integer), so
any linear critic works as a Q-critic: ``TdCritic(DiscreteActionFeatures(rbf, 3))`` with
``observe(np.r_[s, a], r, np.r_[s2, a2])`` is Sarsa(λ) (eqs 6-10, 6-13, 6-14). The Jacobian
is with respect to x; its last column (the action) is 0.
"""

from __future__ import annotations

import numpy as np

from lrsel.checks import as_int, as_states, as_vector
from lrsel.features.base import Features

__all__ = ["DiscreteActionFeatures"]


class DiscreteActionFeatures(Features):
    """One block of ``state_features`` per discrete action.

    Parameters
    ----------
    state_features:
        Any :class:`lrsel.features.Features` (n features over d state dimensions).
    n_actions:
        Number of discrete actions (``>= 1``).

    ``dim`` is d + 1 (joint input ``[s; a]``), ``n_features`` is ``n_actions * n``; block a
    occupies ``[a * n, (a + 1) * n)``. ``f(s, a)`` / ``f.jacobian(s, a)`` take the state and
    the action separately (``a`` an int, or an int array ``(B,)`` for a batch of states).
    """

    def __init__(self, state_features: Features, n_actions: int) -> None:
        if not isinstance(state_features, Features):
            raise ValueError(
                f"state_features: expected a Features instance, got {type(state_features).__name__}"
            )
        self.state_features = state_features
        self.n_actions = as_int(n_actions, "n_actions", minimum=1)
        self.state_dim = state_features.dim
        self.dim = self.state_dim + 1
        self.n_state = state_features.n_features
        self.n_features = self.n_actions * self.n_state

    def _actions(self, a: np.ndarray) -> np.ndarray:
        ai = a.astype(np.intp)
        if (ai != a).any() or (ai < 0).any() or (ai >= self.n_actions).any():
            raise ValueError(f"a: expected action indices in [0, {self.n_actions}), got {a}"[:200])
        return ai

    def _scatter(self, blocks: np.ndarray, a: np.ndarray) -> np.ndarray:
        B = blocks.shape[0]
        out = np.zeros((B, self.n_actions) + blocks.shape[1:])
        out[np.arange(B), a] = blocks
        return out.reshape((B, self.n_features) + blocks.shape[2:])

    def _phi(self, X: np.ndarray) -> np.ndarray:
        a = self._actions(X[:, -1])
        return self._scatter(self.state_features._phi(X[:, :-1]), a)

    def _phi_jac(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = self._actions(X[:, -1])
        phi, jac = self.state_features._phi_jac(X[:, :-1])
        jac = np.concatenate([jac, np.zeros(jac.shape[:2] + (1,))], axis=2)
        return self._scatter(phi, a), self._scatter(jac, a)

    def _joint(self, s: np.ndarray, a: int | np.ndarray | None) -> np.ndarray:
        if a is None:
            return s
        S, batched = as_states(s, self.state_dim, "s")
        act = np.asarray(a)
        want = (S.shape[0],) if batched else ()
        if act.shape != want or not np.issubdtype(act.dtype, np.integer):
            raise ValueError(f"a: expected integer action(s) of shape {want}, got {a!r}"[:200])
        X = np.concatenate([S, act.reshape(-1, 1).astype(np.float64)], axis=1)
        return X if batched else X[0]

    def __call__(self, s: np.ndarray, a: int | np.ndarray | None = None) -> np.ndarray:
        """φ(s, a) ``(n_actions * n,)`` (batch: ``(B, ·)``); with ``a=None``, s is ``[s; a]``."""
        return super().__call__(self._joint(s, a))

    def jacobian(self, s: np.ndarray, a: int | np.ndarray | None = None) -> np.ndarray:
        """∂φ/∂[s; a]: ``(n_actions * n, d + 1)`` or ``(B, n_actions * n, d + 1)``."""
        return super().jacobian(self._joint(s, a))

    def q_values(self, theta: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Q(s, a) for every action: ``(n_actions,)`` for one state, ``(B, n_actions)``."""
        th = as_vector(theta, self.n_features, "theta").reshape(self.n_actions, self.n_state)
        S, batched = as_states(s, self.state_dim, "s")
        q = self.state_features._phi(S) @ th.T
        return q if batched else q[0]

    def block(self, a: int) -> slice:
        """Slice of θ (or φ) that belongs to action ``a``."""
        a = as_int(a, "a")
        if a >= self.n_actions:
            raise ValueError(f"a: expected an index in [0, {self.n_actions}), got {a}")
        return slice(a * self.n_state, (a + 1) * self.n_state)

    def __repr__(self) -> str:
        return f"DiscreteActionFeatures({self.state_features!r}, n_actions={self.n_actions})"
