"""State-action features for discrete-action Q-functions (thesis section 6-7-1, Sarsa).

Each of the ``n_actions`` actions has its own copy of the state features φ_b(s) ∈ Rⁿ; the
state-action feature vector is zero except for the block of the chosen action, e.g. with
three actions ``φ(s, a_1) = [0ᵀ φ_b(s)ᵀ 0ᵀ]ᵀ`` and ``Q(s, a) = θᵀ φ(s, a)``, θ ∈ R^{3n}.
Actions are indices ``0 … n_actions - 1`` (the caller maps them to e.g. {-3, 0, 3} V).
"""

from __future__ import annotations

import numpy as np

from lrsel.checks import as_int, as_states, as_vector
from lrsel.features.base import Features

__all__ = ["DiscreteActionFeatures"]


class DiscreteActionFeatures:
    """One block of ``state_features`` per discrete action.

    Parameters
    ----------
    state_features:
        Any :class:`lrsel.features.Features` (n features over d state dimensions).
    n_actions:
        Number of discrete actions (``>= 1``).

    ``dim`` is d, ``n_features`` is ``n_actions * n``; block a occupies
    ``[a * n, (a + 1) * n)``.
    """

    def __init__(self, state_features: Features, n_actions: int) -> None:
        if not isinstance(state_features, Features):
            raise ValueError(
                f"state_features: expected a Features instance, got {type(state_features).__name__}"
            )
        self.state_features = state_features
        self.n_actions = as_int(n_actions, "n_actions", minimum=1)
        self.dim = state_features.dim
        self.n_state = state_features.n_features
        self.n_features = self.n_actions * self.n_state

    def _actions(self, a: object, B: int, batched: bool) -> np.ndarray:
        arr = np.asarray(a)
        want = (B,) if batched else ()
        if arr.shape != want or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"a: expected integer action(s) of shape {want}, got {a!r}"[:200])
        if ((arr < 0) | (arr >= self.n_actions)).any():
            raise ValueError(f"a: expected indices in [0, {self.n_actions}), got {a!r}"[:200])
        return arr.reshape(-1)

    def _scatter(self, blocks: np.ndarray, a: np.ndarray) -> np.ndarray:
        B = blocks.shape[0]
        out = np.zeros((B, self.n_actions) + blocks.shape[1:])
        out[np.arange(B), a] = blocks
        return out.reshape((B, self.n_features) + blocks.shape[2:])

    def __call__(self, s: np.ndarray, a: int | np.ndarray) -> np.ndarray:
        """φ(s, a): one state ``(d,)`` and action → ``(n_actions * n,)``; batch → ``(B, ·)``."""
        S, batched = as_states(s, self.dim, "s")
        act = self._actions(a, S.shape[0], batched)
        out = self._scatter(self.state_features._phi(S), act)
        return out if batched else out[0]

    def jacobian(self, s: np.ndarray, a: int | np.ndarray) -> np.ndarray:
        """∂φ(s, a)/∂s: ``(n_actions * n, d)`` or ``(B, n_actions * n, d)``."""
        S, batched = as_states(s, self.dim, "s")
        act = self._actions(a, S.shape[0], batched)
        out = self._scatter(self.state_features._phi_jac(S)[1], act)
        return out if batched else out[0]

    def q_values(self, theta: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Q(s, a) for every action: ``(n_actions,)`` for one state, ``(B, n_actions)``."""
        th = as_vector(theta, self.n_features, "theta").reshape(self.n_actions, self.n_state)
        S, batched = as_states(s, self.dim, "s")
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
